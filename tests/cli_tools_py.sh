#!/usr/bin/env bash
# The Python tools without blender: compare_paths.py's kernel_tv (the blur kernels' total
# variation distance), its one-line errors on bad input, and every numpy tool's one line when
# numpy does not import. Needs python3-numpy; exit 77 (skipped) without it.
# Usage: cli_tools_py.sh BIN SRC
set -u
SRC=$2
. "$SRC/tests/lib/cli_common.sh"
PY3=$(cli_numpy_python) || cli_skip "skip: python3-numpy is not installed"
out=$("$PY3" - "$SRC/tools/blender/compare_paths.py" <<'PY' 2>&1
import importlib.util, sys
import numpy as np
spec = importlib.util.spec_from_file_location("cp", sys.argv[1])
cp = importlib.util.module_from_spec(spec)
spec.loader.exec_module(cp)
t = np.linspace(0, 1, 129)
path = np.stack([12 * t + 3 * np.sin(9 * t), 4 * np.cos(5 * t)], 1)
pt = np.array([[0.3, 0.2]])
checks = [
    ("the same path", cp.kernel_tv(path, path), 0, 1e-12),
    ("the path in reverse time order", cp.kernel_tv(path, path[::-1]), 0, 1e-12),
    # one Gaussian of 1 px against itself moved 1 px: 2 Phi(1/2) - 1 = 0.383 in the continuum
    ("one point moved 1 px", cp.kernel_tv(pt, pt + [1, 0]), 0.383, 0.03),
    ("one point moved 1 px down", cp.kernel_tv(pt, pt + [0, 1]), 0.383, 0.03),
    ("disjoint paths", cp.kernel_tv(path, path + [40, 0]), 1, 1e-6),
    ("a path 1e5 px away", cp.kernel_tv(path, path + [1e5, 0]), 1, 0),
]
bad = [c for c in checks if not abs(c[1] - c[2]) <= c[3]]
for name, got, want, tol in checks:
    print("%s: %.4f (want %g +- %g)" % (name, got, want, tol))
sys.exit(1 if bad else 0)
PY
) && ok "compare_paths.py kernel_tv: $(echo "$out" | tr '\n' ';')" || fail "compare_paths.py kernel_tv: $out"

# bad input: one line naming the file, exit status 1, no traceback
T=$(mktemp -d "${TMPDIR:-/tmp}/cli_tools_py.XXXXXX") || { fail "mktemp"; cli_finish; }
trap 'rm -rf "$T"' EXIT
mkdir -p "$T/scene/motion" "$T/junk/motion" && echo '{"motion": [null, {"streak_px": 1}]}' > "$T/scene/render_meta.json" &&
    cp "$T/scene/render_meta.json" "$T/junk/render_meta.json" && printf 'junk' > "$T/junk/motion/poses_bounds.npy" &&
    "$PY3" -c 'import sys, numpy as np
m = np.hstack([np.eye(3), np.zeros((3, 1)), [[10], [10], [10]]])
np.save(sys.argv[1], np.tile(np.concatenate([m.ravel(), [1, 10]]), (2, 1)))' "$T/scene/motion/poses_bounds.npy" &&
    printf 'not a checkpoint' > "$T/bad.bin" || fail "the test's scene"
one_line_error() { # NAME WANT_SUBSTRING OUTPUT STATUS
    if [ "$4" -eq 1 ] && [ "$(printf '%s\n' "$3" | wc -l)" -eq 1 ] && [ "${3#*"$2"}" != "$3" ] &&
        [ "${3#*Traceback}" = "$3" ]; then ok "$1: $3"; else fail "$1 (status $4): $3"; fi
}
cp_err() { # NAME WANT_SUBSTRING SCENE CKPT
    local out st
    out=$("$PY3" "$SRC/tools/blender/compare_paths.py" "$3" "$4" 2>&1); st=$?
    one_line_error "compare_paths.py, $1" "$2" "$out" $st
}
cp_err "a file that is not a checkpoint" "$T/bad.bin: not a readable checkpoint" "$T/scene" "$T/bad.bin"
cp_err "a missing checkpoint" "$T/none.bin: not a readable checkpoint" "$T/scene" "$T/none.bin"
head -c 300 "$SRC/tests/data/colmap_tiny/images/$(ls "$SRC/tests/data/colmap_tiny/images" | head -n 1)" > "$T/png.bin"
cp_err "an image as the checkpoint" "$T/png.bin: not a readable checkpoint" "$T/scene" "$T/png.bin"
cp_err "a missing scene" "$T/noscene/render_meta.json: " "$T/noscene" "$T/bad.bin"
cp_err "a poses_bounds.npy that is not an array" "$T/junk/motion/poses_bounds.npy: " "$T/junk" "$T/bad.bin"
# shake_photos.py with --poses and --images from two other folders (room1's layout): the
# held-out view is the cropped photo, the others are blurred, the poses get the cropped size
mkdir -p "$T/shk_in/imgs" "$T/shk_in/p" && out=$("$PY3" - "$SRC/tools/shake_photos.py" "$T/shk_in" <<'PY' 2>&1
import importlib.util, sys
import numpy as np
spec = importlib.util.spec_from_file_location("sp", sys.argv[1]); sp = importlib.util.module_from_spec(spec)
spec.loader.exec_module(sp)
y, x = np.mgrid[0:96, 0:128]
for i in range(3):
    img = np.stack([(x * 7 + i * 20) % 256, (y * 5) % 256, ((x + y) * 3) % 256], -1).astype(np.uint8)
    sp.write_png(sys.argv[2] + '/imgs/%02d.png' % i, img)
m = np.hstack([np.eye(3), np.zeros((3, 1)), [[96], [128], [100]]])
np.save(sys.argv[2] + '/p/poses_bounds.npy', np.tile(np.concatenate([m.ravel(), [1, 10]]), (3, 1)))
PY
) || fail "shake_photos.py's test scene: $out"
out=$("$PY3" "$SRC/tools/shake_photos.py" "$T/shk_in/nothing" "$T/shk" --poses "$T/shk_in/p/poses_bounds.npy" \
    --images "$T/shk_in/imgs" --len 4 8 --crop 16 --hold 2 --subframes 8 2>&1) && out=$("$PY3" - "$SRC/tools/shake_photos.py" "$T" <<'PY' 2>&1
import importlib.util, json, sys
import numpy as np
spec = importlib.util.spec_from_file_location("sp", sys.argv[1]); sp = importlib.util.module_from_spec(spec)
spec.loader.exec_module(sp)
T = sys.argv[2]
src = [sp.read_png(T + '/shk_in/imgs/%02d.png' % i)[16:80, 16:112] for i in range(3)]
mot = [sp.read_png(T + '/shk/motion/images_1/%03d.png' % i) for i in range(3)]
pb = np.load(T + '/shk/motion/poses_bounds.npy')
meta = json.load(open(T + '/shk/render_meta.json'))
checks = [("view 0 held out, the cropped photo", np.array_equal(mot[0], src[0])),
          ("view 2 held out", np.array_equal(mot[2], src[2])),
          ("view 1 blurred", mot[1].shape == src[1].shape and not np.array_equal(mot[1], src[1])),
          ("view 1's streak in [4, 8] px", 4 <= meta['motion'][1]['streak_px'] <= 8),
          ("hwf: the cropped size, the focal", np.allclose(pb[:, [4, 9, 14]], [64, 96, 100])),
          ("the meta names the poses file", meta['poses'].endswith('/shk_in/p/poses_bounds.npy'))]
print('; '.join('%s: %s' % c for c in checks))
sys.exit(0 if all(c[1] for c in checks) else 1)
PY
) && ok "shake_photos.py --poses --images: $out" || fail "shake_photos.py --poses --images: $out"
out=$("$PY3" "$SRC/tools/shake_photos.py" "$T/shk_in" "$T/shk2" --poses "$T/shk_in/none.npy" 2>&1); st=$?
one_line_error "shake_photos.py, a missing --poses" "$T/shk_in/none.npy: not found" "$out" $st
SHK_ARGS="--poses $T/shk_in/p/poses_bounds.npy --images $T/shk_in/imgs --len 4 8 --hold 2 --subframes 8"
out=$("$PY3" "$SRC/tools/shake_photos.py" "$T/shk_in" "$T/shk3" $SHK_ARGS --hold 0 2>&1); st=$?
one_line_error "shake_photos.py --hold 0" "--hold 0: must be at least 1" "$out" $st
# an image too small for the crop: one line, and neither OUT nor its partial folder left
out=$("$PY3" "$SRC/tools/shake_photos.py" "$T/shk_in" "$T/shk3" $SHK_ARGS --crop 500 2>&1); st=$?
one_line_error "shake_photos.py --crop 500" "too small for --crop 500" "$out" $st
ls -d "$T"/shk3* >/dev/null 2>&1 && fail "shake_photos.py --crop 500 left $(ls -d "$T"/shk3*)"
out=$("$PY3" "$SRC/tools/shake_photos.py" "$T/shk_in" "$T/shk" $SHK_ARGS --crop 16 2>&1); st=$?
one_line_error "shake_photos.py into a full folder" "$T/shk: folder is not empty (use --force to replace it)" "$out" $st
out=$("$PY3" "$SRC/tools/shake_photos.py" "$T/shk_in" "$T/shk_in" $SHK_ARGS --crop 16 --force 2>&1); st=$?
one_line_error "shake_photos.py --force into its own input" "$T/shk_in: holds the input" "$out" $st
[ -d "$T/shk_in/imgs" ] || fail "shake_photos.py --force into its own input: the input is gone"
out=$("$PY3" "$SRC/tools/perturb_poses.py" "$T/scene/motion" "$T/scene/motion" 2>&1); st=$?
one_line_error "perturb_poses.py OUT = SCENE" "is SCENE itself" "$out" $st
# a python3 without numpy (a numpy that fails to import first on the path): the tools say what they need
mkdir -p "$T/nonumpy/numpy" && echo 'raise ImportError("no numpy here")' > "$T/nonumpy/numpy/__init__.py"
for tool in tools/shake_photos.py tools/perturb_poses.py tools/blender/true_paths.py tools/blender/compare_paths.py \
    tools/blender/compare_lens.py; do
    out=$(PYTHONPATH="$T/nonumpy" "$PY3" "$SRC/$tool" 2>&1); st=$?
    one_line_error "$tool without numpy" "needs numpy" "$out" $st
done
cli_finish
