#!/usr/bin/env bash
# `deblur-nerf colmap VIDEO SCENE`: (1) with ffmpeg, a 20-frame video whose
# frame k is grey level 10k+5 goes through the command with a stand-in colmap
# (a script on PATH that keeps the frames it is given): which frames come out
# for --frames and --fps, their names and order, the unregistered ones left
# out, nothing left behind on failure, and bad videos (empty, truncated, not a
# video, no video stream, one frame): one line naming the file, exit 2, no
# scene. (2) with colmap too and DN_SLOW_TESTS=1: a video of the demo's 34
# room1 views (camera shake, every 8th view sharp) through the real COLMAP,
# `info` on the scene (its sharp frames are those of the sharp views), its
# poses against the demo's, and 20 training iterations on it.
# Usage: cli_colmap_video.sh BIN SRC
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_colmap_video.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
. "$SRC/tests/lib/cli_common.sh"
FIX=$SRC/tests/data/colmap_tiny
command -v ffmpeg >/dev/null && command -v ffprobe >/dev/null ||
    cli_skip "cli_colmap_video: skipped: ffmpeg is not installed (sudo apt-get install ffmpeg)"

# --- (1) frame extraction, with a stand-in colmap --------------------------------
# 8x6 (the fixture camera's size), 10 fps, 2 s; lossless so that levels survive
ffmpeg -v error -f lavfi -i "color=c=black:s=8x6:r=10:d=2,format=gray,geq=lum='10*N+5'" -c:v libx264 -qp 0 \
    -pix_fmt yuv420p "$TMP/ramp.mp4" || fail "cannot make the test video with ffmpeg"
level() { ffmpeg -v error -i "$1" -f rawvideo -pix_fmt gray - | od -An -tu1 -N1 | tr -d ' '; }
levels() { for f in "$1"/*.png; do printf '%s ' "$(level "$f")"; done; }
# near LEVELS EXPECTED: each level within 3 of its expected value, as many of them
near() { awk -v a="$1" -v b="$2" 'BEGIN { n = split(a, x, " "); m = split(b, y, " "); if (n != m) exit 1
                                          for (i = 1; i <= n; i++) if (x[i] - y[i] > 3 || y[i] - x[i] > 3) exit 1 }'; }

# stand-in colmap: feature_extractor copies the frames it is given to $1/seen;
# the mapper writes the fixture model with a.png, b.png, c.png renamed to
# frame_0001.png, frame_0003.png, frame_0005.png; $2: the matcher's exit status
fake_colmap() {
    mkdir -p "$1"
    cat >"$1/colmap" <<EOF
#!/bin/sh
cmd=\$1
while [ \$# -gt 0 ]; do
    case \$1 in --image_path) img=\$2 ;; --output_path) out=\$2 ;; esac
    shift
done
case \$cmd in
feature_extractor) rm -rf "$1/seen" && cp -r "\$img" "$1/seen" ;;
*_matcher) exit $2 ;;
mapper) mkdir -p "\$out/0" && cp "$FIX/sparse_txt/"*.txt "\$out/0/" &&
        sed -i 's/ a\.png\$/ frame_0001.png/; s/ b\.png\$/ frame_0003.png/; s/ c\.png\$/ frame_0005.png/' "\$out/0/images.txt" ;;
esac
EOF
    chmod +x "$1/colmap"
}
fake_colmap "$TMP/fake_ok" 0
fake_colmap "$TMP/fake_fail" 3
no_temp() { ! ls -A "$TMP" | grep -q "^\.$1\.tmp"; }

# --frames 5 of 20: frames 1, 5, 9, 13, 17 (the one nearest the middle of each fifth)
PATH="$TMP/fake_ok:$PATH" "$BIN" colmap "$TMP/ramp.mp4" "$TMP/s5" --frames 5 >"$TMP/o" 2>"$TMP/e"
rc=$?
lv=$(levels "$TMP/fake_ok/seen")
[ $rc -eq 0 ] && [ ! -s "$TMP/e" ] && [ "$(ls "$TMP/fake_ok/seen" | tr '\n' ' ')" = \
    "frame_0001.png frame_0002.png frame_0003.png frame_0004.png frame_0005.png " ] && near "$lv" "15 55 95 135 175" &&
    grep -q '^video      .*ramp.mp4: 8x6, 20 frames, 2.00 s$' "$TMP/o" && grep -q '^frames     5 extracted (1 in 4, spread evenly)' "$TMP/o" &&
    ok "--frames 5 of 20: frame_0001..0005.png, source frames 1 5 9 13 17 in time order (levels $lv)" ||
    fail "--frames 5: exit $rc, levels '$lv', seen $(ls "$TMP/fake_ok/seen" 2>&1): $(cat "$TMP/e" "$TMP/o")"
[ "$(ls "$TMP/s5/images" 2>/dev/null | tr '\n' ' ')" = "frame_0001.png frame_0003.png frame_0005.png " ] &&
    near "$(levels "$TMP/s5/images")" "15 95 175" && [ "$(png_size "$TMP/s5/images/frame_0003.png")" = 8x6 ] &&
    grep -q '^model      sparse/0: 3 of 5 frames registered' "$TMP/o" &&
    grep -q '^unregistered 2: frame_0002.png frame_0004.png$' "$TMP/o" && no_temp s5 &&
    "$BIN" info "$TMP/s5" >"$TMP/info" 2>&1 && grep -q '^views      3, 8x6' "$TMP/info" &&
    ok "the scene holds the 3 registered frames; frame_0002 and frame_0004 named as unregistered; info loads it" ||
    fail "the scene of --frames 5: $(ls -A "$TMP" "$TMP/s5/images" 2>&1) $(cat "$TMP/o")"
grep -q 'frame_0003.png *train .*[0-9]' "$TMP/info" ||
    fail "info does not list frame_0003.png with a blur estimate: $(cat "$TMP/info")"

# --fps 2: the first frame of each half second (0, 5, 10, 15); colmap failing then
PATH="$TMP/fake_fail:$PATH" TMPDIR=$TMP "$BIN" colmap "$TMP/ramp.mp4" "$TMP/sf" --fps 2 >"$TMP/o" 2>"$TMP/e"
rc=$?
lv=$(levels "$TMP/fake_fail/seen")
[ $rc -eq 1 ] && near "$lv" "5 55 105 155" && grep -q '^frames     4 extracted (2 per second)' "$TMP/o" &&
    grep -q 'exhaustive_matcher failed (exit status 3)' "$TMP/e" && [ ! -e "$TMP/sf" ] && no_temp sf &&
    ok "--fps 2: 4 frames (levels $lv); colmap failing: exit 1, no scene, no temporary folders" ||
    fail "--fps 2: exit $rc, levels '$lv': $(ls -A "$TMP") $(cat "$TMP/e" "$TMP/o")"
# more frames asked for than the video has: each frame once
PATH="$TMP/fake_fail:$PATH" TMPDIR=$TMP "$BIN" colmap "$TMP/ramp.mp4" "$TMP/sa" --frames 40 >"$TMP/o" 2>"$TMP/e"
[ "$(ls "$TMP/fake_fail/seen" | wc -l)" -eq 20 ] && grep -q '^frames     20 extracted (all: the video has only 20)' "$TMP/o" &&
    ok "--frames 40 of a 20-frame video: the 20 frames, none twice" || fail "--frames 40: $(cat "$TMP/o" "$TMP/e")"

# bad videos: one line naming the file, exit 2, no scene and no temporary folder
expect2() { # expect2 LABEL PATTERN ARGS...
    local label=$1 pat=$2
    shift 2
    PATH="$TMP/fake_ok:$PATH" "$BIN" colmap "$@" >"$TMP/o" 2>"$TMP/e"
    local rc=$?
    if [ $rc -ne 2 ] || [ "$(wc -l <"$TMP/e")" -ne 1 ] || ! grep -q -- "$pat" "$TMP/e" || [ -e "$TMP/bad" ] || ! no_temp bad; then
        fail "$label: exit $rc, stderr: $(cat "$TMP/e"), left: $(ls -A "$TMP" | grep bad)"
    else
        ok "$label: $(cat "$TMP/e")"
    fi
}
: >"$TMP/empty.mp4"
head -c 600 "$TMP/ramp.mp4" >"$TMP/truncated.mp4" # the moov box, at the end, is cut off
head -c 4000 "$SRC/README.md" >"$TMP/text.mp4"
ffmpeg -v error -f lavfi -i anullsrc -t 0.5 "$TMP/audio.m4a" || fail "cannot make the audio file"
ffmpeg -v error -i "$TMP/ramp.mp4" -frames:v 1 -c:v libx264 -qp 0 "$TMP/one.mp4" || fail "cannot make the one-frame video"
expect2 "empty video" "empty.mp4: empty file" "$TMP/empty.mp4" "$TMP/bad"
expect2 "truncated video" "truncated.mp4: not a video ffmpeg can read (" "$TMP/truncated.mp4" "$TMP/bad"
expect2 "not a video" "text.mp4: not a video ffmpeg can read (" "$TMP/text.mp4" "$TMP/bad"
expect2 "audio only" "audio.m4a: has no video stream" "$TMP/audio.m4a" "$TMP/bad"
expect2 "one frame" "one.mp4: ffmpeg extracted 1 frame of 1; COLMAP needs at least 2" "$TMP/one.mp4" "$TMP/bad"
expect2 "missing video" "nosuch.mp4: No such file or directory" "$TMP/nosuch.mp4" "$TMP/bad"
expect2 "--frames with --fps" "--frames and --fps exclude each other" "$TMP/ramp.mp4" "$TMP/bad" --frames 5 --fps 2
expect2 "--frames 1" "--frames needs an integer >= 2" "$TMP/ramp.mp4" "$TMP/bad" --frames 1
expect2 "--frames on photos" "--frames and --fps are for a video input" "$FIX/images" "$TMP/bad" --frames 5
env PATH="$TMP/fake_ok" "$BIN" colmap "$TMP/ramp.mp4" "$TMP/bad" >"$TMP/o" 2>"$TMP/e"
rc=$?
[ $rc -eq 2 ] && [ "$(wc -l <"$TMP/e")" -eq 1 ] && grep -q 'sudo apt-get install ffmpeg' "$TMP/e" && [ ! -e "$TMP/bad" ] &&
    ok "no ffmpeg on PATH: exit 2, $(cat "$TMP/e")" || fail "no ffmpeg on PATH: exit $rc: $(cat "$TMP/e")"

if [ $FAILS -ne 0 ]; then
    echo "cli_colmap_video: $FAILS failure(s)"
    exit 1
fi

# --- (2) a video of room1 through COLMAP, then training --------------------------
command -v colmap >/dev/null ||
    cli_skip "cli_colmap_video: extraction tests passed; skipped COLMAP on a video: colmap is not installed"
[ "${DN_SLOW_TESTS:-0}" = 1 ] ||
    cli_skip "cli_colmap_video: extraction tests passed; skipped COLMAP on a video (half a minute of CPU): set DN_SLOW_TESTS=1"
DEMO=$SRC/demo/room1_motion
ffmpeg -v error -framerate 4 -i "$DEMO/images_2/%03d.png" -c:v libx264 -pix_fmt yuv420p "$TMP/room1.mp4" ||
    fail "cannot make the room1 video"
t0=$(date +%s.%N)
"$BIN" colmap "$TMP/room1.mp4" "$TMP/room1" --frames 17 --factor 2 --threads 2 >"$TMP/p.out" 2>"$TMP/p.err"
rc=$?
echo "     colmap on 17 frames of a 34-frame 210x140 video: $(since "$t0") s"
sed 's/^/     | /' "$TMP/p.out"
[ $rc -eq 0 ] || fail "colmap on the room1 video: exit $rc: $(cat "$TMP/p.err")"
reg=$(sed -n 's/^model      sparse\/0: \([0-9]*\) of 17 frames registered.*/\1/p' "$TMP/p.out")
[ -n "$reg" ] && [ "$reg" -ge 15 ] && [ "$(ls "$TMP/room1/images" | wc -l)" -eq "$reg" ] &&
    [ "$(ls "$TMP/room1/images_2" | wc -l)" -eq "$reg" ] && [ "$(png_size "$TMP/room1/images_2/frame_0001.png")" = 105x70 ] &&
    ok "room1 video: $reg of 17 frames registered, as many in images/ and in images_2/ (105x70)" ||
    fail "room1 video: registered '$reg' of 17, images/ has $(ls "$TMP/room1/images" 2>&1 | wc -l)"
# frame k is view 2k-2 of room1, whose views 0, 8, 16, ... are the sharp ones:
# frames 1, 5, 9, 13, 17 are the sharp frames info reports (lap_var > 2.5 x median)
"$BIN" info "$TMP/room1" >"$TMP/info" 2>&1 || fail "info on the video's scene: $(cat "$TMP/info")"
sharp=$(awk '$2 ~ /^frame_[0-9]+\.png$/ && $5 > 2.5 { printf "%s ", $2 }' "$TMP/info")
extra=$(echo "$sharp" | tr ' ' '\n' | grep -v -E '^(frame_000[159]|frame_001[37])\.png$' | grep . | tr '\n' ' ')
[ "$(echo "$sharp" | wc -w)" -ge 4 ] && [ -z "$extra" ] &&
    ok "info lists each frame's blur estimate; the sharp frames are those of room1's sharp views: $sharp" ||
    fail "info: sharp frames '$sharp' (unexpected: '$extra'): $(cat "$TMP/info")"
# the poses against the demo's, by name: frame k is view 2k-2
ls "$TMP/room1/images" | awk -F'[_.]' '{ printf "%03d.png\n", 2 * $2 - 2 }' >"$TMP/views.txt"
"$BIN" colmap --compare-poses "$TMP/room1/poses_bounds.npy" "$DEMO" --names "$TMP/views.txt" --tol_pos 0.25 --tol_deg 8 \
    >"$TMP/c.out" 2>&1
rc=$?
sed 's/^/     | /' "$TMP/c.out"
[ $rc -eq 0 ] && grep -q "^paired     $reg views by image name" "$TMP/c.out" &&
    ok "the video's poses agree with the demo's (paired by name, within 0.25 of the scene size and 8 degrees)" ||
    fail "--compare-poses of the video's scene: exit $rc"
t0=$(date +%s.%N)
# the tiny hash model at factor 2 with one test view: about a second, ASan too
tiny_hash "$TMP/logs"
"$BIN" train --config "$CFG" --datadir "$TMP/room1" --factor 2 --llffhold 100 --basedir "$TMP/logs" $TINY \
    --N_iters 20 --i_print 10 --i_weights 20 >"$TMP/t.out" 2>"$TMP/t.err"
rc=$?
echo "     train 20 iterations on the video's scene: $(since "$t0") s"
[ $rc -eq 0 ] && grep -q '^\[TRAIN\] Iter: 20 ' "$TMP/t.out" && ok "the video's scene trains (20 iterations)" ||
    fail "train on the video's scene: exit $rc: $(head -c 400 "$TMP/t.err") $(tail -3 "$TMP/t.out")"
cli_finish
