#!/usr/bin/env bash
# `deblur-nerf colmap`: (1) --convert the tiny fixture model (bin and txt) into
# a scene that `info` loads, --compare-poses (in row order, and by image name
# with views missing on either side), bad input, and the pipeline's own steps
# with a stand-in colmap script; (2) with colmap installed and the fern
# photos at hand, the whole pipeline on the 20 fern images at 504x378, its poses
# against fern's shipped poses_bounds.npy, and a 20-iteration training run on
# the new scene. (2) takes minutes of CPU, so it runs only with DN_SLOW_TESTS=1.
# Usage: cli_colmap.sh BIN SRC
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_colmap.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
. "$SRC/tests/lib/cli_common.sh"
FIX=$SRC/tests/data/colmap_tiny

# --- (1) --convert on the fixture ------------------------------------------------
"$BIN" colmap --convert "$FIX/sparse_bin" "$TMP/s_bin" --images "$FIX/images" --factor 2 >"$TMP/cb.out" 2>"$TMP/cb.err"
rc=$?
if [ $rc -ne 0 ]; then
    fail "--convert sparse_bin: exit $rc: $(head -c 300 "$TMP/cb.err")"
else
    for f in poses_bounds.npy images/a.png images/b.png images/c.png images_2/a.png images_2/c.png; do
        [ -s "$TMP/s_bin/$f" ] || fail "--convert did not write $f"
    done
    cmp -s "$FIX/images/b.png" "$TMP/s_bin/images/b.png" || fail "images/b.png is not a copy of the photo"
    [ "$(png_size "$TMP/s_bin/images_2/b.png")" = 4x3 ] || fail "images_2/b.png is $(png_size "$TMP/s_bin/images_2/b.png"), expected 4x3"
    grep -q 'distortion k=0.01 is not used' "$TMP/cb.out" || fail "--convert did not report the SIMPLE_RADIAL k: $(cat "$TMP/cb.out")"
    ls -A "$TMP" | grep -q '^\.s_bin' && fail "a temporary folder was left beside the scene"
    "$BIN" info "$TMP/s_bin" >"$TMP/info.out" 2>&1 || fail "info on the converted scene: $(cat "$TMP/info.out")"
    grep -q 'views      3, 8x6, focal 10.000 px' "$TMP/info.out" || fail "info: expected 3 views of 8x6, focal 10: $(cat "$TMP/info.out")"
    "$BIN" info "$TMP/s_bin" --factor 2 >"$TMP/info2.out" 2>&1 && grep -q 'views      3, 4x3, focal 5.000 px' "$TMP/info2.out" ||
        fail "info --factor 2: $(cat "$TMP/info2.out")"
    [ $FAILS -eq 0 ] && ok "--convert (bin) wrote poses_bounds.npy, images/, images_2/; info loads it (3 views, 8x6, focal 10)"
fi
"$BIN" colmap --convert "$FIX/sparse_txt" "$TMP/s_txt" >"$TMP/ct.out" 2>"$TMP/ct.err" ||
    fail "--convert sparse_txt: $(head -c 300 "$TMP/ct.err")"
cmp -s "$TMP/s_bin/poses_bounds.npy" "$TMP/s_txt/poses_bounds.npy" && ok "txt and bin models give byte-identical poses_bounds.npy" ||
    fail "txt and bin poses_bounds.npy differ"
# into an existing scene folder without --images: only poses_bounds.npy is (re)written
mkdir -p "$TMP/inplace/images" && cp "$FIX/images/"*.png "$TMP/inplace/images/"
"$BIN" colmap --convert "$FIX/sparse_txt" "$TMP/inplace" >"$TMP/ip.out" 2>&1 && "$BIN" info "$TMP/inplace" >/dev/null 2>&1 &&
    ok "--convert into an existing scene folder writes poses_bounds.npy beside its images/" || fail "in-place --convert: $(cat "$TMP/ip.out")"

# a stray 2-view point at depth 0.1 in a.png's view (0.05 x the other views'
# near bounds; the fixture has too few 3-view points for the conversion to
# leave it out): info and train say that it sets the NDC scale
mkdir -p "$TMP/stray_m" "$TMP/stray/images" && cp "$FIX/images/"*.png "$TMP/stray/images/" && cp "$FIX/sparse_txt/cameras.txt" "$TMP/stray_m/"
sed -e '/ a.png$/{n;s/$/ 4.0 3.0 40/;}' -e '/ b.png$/{n;s/$/ 4.0 3.0 40/;}' "$FIX/sparse_txt/images.txt" >"$TMP/stray_m/images.txt"
{ sed "s/Number of points: 6,/Number of points: 7,/" "$FIX/sparse_txt/points3D.txt"; echo "40 0.0 0.0 0.1 9 9 9 0.5 2 8 1 5"; } >"$TMP/stray_m/points3D.txt"
if "$BIN" colmap --convert "$TMP/stray_m" "$TMP/stray" >"$TMP/st.out" 2>&1; then
    "$BIN" info "$TMP/stray" >"$TMP/sti.out" 2>&1
    grep -q "^bounds     view 0's near bound is 0.05 x the median view's; the smallest sets the NDC scale" "$TMP/sti.out" &&
        ok "info names a view whose near bound is a stray (0.05 x the median)" || fail "info on a stray near bound: $(cat "$TMP/sti.out")"
    # the fixture itself is not flagged, though narrowly: a.png's near is 0.5009 x the median
    [ -s "$TMP/info.out" ] && ! grep -q "near bound is" "$TMP/info.out" && ok "info flags no near bound on the fixture" ||
        fail "info on the fixture: $(cat "$TMP/info.out" 2>&1)"
    "$BIN" train --datadir "$TMP/stray" --dataset_type llff --factor 0 --N_iters 1 --N_rand 8 --N_samples 4 --netdepth 1 \
        --netwidth 8 --netdepth_fine 1 --netwidth_fine 8 --N_importance 0 --multires 1 --multires_views 1 --i_weights 100 \
        --i_testset 100 --i_video 100 --basedir "$TMP/stray_runs" --expname e >"$TMP/stt.out" 2>&1
    grep -q "^Note: view 0's near bound is 0.05 x the median view's; it sets the NDC scale" "$TMP/stt.out" &&
        ok "train notes the stray near bound" || fail "train on a stray near bound: $(tail -c 600 "$TMP/stt.out")"
else
    fail "--convert with a stray point: $(cat "$TMP/st.out")"
fi

# --compare-poses: a scene against itself
"$BIN" colmap --compare-poses "$TMP/s_bin/poses_bounds.npy" "$TMP/s_txt/poses_bounds.npy" >"$TMP/cmp.out" 2>&1
rc=$?
[ $rc -eq 0 ] && grep -q 'within tolerance' "$TMP/cmp.out" && ok "--compare-poses of identical poses: within tolerance" ||
    fail "--compare-poses self: exit $rc: $(cat "$TMP/cmp.out")"

# bad input: one line on stderr, exit 2, nothing written
expect2() { # expect2 LABEL PATTERN ARGS...
    local label=$1 pat=$2
    shift 2
    "$BIN" colmap "$@" >"$TMP/e.out" 2>"$TMP/e.err"
    local rc=$?
    if [ $rc -ne 2 ] || ! cli_one_line "$TMP/e.err" || ! grep -q -- "$pat" "$TMP/e.err"; then
        fail "$label: exit $rc, stderr: $(cat "$TMP/e.err")"
    else
        ok "$label: $(cat "$TMP/e.err")"
    fi
}
mkdir -p "$TMP/bad"
cp -r "$FIX/sparse_bin" "$TMP/bad/trunc"
head -c 300 "$FIX/sparse_bin/images.bin" >"$TMP/bad/trunc/images.bin"
expect2 "truncated images.bin" "images.bin: truncated in image record 2" --convert "$TMP/bad/trunc" "$TMP/out1" --images "$FIX/images"
[ -e "$TMP/out1" ] && fail "a failed --convert left $TMP/out1"
ls -A "$TMP" | grep -q '^\.out1' && fail "a failed --convert left a temporary folder"
expect2 "no model" "no COLMAP model" --convert "$FIX/images" "$TMP/out2"
expect2 "existing scene" "already exists" --convert "$FIX/sparse_bin" "$TMP/s_bin" --images "$FIX/images"
expect2 "missing photos" "registered image is missing" --convert "$FIX/sparse_bin" "$TMP/out3" --images "$TMP/bad"
expect2 "--factor larger than the photos" "a.png: --factor 9 is larger than the image (8x6)" --convert "$FIX/sparse_bin" "$TMP/out6" --images "$FIX/images" --factor 9
[ -e "$TMP/out3" ] && fail "a failed --convert left $TMP/out3"
[ -e "$TMP/out6" ] && fail "a failed --convert left $TMP/out6"
expect2 "bad option" "unknown option" --convert "$FIX/sparse_bin" "$TMP/out4" --bogus 1
expect2 "bad camera model" "--camera takes" "$FIX/images" "$TMP/out5" --camera OPENCV_FISHEYE
expect2 "compare different counts" "has 3 poses but" --compare-poses "$TMP/s_bin/poses_bounds.npy" "$SRC/demo/room1_motion/poses_bounds.npy"
env PATH=/nonexistent "$BIN" colmap "$FIX/images" "$TMP/out6" >"$TMP/e.out" 2>"$TMP/e.err"
rc=$?
[ $rc -eq 2 ] && grep -q 'sudo apt-get install colmap' "$TMP/e.err" && cli_one_line "$TMP/e.err" &&
    ok "no colmap on PATH: exit 2, $(cat "$TMP/e.err")" || fail "no colmap on PATH: exit $rc: $(cat "$TMP/e.err")"

# the pipeline's own steps with a stand-in colmap (a script on PATH): its
# mapper copies the fixture model; one photo more than the model registers
fake_colmap() { # fake_colmap DIR MATCHER_STATUS
    mkdir -p "$1"
    printf '#!/bin/sh\n[ "$1" = exhaustive_matcher ] && exit %d\nif [ "$1" = mapper ]; then\n' "$2" >"$1/colmap"
    printf '  while [ $# -gt 0 ]; do [ "$1" = --output_path ] && o=$2; shift; done\n  cp -r "%s" "$o/0"\nfi\nexit 0\n' \
        "$FIX/sparse_bin" >>"$1/colmap"
    chmod +x "$1/colmap"
}
fake_colmap "$TMP/fake_ok" 0
fake_colmap "$TMP/fake_fail" 3
mkdir -p "$TMP/photos" && cp "$FIX/images/"*.png "$TMP/photos/" && cp "$FIX/images/a.png" "$TMP/photos/z.png"
PATH="$TMP/fake_ok:$PATH" "$BIN" colmap "$TMP/photos" "$TMP/fake_scene" --factor 2 >"$TMP/f.out" 2>"$TMP/f.err"
rc=$?
[ $rc -eq 0 ] && [ ! -s "$TMP/f.err" ] && grep -q '^unregistered 1: z.png$' "$TMP/f.out" &&
    grep -q '^wrote      .*fake_scene: poses_bounds.npy (3 views), images/, images_2/, sparse/, colmap.log$' "$TMP/f.out" &&
    [ "$(png_size "$TMP/fake_scene/images_2/c.png")" = 4x3 ] && [ ! -e "$TMP/fake_scene/database.db" ] &&
    cmp -s "$TMP/s_bin/poses_bounds.npy" "$TMP/fake_scene/poses_bounds.npy" &&
    ok "pipeline (stand-in colmap): 3 of 4 photos registered, the 4th named; the scene matches --convert's" ||
    fail "pipeline with a stand-in colmap: exit $rc: $(cat "$TMP/f.err") $(cat "$TMP/f.out")"
PATH="$TMP/fake_ok:$PATH" "$BIN" colmap "$TMP/photos" "$TMP/sp_scene" --camera SIMPLE_PINHOLE >"$TMP/f.out" 2>&1 &&
    grep -q -- '--ImageReader.camera_model SIMPLE_PINHOLE' "$TMP/sp_scene/colmap.log" &&
    ok "--camera SIMPLE_PINHOLE reaches COLMAP's feature extractor" || fail "--camera SIMPLE_PINHOLE: $(cat "$TMP/f.out")"
# photos the scene writer could not use fail before COLMAP runs (a log of the
# stand-in would show it ran): a TIFF, and a --factor larger than the photos
mkdir -p "$TMP/photos_tif" && cp "$FIX/images/"*.png "$TMP/photos_tif/" && printf 'II*\0garbage' >"$TMP/photos_tif/d.tif"
PATH="$TMP/fake_ok:$PATH" "$BIN" colmap "$TMP/photos_tif" "$TMP/tif_scene" >"$TMP/f.out" 2>"$TMP/f.err"
rc=$?
[ $rc -eq 2 ] && cli_one_line "$TMP/f.err" && grep -q 'photos_tif/d.tif: cannot decode image: not a PNG or JPEG file' "$TMP/f.err" &&
    ! grep -q '^colmap ' "$TMP/f.out" && [ ! -e "$TMP/tif_scene" ] &&
    ok "a photo the loader cannot read: exit 2 before COLMAP runs: $(cat "$TMP/f.err")" ||
    fail "a TIFF among the photos: exit $rc: $(cat "$TMP/f.err") $(cat "$TMP/f.out")"
PATH="$TMP/fake_ok:$PATH" "$BIN" colmap "$TMP/photos" "$TMP/f9_scene" --factor 9 >"$TMP/f.out" 2>"$TMP/f.err"
rc=$?
[ $rc -eq 2 ] && cli_one_line "$TMP/f.err" && grep -q 'photos/a.png: --factor 9 is larger than the image (8x6)' "$TMP/f.err" &&
    ! grep -q '^colmap ' "$TMP/f.out" && [ ! -e "$TMP/f9_scene" ] &&
    ok "--factor larger than the photos: exit 2 before COLMAP runs" || fail "--factor 9 on 8x6 photos: exit $rc: $(cat "$TMP/f.err")"
PATH="$TMP/fake_fail:$PATH" TMPDIR="$TMP" "$BIN" colmap "$TMP/photos" "$TMP/fail_scene" >"$TMP/f.out" 2>"$TMP/f.err"
rc=$?
kept=$(sed -n "s/^deblur-nerf colmap: colmap exhaustive_matcher failed (exit status 3); colmap's output is in //p" "$TMP/f.err")
[ $rc -eq 1 ] && cli_one_line "$TMP/f.err" &&
    [ -n "$kept" ] && grep -q '/colmap exhaustive_matcher ' "$kept" && ! grep -q '/colmap mapper ' "$kept" &&
    [ ! -e "$TMP/fail_scene" ] && ! ls -A "$TMP" | grep -q '^\.fail_scene' &&
    ok "colmap failing: exit 1, one line: the error and where its log was kept; no scene, no temporary folder" ||
    fail "pipeline with a failing colmap: exit $rc: $(cat "$TMP/f.err")"
PATH="$TMP/fake_ok:$PATH" "$BIN" colmap "$TMP/photos" "$TMP/no_such_dir/scene" >"$TMP/f.out" 2>"$TMP/f.err"
rc=$?
[ $rc -eq 2 ] && cli_one_line "$TMP/f.err" && grep -q "no_such_dir/scene: cannot create a temporary folder beside it" "$TMP/f.err" &&
    ok "a scene folder whose parent is missing: exit 2" || fail "a scene under a missing folder: exit $rc: $(cat "$TMP/f.err")"

# --compare-poses by image name: scenes cut from the demo's 34 poses, a view
# left out on one side or the other (rows of a float64 .npy are 136 bytes after
# its 128-byte header; the header's shape is rewritten)
npy_without() { # npy_without SRC ROW DST: SRC without row ROW
    local n=$((($(wc -c <"$1") - 128) / 136))
    { head -c 128 "$1" | LC_ALL=C sed "s/($n, 17)/($((n - 1)), 17)/"; head -c $((128 + $2 * 136)) "$1" | tail -c +129
      tail -c +$((129 + ($2 + 1) * 136)) "$1"; } >"$3"
}
DEMO=$SRC/demo/room1_motion
scene_without() { # scene_without DIR ROW: the demo's poses and image names without view ROW
    mkdir -p "$1/images_2"
    npy_without "$DEMO/poses_bounds.npy" "$2" "$1/poses_bounds.npy"
    for f in "$DEMO/images_2/"*.png; do touch "$1/images_2/$(basename "$f")"; done
    rm "$1/images_2/$(printf %03d.png "$2")"
}
scene_without "$TMP/no5" 5
scene_without "$TMP/no20" 20
cmp_out() { "$BIN" colmap --compare-poses "$@" >"$TMP/cn.out" 2>"$TMP/cn.err"; }
rms_of() { sed -n 's/^position   RMS centre error \([0-9.e+-]*\) .*/\1/p' "$TMP/cn.out"; }
cmp_out "$TMP/no5" "$DEMO"
rc=$?
[ $rc -eq 0 ] && grep -q '^paired     33 views by image name$' "$TMP/cn.out" && grep -q '^only in B  1: 005$' "$TMP/cn.out" &&
    ! grep -q '^only in A' "$TMP/cn.out" && awk -v e="$(rms_of)" 'BEGIN { exit !(e != "" && e < 1e-9) }' &&
    ok "--compare-poses by name: 33 of the demo's 34 views paired, 005 named as only in B, RMS error $(rms_of)" ||
    fail "--compare-poses by name (A lacks 005): exit $rc: $(cat "$TMP/cn.out" "$TMP/cn.err")"
cmp_out "$TMP/no5" "$TMP/no20"
rc=$?
[ $rc -eq 0 ] && grep -q '^paired     32 views by image name$' "$TMP/cn.out" && grep -q '^only in A  1: 020$' "$TMP/cn.out" &&
    grep -q '^only in B  1: 005$' "$TMP/cn.out" && awk -v e="$(rms_of)" 'BEGIN { exit !(e != "" && e < 1e-9) }' &&
    ok "--compare-poses by name, a view missing on each side: 32 paired, 020 only in A, 005 only in B" ||
    fail "--compare-poses by name (no5 vs no20): exit $rc: $(cat "$TMP/cn.out" "$TMP/cn.err")"
# a bare .npy takes its names from --names; in row order they would not pair
ls "$TMP/no5/images_2" >"$TMP/no5.txt"
cmp_out "$TMP/no5/poses_bounds.npy" "$DEMO" --names "$TMP/no5.txt"
rc=$?
[ $rc -eq 0 ] && grep -q '^paired     33 views by image name$' "$TMP/cn.out" && grep -q '^only in B  1: 005$' "$TMP/cn.out" &&
    ok "--compare-poses A.npy --names LIST against a scene folder: paired by name as with folders" ||
    fail "--compare-poses with --names: exit $rc: $(cat "$TMP/cn.out" "$TMP/cn.err")"
# the names must belong to their rows: shifted by one after 004, the error is large
seq 0 32 | awk '{ printf "%03d.png\n", $1 }' >"$TMP/shifted.txt"
cmp_out "$TMP/no5/poses_bounds.npy" "$DEMO" --names "$TMP/shifted.txt"
rc=$?
[ $rc -eq 1 ] && grep -q '^OUT OF TOLERANCE' "$TMP/cn.out" && awk -v e="$(rms_of)" 'BEGIN { exit !(e > 0.01) }' &&
    ok "--compare-poses with names shifted against their rows: out of tolerance (RMS $(rms_of)), exit 1" ||
    fail "--compare-poses with shifted names: exit $rc: $(cat "$TMP/cn.out" "$TMP/cn.err")"
cmp_out "$TMP/no5/poses_bounds.npy" "$DEMO/poses_bounds.npy"
[ $? -eq 2 ] && grep -q 'has 33 poses but .* has 34 (rows are paired in order' "$TMP/cn.err" ||
    fail "--compare-poses of bare .npy files of different lengths: $(cat "$TMP/cn.err")"
head -5 "$TMP/no5.txt" >"$TMP/short.txt"
expect2 "--names of the wrong length" "short.txt: 5 names but .*has 33 poses" --compare-poses "$TMP/no5/poses_bounds.npy" "$DEMO" --names "$TMP/short.txt"
expect2 "--names for two bare .npy given once" "give --names twice" --compare-poses "$TMP/no5/poses_bounds.npy" "$DEMO/poses_bounds.npy" --names "$TMP/no5.txt"
mkdir -p "$TMP/renamed/images" && cp "$TMP/no5/poses_bounds.npy" "$TMP/renamed/" &&
    for i in $(seq 1 33); do touch "$TMP/renamed/images/IMG_$i.JPG"; done
expect2 "no names in common" "have 0 view names in common (IMG_1 vs 000)" --compare-poses "$TMP/renamed" "$DEMO"

if [ $FAILS -ne 0 ]; then
    echo "cli_colmap: $FAILS failure(s)"
    exit 1
fi

# --- (2) the whole pipeline on fern ------------------------------------------------
FERN=${DN_SHARED_DATA:-$SRC/../shared/data}/fern
command -v colmap >/dev/null ||
    cli_skip "cli_colmap: conversion tests passed; skipped the COLMAP pipeline: colmap is not installed"
[ -d "$FERN/images_8" ] && [ -f "$FERN/poses_bounds.npy" ] ||
    cli_skip "cli_colmap: conversion tests passed; skipped the COLMAP pipeline: no fern photos at $FERN/images_8 (set DN_SHARED_DATA)"
[ "${DN_SLOW_TESTS:-0}" = 1 ] ||
    cli_skip "cli_colmap: conversion tests passed; skipped the COLMAP pipeline on fern (minutes of CPU): set DN_SLOW_TESTS=1"
t0=$(date +%s.%N)
"$BIN" colmap "$FERN/images_8" "$TMP/fern" --factor 4 --threads 2 --max_features 2048 >"$TMP/p.out" 2>"$TMP/p.err"
rc=$?
echo "     colmap pipeline on 20 fern photos (504x378): $(since "$t0") s"
sed 's/^/     | /' "$TMP/p.out"
if [ $rc -ne 0 ]; then
    fail "pipeline: exit $rc: $(cat "$TMP/p.err")"
else
    n=$(ls "$TMP/fern/images" | wc -l)
    [ "$n" -eq 20 ] || fail "the fern scene has $n images, expected all 20 registered"
    [ -s "$TMP/fern/colmap.log" ] && [ -d "$TMP/fern/sparse/0" ] || fail "no colmap.log or sparse/0 in the scene"
    [ "$(png_size "$TMP/fern/images_4/image000.png")" = 126x94 ] || fail "images_4/image000.png is not 126x94"
    "$BIN" colmap --compare-poses "$TMP/fern/poses_bounds.npy" "$FERN/poses_bounds.npy" >"$TMP/fc.out" 2>&1
    rc=$?
    sed 's/^/     | /' "$TMP/fc.out"
    [ $rc -eq 0 ] && ok "fern: COLMAP's poses agree with the shipped poses_bounds.npy" || fail "fern --compare-poses: exit $rc"
    t0=$(date +%s.%N)
    "$BIN" train --config "$SRC/configs/demo_room1_motion.txt" --datadir "$TMP/fern" --factor 4 --basedir "$TMP/logs" --llffhold 100 \
        --N_iters 20 --N_rand 64 --hash_log2_size 12 --kernel_start_iter 10 --i_print 10 --i_weights 20 --i_testset 1000 \
        >"$TMP/t.out" 2>"$TMP/t.err"
    rc=$?
    echo "     train 20 iterations on the new scene: $(since "$t0") s"
    [ $rc -eq 0 ] && grep -q '^\[TRAIN\] Iter: 20 ' "$TMP/t.out" && ok "the new scene trains (20 iterations)" ||
        fail "train on the new scene: exit $rc: $(head -c 400 "$TMP/t.err") $(tail -3 "$TMP/t.out")"
fi
cli_finish
