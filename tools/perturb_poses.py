#!/usr/bin/env python3
"""Perturbs the training views' poses of an LLFF scene (poses_bounds.npy), as
poses from blurry photos are off: each training view's camera turns by a Gaussian
rotation (ROT rad per axis, about its centre) and moves by a Gaussian translation
(TRANS per axis, scene units); the held-out views (every HOLD-th) keep theirs.
Writes OUT/poses_bounds.npy and links OUT's images_* and hold file to the scene's.
Usage: perturb_poses.py SCENE OUT [--rot 0.002] [--trans 0.01] [--hold 8] [--seed 12345]
Needs python3-numpy."""
import argparse, os, sys
try:
    import numpy as np
except ImportError:  # e.g. a pyenv python3 first on PATH; Debian's python3-numpy serves /usr/bin/python3
    sys.exit(f"{sys.argv[0]}: needs numpy (apt-get install python3-numpy, then run it with /usr/bin/python3)")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from poses_bounds import load_poses_bounds  # noqa: E402


def rodrigues(w):
    th = np.linalg.norm(w)
    if th == 0:
        return np.eye(3)
    k = w / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('scene'); ap.add_argument('out')
    ap.add_argument('--rot', type=float, default=0.002); ap.add_argument('--trans', type=float, default=0.01)
    ap.add_argument('--hold', type=int, default=8); ap.add_argument('--seed', type=int, default=12345)
    a = ap.parse_args()
    if a.hold < 1:
        sys.exit('--hold %d: must be at least 1' % a.hold)
    src = os.path.join(a.scene, 'poses_bounds.npy')
    if not os.path.isfile(src):
        sys.exit('%s: not found' % src)
    if os.path.isdir(a.out) and os.path.samefile(a.out, a.scene):
        sys.exit('%s: is SCENE itself (its poses_bounds.npy would be overwritten)' % a.out)
    pb = load_poses_bounds(src)
    rng = np.random.default_rng(a.seed)
    for i in range(pb.shape[0]):
        if i % a.hold == 0:
            continue  # held out: exact
        P = pb[i, :15].reshape(3, 5).copy()
        w, t = rng.normal(0, a.rot, 3), rng.normal(0, a.trans, 3)
        P[:, :3] = rodrigues(w) @ P[:, :3]
        P[:, 3] += t
        pb[i, :15] = P.reshape(-1)
    os.makedirs(a.out, exist_ok=True)
    dst = os.path.join(a.out, 'poses_bounds.npy')
    np.save(dst + '.tmp.npy', pb)  # renamed into place: never half-written
    os.replace(dst + '.tmp.npy', dst)
    for name in os.listdir(a.scene):
        if name.startswith('images') or name.startswith('hold'):
            dst = os.path.join(a.out, name)
            if not os.path.lexists(dst):
                os.symlink(os.path.abspath(os.path.join(a.scene, name)), dst)
    print('%s: %d training views perturbed (rotation %g rad, translation %g per axis)' %
          (a.out, sum(1 for i in range(pb.shape[0]) if i % a.hold), a.rot, a.trans))


if __name__ == '__main__':
    main()
