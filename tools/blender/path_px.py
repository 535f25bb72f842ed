#!/usr/bin/env python3
# How long and how bent the motion streaks of a make_blur_scene.py scene are, in images_1
# pixels: projects scene points through each blurry view's exposure path (render_meta.json)
# and prints, per view, the streak's length along the path, its chord (start to end), and
# its largest distance from the chord, for the image centre at the nearest and the farthest
# scene depth (translation moves near points more). Plain Python 3, no numpy.
#
#   python3 tools/blender/path_px.py SCENE
#
# SCENE is make_blur_scene.py's --out folder (render_meta.json, motion/poses_bounds.npy).
import argparse
import json
import math
import os
import struct
import sys


def rot_zyx(rx, ry, rz):
    """Rz @ Ry @ Rx as 3x3 rows, as make_blur_scene.py's motion_end_pose."""
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    Rx = [[1, 0, 0], [0, cx, -sx], [0, sx, cx]]
    Ry = [[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]]
    Rz = [[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]

    def mul(a, b):
        return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    return mul(Rz, mul(Ry, Rx))


def keys_of(mo):
    if "keys" in mo:
        return mo["keys"]
    off = mo["rot_rad"] + mo["trans_cam"]  # linear, pose at start: two keyframes
    return [[s] + [s * o for o in off] for s in (0.0, 0.25, 0.5, 0.75, 1.0)]


def project(key, p, W, H, f):
    """Pixel of the point p (in the written pose's camera frame) seen from the key's pose."""
    R = rot_zyx(*key[1:4])
    d = [p[i] - key[4 + i] for i in range(3)]
    x, y, z = (sum(R[k][i] * d[k] for k in range(3)) for i in range(3))  # R^T d
    return W / 2 + f * x / -z, H / 2 - f * y / -z


def streak(keys, p, W, H, f, sub=4):
    # the keyframes are linear in between; subdivide for the length
    pts = []
    for a, b in zip(keys, keys[1:]):
        for j in range(sub):
            t = j / sub
            pts.append(project([x + t * (y - x) for x, y in zip(a, b)], p, W, H, f))
    pts.append(project(keys[-1], p, W, H, f))
    length = sum(math.dist(u, v) for u, v in zip(pts, pts[1:]))
    (x0, y0), (x1, y1) = pts[0], pts[-1]
    chord = math.hypot(x1 - x0, y1 - y0)
    if chord > 1e-9:
        dev = max(abs((x1 - x0) * (y0 - y) - (x0 - x) * (y1 - y0)) / chord for x, y in pts)
    else:
        dev = max(math.hypot(x - x0, y - y0) for x, y in pts)
    return length, chord, dev


def read_bounds(path, n):
    with open(path, "rb") as fh:
        data = fh.read()
    hlen = struct.unpack("<H", data[8:10])[0]
    body = data[10 + hlen:]
    rows = [struct.unpack("<17d", body[i * 136:(i + 1) * 136]) for i in range(n)]
    return [r[15:17] for r in rows], rows[0][14]  # near, far per view; focal (hwf) of view 0


def main():
    ap = argparse.ArgumentParser(description="Motion streak lengths of a make_blur_scene.py scene, in pixels.")
    ap.add_argument("scene", help="make_blur_scene.py's --out folder (or room1)")
    a = ap.parse_args()
    meta = json.load(open(os.path.join(a.scene, "render_meta.json")))
    bounds, f_npy = read_bounds(os.path.join(a.scene, "motion", "poses_bounds.npy"), meta["views"])
    W, H, f = meta["W"], meta["H"], meta.get("focal_px", f_npy)  # room1's meta has no focal_px
    print("scene %s: %s path, pose at %s, %dx%d, focal %.1f px" % (
        a.scene, meta.get("motion_path", "linear"), meta.get("pose_at", "start"), W, H, f))
    print("view  depth   length  chord  off-chord (px, image centre)   depth   length  chord  off-chord")
    tot = [0.0] * 6
    n = 0
    for i, mo in enumerate(meta["motion"]):
        if mo is None:
            continue
        keys = keys_of(mo)
        near, far = bounds[i][0] / 0.9, bounds[i][1] / 1.1  # the 0.5 / 99.5 percentile depths
        row = []
        for d in (near, far):
            row += [d, *streak(keys, (0.0, 0.0, -d), W, H, f)]
        print("%3d  %6.2f  %6.1f %6.1f %8.1f                      %6.2f  %6.1f %6.1f %8.1f" % (i, *row))
        for j, v in enumerate([row[1], row[2], row[3], row[5], row[6], row[7]]):
            tot[j] += v
        n += 1
    if n:
        print("mean         %6.1f %6.1f %8.1f                              %6.1f %6.1f %8.1f" % tuple(t / n for t in tot))


if __name__ == "__main__":
    sys.exit(main())
