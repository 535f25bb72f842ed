#!/usr/bin/env python3
"""Learned camera paths (kernel_type motion) against a make_blur_scene.py scene's true ones.

Usage: compare_paths.py SCENE CKPT [--anchor learn|start|middle|free|mean] [--gauge anchor|centroid] [--focal F]
  SCENE  a scene folder made by make_blur_scene.py or tools/shake_photos.py (render_meta.json,
         motion/poses_bounds.npy)
  CKPT   a checkpoint (ckpt_N.bin) of a motion run on SCENE/motion (LLFF loader defaults:
         bd_factor 0.75, recentred, not spherified)

For each blurry view, the true path (render_meta.json: keys, or the linear end offset) and the
learned one are sampled at 9 exposure times, and the scene points they see through the image
centre at twice the median near bound are compared in pixels (a path is a set of poses: the
better of both time orders counts). Prints per view and the medians: point error, path lengths,
anchor time, and the kernels' total variation distance (each path's image points at 129 times
splatted with a 1 px Gaussian: where the camera was, whatever the time order, which is all the
blur sees; 0: the same kernel, 1: disjoint). Needs python3-numpy."""
import argparse, json, struct, sys
try:
    import numpy as np
except ImportError:  # e.g. a pyenv python3 first on PATH; Debian's python3-numpy serves /usr/bin/python3
    sys.exit(f"{sys.argv[0]}: needs numpy (apt-get install python3-numpy, then run it with /usr/bin/python3)")


def load_ckpt(path):
    b = open(path, 'rb').read()
    pos = 8
    _ver, es = struct.unpack_from('<II', b, pos); pos += 8
    _step, _seed, _ep, _bp, total = struct.unpack_from('<qQQQQ', b, pos); pos += 40
    nt, = struct.unpack_from('<I', b, pos); pos += 4
    tensors = {}
    for _ in range(nt):
        L, = struct.unpack_from('<H', b, pos); pos += 2
        name = b[pos:pos + L].decode(); pos += L
        nd, = struct.unpack_from('<I', b, pos); pos += 4
        sh = struct.unpack_from('<4I', b, pos); pos += 16
        off, cnt = struct.unpack_from('<QQ', b, pos); pos += 16
        tensors[name] = (sh[:nd], off, cnt)
    data = np.frombuffer(b[pos:pos + total * es], dtype='<f4' if es == 4 else '<f8')
    return {k: data[o:o + c].reshape(s) for k, (s, o, c) in tensors.items()}


def loader_poses(pb):
    """camera-to-world as the LLFF loader gives them (x right, y up, z back), scaled and recentred"""
    poses, bds = pb[:, :15].reshape(-1, 3, 5), pb[:, 15:]
    p = np.concatenate([poses[:, :, 1:2], -poses[:, :, 0:1], poses[:, :, 2:4]], 2)
    sc = 1.0 / (bds.min() * 0.75)
    p[:, :, 3] *= sc
    n = lambda x: x / np.linalg.norm(x)
    z = n(p[:, :, 2].sum(0)); x = n(np.cross(p[:, :, 1].sum(0), z)); y = n(np.cross(z, x))
    c2w = np.vstack([np.stack([x, y, z, p[:, :, 3].mean(0)], 1), [0, 0, 0, 1]])
    P4 = np.linalg.inv(c2w) @ np.concatenate([p, np.tile([0, 0, 0, 1.], (len(p), 1, 1))], 1)
    return P4[:, :3, :], sc, bds * sc


def rot_local(r):  # Blender's Rz Ry Rx
    cx, sx, cy, sy, cz, sz = np.cos(r[0]), np.sin(r[0]), np.cos(r[1]), np.sin(r[1]), np.cos(r[2]), np.sin(r[2])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def true_offset(meta, m, tau):
    """view m's true pose offset at exposure time tau, from render_meta.json (shake_photos.py's
    rotations at sub-frame times, make_blur_scene.py's keys, or a linear end offset): the
    camera-local rotation and the camera-frame translation (scene units, before the loader's scale)"""
    if 'subframes' in meta:  # tools/shake_photos.py: rotations (image axes: x right, y down, z forward)
        rr, M = np.array(m['rot_rad']), np.diag([1.0, -1.0, -1.0])  # image axes <-> camera axes
        ts = (np.arange(len(rr)) + 0.5) / len(rr)
        k = np.array([np.interp(tau, ts, rr[:, j]) for j in range(3)])
        return M @ rot_local(k) @ M, np.zeros(3)
    if 'keys' in m:
        keys = np.array(m['keys'])
        k = np.array([np.interp(tau, keys[:, 0], keys[:, j]) for j in range(1, 7)])
    else:
        k = tau * np.array(m['rot_rad'] + m['trans_cam'])
    return rot_local(k[:3]), k[3:]


def qrot(w, u):  # the motion model's rotation: quaternion (1, w / 2)
    a = 0.5 * w; aa = a @ a
    return ((1 - aa) * u + 2 * (a @ u) * a + 2 * np.cross(a, u)) / (1 + aa)


def basis(ctrl, t):
    """the motion model's weights (blur_motion.c): linear, or a uniform cubic B-spline of ctrl - 3 segments"""
    if ctrl >= 4:
        u = t * (ctrl - 3); i = min(int(u), ctrl - 4); t = u - i; s = 1 - t
        w = np.zeros(ctrl)
        w[i:i + 4] = [s ** 3 / 6, (3 * t ** 3 - 6 * t * t + 4) / 6, (-3 * t ** 3 + 3 * t * t + 3 * t + 1) / 6, t ** 3 / 6]
        return w
    return np.array([1 - t, t])


def basis_mean(ctrl):
    """the basis averaged over the exposure (motion_anchor mean; blur_motion.c motion_basis_mean)"""
    if ctrl < 4:
        return np.array([0.5, 0.5])
    w, n = np.zeros(ctrl), ctrl - 3
    for i in range(n):
        w[i:i + 4] += np.array([1, 11, 11, 1]) / 24.0 / n
    return w


def kernel_tv(a, b):
    """total variation distance (0: the same, 1: disjoint) between two blur kernels, each a
    path's image points (px) splatted with a Gaussian of 1 px on a 1 px grid: on fern_shake the
    true kernel moved 1 px sideways is 0.27 from itself (0.24 vertically), one point 0.38"""
    lo = np.floor(np.minimum(a.min(0), b.min(0))) - 5
    n = int(np.ceil((np.maximum(a.max(0), b.max(0)) - lo).max())) + 6
    if n > 2000:  # far apart (a diverged path): no overlap worth a grid
        return 1.0
    g = np.arange(n)

    def splat(p):  # separable: rows (y) x columns (x)
        ey = np.exp(-0.5 * (g[None, :] - (p[:, 1] - lo[1])[:, None]) ** 2)
        ex = np.exp(-0.5 * (g[None, :] - (p[:, 0] - lo[0])[:, None]) ** 2)
        k = ey.T @ ex
        return k / k.sum()
    return 0.5 * np.abs(splat(a) - splat(b)).sum()


def run_config(ckpt):
    """the key = value lines of the run's config.txt beside the checkpoint ({} without one)"""
    import os
    cfg = {}
    try:
        for line in open(os.path.join(os.path.dirname(os.path.abspath(ckpt)), 'config.txt')):
            k, eq, val = line.partition('=')
            if eq:
                cfg[k.strip()] = val.strip()
    except OSError:
        pass
    return cfg


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('scene'); ap.add_argument('ckpt')
    ap.add_argument('--anchor', default=None, help='the run\'s motion_anchor: learn, start, middle, free or mean (default: learn if the checkpoint has one, else free)')
    ap.add_argument('--focal', type=float, default=None)
    ap.add_argument('--gauge', default=None, help='the run\'s motion_gauge: anchor or centroid (default: its config.txt beside CKPT, else anchor)')
    a = ap.parse_args()
    mp, pp = a.scene + '/render_meta.json', a.scene + '/motion/poses_bounds.npy'
    try:
        meta = json.load(open(mp))
    except (OSError, ValueError) as e:
        sys.exit('%s: %s' % (mp, e))
    if not (isinstance(meta, dict) and isinstance(meta.get('motion'), list)):
        sys.exit('%s: no motion list (not a make_blur_scene.py or shake_photos.py scene)' % mp)
    if not any(m is not None for m in meta['motion']):
        sys.exit('%s: no blurry view' % mp)
    try:
        pb = np.load(pp, allow_pickle=False)
        if not (isinstance(pb, np.ndarray) and pb.ndim == 2 and pb.shape[1] == 17 and len(pb) >= len(meta['motion'])):
            raise ValueError('not an array of one 17-value row per view of render_meta.json')
        P, sc, bds = loader_poses(pb.astype(float))
    except (OSError, ValueError, np.linalg.LinAlgError) as e:
        sys.exit('%s: %s' % (pp, e))
    try:
        t = load_ckpt(a.ckpt)
    except (OSError, ValueError, struct.error) as e:
        sys.exit('%s: not a readable checkpoint (%s)' % (a.ckpt, e))
    if 'blur.motion.ctrl' not in t:
        sys.exit('%s: no blur.motion.ctrl (not a kernel_type motion run)' % a.ckpt)
    v = t['blur.motion.ctrl'].astype(float)
    if v.ndim != 3 or v.shape[2] != 6 or len(v) < len(meta['motion']):
        sys.exit('%s: blur.motion.ctrl of shape %s does not fit %s (%d views)' % (a.ckpt, v.shape, mp, len(meta['motion'])))
    ctrl = v.shape[1]
    mode = a.anchor or ('learn' if 'blur.motion.anchor' in t else 'free')
    anc = 1 / (1 + np.exp(-t['blur.motion.anchor'].astype(float))) if mode == 'learn' else None
    cfg = run_config(a.ckpt)
    gauge = a.gauge or cfg.get('motion_gauge', 'anchor')
    corr = t['blur.motion.pose'].astype(float) if 'blur.motion.pose' in t else np.zeros((len(v), 6))

    def anchor_weights(i):
        s = {'learn': anc[i] if anc is not None else 0.5, 'start': 0.0, 'middle': 0.5}.get(mode)
        return s, (basis(ctrl, s) if s is not None else basis_mean(ctrl) if mode == 'mean' else 0)

    shift = np.zeros(6)  # motion_gauge centroid: the mean over the training views of the time averages
    if gauge == 'centroid':
        hold = int(cfg.get('llffhold', 8))
        train = [i for i in range(len(v)) if not (hold > 0 and i % hold == 0)]
        shift = np.mean([(basis_mean(ctrl) - anchor_weights(i)[1]) @ v[i] + corr[i] for i in train], 0)
    f = a.focal or meta.get('focal_px', 350.0)
    D = 2 * np.median(bds[:, 0])
    rows = []
    for i, m in enumerate(meta['motion']):
        if m is None:
            continue
        R, c = P[i, :, :3], P[i, :, 3]
        u = R @ np.array([0, 0, -1.0])
        s, wa = anchor_weights(i)

        def points(taus):  # the scene points both paths see through the image centre at these times
            pt, pl = [], []
            for tau in taus:
                Rl, kt = true_offset(meta, m, tau)
                pt.append(c + sc * (R @ kt) + D * ((R @ Rl @ R.T) @ u))
                dl = (basis(ctrl, tau) - wa) @ v[i] + corr[i] - shift
                pl.append(c + dl[3:] + D * qrot(dl[:3], u))
            return np.array(pt), np.array(pl)

        pt, pl = points(np.linspace(0, 1, 33 if 'subframes' in meta else 9))  # shaky photo paths turn often
        err = min(np.linalg.norm(pt - pl, axis=1).mean(), np.linalg.norm(pt - pl[::-1], axis=1).mean())
        L = lambda q: np.linalg.norm(np.diff(q, axis=0), axis=1).sum()
        # the blur sees where the camera was, not when: the kernels' distance, whatever the time order
        kt, kl = points((np.arange(129) + 0.5) / 129)
        img = lambda q: (f / D) * np.stack([(q - c) @ R[:, 0], (q - c) @ R[:, 1]], 1)
        rows.append((i, f * err / D, f * L(pt) / D, f * L(pl) / D, s if s is not None else float('nan'),
                     kernel_tv(img(kt), img(kl))))
    print('view  point error px  true length px  learned length px  anchor time  kernel TV')
    for r in rows:
        print('%4d  %14.1f  %14.1f  %17.1f  %11.2f  %9.2f' % r)
    r = np.array(rows)
    print('median %13.1f  %14.1f  %17.1f  %11.2f  %9.2f   (%d blurry views, depth %.2f, anchor %s, gauge %s)'
          % (*np.median(r[:, 1:], 0), len(rows), D, mode, gauge))


if __name__ == '__main__':
    main()
