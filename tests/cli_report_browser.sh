# the report in a real browser (headless chromium): the page's own self-check
# (every <img> loaded, every curve drawn) must say OK with the right counts.
# usage: bash cli_report_browser.sh PATH/TO/deblur-nerf SOURCE_DIR [SCREENSHOT.png]
set -u
BIN=$1
SRC=$2
SHOT=${3:-}
. "$SRC/tests/lib/cli_common.sh"
CHROMIUM=
if [ -x /usr/bin/chromium ]; then CHROMIUM=/usr/bin/chromium
elif command -v chromium >/dev/null; then CHROMIUM=$(command -v chromium)
else
    cli_skip "skip: no chromium (/usr/bin/chromium or on PATH): report not checked in a browser"
fi
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_report_browser.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1

EXP=$TMP/logs/demo
"$BIN" train --config "$SRC/configs/demo_room1_motion.txt" --datadir "$SRC/demo/room1_motion" --basedir "$TMP/logs" \
    --expname demo --N_iters 30 --i_testset 30 --i_print 10 --kernel_start_iter 10 --i_weights 30 --threads 1 \
    --N_rand 128 --hash_log2_size 14 --prop_samples 0 --march_step 0.03125 \
    --eval_minutes 10 >"$TMP/train.out" 2>"$TMP/train.err" || { fail "train: status $?"; tail -3 "$TMP/train.err"; exit 1; }
"$BIN" report "$EXP" >"$TMP/r.out" 2>"$TMP/r.err" || { fail "report: status $?: $(head -c 300 "$TMP/r.err")"; exit 1; }
want=$(grep -o 'data-images="[0-9]*" data-curves="[0-9]*"' "$EXP/report.html" | sed 's/data-images="\([0-9]*\)" data-curves="\([0-9]*\)"/OK images=\1 curves=\2/')
# --eval_minutes: quality.csv (one row, the last test) makes a 3rd curve; 5 views x 5 images
[ "$want" = "OK images=25 curves=3" ] || fail "report.html announces '$want', expected 25 images and 3 curves"

# a private profile: no first-run state, nothing shared with a user's browser
FLAGS="--headless --no-sandbox --disable-gpu --allow-file-access-from-files --user-data-dir=$TMP/profile
       --no-first-run --disable-extensions --virtual-time-budget=5000"
timeout 60 "$CHROMIUM" $FLAGS --dump-dom "file://$EXP/report.html" >"$TMP/dom.html" 2>"$TMP/chromium.err"
rc=$?
got=$(grep -o '<div id="selfcheck"[^>]*>[^<]*' "$TMP/dom.html" | sed 's/.*>//')
if [ $rc -ne 0 ]; then
    fail "chromium --dump-dom: status $rc: $(tail -2 "$TMP/chromium.err")"
elif [ "$got" != "$want" ]; then
    fail "self-check in the browser says '$got', expected '$want'"
else
    ok "chromium self-check: $got"
fi
timeout 60 "$CHROMIUM" $FLAGS --hide-scrollbars --window-size=1280,2000 --screenshot="$TMP/report.png" \
    "file://$EXP/report.html" >/dev/null 2>"$TMP/shot.err"
if [ -s "$TMP/report.png" ]; then
    ok "screenshot $(png_size "$TMP/report.png")"
    [ -n "$SHOT" ] && cp "$TMP/report.png" "$SHOT"
else
    fail "chromium --screenshot wrote nothing: $(tail -2 "$TMP/shot.err")"
fi
cli_finish
