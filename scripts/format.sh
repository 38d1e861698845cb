#!/usr/bin/env bash
# Formats the C++ sources tracked by git (*.cpp, *.hpp) with clang-format-14 and the repository's
# .clang-format, in place. With --check (a stage of scripts/test.sh), fails when that changed a file, and
# shows the change with `git diff --exit-code` over the files it reformatted, as fmt's CI does.
# Usage: scripts/format.sh [--check]
set -euo pipefail
cd "$(dirname "$0")/.."
CLANG_FORMAT=${CLANG_FORMAT:-clang-format-14}
check=0
case "${1:-}" in
  --check) check=1 ;;
  "") ;;
  *)
    echo "usage: scripts/format.sh [--check]" >&2
    exit 2
    ;;
esac
mapfile -t files < <(git ls-files '*.cpp' '*.hpp')
# The files whose formatting would change (clang-format names each in a warning).
mapfile -t changed < <("$CLANG_FORMAT" --style=file --dry-run "${files[@]}" 2>&1 |
  sed -n 's/^\(.*\):[0-9]*:[0-9]*: warning: code should be clang-formatted.*/\1/p' | sort -u)
((${#changed[@]})) && "$CLANG_FORMAT" --style=file -i "${changed[@]}"
echo "format: ${#files[@]} files, ${#changed[@]} reformatted"
if ((check && ${#changed[@]})); then
  echo "format: these files were not formatted by $CLANG_FORMAT (now they are; commit the change):"
  git --no-pager diff --exit-code -- "${changed[@]}"
fi
