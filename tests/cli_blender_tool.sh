# tools/blender/make_blur_scene.py --quick: the scene it renders loads with
# `deblur-nerf info`, its held-out views are the sharp renders, its blurry views differ.
# usage: bash cli_blender_tool.sh PATH/TO/deblur-nerf SOURCE_DIR
# Needs blender (3.4) with numpy (python3-numpy); exit 77 (skipped) without it, a failure
# under CI (CI=true). Opt-in (DN_SLOW_TESTS=1): Blender's
# start-up and 22 + 4 small renders take well over a minute on 2 shared, busy cores.
set -u
BIN=$1
SRC=$2
. "$SRC/tests/lib/cli_common.sh"
command -v blender >/dev/null 2>&1 ||
    cli_skip "skip: blender is not installed (tools/blender/make_blur_scene.py not tested)"
PY3=$(cli_numpy_python) ||
    cli_skip "skip: python3-numpy is not installed (tools/blender/true_paths.py, compare_paths.py)"
[ "${DN_SLOW_TESTS:-0}" = 1 ] ||
    cli_skip "skip: slow test, set DN_SLOW_TESTS=1 to render tools/blender/make_blur_scene.py --quick"
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_blender.XXXXXX")
trap 'rm -rf "$TMP"' EXIT

OUT=$TMP/scene
t0=$(date +%s.%N)
blender -b -noaudio --factory-startup --python-exit-code 1 --python "$SRC/tools/blender/make_blur_scene.py" -- --out "$OUT" --quick \
    >"$TMP/blender.out" 2>&1
rc=$?
echo "     blender --quick (8 views, 80x60, 8 spp, 22 renders): $(since "$t0") s"
if [ $rc -ne 0 ]; then
    fail "make_blur_scene.py --quick: exit status $rc"
    grep -v '^Fra:' "$TMP/blender.out" | tail -20
    exit 1
fi
for f in motion/poses_bounds.npy defocus/poses_bounds.npy render_meta.json motion/hold=8; do
    [ -e "$OUT/$f" ] || fail "missing $f"
done
for s in motion/images_1 motion/images_2 defocus/images_1 defocus/images_2 sharp_all/images_1 sharp_all/images_2; do
    n=$(ls "$OUT/$s" 2>/dev/null | grep -c '^[0-9][0-9][0-9]\.png$')
    [ "$n" -eq 8 ] || fail "$s has $n images, expected 8"
done
ls "$TMP" | grep -q partial && fail "a .partial folder was left behind"
# 8 views x 17 float64 after the 128-byte npy header
sz=$(wc -c <"$OUT/motion/poses_bounds.npy")
[ "$sz" -eq $((128 + 8 * 17 * 8)) ] || fail "poses_bounds.npy is $sz bytes, expected $((128 + 8 * 17 * 8))"

# --- the loader reads it -------------------------------------------------------
f0=$FAILS
"$BIN" info "$OUT/motion" --factor 1 >"$TMP/info1.out" 2>&1 || fail "info --factor 1: exit status $?"
grep -q 'views      8, 80x60, focal 66.667 px' "$TMP/info1.out" && grep -q 'test views 0  (llffhold 8)' "$TMP/info1.out" ||
    { fail "info --factor 1: expected 8 views of 80x60, focal 66.667, test view 0:"; cat "$TMP/info1.out"; }
"$BIN" info "$OUT/motion" >"$TMP/info2.out" 2>&1 || fail "info: exit status $?"
grep -q 'views      8, 40x30' "$TMP/info2.out" || { fail "info: expected 8 views of 40x30 (images_2):"; cat "$TMP/info2.out"; }
grep -q '^blur ' "$TMP/info2.out" && grep -Eq '^  7 +007\.png +train +[0-9.]+' "$TMP/info2.out" ||
    { fail "info: no per-view blur estimate:"; cat "$TMP/info2.out"; }
[ $FAILS -eq $f0 ] && ok "info loads motion/ (8 views, 80x60 and 40x30)"

# --- sharp views are the sharp renders, blurry ones differ ----------------------
# PSNR of each view against sharp_all: view 000 (held out) identical (inf), the
# others blurred (a few pixels of motion or defocus at 80x60: well under 40 dB).
for set in motion defocus; do
    for f in 1 2; do
        "$BIN" eval "$OUT/sharp_all/images_$f" "$OUT/$set/images_$f" >"$TMP/eval.out" 2>&1 ||
            { fail "eval $set images_$f: exit status $?"; cat "$TMP/eval.out"; continue; }
        awk -v set="$set/images_$f" '
            /^[0-9][0-9][0-9]\.png / {
                v = $2 + 0; n++
                if ($1 == "000.png") { if ($2 != "inf" && v < 60) { print "FAIL: " set " 000.png PSNR " $2 " vs sharp_all, expected identical"; bad++ } }
                else if ($2 == "inf" || v > 40) { print "FAIL: " set " " $1 " PSNR " $2 " vs sharp_all, expected blurred (< 40 dB)"; bad++ }
                else { s += v; m++ }
            }
            END { if (n != 8) { print "FAIL: " set ": " n " eval lines"; bad++ }
                  if (!bad) printf "ok   %s: view 000 identical to sharp_all, 7 blurry views %.1f dB mean\n", set, s / m
                  exit bad > 0 }' "$TMP/eval.out" || FAILS=$((FAILS + 1))
    done
done

# --- a path a straight line cannot explain, in the garden ---------------------------
# 2 views (view 1 blurry): shaky path keyframed at Cycles' 33 motion sample times, the
# written pose at the middle of the exposure; the scene loads and view 1 is blurred.
G=$TMP/garden
f0=$FAILS
blender -b -noaudio --factory-startup --python-exit-code 1 --python "$SRC/tools/blender/make_blur_scene.py" -- --out "$G" --quick \
    --views 2 --layout garden --motion_path shaky --pose_at middle >"$TMP/garden.out" 2>&1 ||
    { fail "--layout garden --motion_path shaky: exit status $?"; grep -v '^Fra:' "$TMP/garden.out" | tail -20; }
"$BIN" info "$G/motion" --factor 1 >"$TMP/ginfo.out" 2>&1 && grep -q 'views      2, 80x60' "$TMP/ginfo.out" ||
    { fail "garden: info does not see 2 views of 80x60:"; cat "$TMP/ginfo.out"; }
"$BIN" eval "$G/sharp_all/images_1" "$G/motion/images_1" >"$TMP/geval.out" 2>&1 &&
    awk '$1 == "001.png" { v = $2 + 0; ok = ($2 != "inf" && v < 40) } END { exit !ok }' "$TMP/geval.out" ||
    { fail "garden: motion 001.png not blurred against sharp_all:"; cat "$TMP/geval.out"; }
"$PY3" - "$G/render_meta.json" <<'PY' || fail "garden: render_meta.json does not record the shaky path"
import json, sys
m = json.load(open(sys.argv[1]))
mo = m["motion"][1]
k = mo["keys"]
assert m["layout"] == "garden" and m["motion_path"] == "shaky" and m["pose_at"] == "middle", m
assert m["motion"][0] is None and mo["path"] == "shaky" and len(k) == 33, len(k)
assert [r[0] for r in k] == [i / 32 for i in range(33)]
assert all(x == 0 for x in k[16][1:]), k[16]  # the written pose is the middle of the path
assert mo["rot_rad"] == k[-1][1:4] and mo["trans_cam"] == k[-1][4:7]
assert len(mo["params"]["sinusoids"]) == 6
PY
[ $FAILS -eq $f0 ] && ok "--layout garden --motion_path shaky --pose_at middle: 33 keyframes, middle at the pose, loads, blurred"

# --- the true paths as control poses (true_paths.py -> motion_init) -------------------------
# a run started from them (2 iterations, blur rate ~0) holds paths that compare_paths.py finds
# within a fraction of a pixel of the truth
f0=$FAILS
"$PY3" "$SRC/tools/blender/true_paths.py" "$G" "$TMP/true.npy" --ctrl 16 --anchor middle >"$TMP/tp.out" 2>&1 &&
    grep -q 'true.npy: 1 blurry views, ctrl 16, anchor middle' "$TMP/tp.out" ||
    { fail "true_paths.py:"; cat "$TMP/tp.out"; }
"$BIN" train --config "$SRC/configs/demo_room1_motion.txt" --datadir "$G/motion" --factor 1 \
    --basedir "$TMP/tp" --expname tp --N_iters 2 --N_rand 32 --hash_levels 4 --hash_log2_size 12 \
    --hash_finest_res 64 --density_hidden 16 --color_hidden 16 --i_weights 2 --i_testset 1000 \
    --kernel_type motion --motion_ctrl 16 --motion_anchor middle --motion_init "$TMP/true.npy" \
    --blur_lrate 1e-12 >"$TMP/tp.train" 2>&1 || { fail "train with motion_init:"; tail -5 "$TMP/tp.train"; }
"$PY3" "$SRC/tools/blender/compare_paths.py" "$G" "$TMP/tp/tp/ckpt_000002.bin" --anchor middle >"$TMP/cp.out" 2>&1 &&
    awk '$1 == "median" { ok = ($2 ~ /^[0-9.]+$/ && $6 ~ /^[0-9.]+$/ && $2 + 0 < 0.5 && $6 + 0 < 0.05) } END { exit !ok }' "$TMP/cp.out" ||
    { fail "compare_paths.py after motion_init: the paths are not the true ones:"; cat "$TMP/cp.out"; }
[ $FAILS -eq $f0 ] && ok "true_paths.py -> motion_init: the run holds the true paths ($(awk '$1 == "median" {print $2}' "$TMP/cp.out") px)"

# --- bad input: one line, exit 2, nothing written ---------------------------------
mkdir -p "$TMP/full" && touch "$TMP/full/x"
f0=$FAILS
blender -b -noaudio --factory-startup --python-exit-code 1 --python "$SRC/tools/blender/make_blur_scene.py" -- --out "$TMP/full" --quick \
    >"$TMP/bad.out" 2>"$TMP/bad.err"
rc=$?
[ $rc -eq 2 ] && grep -q 'make_blur_scene.py: .*full: folder is not empty' "$TMP/bad.err" ||
    { fail "non-empty --out: exit status $rc (expected 2 and one line):"; cat "$TMP/bad.err"; }
[ "$(ls "$TMP/full")" = x ] || fail "non-empty --out was modified"
[ $FAILS -eq $f0 ] && ok "non-empty --out refused with exit status 2"
cli_finish
