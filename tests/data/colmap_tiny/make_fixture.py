#!/usr/bin/env python3
"""Writes the tiny COLMAP model of this folder twice, as COLMAP 3.x writes it:
sparse_txt/{cameras,images,points3D}.txt and sparse_bin/*.bin, plus three 8x6
PNGs in images/. Pure Python (no numpy). Numbers are written with repr(), so
the text and the binary model hold the same doubles.

Three images (ids 2, 1, 5; file order not name order), simple poses so that
test64_colmap.c can check the conversion by hand:
  a.png (id 2): identity, t = 0            -> depth = Z
  b.png (id 1): 90 deg about y, t = (1,2,3) -> depth = 3 - X, centre (3,-2,-1)
  c.png (id 5): 180 deg about x, t = (0,0,5) -> depth = 5 - Z, centre (0,0,5)
Point 10 is observed twice by a.png (LLFF counts it once).
"""
import math
import os
import struct
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))

# id, model name, model id, width, height, params
CAMERAS = [
    (1, "SIMPLE_RADIAL", 2, 8, 6, [10.0, 4.0, 3.0, 0.01]),
    (2, "PINHOLE", 1, 8, 6, [10.0, 10.5, 4.0, 3.0]),
    (3, "OPENCV", 4, 8, 6, [11.0, 11.0, 4.0, 3.0, -0.1, 0.02, 0.0, 0.001]),
]
s = math.sqrt(0.5)
# id, qvec (w x y z), tvec, camera id, name
IMAGES = [
    (2, [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 1, "a.png"),
    (1, [s, 0.0, s, 0.0], [1.0, 2.0, 3.0], 1, "b.png"),
    (5, [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 5.0], 1, "c.png"),
]
# id, xyz, rgb, error, image ids that see it (a repeat = two observations)
POINTS = [
    (10, [1.0, 0.0, 2.0], [200, 10, 10], 0.5, [2, 2, 1, 5]),
    (11, [0.0, 1.0, 1.0], [10, 200, 10], 0.25, [2, 1]),
    (12, [-1.0, 0.5, 3.0], [10, 10, 200], 0.125, [2, 1, 5]),
    (20, [0.5, -0.5, 4.0], [50, 60, 70], 1.0, [2, 1]),
    (21, [2.0, 1.0, 2.5], [80, 90, 100], 0.75, [2, 5]),
    (30, [-0.5, -1.0, 1.5], [1, 2, 3], 0.375, [2, 5]),
]


def rotmat(q):
    w, x, y, z = q
    return [[1 - 2 * y * y - 2 * z * z, 2 * x * y - 2 * w * z, 2 * z * x + 2 * w * y],
            [2 * x * y + 2 * w * z, 1 - 2 * x * x - 2 * z * z, 2 * y * z - 2 * w * x],
            [2 * z * x - 2 * w * y, 2 * y * z + 2 * w * x, 1 - 2 * x * x - 2 * y * y]]


def project(img, X):
    _, q, t, _, _ = img
    R = rotmat(q)
    p = [sum(R[r][k] * X[k] for k in range(3)) + t[r] for r in range(3)]
    f, cx, cy = 10.0, 4.0, 3.0
    return [f * p[0] / p[2] + cx, f * p[1] / p[2] + cy]


# observations: per image a list of (x, y, point id); one unmatched keypoint first
obs = {img[0]: [(0.5, 0.25, -1)] for img in IMAGES}
tracks = {}
for pid, X, _, _, seen in POINTS:
    tracks[pid] = []
    for iid in seen:
        img = next(i for i in IMAGES if i[0] == iid)
        x, y = project(img, X)
        tracks[pid].append((iid, len(obs[iid])))
        obs[iid].append((x, y, pid))


def write_txt(d):
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "cameras.txt"), "w") as f:
        f.write("# Camera list with one line of data per camera:\n")
        f.write("#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n")
        f.write("# Number of cameras: %d\n" % len(CAMERAS))
        for cid, name, _, w, h, params in CAMERAS:
            f.write("%d %s %d %d %s\n" % (cid, name, w, h, " ".join(repr(p) for p in params)))
    with open(os.path.join(d, "images.txt"), "w") as f:
        f.write("# Image list with two lines of data per image:\n")
        f.write("#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n")
        f.write("#   POINTS2D[] as (X, Y, POINT3D_ID)\n")
        n_obs = sum(len(v) for v in obs.values())
        f.write("# Number of images: %d, mean observations per image: %r\n" % (len(IMAGES), n_obs / len(IMAGES)))
        for iid, q, t, cid, name in IMAGES:
            f.write("%d %s %s %d %s\n" % (iid, " ".join(repr(v) for v in q), " ".join(repr(v) for v in t), cid, name))
            f.write(" ".join("%r %r %d" % o for o in obs[iid]) + "\n")
    with open(os.path.join(d, "points3D.txt"), "w") as f:
        f.write("# 3D point list with one line of data per point:\n")
        f.write("#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n")
        mean_track = sum(len(v) for v in tracks.values()) / len(POINTS)
        f.write("# Number of points: %d, mean track length: %r\n" % (len(POINTS), mean_track))
        for pid, X, rgb, err, _ in POINTS:
            f.write("%d %s %d %d %d %r %s\n" % (pid, " ".join(repr(v) for v in X), *rgb, err,
                                                 " ".join("%d %d" % tr for tr in tracks[pid])))


def write_bin(d):
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "cameras.bin"), "wb") as f:
        f.write(struct.pack("<Q", len(CAMERAS)))
        for cid, _, mid, w, h, params in CAMERAS:
            f.write(struct.pack("<iiQQ", cid, mid, w, h))
            f.write(struct.pack("<%dd" % len(params), *params))
    with open(os.path.join(d, "images.bin"), "wb") as f:
        f.write(struct.pack("<Q", len(IMAGES)))
        for iid, q, t, cid, name in IMAGES:
            f.write(struct.pack("<i4d3di", iid, *q, *t, cid))
            f.write(name.encode() + b"\0")
            f.write(struct.pack("<Q", len(obs[iid])))
            for x, y, pid in obs[iid]:
                f.write(struct.pack("<ddq", x, y, pid))
    with open(os.path.join(d, "points3D.bin"), "wb") as f:
        f.write(struct.pack("<Q", len(POINTS)))
        for pid, X, rgb, err, _ in POINTS:
            f.write(struct.pack("<Q3d3Bd", pid, *X, *rgb, err))
            f.write(struct.pack("<Q", len(tracks[pid])))
            for iid, idx in tracks[pid]:
                f.write(struct.pack("<ii", iid, idx))


def write_png(path, w, h, pix):
    raw = b"".join(b"\0" + bytes(pix[y * w * 3:(y + 1) * w * 3]) for y in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xffffffff)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) +
                chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


write_txt(os.path.join(HERE, "sparse_txt"))
write_bin(os.path.join(HERE, "sparse_bin"))
os.makedirs(os.path.join(HERE, "images"), exist_ok=True)
for k, (_, _, _, _, name) in enumerate(IMAGES):
    pix = [(x * 30 + y * 7 + k * 50 + c * 20) % 256 for y in range(6) for x in range(8) for c in range(3)]
    write_png(os.path.join(HERE, "images", name), 8, 6, pix)
