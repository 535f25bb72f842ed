#!/usr/bin/env bash
# Outputs people look at: kernel pictures (render --kernels), the published
# render_multipoints (render --multipoints), colour-mapped depth and the MP4
# videos of render --path (skipped, exit 77, where ffmpeg is missing, a failure
# under CI; the PNG frames without ffmpeg are checked in any case).
# usage: bash cli_outputs.sh PATH/TO/deblur-nerf SOURCE_DIR
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_outputs.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
. "$SRC/tests/lib/cli_common.sh"
# colour type byte of the IHDR chunk: 2 RGB, 0 grey
png_type() { od -An -tu1 -j25 -N1 "$1" | tr -d ' '; }

tiny_hash "$TMP/logs"
"$BIN" train $ARGS --N_iters 4 --i_weights 4 >"$TMP/train.out" 2>"$TMP/train.err" ||
    { fail "train: exit $?: $(head -c 300 "$TMP/train.err")"; exit 1; }

# --- render --kernels 1 ------------------------------------------------------
"$BIN" render $ARGS --kernels 1 --kernel_grid 4 >"$TMP/k.out" 2>"$TMP/k.err"
rc=$?
K=$EXP/kernels_000004
if [ $rc -ne 0 ]; then
    fail "render --kernels 1: exit $rc: $(head -c 300 "$TMP/k.err")"
else
    [ -s "$K/view_001.png" ] || fail "no $K/view_001.png"
    sz=$(png_size "$K/view_001.png")
    [ "$sz" = 1050x700 ] || fail "view_001.png is $sz, expected 1050x700 (210x140 drawn 5x)"
    # the numbers: 4x4 pixels x 5 points, weights of each pixel summing to 1, points within the window
    awk -F, 'NR == 1 { next } { n++; s[$1 "," $2] += $6; dx = $4 - $1; dy = $5 - $2; if (dx * dx + dy * dy > 400) far++ }
        END { bad = 0; for (p in s) { m++; if (s[p] < 0.9999 || s[p] > 1.0001) bad++ }
              exit !(n == 80 && m == 16 && bad == 0 && far == 0) }' "$K/view_001.csv" ||
        fail "view_001.csv: expected 16 pixels x 5 points, weights summing to 1, points within 20 px"
    [ -e "$K/view_001.csv.tmp" ] && fail "temporary csv left behind"
    [ $FAILS -eq 0 ] && ok "render --kernels 1: view_001.png ($sz) and view_001.csv"
fi
# bad input: a held-out view, a view out of range, a bad grid, no DSK: one line, exit 2
for bad in "--kernels 0" "--kernels 99" "--kernels x" "--kernels 1 --kernel_grid 0" "--kernels 1 --path" \
           "--kernels 1 --kernel_type none" "--multipoints 1 --kernel_type none"; do
    "$BIN" render $ARGS $bad >"$TMP/bad.out" 2>"$TMP/bad.err"
    rc=$?
    [ $rc -eq 2 ] && [ "$(wc -l <"$TMP/bad.err")" -eq 1 ] || fail "render $bad: exit $rc, stderr: $(cat "$TMP/bad.err")"
done
[ $FAILS -eq 0 ] && ok "bad --kernels / --multipoints input: one line, exit 2"

# --- render --multipoints 1 ---------------------------------------------------
"$BIN" render $ARGS --multipoints 1 >"$TMP/m.out" 2>"$TMP/m.err"
rc=$?
M=$EXP/multipoints_000004
if [ $rc -ne 0 ]; then
    fail "render --multipoints 1: exit $rc: $(head -c 300 "$TMP/m.err")"
else
    for k in 0 1 2 3 4; do
        for f in "view_001_pt$k.png" "view_001_pt${k}_weight.png"; do
            [ -s "$M/$f" ] || fail "no $M/$f"
        done
        [ "$(png_type "$M/view_001_pt$k.png")" = 2 ] || fail "view_001_pt$k.png is not RGB"
        [ "$(png_type "$M/view_001_pt${k}_weight.png")" = 0 ] || fail "view_001_pt${k}_weight.png is not grey"
    done
    for f in blend sharp blurry; do
        [ -s "$M/view_001_$f.png" ] || fail "no view_001_$f.png"
        [ "$(png_size "$M/view_001_$f.png")" = 210x140 ] || fail "view_001_$f.png is not 210x140"
    done
    # the same pixels as the training image (eval: inf PSNR)
    mkdir -p "$TMP/ea" "$TMP/eb"
    cp "$SCENE/images_2/001.png" "$TMP/ea/001.png"
    cp "$M/view_001_blurry.png" "$TMP/eb/001.png"
    "$BIN" eval "$TMP/ea" "$TMP/eb" 2>&1 | grep -Eq '^001\.png +inf' || fail "view_001_blurry.png is not the training image"
    grep -Eq 'PSNR [0-9]+\.[0-9]+ dB' "$TMP/m.out" || fail "no blend PSNR printed: $(cat "$TMP/m.out")"
    [ $FAILS -eq 0 ] && ok "render --multipoints 1: 5 points + weights, blend, sharp, blurry ($(grep -Eo 'PSNR [0-9.]+ dB' "$TMP/m.out"))"
fi

# --- an output folder that cannot be made (a file of its name): one line, exit 2, as train ---
rm -rf "$EXP/multipoints_000004" "$EXP/kernels_000004" # checked above
touch "$EXP/renderonly_test_000004" "$EXP/renderonly_path_000004" "$EXP/multipoints_000004" "$EXP/kernels_000004"
for how in "--test" "--path --render_factor 10" "--multipoints 1" "--kernels 1 --kernel_grid 4"; do
    "$BIN" render $ARGS $how >"$TMP/ro.out" 2>"$TMP/ro.err"
    rc=$?
    [ $rc -eq 2 ] && [ "$(wc -l <"$TMP/ro.err")" -eq 1 ] && grep -q 'not a directory' "$TMP/ro.err" ||
        fail "render $how into a file: exit $rc, stderr: $(cat "$TMP/ro.err")"
done
rm -f "$EXP/renderonly_test_000004" "$EXP/renderonly_path_000004" "$EXP/multipoints_000004" "$EXP/kernels_000004"
[ $FAILS -eq 0 ] && ok "render --test / --path / --multipoints / --kernels: an output folder that is a file: one line, exit 2"

# --- render --path: colour-mapped depth; no ffmpeg on PATH: PNG frames, exit 0 ----
P=$EXP/renderonly_path_000004
# what an earlier render of more views, with ffmpeg, left there: the render replaces it
mkdir -p "$P"
for f in 120.png 120_depth.png 999.png video.mp4 video_depth.mp4 video.mp4.tmp.mp4 notes.txt; do echo old >"$P/$f"; done
PATH= "$BIN" render $ARGS --path --render_factor 10 >"$TMP/p0.out" 2>"$TMP/p0.err"
rc=$?
if [ $rc -ne 0 ]; then
    fail "render --path without ffmpeg: exit $rc: $(head -c 300 "$TMP/p0.err")"
else
    n=$(ls "$P" | grep -c '^[0-9][0-9][0-9]\.png$')
    nd=$(ls "$P" | grep -c '^[0-9][0-9][0-9]_depth\.png$')
    [ "$n" -eq 120 ] && [ "$nd" -eq 120 ] || fail "render --path wrote $n colour and $nd depth frames, expected 120 each"
    [ "$(png_type "$P/000_depth.png")" = 2 ] || fail "000_depth.png is not colour-mapped (RGB)"
    [ -e "$P/video.mp4" ] && fail "video.mp4 written or an old one kept without ffmpeg on PATH"
    for f in 120.png 120_depth.png 999.png video_depth.mp4 video.mp4.tmp.mp4; do
        [ -e "$P/$f" ] && fail "the earlier render's $f is still in $P"
    done
    [ -s "$P/notes.txt" ] || fail "render --path removed a file that is not its own (notes.txt)"
    [ "$(grep -c 'ffmpeg not found' "$TMP/p0.out")" -eq 1 ] || fail "expected one 'ffmpeg not found' note: $(cat "$TMP/p0.out")"
    [ $FAILS -eq 0 ] && ok "render --path without ffmpeg: 120 PNG frames + colour depth, an earlier render's extra frames and videos removed, one note, exit 0"
fi

# --- with ffmpeg: video.mp4 and video_depth.mp4 -------------------------------
if ! command -v ffmpeg >/dev/null; then
    [ $FAILS -eq 0 ] || { echo "cli_outputs: $FAILS failure(s)"; exit 1; }
    cli_skip "skip video.mp4: no ffmpeg installed"
fi
rm -rf "$P"
# through a relative basedir with a colon: ffmpeg reads "v:1/..." as protocol v unless told it is a file
ln -s "$TMP/logs" "$TMP/v:1"
(cd "$TMP" && "$BIN" render $ARGS --basedir v:1 --path --render_factor 10) >"$TMP/p.out" 2>"$TMP/p.err"
rc=$?
if [ $rc -ne 0 ]; then
    fail "render --path: exit $rc: $(head -c 300 "$TMP/p.err")"
else
    for v in video.mp4 video_depth.mp4; do
        [ -s "$P/$v" ] || { fail "no $P/$v"; continue; }
        if command -v ffprobe >/dev/null; then
            got=$(ffprobe -v error -count_frames -select_streams v:0 \
                -show_entries stream=codec_name,width,height,nb_read_frames -of csv=p=0 "$P/$v")
            # 21x14 frames: the odd width is padded to 22
            [ "$got" = "h264,22,14,120" ] || fail "$v: ffprobe says '$got', expected h264,22,14,120"
        fi
    done
    ls "$P" | grep -q 'tmp' && fail "temporary files left in $P: $(ls "$P" | grep tmp)"
    [ $FAILS -eq 0 ] && ok "render --path: video.mp4 and video_depth.mp4 (h264, 22x14, 120 frames)"
fi

cli_finish
