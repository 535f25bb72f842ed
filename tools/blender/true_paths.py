#!/usr/bin/env python3
"""A scene's true camera paths as the motion model's control poses, for `motion_init`.

Usage: true_paths.py SCENE OUT.npy [--ctrl 8] [--anchor learn|start|middle|mean|free]
  SCENE  a scene folder made by make_blur_scene.py or tools/shake_photos.py (render_meta.json,
         motion/poses_bounds.npy)
  OUT    float32 array (views, ctrl, 6): per view the control poses (rotation w, translation v,
         world frame of the LLFF loader: bd_factor 0.75, recentred) that a run with
         `--kernel_type motion --motion_ctrl CTRL --motion_anchor ANCHOR --motion_init OUT`
         starts from; sharp (held-out) views get zeros.

The true path (render_meta.json) is sampled at 257 exposure times and the control poses are
fitted to it by least squares in the model's own form (the B-spline basis minus its value at
the anchor time; learn starts at the middle). The path must pass through the given pose at the
anchor for an exact fit: use the anchor where the scene put its poses (make_blur_scene.py:
start unless --pose_at middle; shake_photos.py: middle, or mean). Prints the largest fit
error per view in pixels. With `--blur_lrate 1e-12` the run keeps the true paths: the quality
that the motion model reaches when its paths are right (an upper bound for path learning).
Needs python3-numpy."""
import argparse, json, os, sys
try:
    import numpy as np
except ImportError:  # e.g. a pyenv python3 first on PATH; Debian's python3-numpy serves /usr/bin/python3
    sys.exit(f"{sys.argv[0]}: needs numpy (apt-get install python3-numpy, then run it with /usr/bin/python3)")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compare_paths import loader_poses, true_offset, basis, basis_mean  # noqa: E402


def log_rot(R):
    """axis-angle of a rotation matrix (the motion model's w, small angles)"""
    c = (np.trace(R) - 1) / 2
    th = np.arccos(np.clip(c, -1, 1))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2
    return w if th < 1e-9 else w * th / np.sin(th)


def true_offsets(meta, m, R, sc, taus):
    """the true path of one view at exposure times taus: (len(taus), 6) world-frame (w, v)"""
    out = []
    for tau in taus:
        Rl, kt = true_offset(meta, m, tau)
        out.append(np.concatenate([log_rot(R @ Rl @ R.T), sc * (R @ kt)]))
    return np.array(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('scene'); ap.add_argument('out')
    ap.add_argument('--ctrl', type=int, default=8)
    ap.add_argument('--anchor', default='learn', choices=['learn', 'start', 'middle', 'mean', 'free'])
    a = ap.parse_args()
    if not (a.ctrl == 2 or 4 <= a.ctrl <= 16):
        sys.exit('true_paths.py: --ctrl must be 2 or 4..16 (got %d)' % a.ctrl)
    try:
        meta = json.load(open(os.path.join(a.scene, 'render_meta.json')))
        pb = np.load(os.path.join(a.scene, 'motion', 'poses_bounds.npy'))
    except (OSError, ValueError) as e:
        sys.exit('%s: %s' % (a.scene, e))
    if 'motion' not in meta or len(meta['motion']) != len(pb):
        sys.exit('%s: render_meta.json has no motion list of one entry per view' % a.scene)
    P, sc, _ = loader_poses(pb)
    taus = np.linspace(0, 1, 257)
    B = np.array([basis(a.ctrl, t) for t in taus])
    if a.anchor == 'mean':
        B = B - basis_mean(a.ctrl)
    elif a.anchor != 'free':
        B = B - basis(a.ctrl, 0.0 if a.anchor == 'start' else 0.5)
    f = meta.get('focal_px', 350.0)
    C = np.zeros((len(P), a.ctrl, 6), np.float32)
    errs = []
    for i, m in enumerate(meta['motion']):
        if m is None:
            continue
        Y = true_offsets(meta, m, P[i, :, :3], sc, taus)
        c = np.linalg.lstsq(B, Y, rcond=None)[0]
        C[i] = c
        e = f * np.abs(B @ c - Y)[:, :3].max()
        errs.append(e)
        print('view %3d: largest rotation fit error %.2f px' % (i, e))
    np.save(a.out, C)
    print('%s: %d blurry views, ctrl %d, anchor %s, median fit error %.2f px (largest %.2f)'
          % (a.out, len(errs), a.ctrl, a.anchor, float(np.median(errs)), float(np.max(errs))))


if __name__ == '__main__':
    main()
