#!/usr/bin/env bash
# The hash backbone end to end with a tiny network: train with the DSK and the
# occupancy grid, resume, render the test view; the same seed twice gives the
# same checkpoint. Usage: cli_hash.sh BIN SRC
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
FAILS=0
fail() { echo "FAIL: $*"; FAILS=$((FAILS + 1)); }
ok() { echo "ok   $*"; }
TINY="--hash_levels 4 --hash_log2_size 12 --hash_finest_res 64 --density_hidden 16 --color_hidden 16
      --prop_samples 0 --march_step 0.03125 --occ_warmup 2 --occ_update_every 2 --occ_res 16 --N_rand 32
      --kernel_start_iter 4 --llffhold 100 --i_print 2 --i_weights 4 --i_testset 1000"
run() { # run BASEDIR LOG ARGS...
    local base=$1 log=$2
    shift 2
    "$BIN" train --config "$SRC/configs/demo_room1_motion.txt" --datadir "$SRC/demo/room1_motion" \
        --basedir "$base" $TINY "$@" >"$TMP/$log.out" 2>"$TMP/$log.err"
    local rc=$?
    [ $rc -eq 0 ] || fail "train $log: exit $rc: $(head -c 300 "$TMP/$log.err")"
}
E=demo_room1_motion
run "$TMP/a" a --N_iters 8
[ -f "$TMP/a/$E/ckpt_000008.bin" ] && ok "hash run wrote ckpt_000008.bin" || fail "no checkpoint"
grep -q "hash backbone" "$TMP/a.out" && ok "header names the hash backbone" || fail "header: $(head -1 "$TMP/a.out")"
grep -q "DSK" "$TMP/a.out" && ok "the DSK ran" || fail "no DSK iterations in the log"
[ -f "$TMP/a/$E/testset_000008/000.png" ] && ok "test view rendered" || fail "no test render"
grep -Eq "mean +[0-9.]+ +[0-9.]+" "$TMP/a.out" && ok "PSNR/SSIM printed" || fail "no metrics"
run "$TMP/b" b --N_iters 8
cmp -s "$TMP/a/$E/ckpt_000008.bin" "$TMP/b/$E/ckpt_000008.bin" && ok "same seed: identical checkpoints" ||
    fail "same seed gave different checkpoints"
run "$TMP/a" a2 --N_iters 10
grep -q "Resuming from" "$TMP/a2.out" && [ -f "$TMP/a/$E/ckpt_000010.bin" ] && ok "resumed to iteration 10" ||
    fail "resume: $(head -3 "$TMP/a2.out")"
"$BIN" render --config "$SRC/configs/demo_room1_motion.txt" --datadir "$SRC/demo/room1_motion" --basedir "$TMP/a" \
    $TINY --test >"$TMP/r.out" 2>"$TMP/r.err" && [ -f "$TMP/a/$E/renderonly_test_000010/000.png" ] &&
    ok "render --test from the checkpoint" || fail "render: $(cat "$TMP/r.err")"
# The proposal sampler's test-time counts (render_prop_samples / render_prop_fine):
# fewer samples give another image, the same counts as training the same one.
PROP="--prop_samples 16 --prop_fine 8 --prop_levels 2 --prop_log2_size 10 --prop_finest_res 32"
run "$TMP/p" p --N_iters 4 $PROP
rp() { # rp NAME ARGS...: render --test into $TMP/p_NAME
    local name=$1
    shift
    rm -rf "$TMP/p/$E/renderonly_test_000004"
    "$BIN" render --config "$SRC/configs/demo_room1_motion.txt" --datadir "$SRC/demo/room1_motion" --basedir "$TMP/p" \
        $TINY $PROP --test "$@" >"$TMP/rp_$name.out" 2>"$TMP/rp_$name.err" &&
        cp "$TMP/p/$E/renderonly_test_000004/000.png" "$TMP/p_$name.png" ||
        fail "render $name: $(cat "$TMP/rp_$name.err")"
}
rp default
rp same --render_prop_samples 16 --render_prop_fine 8
rp fewer --render_prop_samples 8 --render_prop_fine 4
cmp -s "$TMP/p_default.png" "$TMP/p_same.png" && ok "render_prop_* at the training counts: the same image" ||
    fail "render_prop_* at the training counts changed the image"
[ -f "$TMP/p_fewer.png" ] && ! cmp -s "$TMP/p_default.png" "$TMP/p_fewer.png" &&
    ok "render_prop_samples 8, render_prop_fine 4: another image" || fail "fewer test-time samples did not change the image"
[ $FAILS -eq 0 ] && echo "cli_hash: PASS" || echo "cli_hash: $FAILS failure(s)"
exit $((FAILS > 0))
