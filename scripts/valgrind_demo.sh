#!/usr/bin/env bash
# Memcheck on the real program: `train` of configs/demo_room1_motion.txt for a
# few iterations (writes a checkpoint), then `render --test` from it.
#   scripts/valgrind_demo.sh [BUILD_DIR]    (default build-valgrind; ITERS=2)
# Builds a portable (-DDN_NATIVE=OFF) -O1 -g binary: valgrind does not decode
# AVX-512, and OpenBLAS is pinned to its Haswell (AVX2) kernels for the same
# reason. Any memcheck error or definite leak fails the script (exit 1).
set -euo pipefail
cd "$(dirname "$0")/.."
command -v valgrind >/dev/null || { echo "valgrind_demo.sh: valgrind not installed; skipped"; exit 77; }
dir=${1:-build-valgrind}
iters=${ITERS:-2}
cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DDN_NATIVE=OFF -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g" >/dev/null
cmake --build "$dir" -j"${JOBS:-2}" --target deblur-nerf
tmp=$(mktemp -d "${TMPDIR:-/tmp}/valgrind_demo.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 OPENBLAS_CORETYPE=Haswell DN_NO_REEXEC=1
# --track-origins=yes (where an uninitialised value came from) doubles the time: add it
# through VALGRIND_EXTRA when an error needs explaining.
vg=(valgrind --tool=memcheck --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=definite
    --show-leak-kinds=definite --num-callers=30 -q ${VALGRIND_EXTRA:-})
# Fewer rays, a coarser march and one held-out view (llffhold 100: a 210x140 view
# takes minutes under memcheck) instead of the demo's 5; the code paths (hash grid,
# occupancy, DSK, tone mapping, Adam, checkpoint, test render) are the same.
small=(--N_rand 64 --march_step 0.03 --llffhold 100 --i_print 1 --i_weights "$iters" --i_testset 1000000
       --i_video 1000000)
t0=$(date +%s)
echo "valgrind_demo.sh: train $iters iterations"
"${vg[@]}" "$dir/deblur-nerf" train --config configs/demo_room1_motion.txt --basedir "$tmp/logs" \
    --N_iters "$iters" "${small[@]}" > "$tmp/train.out"
ls "$tmp/logs/demo_room1_motion/" | grep -q '^ckpt_.*\.bin$' || { echo "valgrind_demo.sh: train wrote no checkpoint"; exit 1; }
echo "valgrind_demo.sh: render --test"
"${vg[@]}" "$dir/deblur-nerf" render --config configs/demo_room1_motion.txt --basedir "$tmp/logs" --test \
    --march_step 0.03 --llffhold 100 > "$tmp/render.out"
ls "$tmp/logs/demo_room1_motion/"renderonly_test_*/000.png >/dev/null
echo "valgrind_demo.sh: no memcheck errors, no definite leaks ($(( $(date +%s) - t0 )) s)"
