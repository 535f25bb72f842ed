#!/usr/bin/env bash
# Installs the Debian packages deblur-nerf builds against (idempotent).
#   scripts/install_deps.sh            build + tests
#   scripts/install_deps.sh --checks   also the robustness checks of CI: clang with
#                                      libFuzzer (scripts/fuzz.sh), valgrind
#                                      (scripts/valgrind_demo.sh)
set -euo pipefail
pkgs=(gcc cmake make libopenblas-openmp-dev libstb-dev libcjson-dev)
[ "${1:-}" = --checks ] && pkgs+=(clang libclang-rt-dev valgrind)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq || true
  $SUDO apt-get install -y --no-install-recommends "${missing[@]}"
fi
