#!/usr/bin/env bash
# The Python tools' numerical parts without blender: compare_paths.py's kernel_tv (the blur
# kernels' total variation distance). Needs python3-numpy; exit 77 (skipped) without it.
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
cli_finish
