#!/usr/bin/env bash
# Builds the whole project with AddressSanitizer + UndefinedBehaviorSanitizer
# in its own build dir and runs the whole ctest suite under it.
#   scripts/sanitize.sh [BUILD_DIR]      (default build-asan; CC=clang to switch compiler)
# Any ASan/UBSan report aborts the test that hit it, so the suite fails.
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-build-asan}
cc=${CC:-gcc}
flags="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined"
# -O1 keeps the suite fast enough; -g gives file:line in reports.
cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER="$cc" \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g" -DCMAKE_C_FLAGS="$flags" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
cmake --build "$dir" -j"${JOBS:-2}"
# Leaks count as failures; OpenBLAS/OpenMP thread pools keep memory until exit, which
# LSan does not report (still reachable). halt_on_error: the first error fails the test.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:halt_on_error=1:abort_on_error=0:strict_string_checks=1:detect_stack_use_after_return=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
# The program re-executes itself for OpenBLAS' core type; that is fine under ASan.
start=$(date +%s)
ctest --test-dir "$dir" --output-on-failure ${CTEST_ARGS:-}
echo "sanitize.sh: whole suite passed under ASan+UBSan in $(( $(date +%s) - start )) s"
