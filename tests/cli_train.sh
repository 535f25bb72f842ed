# train end to end with a tiny network, then render --test / --path and eval.
# usage: bash cli_train.sh PATH/TO/deblur-nerf SOURCE_DIR
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_train.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
# One thread: the outputs depend on the OpenMP thread count, and on 2 shared
# cores spinning OpenMP barriers are much slower than one thread.
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
. "$SRC/tests/lib/cli_common.sh"

CFG=$SRC/configs/demo_room1_motion_mlp.txt
SCENE=$SRC/demo/room1_motion
TINY="--N_rand 32 --N_samples 4 --N_importance 4 --netdepth 2 --netdepth_fine 2 --netwidth 16 --netwidth_fine 16
      --kernel_num_hidden 1 --kernel_num_wide 16 --kernel_start_iter 2"
EXP=$TMP/logs/demo_room1_motion_mlp
has_cr() { LC_ALL=C grep -q $'\r' "$1"; }

# --- info ---------------------------------------------------------------------
"$BIN" info "$SCENE" >"$TMP/info.out" 2>&1 || fail "info $SCENE: exit status $?"
grep -q '34, 210x140' "$TMP/info.out" && grep -q 'test views 0 8 16 24 32' "$TMP/info.out" ||
    { fail "info: expected 34 views of 210x140, test views 0 8 16 24 32:"; cat "$TMP/info.out"; }
# the demo's views are camera shake with every 8th sharp (the sharp views: the 6 within 2x of the sharpest)
grep -q 'suggest    kernel_type = motion: the blurrier views.*in the 6 sharp views' "$TMP/info.out" ||
    { fail "info: expected kernel_type = motion from the 6 sharp views:"; grep suggest "$TMP/info.out"; }
# the marks against the sharp views' median (the scene's median is a blurry view): 27 of the 29
# blurry views (the two lightest blurs, 2.5x and 3.0x the median, stay unmarked), no held-out view
grep -q '^blur       27 of 34 views marked likely blurry (< 0.50 x the median of the 6 sharp views' "$TMP/info.out" &&
    ! grep -q ' test .*likely blurry' "$TMP/info.out" ||
    { fail "info: expected 27 of 34 views marked against the 6 sharp views, none of them a test view:"; grep 'blurry' "$TMP/info.out"; }
grep -q "^settings   --config configs/room1_motion.txt --datadir $SCENE --factor 2 --kernel_type motion .*--config configs/handheld_shake.txt --datadir $SCENE --factor 2\$" \
    "$TMP/info.out" && [ -f "$SRC/configs/handheld_shake.txt" ] && [ -f "$SRC/configs/room1_motion.txt" ] ||
    { fail "info: expected the motion settings line, naming configs that exist:"; grep settings "$TMP/info.out"; }
# a datadir with a space and a quote: the printed commands quote it so that they can be pasted
Q="$TMP/it's a scene" && ln -s "$SCENE" "$Q" && "$BIN" info --config "$CFG" --datadir "$Q" >"$TMP/infoq.out" 2>&1 &&
    grep -qF -- "--datadir '$TMP/it'\''s a scene' --factor 2 --kernel_type motion" "$TMP/infoq.out" ||
    { fail "info: the datadir with a quote is not quoted:"; grep settings "$TMP/infoq.out"; }

# --- train ------------------------------------------------------------------
t0=$(date +%s.%N)
"$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$TMP/logs" $TINY \
    --N_iters 4 --i_print 2 --i_weights 4 --i_testset 4 >"$TMP/train.out" 2>"$TMP/train.err"
rc=$?
echo "     train (4 iterations + 5 test views): $(since "$t0") s"
[ $rc -eq 0 ] || { fail "train: exit status $rc"; cat "$TMP/train.out" "$TMP/train.err"; exit 1; }
for f in config.txt ckpt_000004.bin test_metrics.txt test_metrics.json; do
    [ -s "$EXP/$f" ] || fail "train did not write $EXP/$f"
done
n=$(ls "$EXP/testset_000004" 2>/dev/null | grep -c '^[0-9][0-9][0-9]\.png$')
[ "$n" -eq 5 ] || fail "testset_000004 has $n NNN.png views, expected 5"
for v in 000 001 002 003 004; do
    [ -s "$EXP/testset_000004/$v.png" ] || fail "missing testset_000004/$v.png"
done
sz=$(png_size "$EXP/testset_000004/000.png")
[ "$sz" = 210x140 ] || fail "testset_000004/000.png is $sz, expected 210x140"
grep -q '^iter4: .*PSNR:[0-9.]* SSIM:[0-9.]*' "$EXP/test_metrics.txt" || fail "test_metrics.txt: no iter4 line"
if command -v python3 >/dev/null; then
    python3 - "$EXP/test_metrics.json" <<'EOF' || fail "test_metrics.json: not valid JSON with iter 4, 5 views and a finite mean_psnr"
import json, math, sys
d = json.load(open(sys.argv[1]))
assert d["iter"] == 4 and len(d["views"]) == 5
assert isinstance(d["mean_psnr"], float) and math.isfinite(d["mean_psnr"]) and 0 < d["mean_psnr"] < 60
assert 0 < d["mean_ssim"] <= 1
assert abs(sum(v["psnr"] for v in d["views"]) / 5 - d["mean_psnr"]) < 1e-9
EOF
else
    grep -q '"mean_psnr":[[:space:]]*[0-9]' "$EXP/test_metrics.json" || fail "test_metrics.json: no mean_psnr"
    echo "     (no python3: test_metrics.json checked by grep only)"
fi
# the printed table: PSNR and SSIM header, 5 views, a mean
grep -q 'PSNR.*SSIM' "$TMP/train.out" || fail "train printed no PSNR/SSIM table"
[ "$(grep -Ec '^ +[0-9]{3}\.png +[0-9.]+ +[0-9.]+' "$TMP/train.out")" -eq 5 ] || fail "train printed not 5 view rows"
grep -Eq '^ +mean +[0-9]+\.[0-9]+ +[0-9]\.[0-9]+' "$TMP/train.out" || fail "train printed no mean PSNR/SSIM"
# stdout not a terminal: plain [TRAIN] lines every i_print, no carriage returns
[ "$(grep -c '^\[TRAIN\] Iter: ' "$TMP/train.out")" -eq 2 ] || fail "expected 2 [TRAIN] lines (i_print 2, 4 iterations)"
grep -q '^\[TRAIN\] Iter: 2 Loss: [0-9.]* PSNR: [0-9.]*' "$TMP/train.out" || fail "no '[TRAIN] Iter: 2 Loss: .. PSNR: ..' line"
grep -q '^\[TRAIN\] Iter: 4 ' "$TMP/train.out" || fail "no [TRAIN] line at iteration 4"
grep -q '^\[TRAIN\] Iter: [13] ' "$TMP/train.out" && fail "[TRAIN] lines at iterations that are not multiples of i_print"
has_cr "$TMP/train.out" && fail "train stdout (not a terminal) contains carriage returns"
has_cr "$TMP/train.err" && fail "train stderr contains carriage returns"
[ -s "$TMP/train.err" ] && { fail "train wrote to stderr:"; head -5 "$TMP/train.err"; }
[ $FAILS -eq 0 ] && ok "train: files, 5 test views, metrics txt/json, table, plain progress lines"

# --- stdout a terminal (through script(1), where it exists): a \r progress bar
if command -v script >/dev/null && script -qec true /dev/null >/dev/null 2>&1; then
    script -qec "'$BIN' train --config '$CFG' --datadir '$SCENE' --basedir '$TMP/tty' $(echo $TINY) --llffhold 100 \
        --N_iters 3 --i_print 1" "$TMP/tty.log" >/dev/null 2>&1
    rc=$?
    [ $rc -eq 0 ] || fail "train on a terminal: exit status $rc"
    LC_ALL=C grep -q $'\r\[#' "$TMP/tty.log" || fail "train on a terminal: no \\r progress bar"
    grep -q '^\[TRAIN\]' "$TMP/tty.log" && fail "train on a terminal printed [TRAIN] lines too"
    LC_ALL=C grep -q $'^Test views at iteration 3' "$TMP/tty.log" || fail "train on a terminal: the bar's line was not ended before the test table"
    [ $FAILS -eq 0 ] && ok "stdout a terminal: \\r progress bar instead of [TRAIN] lines"
else
    echo "skip terminal output: no script(1)"
fi

# --- config.txt loads again as a config (and is written back unchanged) ----
cp "$EXP/config.txt" "$TMP/config_before.txt"
"$BIN" train --config "$EXP/config.txt" >"$TMP/reload.out" 2>"$TMP/reload.err"
rc=$?
if [ $rc -ne 0 ]; then
    fail "train --config config.txt: exit status $rc: $(head -c 300 "$TMP/reload.err")"
else
    grep -q 'iteration 4' "$TMP/reload.out" || fail "train --config config.txt did not resume at iteration 4"
    cmp -s "$TMP/config_before.txt" "$EXP/config.txt" || fail "config.txt changed when reloaded: $(diff "$TMP/config_before.txt" "$EXP/config.txt" | head -5)"
    [ -e "$EXP/testset_000004" ] && [ ! -e "$EXP/ckpt_000005.bin" ] && ok "config.txt reloads as a config (and round-trips)"
fi

# --- render --test: the same pixels as the training's test render ----------
cp "$EXP/test_metrics.json" "$TMP/train_metrics.json"
t0=$(date +%s.%N)
"$BIN" render --config "$EXP/config.txt" --test >"$TMP/rt.out" 2>"$TMP/rt.err"
rc=$?
echo "     render --test (5 views): $(since "$t0") s"
if [ $rc -ne 0 ]; then
    fail "render --test: exit status $rc: $(head -c 300 "$TMP/rt.err")"
else
    for v in 000 001 002 003 004; do
        cmp -s "$EXP/testset_000004/$v.png" "$EXP/renderonly_test_000004/$v.png" ||
            fail "render --test $v.png differs from testset_000004/$v.png"
    done
    m1=$(grep -E '^ +mean ' "$TMP/train.out" | awk '{print $2, $3}')
    m2=$(grep -E '^ +mean ' "$TMP/rt.out" | awk '{print $2, $3}')
    [ -n "$m1" ] && [ "$m1" = "$m2" ] || fail "render --test mean '$m2' differs from training's '$m1'"
    [ "$(grep -c '^iter4: ' "$EXP/test_metrics.txt")" -eq 1 ] || fail "render --test wrote into the run's test_metrics.txt"
    cmp -s "$TMP/train_metrics.json" "$EXP/test_metrics.json" || fail "render --test replaced the run's test_metrics.json"
    grep -q '^iter4: ' "$EXP/renderonly_test_000004/test_metrics.txt" 2>/dev/null &&
        grep -q '"mean_psnr"' "$EXP/renderonly_test_000004/test_metrics.json" 2>/dev/null ||
        fail "render --test: no test_metrics.txt / .json in renderonly_test_000004"
    [ $FAILS -eq 0 ] && ok "render --test reproduces the training's test views byte for byte (mean $m2)"
fi

# --- render --path: 120 spiral views, downscaled by render_factor ----------
t0=$(date +%s.%N)
"$BIN" render --config "$EXP/config.txt" --path --render_factor 10 >"$TMP/rp.out" 2>"$TMP/rp.err"
rc=$?
echo "     render --path --render_factor 10 (120 views, 21x14): $(since "$t0") s"
P=$EXP/renderonly_path_000004
if [ $rc -ne 0 ]; then
    fail "render --path: exit status $rc: $(head -c 300 "$TMP/rp.err")"
else
    n=$(ls "$P" | grep -c '^[0-9][0-9][0-9]\.png$')
    nd=$(ls "$P" | grep -c '^[0-9][0-9][0-9]_depth\.png$')
    [ "$n" -eq 120 ] && [ "$nd" -eq 120 ] || fail "render --path wrote $n colour and $nd depth frames, expected 120 each"
    for v in 000 119; do
        sz=$(png_size "$P/$v.png")
        [ "$sz" = 21x14 ] || fail "$P/$v.png is $sz, expected 21x14"
    done
    cmp -s "$P/000.png" "$P/030.png" && fail "spiral frames 000 and 030 are identical"  # (060 is 000 again: two turns)
    [ $FAILS -eq 0 ] && ok "render --path: 120 frames + depth at 21x14"
fi

# --- eval --------------------------------------------------------------------
mkdir -p "$TMP/gt"
i=0
for v in 000 008 016 024 032; do  # the held-out views (llffhold 8), renamed like the renders
    cp "$SCENE/images_2/$v.png" "$TMP/gt/$(printf %03d $i).png"
    i=$((i + 1))
done
"$BIN" eval "$TMP/gt" "$EXP/testset_000004" >"$TMP/eval.out" 2>"$TMP/eval.err"
rc=$?
if [ $rc -ne 0 ]; then
    fail "eval: exit status $rc: $(head -c 300 "$TMP/eval.err")"
else
    [ "$(grep -Ec '^00[0-4]\.png +[0-9]+\.[0-9]+ +[0-9]\.[0-9]+' "$TMP/eval.out")" -eq 5 ] || fail "eval: not 5 rows with PSNR and SSIM"
    em=$(awk '$1 == "mean" {print $2}' "$TMP/eval.out")
    tm=$(grep -E '^ +mean ' "$TMP/train.out" | awk '{print $2}')
    # eval reads the 8-bit PNGs, training used the unquantised render: a few 0.01 dB apart
    awk -v a="$em" -v b="$tm" 'BEGIN { d = a - b; if (d < 0) d = -d; exit !(a > 0 && d < 0.1) }' ||
        fail "eval mean PSNR '$em' is not within 0.1 dB of training's '$tm'"
    [ $FAILS -eq 0 ] && ok "eval A B: 5 rows and mean $em (training: $tm)"
fi
"$BIN" eval "$TMP/gt" "$TMP/gt" >"$TMP/eval2.out" 2>"$TMP/eval2.err"
rc=$?
if [ $rc -ne 0 ]; then
    fail "eval A A: exit status $rc"
else
    [ "$(grep -Ec '^(00[0-4]\.png|mean) +inf +1\.000000' "$TMP/eval2.out")" -eq 6 ] || { fail "eval A A: expected inf PSNR and SSIM 1 on 6 rows:"; cat "$TMP/eval2.out"; }
    [ $FAILS -eq 0 ] && ok "eval A A: inf PSNR"
fi

cli_finish
