# train the demo config a few iterations, then `report EXPDIR` and `report --config`.
# usage: bash cli_report.sh PATH/TO/deblur-nerf SOURCE_DIR
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_report.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
. "$SRC/tests/lib/cli_common.sh"

EXP=$TMP/logs/demo
# not trained yet: a missing folder or config.txt is one line and status 2
"$BIN" report "$TMP/nothere" >"$TMP/e1.out" 2>"$TMP/e1.err"
rc=$?
[ $rc -eq 2 ] && [ "$(wc -l <"$TMP/e1.err")" -eq 1 ] && grep -q nothere "$TMP/e1.err" ||
    fail "report of a missing folder: status $rc (want 2), stderr: $(cat "$TMP/e1.err")"
mkdir -p "$TMP/empty"
"$BIN" report "$TMP/empty" >"$TMP/e2.out" 2>"$TMP/e2.err"
rc=$?
[ $rc -eq 2 ] && [ "$(wc -l <"$TMP/e2.err")" -eq 1 ] && grep -q 'config.txt' "$TMP/e2.err" ||
    fail "report of a folder without config.txt: status $rc (want 2), stderr: $(cat "$TMP/e2.err")"
[ -e "$TMP/empty/report.html" ] && fail "report wrote report.html into a folder without config.txt"
"$BIN" report >/dev/null 2>&1
[ $? -eq 2 ] || fail "report without arguments: status not 2"

"$BIN" train --config "$SRC/configs/demo_room1_motion.txt" --datadir "$SRC/demo/room1_motion" --basedir "$TMP/logs" \
    --expname demo --N_iters 30 --i_testset 30 --i_print 10 --kernel_start_iter 10 --i_weights 30 --threads 1 \
    --N_rand 128 --hash_log2_size 14 --prop_samples 0 --march_step 0.03125 \
    >"$TMP/train.out" 2>"$TMP/train.err" || { fail "train: status $?"; tail -3 "$TMP/train.err"; exit 1; }

"$BIN" report "$EXP" >"$TMP/r.out" 2>"$TMP/r.err"
rc=$?
H=$EXP/report.html
if [ $rc -ne 0 ] || [ ! -s "$H" ]; then
    fail "report EXPDIR: status $rc: $(head -c 300 "$TMP/r.err")"
else
    # 5 test views x (blurry, render, ground truth, wipe's two) = 25 images; loss and PSNR curves
    grep -q 'data-images="25" data-curves="2"' "$H" || fail "report: expected data-images=\"25\" data-curves=\"2\": $(grep -o 'data-images="[0-9]*" data-curves="[0-9]*"' "$H")"
    [ "$(grep -o '<img ' "$H" | wc -l)" -eq 25 ] || fail "report: not 25 <img> tags"
    [ "$(grep -o '<svg class="curve"' "$H" | wc -l)" -eq 2 ] || fail "report: not 2 curves"
    # one point per train_log.csv row (3: iterations 10, 20, 30)
    rows=$(($(wc -l <"$EXP/train_log.csv") - 1))
    pts=$(grep -A200 'id="curve_psnr"' "$H" | grep -o 'class="series"[^>]* d="[^"]*"' | head -1 | tr -cd , | wc -c)
    [ "$rows" -eq 3 ] && [ "$pts" -eq "$rows" ] || fail "PSNR curve has $pts points, train_log.csv $rows rows"
    grep -q 'no quality.csv' "$H" || fail "report: no note for the missing quality.csv"
    grep -q 'DSK starts' "$H" || fail "report: the DSK start is not marked"
    m=$(python3 -c 'import json,sys; print("%.3f" % json.load(open(sys.argv[1]))["mean_psnr"])' "$EXP/test_metrics.json" 2>/dev/null)
    [ -z "$m" ] || grep -q "<td>mean</td><td class=\"n\">$m</td>" "$H" || fail "report: the mean PSNR $m is not in the table"
    for v in 000 004; do
        [ -s "$EXP/report_files/gt_$v.png" ] && [ -s "$EXP/report_files/blurry_$v.png" ] || fail "report_files/ lacks gt_$v.png or blurry_$v.png"
    done
    # test view 1 is scene view 8; its ground truth is that file
    cmp -s "$EXP/report_files/gt_001.png" "$SRC/demo/room1_motion/images_2/008.png" || fail "gt_001.png is not images_2/008.png"
    # each src= resolves inside the experiment folder
    miss=0
    for s in $(grep -o ' src="[^"]*"' "$H" | sed 's/^ src="//; s/"$//' | sort -u); do
        [ -e "$EXP/$s" ] || { miss=$((miss + 1)); echo "  missing $s"; }
    done
    [ $miss -eq 0 ] || fail "report: $miss referenced files missing"
    grep -qiE 'https?://' "$H" && fail "report refers to the network"
    ls -a "$EXP" | grep -q 'tmp' && fail "a temporary file was left in $EXP"
    [ $FAILS -eq 0 ] && ok "report EXPDIR: 25 images, 2 curves, table, self-contained folder"
fi

# --config FILE: the same page at basedir/expname
cp "$H" "$TMP/first.html"
"$BIN" report --config "$EXP/config.txt" >"$TMP/r2.out" 2>"$TMP/r2.err"
rc=$?
[ $rc -eq 0 ] || fail "report --config: status $rc: $(head -c 300 "$TMP/r2.err")"
diff <(grep -v '<footer>' "$TMP/first.html") <(grep -v '<footer>' "$H") >/dev/null ||
    fail "report --config wrote a different page than report EXPDIR"
[ $FAILS -eq 0 ] && ok "report --config FILE gives the same page"

cli_finish
