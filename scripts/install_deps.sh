#!/usr/bin/env bash
# Installs the Debian packages deblur-nerf builds against (idempotent).
#   scripts/install_deps.sh             build + tests
#   scripts/install_deps.sh --checks    also the robustness checks of CI: clang with
#                                       libFuzzer (scripts/fuzz.sh), valgrind
#                                       (scripts/valgrind_demo.sh)
#   scripts/install_deps.sh --optional  also the programs the optional tests need
#                                       (CI runs them all): colmap (cli_colmap), ffmpeg
#                                       (cli_outputs), chromium (cli_report_browser),
#                                       blender + numpy for its Python (cli_blender_tool)
set -euo pipefail
pkgs=(gcc cmake make libopenblas-openmp-dev libstb-dev libcjson-dev)
case "${1:-}" in
  --checks) pkgs+=(clang libclang-rt-dev valgrind) ;;
  --optional) pkgs+=(colmap ffmpeg chromium blender python3-numpy) ;;
  "") ;;
  *) echo "usage: scripts/install_deps.sh [--checks | --optional]" >&2; exit 2 ;;
esac
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  # Lock::Timeout: wait for another apt-get on the same machine instead of failing.
  $SUDO apt-get -o DPkg::Lock::Timeout=600 update -qq || true
  $SUDO apt-get -o DPkg::Lock::Timeout=600 install -y --no-install-recommends "${missing[@]}"
fi
