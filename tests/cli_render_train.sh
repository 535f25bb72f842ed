#!/usr/bin/env bash
# render --train [--gt DIR]: the training views rendered sharp (no DSK, as the
# test views), and with a folder of ground truth every view scored, marked
# train / test, with the two means, metrics.csv and the report's table; bad
# --gt input: one line, exit 2, no output folder; SIGINT: nothing kept.
# usage: bash cli_render_train.sh PATH/TO/deblur-nerf SOURCE_DIR
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_render_train.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
. "$SRC/tests/lib/cli_common.sh"
# an 8x8 RGB PNG
PNG8='\x89\x50\x4e\x47\x0d\x0a\x1a\x0a\x00\x00\x00\x0d\x49\x48\x44\x52\x00\x00\x00\x08\x00\x00\x00\x08\x08\x02\x00\x00\x00\x4b\x6d\x29\xdc\x00\x00\x00\x11\x49\x44\x41\x54\x78\xda\x63\x68\x70\x50\xc0\x8a\x18\x86\x96\x04\x00\xfa\x03\x38\x01\xb7\x01\x44\xe4\x00\x00\x00\x00\x49\x45\x4e\x44\xae\x42\x60\x82'

tiny_hash "$TMP/logs"
OUTD=$EXP/trainset_000004
"$BIN" train $ARGS --N_iters 4 --i_weights 4 >"$TMP/train.out" 2>"$TMP/train.err" ||
    { fail "train: exit $?: $(head -c 300 "$TMP/train.err")"; exit 1; }
npng() { find "$1" -maxdepth 1 -name '[0-9][0-9][0-9].png' 2>/dev/null | wc -l; }
leftovers() { find "$EXP" -maxdepth 1 -name 'trainset_*' | grep -v '/trainset_[0-9]*$'; }

# the demo holds 34 views (every 8th, 5 of them, held out and sharp); the
# ground truth here: the demo's own images (the blurry training views, the sharp test views)
mkdir -p "$TMP/gt"
cp "$SCENE"/images_2/*.png "$TMP/gt/"

# --- bad input: one line naming the file, exit 2, no trainset_* at all --------
mkdir -p "$TMP/gt33" "$TMP/gtbad" "$TMP/gtsize"
cp "$TMP"/gt/*.png "$TMP/gt33/" && rm "$TMP/gt33/020.png"
cp "$TMP"/gt/*.png "$TMP/gtbad/" && printf 'not a png' >"$TMP/gtbad/013.png"
cp "$TMP"/gt/*.png "$TMP/gtsize/" && printf "$PNG8" >"$TMP/gtsize/021.png"
printf x >"$TMP/afile"
bad() { # NAME REGEX ARGS...
    local name=$1 re=$2
    shift 2
    "$BIN" render $ARGS "$@" >"$TMP/bad.out" 2>"$TMP/bad.err"
    local rc=$? n
    n=$(wc -l <"$TMP/bad.err")
    if [ $rc -ne 2 ] || [ "$n" -ne 1 ] || ! grep -Eq -- "$re" "$TMP/bad.err"; then
        fail "$name: exit $rc (want 2), $n stderr lines (want 1 matching /$re/): $(head -c 400 "$TMP/bad.err")"
    elif [ -n "$(find "$EXP" -maxdepth 1 -name 'trainset_*')" ]; then
        fail "$name: left $(find "$EXP" -maxdepth 1 -name 'trainset_*' | head -3)"
    else
        echo "ok   $name: $(cat "$TMP/bad.err")"
    fi
}
bad "--gt missing folder" "$TMP/nothere" --train --gt "$TMP/nothere"
bad "--gt a file" "afile.*not a directory" --train --gt "$TMP/afile"
bad "--gt 33 images for 34 views" "gt33.*33 png/jpg images.*34 views" --train --gt "$TMP/gt33"
bad "--gt unreadable image" "gtbad/013.png.*cannot decode" --train --gt "$TMP/gtbad"
bad "--gt image of another size" "gtsize/021.png is 8x8 but the views are 210x140" --train --gt "$TMP/gtsize"
bad "--gt without --train" "--gt DIR goes with --train" --gt "$TMP/gt"
bad "--train with --path" "exclude each other" --train --path
bad "--train with --kernels" "exclude" --train --kernels 1

# --- --train alone: the 29 training views, no metrics ------------------------
"$BIN" render $ARGS --train >"$TMP/t.out" 2>"$TMP/t.err"
rc=$?
if [ $rc -ne 0 ]; then
    fail "render --train: exit $rc: $(head -c 300 "$TMP/t.err")"
else
    n=$(npng "$OUTD")
    [ "$n" -eq 29 ] || fail "render --train: $n PNGs in $OUTD, want 29 (the training views)"
    [ -e "$OUTD/000.png" ] && fail "render --train: held-out view 000 rendered without --gt"
    [ -s "$OUTD/001.png" ] && [ "$(png_size "$OUTD/001.png")" = 210x140 ] || fail "render --train: no 210x140 001.png"
    [ -e "$OUTD/metrics.csv" ] && fail "render --train: metrics.csv without --gt"
    [ -z "$(leftovers)" ] || fail "render --train: left $(leftovers)"
    [ $FAILS -eq 0 ] && ok "render --train: 29 training views, 210x140, no metrics"
fi

# --- --train --gt: every view, per-view lines, two means, metrics.csv -------
"$BIN" render $ARGS --train --gt "$TMP/gt" >"$TMP/g.out" 2>"$TMP/g.err"
rc=$?
F0=$FAILS
if [ $rc -ne 0 ]; then
    fail "render --train --gt: exit $rc: $(head -c 300 "$TMP/g.err")"
else
    n=$(npng "$OUTD")
    [ "$n" -eq 34 ] || fail "render --train --gt: $n PNGs, want 34"
    ntr=$(grep -Ec '^ +[0-9]+ +[0-9]{3}\.png +train +[0-9.]+ +[0-9.]+ +[-+][0-9.]+ [-+][0-9.]+ +[0-9.]+$' "$TMP/g.out")
    nte=$(grep -Ec '^ +[0-9]+ +[0-9]{3}\.png +test +[0-9.]+ +[0-9.]+ +[-+][0-9.]+ [-+][0-9.]+ +[0-9.]+$' "$TMP/g.out")
    [ "$ntr" -eq 29 ] && [ "$nte" -eq 5 ] || fail "per-view lines: $ntr train (want 29), $nte test (want 5): $(head -5 "$TMP/g.out")"
    grep -Eq '^ +0 +000\.png +test ' "$TMP/g.out" && grep -Eq '^ +1 +001\.png +train ' "$TMP/g.out" ||
        fail "view 0 is not marked test or view 1 not train"
    grep -Eq '^ +train mean \(29 views\) +[0-9.]+ +[0-9.]+$' "$TMP/g.out" || fail "no train mean line"
    grep -Eq '^ +test mean \(5 views\) +[0-9.]+ +[0-9.]+$' "$TMP/g.out" || fail "no test mean line"
    grep -Eq '^ +best shift: mean [0-9.]+ px \(train\), [0-9.]+ px \(test\); it would add [0-9.]+ dB \(train\), [0-9.]+ dB \(test\)$' \
        "$TMP/g.out" || fail "no best-shift line"
    C=$OUTD/metrics.csv
    [ "$(head -1 "$C")" = "view,name,split,psnr,ssim,shift_x,shift_y,shift_gain_db" ] || fail "metrics.csv header: $(head -1 "$C")"
    [ "$(tail -n +2 "$C" | wc -l)" -eq 34 ] || fail "metrics.csv: $(tail -n +2 "$C" | wc -l) rows, want 34"
    awk -F, 'NR > 1 { if ($3 == "test") t++; else if ($3 == "train") r++; else bad++; if ($1 != NR - 2) bad++ }
             END { exit !(t == 5 && r == 29 && !bad) }' "$C" || fail "metrics.csv: not views 0..33, 5 test, 29 train"
    [ -z "$(leftovers)" ] || fail "render --train --gt: left $(leftovers)"
    # the held-out views are scored as render --test scores them: the same test mean
    "$BIN" render $ARGS --test >"$TMP/test.out" 2>"$TMP/test.err" || fail "render --test: exit $?"
    mt=$(awk '$1 == "mean" { print $2 }' "$TMP/test.out")
    mg=$(awk '$1 == "test" && $2 == "mean" { print $5 }' "$TMP/g.out")
    [ -n "$mt" ] && [ "$mt" = "$mg" ] || fail "test mean $mg differs from render --test's mean $mt"
    [ $FAILS -eq $F0 ] && ok "render --train --gt: 34 views (29 train, 5 test), two means, metrics.csv; test mean = render --test's ($mt)"
fi

# --- a view scored against its own render: high PSNR; the older folder replaced
cp "$OUTD/003.png" "$TMP/gt/003.png"
"$BIN" render $ARGS --train --gt "$TMP/gt" >"$TMP/g2.out" 2>"$TMP/g2.err"
rc=$?
p3=$(awk '$1 == 3 && $3 == "train" { print $4 }' "$TMP/g2.out")
awk -v p="$p3" 'BEGIN { exit !(p + 0 > 45) }' && [ $rc -eq 0 ] ||
    fail "view 3 against its own render: exit $rc, PSNR '$p3' (want > 45): $(head -c 300 "$TMP/g2.err")"
c3=$(awk -F, '$1 == 3 { print $4 }' "$OUTD/metrics.csv")
awk -v a="$p3" -v b="$c3" 'BEGIN { d = a - b; exit !(d < 0.001 && d > -0.001) }' || fail "metrics.csv view 3: $c3, printed $p3"
# against its own render (8-bit) a shift adds next to nothing (this early render is nearly
# flat, so a bilinear shift may smooth its rounding a little: under 0.1 dB)
g3=$(awk -F, '$1 == 3 { print $8 }' "$OUTD/metrics.csv")
awk -v g="$g3" 'BEGIN { exit !(g != "" && g + 0 >= 0 && g + 0 < 0.1) }' ||
    fail "metrics.csv view 3 against its own render: the best shift adds '$g3' dB, want < 0.1"
[ -z "$(leftovers)" ] || fail "rerun: left $(leftovers)"
[ $FAILS -eq $F0 ] && ok "view 3 against its own render: PSNR $p3 dB; rerun replaced $OUTD"

# --- the report: both means ---------------------------------------------------
"$BIN" report "$EXP" >"$TMP/r.out" 2>"$TMP/r.err" || fail "report: exit $?: $(head -c 300 "$TMP/r.err")"
H=$EXP/report.html
tm=$(awk -F, 'NR > 1 && $3 == "train" { s += $4; n++ } END { printf "%.3f", s / n }' "$OUTD/metrics.csv")
sm=$(awk -F, 'NR > 1 && $3 == "test" { s += $4; n++ } END { printf "%.3f", s / n }' "$OUTD/metrics.csv")
tg=$(awk -F, 'NR > 1 && $3 == "train" { s += $8; n++ } END { printf "%.2f", s / n }' "$OUTD/metrics.csv")
grep -q "<td>train mean</td><td class=\"n\">29</td><td class=\"n\">$tm</td>" "$H" &&
    grep -q "<td>test mean</td><td class=\"n\">5</td><td class=\"n\">$sm</td>" "$H" &&
    grep -q "<td>train mean</td><td class=\"n\">29</td><td class=\"n\">$tm</td><td class=\"n\">[0-9.]*</td><td class=\"n\">$tg</td>" "$H" &&
    grep -q 'href="trainset_000004/metrics.csv"' "$H" &&
    ok "report: train mean $tm dB (29 views), test mean $sm dB (5 views)" ||
    fail "report: no train mean $tm / test mean $sm rows: $(grep -o '<td>t[a-z]* mean</td>[^<]*<[^<]*<[^<]*<[^<]*' "$H")"

# --- SIGINT while rendering: exit 130, nothing kept ---------------------------
rm -rf "$OUTD"
"$BIN" render $ARGS --train --gt "$TMP/gt" >"$TMP/s.out" 2>"$TMP/s.err" &
PID=$!
n=0
until [ -e "$OUTD.tmp/000.png" ] || ! kill -0 $PID 2>/dev/null || [ $n -ge 1200 ]; do
    sleep 0.05
    n=$((n + 1))
done
kill -INT $PID 2>/dev/null
wait $PID
rc=$?
if [ $rc -eq 0 ]; then
    echo "     (the render finished before SIGINT arrived: not checked)"
elif [ $rc -eq 130 ] && [ ! -e "$OUTD" ] && [ -z "$(leftovers)" ] && [ "$(wc -l <"$TMP/s.err")" -eq 1 ] &&
    grep -q 'interrupted by SIGINT after [0-9]* of 34 views: nothing kept' "$TMP/s.err"; then
    ok "SIGINT: exit 130, nothing kept: $(cat "$TMP/s.err")"
else
    fail "SIGINT: exit $rc (want 130), left: $(find "$EXP" -maxdepth 1 -name 'trainset_*'), stderr: $(head -c 300 "$TMP/s.err")"
fi

cli_finish
