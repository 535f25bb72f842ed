# Determinism: the same seed, config and thread count give bit-identical
# checkpoints (and occupancy grids), for both backbones at 1 and at 2 threads.
# On the hash backbone 1 and 2 threads agree too (chunks of rays in works of
# their own, added in a fixed order; the DSK's GEMMs in fixed row blocks, one
# thread each), which lets the program change its thread count with the
# machine's load (adapt_threads): asserted, with the marcher and with the
# proposal sampler. The mlp backbone's per-thread partial sums are added in
# thread order, so there the thread count is part of the result (printed).
# usage: bash cli_determinism.sh PATH/TO/deblur-nerf SOURCE_DIR
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_determinism.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
unset OMP_NUM_THREADS OPENBLAS_NUM_THREADS # the config key `threads` decides
# threads that sleep instead of spinning at barriers: on a busy machine 2 spinning
# threads are many times slower (the results do not depend on it)
export OMP_WAIT_POLICY=PASSIVE
. "$SRC/tests/lib/cli_common.sh"

SCENE=$SRC/demo/room1_motion
HASH="--config $SRC/configs/demo_room1_motion.txt --N_rand 64 --hash_log2_size 12 --hash_levels 8 --prop_samples 0 --march_step 0.015625
      --kernel_num_hidden 1 --kernel_num_wide 32 --occ_res 32 --occ_warmup 4 --occ_update_every 2 --kernel_start_iter 4"
MLP="--config $SRC/configs/demo_room1_motion_mlp.txt --N_rand 64 --N_samples 8 --N_importance 8 --netdepth 3
     --netdepth_fine 3 --netwidth 32 --netwidth_fine 32 --kernel_num_hidden 2 --kernel_num_wide 32 --kernel_start_iter 4"
COMMON="--datadir $SCENE --llffhold 100 --N_iters 8 --i_weights 8 --i_testset 100000 --i_print 100"
for bb in hash mlp; do
    if [ $bb = hash ]; then SET=$HASH E=demo_room1_motion; else SET=$MLP E=demo_room1_motion_mlp; fi
    for th in 1 2; do
        for k in a b; do
            "$BIN" train $SET $COMMON --threads $th --basedir "$TMP/$bb$th$k" >/dev/null 2>"$TMP/$bb$th$k.err" ||
                fail "$bb --threads $th: exit status $?: $(head -c 300 "$TMP/$bb$th$k.err")"
        done
        same=1
        for f in ckpt_000008.bin ckpt_000008.occ; do
            [ $bb = mlp ] && [ $f = ckpt_000008.occ ] && continue
            cmp -s "$TMP/${bb}${th}a/$E/$f" "$TMP/${bb}${th}b/$E/$f" || same=0
        done
        [ $same = 1 ] && ok "$bb backbone, --threads $th: two runs give identical checkpoints" ||
            fail "$bb backbone, --threads $th: two runs give different checkpoints"
    done
    if [ $bb = hash ]; then
        cmp -s "$TMP/${bb}1a/$E/ckpt_000008.bin" "$TMP/${bb}2a/$E/ckpt_000008.bin" &&
            ok "hash backbone: --threads 1 and 2 give identical checkpoints" ||
            fail "hash backbone: --threads 1 and 2 give different checkpoints"
    else
        cmp -s "$TMP/${bb}1a/$E/ckpt_000008.bin" "$TMP/${bb}2a/$E/ckpt_000008.bin" &&
            echo "     $bb backbone: --threads 1 and 2 agree too" ||
            echo "     $bb backbone: --threads 1 and 2 differ (expected: per-thread partial sums)"
    fi
done
# the proposal sampler with the DSK from iteration 4, 1 against 2 threads
for th in 1 2; do
    "$BIN" train $HASH $COMMON --prop_samples 16 --prop_fine 8 --threads $th --basedir "$TMP/prop$th" >/dev/null \
        2>"$TMP/prop$th.err" || fail "proposal --threads $th: exit status $?: $(head -c 300 "$TMP/prop$th.err")"
done
cmp -s "$TMP/prop1/demo_room1_motion/ckpt_000008.bin" "$TMP/prop2/demo_room1_motion/ckpt_000008.bin" &&
    ok "hash backbone, proposal sampler: --threads 1 and 2 give identical checkpoints" ||
    fail "hash backbone, proposal sampler: --threads 1 and 2 give different checkpoints"

cli_finish
