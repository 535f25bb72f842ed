#!/usr/bin/env python3
"""Camera shake on real photos: makes a motion-blur scene with sharp ground truth from
an LLFF scene of sharp photos (e.g. ../shared/data/fern).

A camera that only turns about its centre during the exposure sees the same scene
through a homography K R K^-1 at every instant, whatever the depths. So the blurry
photo is exactly the mean, in linear light, of the sharp photo warped by the rotations
along the path; no 3-D model is needed. Each training view gets a shaky rotation path
(per axis, three sinusoids of 0.6..2.6 cycles per exposure, as make_blur_scene.py's
shaky paths), scaled so that its image streak is LEN px long (drawn in --len); the
given pose is the path's middle in time, or with --pose_at mean its time average (where
COLMAP puts a blurry photo: each blurred point's centroid). Every HOLD-th view
stays sharp (held out for testing). A border of --crop px is cut from every image,
so no warped pixel comes from outside the photo; the principal point stays at the
centre.

Writes (the layout of make_blur_scene.py's scenes, which deblur-nerf reads):
  OUT/motion/poses_bounds.npy   the scene's poses and bounds, hwf = the cropped size and
                                the focal length in its pixels
  OUT/motion/images_1/NNN.png   blurry training views, sharp held-out views
  OUT/motion/hold=HOLD          empty marker
  OUT/sharp_all/images_1/       every view sharp (ground truth for the blurry ones)
  OUT/render_meta.json          per view: the path's rotations (rad, camera x/y/z) at the
                                sub-frame times, its streak length in px (null: sharp)
Usage: shake_photos.py SCENE OUT [--factor 8] [--len 12 30] [--crop 32] [--hold 8]
                       [--subframes 64] [--seed 7] [--pose_at middle|mean]
                       [--poses FILE] [--images DIR] [--force]
OUT is written beside itself and moved into place when complete; an OUT that is a folder
with files in it is replaced only with --force. SCENE holds poses_bounds.npy and images_F (F = --factor; images for 1); --poses and --images
take them from elsewhere (room1: the motion poses, the sharp_all renders).
Needs python3-numpy only (PNG read and written here)."""
import argparse, json, math, os, shutil, struct, sys, zlib
try:
    import numpy as np
except ImportError:  # e.g. a pyenv python3 first on PATH; Debian's python3-numpy serves /usr/bin/python3
    sys.exit(f"{sys.argv[0]}: needs numpy (apt-get install python3-numpy, then run it with /usr/bin/python3)")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from poses_bounds import load_poses_bounds  # noqa: E402


def read_png(path):
    """8-bit grey/RGB/RGBA non-interlaced PNG -> H x W x 3 uint8."""
    with open(path, 'rb') as f:
        b = f.read()
    if b[:8] != b'\x89PNG\r\n\x1a\n':
        sys.exit('%s: not a PNG file' % path)
    i, idat, hdr = 8, [], None
    while i + 8 <= len(b):
        n, tag = struct.unpack('>I', b[i:i + 4])[0], b[i + 4:i + 8]
        if tag == b'IHDR':
            hdr = struct.unpack('>IIBBBBB', b[i + 8:i + 21])
        elif tag == b'IDAT':
            idat.append(b[i + 8:i + 8 + n])
        elif tag == b'IEND':
            break
        i += 12 + n
    if hdr is None:
        sys.exit('%s: no IHDR' % path)
    w, h, depth, ctype, _, _, lace = hdr
    ch = {0: 1, 2: 3, 6: 4}.get(ctype)
    if depth != 8 or ch is None or lace:
        sys.exit('%s: only 8-bit grey, RGB or RGBA non-interlaced PNG is read' % path)
    raw = zlib.decompress(b''.join(idat))
    stride = w * ch
    out = bytearray(h * stride)
    prev = bytearray(stride)
    for y in range(h):
        ft, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        if ft == 1:
            for x in range(ch, stride):
                line[x] = (line[x] + line[x - ch]) & 255
        elif ft == 2:
            line = bytearray((a + c) & 255 for a, c in zip(line, prev))
        elif ft == 3:
            for x in range(stride):
                left = line[x - ch] if x >= ch else 0
                line[x] = (line[x] + ((left + prev[x]) >> 1)) & 255
        elif ft == 4:
            for x in range(stride):
                a = line[x - ch] if x >= ch else 0
                c = prev[x - ch] if x >= ch else 0
                bb = prev[x]
                p = a + bb - c
                pa, pb, pc = abs(p - a), abs(p - bb), abs(p - c)
                pr = a if pa <= pb and pa <= pc else (bb if pb <= pc else c)
                line[x] = (line[x] + pr) & 255
        out[y * stride:(y + 1) * stride] = line
        prev = line
    im = np.frombuffer(bytes(out), np.uint8).reshape(h, w, ch)
    if ch == 1:
        im = np.repeat(im, 3, axis=2)
    return im[:, :, :3]


def write_png(path, rgb):
    h, w, _ = rgb.shape
    raw = b''.join(b'\x00' + rgb[y].tobytes() for y in range(h))

    def chunk(tag, data):
        return struct.pack('>I', len(data)) + tag + data + struct.pack('>I', zlib.crc32(tag + data) & 0xFFFFFFFF)
    tmp = path + '.tmp'
    with open(tmp, 'wb') as f:
        f.write(b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', w, h, 8, 2, 0, 0, 0)) +
                chunk(b'IDAT', zlib.compress(raw, 6)) + chunk(b'IEND', b''))
    os.replace(tmp, path)


def to_linear(u8):
    c = u8.astype(np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def to_srgb8(lin):
    c = np.clip(lin, 0, 1)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)
    return np.clip(np.round(s * 255), 0, 255).astype(np.uint8)


def rot(r):
    """Rz Ry Rx, camera axes (x right, y down, z forward: image coordinates)."""
    cx, sx, cy, sy, cz, sz = math.cos(r[0]), math.sin(r[0]), math.cos(r[1]), math.sin(r[1]), math.cos(r[2]), math.sin(r[2])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def warp_coords(R, K, Kinv, xs, ys):
    """Where pixel (xs, ys) of the turned camera looks in the sharp photo: K R K^-1 x."""
    p = np.stack([xs, ys, np.ones_like(xs)], 0).reshape(3, -1)
    q = K @ R @ Kinv @ p
    return (q[0] / q[2]).reshape(xs.shape), (q[1] / q[2]).reshape(xs.shape)


def bilinear(img, u, v):
    H, W, _ = img.shape
    u = np.clip(u, 0, W - 1.000001)
    v = np.clip(v, 0, H - 1.000001)
    x0, y0 = np.floor(u).astype(int), np.floor(v).astype(int)
    fx, fy = (u - x0)[..., None], (v - y0)[..., None]
    return ((img[y0, x0] * (1 - fx) + img[y0, x0 + 1] * fx) * (1 - fy) +
            (img[y0 + 1, x0] * (1 - fx) + img[y0 + 1, x0 + 1] * fx) * fy)


def shaky_path(rng, roll_share):
    """Per axis three sinusoids (0.6..2.6 cycles, random phase and weight), unit scale;
    the roll axis gets roll_share of the others' amplitude."""
    waves = []
    for ax in range(3):
        w = rng.uniform(0.2, 1.0, 3)
        amp = 0.5 * w / w.sum() * (roll_share if ax == 2 else 1.0)
        waves.append(list(zip(amp, rng.uniform(0.6, 2.6, 3), rng.uniform(0, 2 * math.pi, 3))))
    return lambda s: np.array([sum(a * math.sin(2 * math.pi * fr * s + ph) for a, fr, ph in wv) for wv in waves])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('scene'); ap.add_argument('out')
    ap.add_argument('--factor', type=int, default=8)
    ap.add_argument('--len', type=float, nargs=2, default=[12.0, 30.0], metavar=('MIN', 'MAX'),
                    help='streak length at the image centre, px, drawn uniformly per view')
    ap.add_argument('--crop', type=int, default=32)
    ap.add_argument('--hold', type=int, default=8)
    ap.add_argument('--subframes', type=int, default=64)
    ap.add_argument('--roll', type=float, default=0.3, help='roll amplitude relative to pan/tilt')
    ap.add_argument('--seed', type=int, default=7)
    ap.add_argument('--pose_at', choices=['middle', 'mean'], default='middle',
                    help="where the given pose lies on each path: its middle in time, or its time average")
    ap.add_argument('--poses', help='poses_bounds.npy to use instead of SCENE/poses_bounds.npy')
    ap.add_argument('--images', help='folder of sharp PNGs to use instead of SCENE/images_F')
    ap.add_argument('--force', action='store_true', help='replace OUT if it is a folder that is not empty')
    a = ap.parse_args()
    for bad, what in ((a.hold < 1, '--hold %d: must be at least 1' % a.hold),
                      (a.subframes < 1, '--subframes %d: must be at least 1' % a.subframes),
                      (a.crop < 0, '--crop %d: must be at least 0' % a.crop),
                      (a.factor < 0, '--factor %d: must be at least 0' % a.factor),
                      (not 0 <= a.len[0] <= a.len[1], '--len %g %g: must be 0 <= MIN <= MAX' % tuple(a.len))):
        if bad:
            sys.exit(what)
    src = a.poses or os.path.join(a.scene, 'poses_bounds.npy')
    imgdir = a.images or os.path.join(a.scene, 'images_%d' % a.factor if a.factor > 1 else 'images')
    if not os.path.isfile(src):
        sys.exit('%s: not found' % src)
    if not os.path.isdir(imgdir):
        sys.exit('%s: not found' % imgdir)
    names = sorted(f for f in os.listdir(imgdir) if f.lower().endswith('.png'))
    pb = load_poses_bounds(src)
    if len(names) != pb.shape[0]:
        sys.exit('%s: %d images for %d poses' % (imgdir, len(names), pb.shape[0]))
    out = os.path.abspath(a.out)
    if os.path.exists(out) and not os.path.isdir(out):
        sys.exit('%s: exists and is not a folder' % out)
    if os.path.isdir(out) and os.listdir(out) and not a.force:
        sys.exit('%s: folder is not empty (use --force to replace it)' % out)
    if not os.path.isdir(os.path.dirname(out)):
        sys.exit('%s: parent folder does not exist' % os.path.dirname(out))
    real_out = os.path.realpath(out)
    for what in (a.scene, src, imgdir):  # --force replaces OUT: never the inputs with it
        if os.path.commonpath([os.path.realpath(what), real_out]) == real_out:
            sys.exit('%s: holds the input %s (it would be replaced)' % (out, what))
    # written beside OUT and moved into place at the end: OUT is never half-written
    tmp = out + '.partial-%d' % os.getpid()
    try:
        write_scene(a, src, imgdir, names, pb, tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if os.path.lexists(out):
        old = out + '.old-%d' % os.getpid()
        os.rename(out, old)
    try:
        os.rename(tmp, out)
    except OSError:
        if old:
            os.rename(old, out)  # the previous OUT back
        raise
    if old and os.path.islink(old):
        os.unlink(old)  # a link to a folder: the link goes, not what it points to
    elif old:
        shutil.rmtree(old)


def write_scene(a, src, imgdir, names, pb, out):
    rng = np.random.default_rng(a.seed)
    mot, sharp = os.path.join(out, 'motion', 'images_1'), os.path.join(out, 'sharp_all', 'images_1')
    os.makedirs(mot); os.makedirs(sharp)
    meta = {'source': os.path.abspath(a.scene), 'poses': os.path.abspath(src), 'images': os.path.abspath(imgdir),
            'factor': a.factor, 'crop': a.crop, 'hold': a.hold,
            'subframes': a.subframes, 'seed': a.seed, 'len_px': a.len, 'roll': a.roll,
            'rotation': 'Rz Ry Rx about camera x right, y down, z forward; pixel = K R K^-1 x',
            'pose_at': a.pose_at, 'motion': []}
    for i, name in enumerate(names):
        img = read_png(os.path.join(imgdir, name))
        H, W, _ = img.shape
        if 2 * a.crop >= min(H, W):
            sys.exit('%s: %dx%d, too small for --crop %d' % (os.path.join(imgdir, name), W, H, a.crop))
        f = pb[i, 14] * W / pb[i, 9]  # focal in this folder's pixels (hwf is the full size)
        K = np.array([[f, 0, (W - 1) / 2.0], [0, f, (H - 1) / 2.0], [0, 0, 1]])
        Kinv = np.linalg.inv(K)
        c = a.crop
        ys, xs = np.mgrid[c:H - c, c:W - c].astype(np.float64)
        lin = to_linear(img)
        out_name = '%03d.png' % i
        write_png(os.path.join(sharp, out_name), img[c:H - c, c:W - c])
        if i % a.hold == 0:
            write_png(os.path.join(mot, out_name), img[c:H - c, c:W - c])
            meta['motion'].append(None)
            continue
        path = shaky_path(rng, a.roll)
        ts = (np.arange(a.subframes) + 0.5) / a.subframes
        raw = np.array([path(t) for t in ts])
        # the given pose: the path's middle, or its time average (each blurred point's centroid)
        raw -= raw.mean(0) if a.pose_at == 'mean' else path(0.5)
        # streak length at the centre (pan/tilt move it f * angle): scale to the drawn length
        ctr = raw[:, :2] * f
        length = np.sum(np.linalg.norm(np.diff(ctr, axis=0), axis=1))
        target = rng.uniform(a.len[0], a.len[1])
        rots = raw * (target / max(length, 1e-9))
        acc = np.zeros((H - 2 * c, W - 2 * c, 3))
        worst = 0.0
        for r in rots:
            u, v = warp_coords(rot(r), K, Kinv, xs, ys)
            worst = max(worst, np.max(np.abs(u - xs)), np.max(np.abs(v - ys)))
            acc += bilinear(lin, u, v)
        if worst > c:
            sys.exit('view %d: the path moves pixels %.1f px, more than --crop %d' % (i, worst, c))
        write_png(os.path.join(mot, out_name), to_srgb8(acc / a.subframes))
        meta['motion'].append({'streak_px': float(target), 'max_shift_px': float(worst),
                               'rot_rad': rots.tolist()})
        print('view %2d: streak %.1f px, largest shift %.1f px' % (i, target, worst))
    Hc, Wc = H - 2 * c, W - 2 * c
    meta['focal_px'] = float(pb[-1, 14] * W / pb[-1, 9])
    pb2 = pb.copy()
    for i in range(pb2.shape[0]):
        f = pb[i, 14] * W / pb[i, 9]
        pb2[i, 4], pb2[i, 9], pb2[i, 14] = Hc, Wc, f
    np.save(os.path.join(out, 'motion', 'poses_bounds.npy'), pb2)
    open(os.path.join(out, 'motion', 'hold=%d' % a.hold), 'w').close()
    with open(os.path.join(out, 'render_meta.json'), 'w') as fo:
        json.dump(meta, fo, indent=1)
    print('%s: %d views, %dx%d, every %d-th sharp' % (a.out, len(names), Wc, Hc, a.hold))


if __name__ == '__main__':
    main()
