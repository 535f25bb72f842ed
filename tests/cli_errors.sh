# Bad input: exit status 2, exactly one line on stderr naming the file and the
# problem, and no output directory left behind.
# usage: bash cli_errors.sh PATH/TO/deblur-nerf SOURCE_DIR
set -u
BIN=$1
SRC=$2
TMP=$(mktemp -d "${TMPDIR:-/tmp}/cli_errors.XXXXXX")
trap 'chmod -R u+w "$TMP" 2>/dev/null; rm -rf "$TMP"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
FAILS=0
fail() { echo "FAIL: $*"; FAILS=$((FAILS + 1)); }

CFG=$SRC/configs/demo_room1_motion_mlp.txt
SCENE=$SRC/demo/room1_motion
OUT=$TMP/out              # basedir: must not exist after any of these runs
# an 8x8 RGB PNG
PNG8='\x89\x50\x4e\x47\x0d\x0a\x1a\x0a\x00\x00\x00\x0d\x49\x48\x44\x52\x00\x00\x00\x08\x00\x00\x00\x08\x08\x02\x00\x00\x00\x4b\x6d\x29\xdc\x00\x00\x00\x11\x49\x44\x41\x54\x78\xda\x63\x68\x70\x50\xc0\x8a\x18\x86\x96\x04\x00\xfa\x03\x38\x01\xb7\x01\x44\xe4\x00\x00\x00\x00\x49\x45\x4e\x44\xae\x42\x60\x82'
TINY="--N_rand 32 --N_samples 4 --N_importance 4 --netdepth 2 --netdepth_fine 2 --netwidth 16 --netwidth_fine 16"

# expect_err NAME REGEX CMD...: status 2, one stderr line matching REGEX, no $OUT.
expect_err() {
    local name=$1 re=$2
    shift 2
    timeout 60 "$@" >"$TMP/stdout" 2>"$TMP/stderr"
    local rc=$?
    local n
    n=$(wc -l <"$TMP/stderr")
    if [ "$rc" -ne 2 ]; then fail "$name: exit status $rc, expected 2 (stderr: $(head -c 300 "$TMP/stderr"))"; fi
    if [ "$n" -ne 1 ]; then fail "$name: $n lines on stderr, expected 1:"; sed 's/^/    /' "$TMP/stderr" | head -20; fi
    if ! grep -Eq -- "$re" "$TMP/stderr"; then fail "$name: stderr does not match /$re/: $(head -c 300 "$TMP/stderr")"; fi
    if [ -e "$OUT" ]; then fail "$name: created $OUT"; find "$OUT" | head -5; rm -rf "$OUT"; fi
    [ "$rc" -eq 2 ] && [ "$n" -eq 1 ] && echo "ok   $name: $(cat "$TMP/stderr")"
}

# --- configuration ---------------------------------------------------------
expect_err "missing config" "$TMP/nonexistent.txt.*(cannot open|[Nn]o such)" \
    "$BIN" train --config "$TMP/nonexistent.txt" --basedir "$OUT"
printf 'expname = x\ndatadir = %s\nfoo = 3\n' "$SCENE" >"$TMP/unknown_key.txt"
expect_err "unknown key" "unknown_key.txt:3:.*foo" \
    "$BIN" train --config "$TMP/unknown_key.txt" --basedir "$OUT"
printf 'expname = x\ndatadir = %s\n\nN_rand = abc\n' "$SCENE" >"$TMP/bad_value.txt"
expect_err "bad value in config" "bad_value.txt:4:.*abc.*N_rand|bad_value.txt:4:.*N_rand.*abc" \
    "$BIN" train --config "$TMP/bad_value.txt" --basedir "$OUT"
expect_err "--N_rand abc" "N_rand.*abc|abc.*N_rand" \
    "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --N_rand abc
expect_err "unknown option" "bogus" \
    "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --bogus 3
expect_err "option without value" "N_iters" \
    "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --N_iters
expect_err "trailing --config" "--config" \
    "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --config
expect_err "--config twice" "--config" \
    "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --config "$CFG"
expect_err "stray argument" "stray" \
    "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" stray
expect_err "unknown subcommand" "frobnicate" "$BIN" frobnicate --config "$CFG"
expect_err "a switch given a value" "--train takes no value \(got '--train=False'\)" \
    "$BIN" render --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --train=False
expect_err "--time_budget inf" "--time_budget: expected minutes > 0, got 'inf'" \
    "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --time_budget inf
expect_err "--lrate nan" "lrate.*expected a finite number" \
    "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --lrate nan
expect_err "--render_radius_scale inf" "render_radius_scale.*expected a finite number" \
    "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --render_radius_scale inf
expect_err "no training views (llffhold 1)" "$SCENE: no training views: llffhold 1 holds out all 34 views" \
    "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --llffhold 1
expect_err "no training views, hash backbone" "no training views: llffhold 1" \
    "$BIN" train --config "$SRC/configs/demo_room1_motion.txt" --datadir "$SCENE" --basedir "$OUT" --llffhold 1

# --- scene -----------------------------------------------------------------
expect_err "missing datadir" "$TMP/no_scene" \
    "$BIN" train --config "$CFG" --datadir "$TMP/no_scene" --basedir "$OUT"
expect_err "info missing datadir" "$TMP/no_scene" "$BIN" info "$TMP/no_scene"
expect_err "info missing factor" "images_4" "$BIN" info "$SCENE" --factor 4
mkdir -p "$TMP/no_poses/images_2"
cp "$SCENE"/images_2/00[0-3].png "$TMP/no_poses/images_2/"
expect_err "no poses_bounds.npy" "$TMP/no_poses/poses_bounds.npy" \
    "$BIN" train --config "$CFG" --datadir "$TMP/no_poses" --basedir "$OUT"
mkdir -p "$TMP/one_less"
cp -r "$SCENE"/images_2 "$SCENE"/poses_bounds.npy "$TMP/one_less/"
rm "$TMP/one_less/images_2/033.png"
expect_err "wrong image count" "one_less.*33.*34|one_less.*34.*33" \
    "$BIN" train --config "$CFG" --datadir "$TMP/one_less" --basedir "$OUT"
mkdir -p "$TMP/truncated"
cp -r "$SCENE"/images_2 "$TMP/truncated/"
head -c 1000 "$SCENE/poses_bounds.npy" >"$TMP/truncated/poses_bounds.npy"
expect_err "truncated poses_bounds.npy" "truncated/poses_bounds.npy" \
    "$BIN" train --config "$CFG" --datadir "$TMP/truncated" --basedir "$OUT"
head -c 40 "$SCENE/poses_bounds.npy" >"$TMP/truncated/poses_bounds.npy"
expect_err "truncated npy header" "truncated/poses_bounds.npy" \
    "$BIN" train --config "$CFG" --datadir "$TMP/truncated" --basedir "$OUT"
echo "not an npy file at all, just text" >"$TMP/truncated/poses_bounds.npy"
expect_err "not an npy file" "truncated/poses_bounds.npy" \
    "$BIN" train --config "$CFG" --datadir "$TMP/truncated" --basedir "$OUT"

# --- values inside the scene -------------------------------------------------
# poses_bounds.npy of the demo: a 128-byte header, then (34, 17) float64
patch8() { printf "$3" | dd of="$1" bs=1 seek=$((128 + 8 * $2)) conv=notrunc 2>/dev/null; }
fresh() { rm -rf "$TMP/$1" && mkdir -p "$TMP/$1" && cp -r "$SCENE"/images_2 "$SCENE"/poses_bounds.npy "$TMP/$1/"; }
fresh nanpose && patch8 "$TMP/nanpose/poses_bounds.npy" 20 '\x00\x00\x00\x00\x00\x00\xf8\x7f'
expect_err "NaN pose" "nanpose/poses_bounds.npy: non-finite value in row 1, column 3" \
    "$BIN" train --config "$CFG" --datadir "$TMP/nanpose" --basedir "$OUT"
fresh focal0 && patch8 "$TMP/focal0/poses_bounds.npy" 14 '\x00\x00\x00\x00\x00\x00\x00\x00'
expect_err "zero focal" "focal0/poses_bounds.npy: focal length of row 0.*positive" \
    "$BIN" train --config "$CFG" --datadir "$TMP/focal0" --basedir "$OUT"
fresh negbound && patch8 "$TMP/negbound/poses_bounds.npy" $((17 * 2 + 15)) '\x00\x00\x00\x00\x00\x00\xf0\xbf'
expect_err "negative near bound" "negbound/poses_bounds.npy: bounds of row 2 must be positive" \
    "$BIN" train --config "$CFG" --datadir "$TMP/negbound" --basedir "$OUT"
fresh garbage && echo "not a png" >"$TMP/garbage/images_2/005.png"
expect_err "corrupt scene image" "garbage/images_2/005.png.*not a PNG or JPEG" \
    "$BIN" train --config "$CFG" --datadir "$TMP/garbage" --basedir "$OUT"
fresh tiny8 && printf "$PNG8" >"$TMP/tiny8/images_2/007.png"
expect_err "image of another size" "tiny8/images_2/007.png: image is 8x8 but" \
    "$BIN" train --config "$CFG" --datadir "$TMP/tiny8" --basedir "$OUT"
expect_err "llffhold 0" "llffhold" "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --llffhold 0
expect_err "factor -1" "factor" "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --factor -1
BL=$SRC/tests/data/blender_tiny
rm -rf "$TMP/bl" && cp -r "$BL" "$TMP/bl" && printf '{"camera_angle_x": 0.7,\n "frames": [}\n' >"$TMP/bl/transforms_train.json"
expect_err "blender: broken JSON" "bl/transforms_train.json: invalid JSON at line 2" \
    "$BIN" train --config "$CFG" --dataset_type blender --datadir "$TMP/bl" --basedir "$OUT"
rm -rf "$TMP/bl" && cp -r "$BL" "$TMP/bl" && echo "not a png" >"$TMP/bl/train/r_3.png"
expect_err "blender: corrupt image" "bl/train/r_3.png: cannot decode image" \
    "$BIN" train --config "$CFG" --dataset_type blender --datadir "$TMP/bl" --basedir "$OUT"
CT=$SRC/tests/data/colmap_tiny
rm -rf "$TMP/sp" && cp -r "$CT/sparse_bin" "$TMP/sp" && head -c 30 "$CT/sparse_bin/images.bin" >"$TMP/sp/images.bin"
OUT=$TMP/colmap_out
expect_err "colmap: truncated images.bin" "sp/images.bin" "$BIN" colmap --convert "$TMP/sp" "$OUT" --images "$CT/images"
OUT=$TMP/out

# --- render / eval ---------------------------------------------------------
expect_err "render without checkpoint" "$OUT/demo_room1_motion.*checkpoint" \
    "$BIN" render --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --test
mkdir -p "$OUT/demo_room1_motion_mlp" && echo "garbage" >"$OUT/demo_room1_motion_mlp/ckpt_000010.bin"
cp "$OUT/demo_room1_motion_mlp/ckpt_000010.bin" "$TMP/ck_before"
timeout 60 "$BIN" render --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --test >"$TMP/stdout" 2>"$TMP/stderr"
rc=$?
[ $rc -eq 2 ] && [ "$(wc -l <"$TMP/stderr")" -eq 1 ] && grep -q "no intact checkpoint (.*ckpt_000010.bin: checksum mismatch" "$TMP/stderr" &&
    cmp -s "$TMP/ck_before" "$OUT/demo_room1_motion_mlp/ckpt_000010.bin" && [ -z "$(ls -d "$OUT/demo_room1_motion_mlp"/renderonly_* 2>/dev/null)" ] &&
    echo "ok   render with only a corrupt checkpoint: $(cat "$TMP/stderr")" ||
    fail "render with only a corrupt checkpoint: status $rc: $(cat "$TMP/stderr")"
rm -rf "$OUT"
expect_err "render --test --path" "--test.*--path|--path.*--test" \
    "$BIN" render --config "$CFG" --datadir "$SCENE" --basedir "$OUT" --test --path
mkdir -p "$TMP/three" "$TMP/two"
cp "$SCENE"/images_2/00[0-2].png "$TMP/three/"
cp "$SCENE"/images_2/00[0-1].png "$TMP/two/"
expect_err "eval missing dir" "$TMP/nonexistent_dir" "$BIN" eval "$TMP/nonexistent_dir" "$TMP/three"
expect_err "eval missing dir (B)" "$TMP/nonexistent_dir" "$BIN" eval "$TMP/three" "$TMP/nonexistent_dir"
expect_err "eval image counts" "three.*3.*two.*2" "$BIN" eval "$TMP/three" "$TMP/two"
mkdir -p "$TMP/empty" "$TMP/small"
expect_err "eval no images" "$TMP/empty.*no png" "$BIN" eval "$TMP/empty" "$TMP/empty"
for v in 000 001 002; do printf "$PNG8" >"$TMP/small/$v.png"; done
expect_err "eval image sizes" "small/000.png.*8x8.*210x140" "$BIN" eval "$TMP/three" "$TMP/small"
echo "not a png" >"$TMP/small/001.png"
cp "$SCENE/images_2/000.png" "$TMP/small/000.png"
expect_err "eval corrupt image" "small/001.png" "$BIN" eval "$TMP/three" "$TMP/small"
expect_err "eval usage" "usage" "$BIN" eval "$TMP/three"
# a FIFO named like an image blocked the open for ever (expect_err's timeout: exit 124)
mkdir -p "$TMP/fifo" && cp "$TMP/three/000.png" "$TMP/three/001.png" "$TMP/fifo/" && mkfifo "$TMP/fifo/002.png" &&
    expect_err "eval FIFO" "fifo/002.png.*not a regular file" "$BIN" eval "$TMP/three" "$TMP/fifo"
# names numbered without zero padding pair a10 with 000: a one-line warning, exit 0
mkdir -p "$TMP/nat" && for v in 2 3 10; do cp "$TMP/three/000.png" "$TMP/nat/a$v.png"; done
"$BIN" eval "$TMP/nat" "$TMP/three" >"$TMP/stdout" 2>"$TMP/stderr"
rc=$?
[ $rc -eq 0 ] && [ "$(wc -l <"$TMP/stderr")" -eq 1 ] && grep -q "nat: a10.png sorts before a2.png.*paired by sorted name" "$TMP/stderr" &&
    echo "ok   eval unpadded numbers: $(cat "$TMP/stderr")" || fail "eval unpadded numbers: status $rc: $(cat "$TMP/stderr")"
"$BIN" eval "$TMP/three" "$TMP/three" >"$TMP/stdout" 2>"$TMP/stderr" && [ ! -s "$TMP/stderr" ] ||
    fail "eval of equal names: a warning or an error: $(cat "$TMP/stderr")"
# both unpadded alike (b2 b3 b10 against a2 a3 a10): the pairs are right, no warning
mkdir -p "$TMP/nat2" && for v in 2 3 10; do cp "$TMP/three/000.png" "$TMP/nat2/b$v.png"; done
"$BIN" eval "$TMP/nat" "$TMP/nat2" >"$TMP/stdout" 2>"$TMP/stderr" && [ ! -s "$TMP/stderr" ] ||
    fail "eval of two folders unpadded alike: a warning or an error: $(cat "$TMP/stderr")"
# and as the config
mkfifo "$TMP/fifo.txt" && expect_err "config FIFO" "fifo.txt.*not a regular file" "$BIN" train --config "$TMP/fifo.txt"

# --- unwritable output -----------------------------------------------------
# basedir below a regular file: mkdir fails for everyone, root included.
touch "$TMP/a_file"
OUT=$TMP/a_file/sub
expect_err "basedir below a file" "$TMP/a_file" \
    "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" $TINY --N_iters 2
# basedir below a read-only directory. Root ignores the mode: then run as
# nobody through setpriv where it exists, else skip.
mkdir -p "$TMP/ro"
chmod 555 "$TMP/ro"
AS=()
if touch "$TMP/ro/probe" 2>/dev/null; then
    rm -f "$TMP/ro/probe"
    if [ "$(id -u)" -eq 0 ] && command -v setpriv >/dev/null &&
        setpriv --reuid=65534 --regid=65534 --clear-groups true 2>/dev/null; then
        AS=(setpriv --reuid=65534 --regid=65534 --clear-groups)
        chmod 755 "$TMP"   # nobody must reach $TMP/ro
    fi
fi
if [ "${#AS[@]}" -eq 0 ] && touch "$TMP/ro/probe" 2>/dev/null; then
    rm -f "$TMP/ro/probe"
    echo "skip read-only basedir: running as $(id -un), chmod 555 does not stop writes (and no setpriv)"
elif [ "${#AS[@]}" -gt 0 ] && ! "${AS[@]}" test -r "$BIN" -a -r "$CFG" -a -x "$SCENE"; then
    echo "skip read-only basedir: as root, and nobody cannot read $BIN or the scene"
else
    OUT=$TMP/ro/out
    [ "${#AS[@]}" -gt 0 ] && echo "     (read-only basedir: running as nobody, since root ignores chmod 555)"
    expect_err "read-only basedir" "$TMP/ro/out.*(Permission denied|Read-only)" \
        "${AS[@]}" "$BIN" train --config "$CFG" --datadir "$SCENE" --basedir "$OUT" $TINY --N_iters 2
fi
chmod 755 "$TMP/ro"

if [ "$FAILS" -ne 0 ]; then
    echo "cli_errors: $FAILS failure(s)"
    exit 1
fi
echo "cli_errors: all passed"
