#!/usr/bin/env bash
# Time to quality on room1 (420x280, every 8th view sharp and held out): test-view
# PSNR/SSIM against the sharp views after every minute of training, on the hash
# backbone, for motion and defocus blur, for each kernel type: the physical model
# of the blur (motion / defocus), the published DSK and kernel_type = none
# (KERNELS_motion / KERNELS_defocus override the lists, ARGS_motion the motion
# model's options).
# Usage: bench/time_to_quality.sh [MINUTES] [DATA_ROOT] [OUT_DIR]
#   MINUTES   training time per run (default 30)
#   DATA_ROOT folder holding room1/ (default ../shared/data)
#   OUT_DIR   where runs and CSVs go (default bench_out/time_to_quality)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
minutes=${1:-30}
data=${2:-$here/../shared/data}
out=${3:-$here/bench_out/time_to_quality}
bin=${BIN:-$here/build/deblur-nerf}
[ -x "$bin" ] || { echo "build first: cmake --build build" >&2; exit 2; }
[ -d "$data/room1/motion" ] || { echo "$data/room1/motion: not found (give DATA_ROOT)" >&2; exit 2; }
mkdir -p "$out"
csv=$out/time_to_quality.csv
echo "scene,kernel,train_minutes,iteration,test_psnr,test_ssim" > "$csv"
# The two runs of a scene go side by side, one core each (THREADS=2 runs them one
# after the other with both cores); minutes are minutes of training time, the
# evaluations are not counted.
threads=${THREADS:-1}
# With one thread a run's training time is its CPU time (CLOCK=wall to change), so
# other work on the machine slows the benchmark down without changing its figures.
clock=${CLOCK:-$([ "$threads" = 1 ] && echo cpu || echo wall)}
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-passive}
kernels_motion=${KERNELS_motion:-motion deformablesparsekernel none}
kernels_defocus=${KERNELS_defocus:-defocus deformablesparsekernel none}
# The motion model with 4 jittered exposure times (28.97 dB at 20 minutes on room1
# with the configs' lrate_final; ARGS_motion to change)
args_motion=${ARGS_motion---motion_samples 4 --motion_jitter}
args_of() { [ "$1" = motion ] && echo "$args_motion" || true; }
kernels_of() { if [ "$1" = motion ]; then echo "$kernels_motion"; else echo "$kernels_defocus"; fi; }
for scene in motion defocus; do
  pids=()
  for kernel in $(kernels_of $scene); do
    name=${scene}_${kernel}
    rm -rf "$out/$name"
    "$bin" train --config "$here/configs/room1_${scene}.txt" --datadir "$data/room1/$scene" \
      --basedir "$out" --expname "$name" --kernel_type "$kernel" $(args_of "$kernel") --threads "$threads" --budget_clock "$clock" \
      --time_budget "$minutes" --eval_minutes 1 --N_iters 1000000 > "$out/$name.log" 2>&1 &
    pids+=($!)
    [ "$threads" -gt 1 ] && wait "${pids[-1]}"
  done
  wait "${pids[@]}"
  for kernel in $(kernels_of $scene); do
    tail -n +2 "$out/${scene}_${kernel}/quality.csv" | sed "s/^/$scene,$kernel,/" >> "$csv"
  done
done
echo "written: $csv"
for scene in motion defocus; do
  printf "%-8s %-8s" scene minute; for k in $(kernels_of $scene); do printf " %14s %6s" "$k" SSIM; done; echo
  for m in $(seq 1 "$minutes"); do
    row="" any=0
    for k in $(kernels_of $scene); do
      v=$(awk -F, -v s=$scene -v k=$k -v m=$m '$1==s && $2==k && int($3+0.5)==m {print $5, $6; exit}' "$csv")
      [ -n "$v" ] && any=1
      row="$row $(printf " %14s %6s" ${v:-- -})"
    done
    [ $any = 1 ] && printf "%-8s %-8s%s\n" "$scene" "$m" "$row"
  done
done
