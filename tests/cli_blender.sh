#!/usr/bin/env bash
# A Blender-layout scene (tests/data/blender_tiny: 6 train, 2 test views of
# 16x16 RGBA) trains a few iterations on the hash backbone and renders its test
# views and the circle path; a broken transforms json exits 2 with one line
# naming the file. Usage: cli_blender.sh BIN SRC
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_blender.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
FAILS=0
fail() { echo "FAIL: $*"; FAILS=$((FAILS + 1)); }
ok() { echo "ok   $*"; }
SCENE=$SRC/tests/data/blender_tiny
cat >"$TMP/tiny.txt" <<CFG
expname = tiny
basedir = $TMP/logs
datadir = $SCENE
dataset_type = blender
white_bkgd
testskip = 1
backbone = hash
kernel_type = none
hash_levels = 4
hash_log2_size = 12
hash_finest_res = 64
density_hidden = 16
color_hidden = 16
march_step = 0.03125
occ_res = 16
occ_warmup = 2
occ_update_every = 2
N_rand = 64
N_iters = 6
i_print = 2
i_weights = 6
i_testset = 6
i_video = 6
CFG
EXP=$TMP/logs/tiny

"$BIN" train --config "$TMP/tiny.txt" >"$TMP/train.out" 2>"$TMP/train.err"
rc=$?
[ $rc -eq 0 ] && ok "train exit 0" || { fail "train: exit $rc"; cat "$TMP/train.out" "$TMP/train.err"; }
grep -q "8 views (6 train, 2 test), 16x16" "$TMP/train.out" && ok "6 train + 2 test views of 16x16" ||
    fail "header: $(grep Training "$TMP/train.out")"
[ -f "$EXP/ckpt_000006.bin" ] && ok "checkpoint written" || fail "no ckpt_000006.bin"
[ -f "$EXP/testset_000006/000.png" ] && [ -f "$EXP/testset_000006/001.png" ] && ok "test views rendered" ||
    fail "no test renders: $(ls "$EXP" 2>&1)"
psnr=$(awk '$1 == "mean" { print $2 }' "$TMP/train.out" | tail -1)
awk -v p="$psnr" 'BEGIN { exit !(p != "" && p + 0 == p && p > 0 && p < 100) }' && ok "finite test PSNR $psnr dB" ||
    fail "no finite mean PSNR (got '$psnr')"

"$BIN" render --config "$TMP/tiny.txt" --path >"$TMP/path.out" 2>"$TMP/path.err"
rc=$?
n=$(ls "$EXP/renderonly_path_000006" 2>/dev/null | grep -c '^[0-9][0-9][0-9]\.png$')
[ $rc -eq 0 ] && [ "$n" -eq 40 ] && ok "render --path: 40 views of the circle" ||
    fail "render --path: exit $rc, $n views: $(head -c 300 "$TMP/path.err")"

# broken transforms json: exit 2, one line naming the file
mkdir "$TMP/broken"
cp -r "$SCENE/train" "$SCENE/test" "$SCENE/transforms_test.json" "$TMP/broken/"
head -c 200 "$SCENE/transforms_train.json" >"$TMP/broken/transforms_train.json"
"$BIN" train --config "$TMP/tiny.txt" --datadir "$TMP/broken" --expname broken >"$TMP/b.out" 2>"$TMP/b.err"
rc=$?
lines=$(wc -l <"$TMP/b.err")
[ $rc -eq 2 ] && [ "$lines" -eq 1 ] && grep -q "transforms_train.json: invalid JSON at line" "$TMP/b.err" &&
    ok "truncated transforms_train.json: exit 2, one line: $(cat "$TMP/b.err")" ||
    fail "broken json: exit $rc, $lines lines: $(cat "$TMP/b.err")"
[ ! -e "$TMP/logs/broken" ] && ok "nothing written for the broken scene" || fail "wrote $TMP/logs/broken"

[ $FAILS -eq 0 ] && echo "cli_blender: PASS" || echo "cli_blender: $FAILS failure(s)"
exit $((FAILS > 0))
