#!/usr/bin/env bash
# Training speed of the demo on an idle machine and beside other work: it/s of
# configs/demo_room1_motion.txt (2 threads, DSK steps) alone, then beside BUSY
# single-thread CPU-bound processes (default 2), as the program sets itself up and
# with the OpenMP wait policy forced to active (busy-waiting threads, libgomp's
# behaviour when nothing sets it) for comparison.
# Usage: bench/busy_machine.sh [ITERS] [OUT_DIR]   (POLICIES=shipped: skip the forced-active rows)
#   ITERS    iterations per run (default 200; the DSK from iteration 20, it/s
#            counted from iteration 50)
#   OUT_DIR  scratch folder (default bench_out/busy_machine)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
iters=${1:-200}
out=${2:-$here/bench_out/busy_machine}
bin=${BIN:-$here/build/deblur-nerf}
busy=${BUSY:-2}
threads=${THREADS:-2}
[ -x "$bin" ] || { echo "build first: cmake --build build" >&2; exit 2; }
[ "$iters" -gt 50 ] || { echo "ITERS must be above 50" >&2; exit 2; }
mkdir -p "$out"
hogs=()
stop_hogs() { [ ${#hogs[@]} -gt 0 ] && kill "${hogs[@]}" 2>/dev/null; wait "${hogs[@]}" 2>/dev/null || true; hogs=(); }
trap stop_hogs EXIT
# it/s between iteration 50 and the last, from train_log.csv (wall-clock training time)
run() { # NAME [env ...]
  local name=$1
  shift
  rm -rf "${out:?}/$name"
  env "$@" "$bin" train --config "$here/configs/demo_room1_motion.txt" --datadir "$here/demo/room1_motion" \
    --basedir "$out" --expname "$name" --N_iters "$iters" --kernel_start_iter 20 --threads "$threads" --i_print 10 --i_weights 100000 \
    --i_testset 100000 --i_video 100000 > "$out/$name.log" 2>&1
  awk -F, 'NR > 1 && $1 == 50 {t0 = $2} NR > 1 {it = $1; t = $2} END {printf "%.2f", (it - 50) / (t - t0)}' \
    "$out/$name/train_log.csv"
}
printf "%-34s %8s %8s %8s\n" "wait policy" "idle" "busy" "busy/idle"
for policy in ${POLICIES:-shipped active}; do
  envs=()
  [ "$policy" = active ] && envs=(OMP_WAIT_POLICY=active)
  idle=$(run "idle_$policy" "${envs[@]}")
  for _ in $(seq "$busy"); do (while :; do :; done) & hogs+=($!); done
  loaded=$(run "busy_$policy" "${envs[@]}")
  stop_hogs
  label=$([ "$policy" = shipped ] && echo "as shipped (${OMP_WAIT_POLICY:-program default})" || echo "OMP_WAIT_POLICY=active")
  printf "%-34s %8s %8s %7.0f%%\n" "$label" "$idle" "$loaded" "$(awk -v a="$idle" -v b="$loaded" 'BEGIN {print 100 * b / a}')"
done
echo "(it/s, $threads threads, beside $busy busy single-thread processes, iterations 50-$iters)"
