#!/usr/bin/env bash
# Installs the Debian 12 packages compasscal needs to build, test and run (as root, or through sudo).
#   build:  cmake g++ make libeigen3-dev libceres-dev libcli11-dev nlohmann-json3-dev libfmt-dev
#           libserialport-dev libcpp-httplib-dev (the station: serial ports, the live web view)
#   tests:  libgtest-dev libbenchmark-dev chromium (headless rendering of the HTML report), clang-14 (the
#           sanitizer build and the libFuzzer harnesses), clang-format-14 (the format check), ccache (a
#           compiler cache that a fresh clone on a machine that built the same code reuses)
set -euo pipefail
packages=(cmake g++ make libeigen3-dev libceres-dev libcli11-dev nlohmann-json3-dev libfmt-dev
          libserialport-dev libcpp-httplib-dev)
if [[ "${1:-}" == "--tests" ]]; then
  packages+=(libgtest-dev libbenchmark-dev chromium clang-14 libclang-rt-14-dev clang-format-14 ccache)
fi
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "compasscal: installing Debian packages: ${missing[*]}"
  SUDO=""
  [[ $(id -u) -ne 0 ]] && SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  echo "compasscal: all needed Debian packages are installed (${packages[*]})"
fi
