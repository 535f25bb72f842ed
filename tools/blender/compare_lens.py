#!/usr/bin/env python3
"""Learned lenses (kernel_type defocus) against a make_blur_scene.py scene's true ones.

Usage: compare_lens.py SCENE CKPT
  SCENE  a scene folder made by make_blur_scene.py (render_meta.json, defocus/poses_bounds.npy)
  CKPT   a checkpoint (ckpt_N.bin) of a defocus run on SCENE/defocus (either defocus_param)

Prints per blurry view the learned aperture radius and focus distance in scene units (the
loader's scale undone) beside the truth (Cycles: focal / f-stop / 2, 36 mm sensor), and how
many views' focus lies within 5% and 15% of the truth. Needs python3-numpy."""
import json, os, sys
try:
    import numpy as np
except ImportError:  # e.g. a pyenv python3 first on PATH; Debian's python3-numpy serves /usr/bin/python3
    sys.exit(f"{sys.argv[0]}: needs numpy (apt-get install python3-numpy, then run it with /usr/bin/python3)")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compare_paths import load_ckpt, loader_poses  # noqa: E402


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__.split('\n\n')[1])
    scene, ck = sys.argv[1], sys.argv[2]
    meta = json.load(open(scene + '/render_meta.json'))
    _, sc, _ = loader_poses(np.load(scene + '/defocus/poses_bounds.npy'))
    t = load_ckpt(ck)
    if 'blur.defocus.coc' in t:  # (a, b) = (rho, rho kappa)
        L = t['blur.defocus.coc'].astype(float).copy()
        L[:, 1] = L[:, 1] / L[:, 0]
    elif 'blur.defocus.lens' in t:  # (rho, kappa)
        L = t['blur.defocus.lens'].astype(float)
    else:
        sys.exit('%s: no blur.defocus tensor (not a kernel_type defocus run)' % ck)
    f_mm = meta.get('focal_px', 350.0) / meta['W'] * 36
    print('view  aperture learned  true  focus distance learned  true')
    n = w5 = w15 = 0
    for i, d in enumerate(meta['defocus']):
        if d is None:
            continue
        fd = 1 / L[i, 1] / sc if L[i, 1] != 0 else np.inf
        err = abs(fd - d['focus_distance']) / d['focus_distance']
        n, w5, w15 = n + 1, w5 + (err < 0.05), w15 + (err < 0.15)
        print('%4d  %16.3f %5.3f  %22.2f %5.2f' % (i, abs(L[i, 0]) / sc, f_mm / d['fstop'] / 2000, fd, d['focus_distance']))
    print('focus within 5%%: %d of %d views, within 15%%: %d' % (w5, n, w15))


if __name__ == '__main__':
    main()
