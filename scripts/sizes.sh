#!/usr/bin/env bash
# Lists the longest functions and the largest source files of src/ and apps/ (or of the folders given), the
# figures behind the house limits: no function over 100 lines, no source file over 800.
#
# A function's length is counted from the line of its name to the line of its closing brace, both included.
# Functions are found by matching braces over the sources with comments, string and character literals (raw
# strings too) and preprocessor lines blanked out: a brace at namespace or class scope whose declaration ends
# in a parameter list (then `const`, `noexcept`, `override`, a trailing return type or a constructor's
# initialiser list) opens a function; lambdas and local classes count towards the function that holds them.
#
# Usage: scripts/sizes.sh [--functions N] [--files N] [--check] [DIR...]
#   --functions N  list the N longest functions (default 15)
#   --files N      list the N largest files (default 10)
#   --check        exit 1 when a function is over 100 lines or a file over 800
set -euo pipefail
cd "$(dirname "$0")/.."
functions=15
files=10
check=0
dirs=()
while (($#)); do
  case "$1" in
    --functions)
      functions=$2
      shift 2
      ;;
    --files)
      files=$2
      shift 2
      ;;
    --check)
      check=1
      shift
      ;;
    -h | --help)
      sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'
      exit 0
      ;;
    -*)
      echo "usage: scripts/sizes.sh [--functions N] [--files N] [--check] [DIR...]" >&2
      exit 2
      ;;
    *)
      dirs+=("$1")
      shift
      ;;
  esac
done
((${#dirs[@]})) || dirs=(src apps)
mapfile -t sources < <(find "${dirs[@]}" -type f \( -name '*.cpp' -o -name '*.hpp' \) | sort)

python3 - "$functions" "$files" "$check" "${sources[@]}" <<'PY'
import re
import signal
import sys

signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # quiet when the reader stops early (| head)

MAX_FUNCTION_LINES = 100
MAX_FILE_LINES = 800


def blank_literals(text):
    """The source with comments, literals and preprocessor lines replaced by spaces (newlines kept)."""
    out = []
    i, n = 0, len(text)
    at_line_start = True
    while i < n:
        c = text[i]
        if at_line_start and c == "#":
            # A preprocessor directive, with its continuation lines.
            while i < n and text[i] != "\n":
                if text[i] == "\\" and i + 1 < n and text[i + 1] == "\n":
                    out.append(" \n")
                    i += 2
                    continue
                out.append(" ")
                i += 1
            continue
        if c == "\n":
            at_line_start = True
            out.append(c)
            i += 1
            continue
        if not c.isspace():
            at_line_start = False
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
            continue
        if text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
            continue
        raw = re.match(r'(?:u8|u|U|L)?R"([^()\\ ]{0,16})\(', text[i:i + 24])
        if raw and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            end = text.find(")" + raw.group(1) + '"', i + raw.end())
            j = n if end < 0 else end + len(raw.group(1)) + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
            continue
        if c == "'":
            # A digit separator (1'000) when the token before it is a number.
            k = i - 1
            while k >= 0 and (text[k].isalnum() or text[k] in "_."):
                k -= 1
            if k + 1 < i and text[k + 1].isdigit():
                out.append(" ")
                i += 1
                continue
        if c in "\"'":
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            j = min(j + 1, n)
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
            continue
        out.append(c)
        i += 1
    return "".join(out)


def strip_template_heads(header):
    """The declaration without its `template <...>` heads."""
    while True:
        m = re.search(r"\btemplate\s*<", header)
        if not m:
            return header
        depth, j = 1, m.end()
        while j < len(header) and depth:
            depth += {"<": 1, ">": -1}.get(header[j], 0)
            j += 1
        header = header[:m.start()] + " " + header[j:]


def top_level(header):
    """The header with everything inside parentheses, brackets and braces replaced by spaces."""
    out, depth = [], 0
    for c in header:
        if c in "([{":
            out.append(c if depth == 0 else " ")
            depth += 1
        elif c in ")]}":
            depth -= 1
            out.append(c if depth == 0 else " ")
        else:
            out.append(c if depth == 0 else " ")
    return "".join(out)


NAME = r"(~?[A-Za-z_]\w*(?:\s*<[^;{}()]*?>)?(?:\s*::\s*~?[A-Za-z_]\w*(?:\s*<[^;{}()]*?>)?)*" \
       r"|(?:[A-Za-z_]\w*\s*::\s*)*operator\s*(?:\(\)|[^\s(]+|\s+[A-Za-z_][\w:<>*& ]*))\s*\($"
QUALIFIERS = re.compile(r"^\s*(?:(?:const|noexcept|override|final|mutable|volatile|&&|&)\s*|noexcept\s*\(\)\s*)*"
                        r"(?:->[^;{}=]*)?$")
CONTROL = {"if", "for", "while", "switch", "catch", "return", "sizeof", "decltype", "alignof", "static_assert"}


def function_name(header):
    """The name of the function whose body the header opens, or None when the brace opens no function."""
    header = strip_template_heads(header)
    flat = top_level(header)
    if re.search(r"\b(namespace|class|struct|union|enum|extern)\b", flat) and "(" not in flat:
        return None
    # A constructor's initialiser list: the declaration ends at the ':' after the parameter list.
    m = re.search(r"\)\s*(?:noexcept\s*)?:(?!:)", flat)
    if m:
        flat = flat[:m.start() + 1]
    if "(" not in flat:
        return None
    close = flat.rfind(")")
    if not QUALIFIERS.match(flat[close + 1:]):
        return None
    before_params = flat[:flat.rfind("(", 0, close) + 1]
    if re.search(r"(?<![<>!=])=(?!=)", re.sub(r"operator\s*\S+", "", before_params)):
        return None  # an initialiser: `auto f = [](...) {`
    name = re.search(NAME, before_params)
    if not name:
        return None
    name = re.sub(r"\s+", "", name.group(1)) if "operator" not in name.group(1) else \
        re.sub(r"\s+", " ", name.group(1)).strip()
    if name in CONTROL:
        return None
    return name


def functions_of(path):
    text = open(path, encoding="utf-8", errors="replace").read()
    code = blank_literals(text)
    found = []
    # A stack of scopes: 'scope' (namespace, class, extern) or 'body' (a function's body or data in braces).
    stack = []
    header_start = 0
    line = 1
    # In a constructor's initialiser list a brace after a name (`x_{1}`) belongs to the list.
    i, n = 0, len(code)
    while i < n:
        c = code[i]
        if c == "\n":
            line += 1
        elif c in ";}" and not any(kind != "scope" for kind, *_ in stack):
            if c == "}" and stack:
                stack.pop()
            header_start = i + 1
        elif c == "{" and not any(kind != "scope" for kind, *_ in stack):
            header = code[header_start:i]
            flat = top_level(strip_template_heads(header))
            in_init_list = re.search(r"\)\s*(?:noexcept\s*)?:(?!:)", flat) and re.search(r"[\w>]\s*$", header)
            if in_init_list:
                # Skip the member initialiser's braces.
                depth, j = 1, i + 1
                while j < n and depth:
                    depth += {"{": 1, "}": -1}.get(code[j], 0)
                    line += code[j] == "\n"
                    j += 1
                i = j
                continue
            name = function_name(header)
            if name is None and re.search(r"\b(namespace|class|struct|union|extern)\b", flat) \
                    and not re.search(r"=", flat):
                stack.append(("scope",))
                header_start = i + 1
            else:
                name_offset = header_start + (header.find(name.split("::")[-1].split("<")[0])
                                              if name else len(header))
                start_line = code.count("\n", 0, name_offset) + 1
                stack.append(("body", name, start_line))
        elif c == "{":
            stack.append(("block",))
        elif c == "}" and stack:
            kind, *rest = stack.pop()
            if kind == "body":
                name, start_line = rest
                if name is not None:
                    found.append((line - start_line + 1, name, path, start_line))
                if not any(k != "scope" for k, *_ in stack):
                    header_start = i + 1
        i += 1
    return found, text.count("\n")


max_functions, max_files, check = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3] == "1"
all_functions, all_files = [], []
for path in sys.argv[4:]:
    found, lines = functions_of(path)
    all_functions += found
    all_files.append((lines, path))
all_functions.sort(key=lambda f: (-f[0], f[2], f[3]))
all_files.sort(key=lambda f: (-f[0], f[1]))

print(f"longest functions ({len(all_functions)} in {len(all_files)} files):")
print(f"{'lines':>6}  {'function':<48} where")
for lines, name, path, start in all_functions[:max_functions]:
    print(f"{lines:>6}  {name:<48} {path}:{start}")
print()
print("largest files:")
print(f"{'lines':>6}  file")
for lines, path in all_files[:max_files]:
    print(f"{lines:>6}  {path}")
over_functions = [f for f in all_functions if f[0] > MAX_FUNCTION_LINES]
over_files = [f for f in all_files if f[0] > MAX_FILE_LINES]
print()
print(f"over the limits: {len(over_functions)} functions over {MAX_FUNCTION_LINES} lines, "
      f"{len(over_files)} files over {MAX_FILE_LINES}")
if check and (over_functions or over_files):
    for lines, name, path, start in over_functions:
        print(f"  {path}:{start}: {name} is {lines} lines")
    for lines, path in over_files:
        print(f"  {path} is {lines} lines")
    sys.exit(1)
PY
