#!/usr/bin/env python3
"""Writes this fixture: a NeRF-synthetic-layout scene (transforms_{train,val,test}.json,
16x16 RGBA PNGs) of a unit sphere coloured by its normal, seen from a ring of
cameras at radius 4, 30 degrees up (OpenGL camera axes, as NeRF). Stdlib only."""
import json, math, os, struct, zlib

HERE = os.path.dirname(os.path.abspath(__file__))
W = H = 16
ANGLE_X = 0.6911112070083618
FOCAL = 0.5 * W / math.tan(0.5 * ANGLE_X)


def png(path, rows):
    raw = b"".join(b"\0" + bytes(r) for r in rows)
    chunk = lambda t, d: struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", W, H, 8, 6, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def c2w(azimuth_deg, elev_deg=30.0, radius=4.0):
    a, e = math.radians(azimuth_deg), math.radians(elev_deg)
    pos = [radius * math.cos(e) * math.cos(a), radius * math.cos(e) * math.sin(a), radius * math.sin(e)]
    back = [p / radius for p in pos]
    right = [-math.sin(a), math.cos(a), 0.0]                      # z-up x back
    up = [back[1] * right[2] - back[2] * right[1], back[2] * right[0] - back[0] * right[2],
          back[0] * right[1] - back[1] * right[0]]
    return [[right[r], up[r], back[r], pos[r]] for r in range(3)] + [[0.0, 0.0, 0.0, 1.0]]


def render(m):
    o = [m[r][3] for r in range(3)]
    rows = []
    for y in range(H):
        row = []
        for x in range(W):
            acc = [0.0, 0.0, 0.0, 0.0]
            for sy in (0.25, 0.75):
                for sx in (0.25, 0.75):
                    dc = [(x + sx - 0.5 * W) / FOCAL, -(y + sy - 0.5 * H) / FOCAL, -1.0]
                    d = [sum(m[r][k] * dc[k] for k in range(3)) for r in range(3)]
                    b = sum(o[k] * d[k] for k in range(3))
                    a = sum(d[k] * d[k] for k in range(3))
                    disc = b * b - a * (sum(v * v for v in o) - 1.0)
                    if disc < 0:
                        continue
                    t = (-b - math.sqrt(disc)) / a
                    n = [o[k] + t * d[k] for k in range(3)]
                    for k in range(3):
                        acc[k] += 0.25 * (0.5 + 0.5 * n[k])
                    acc[3] += 0.25
            al = acc[3]
            rgb = [c / al if al > 0 else 0.0 for c in acc[:3]]      # straight alpha, as Blender writes
            row += [int(round(255 * v)) for v in rgb] + [int(round(255 * al))]
        rows.append(row)
    return rows


splits = {"train": [0, 60, 120, 180, 240, 300], "val": [30], "test": [90, 210]}
for split, azs in splits.items():
    os.makedirs(os.path.join(HERE, split), exist_ok=True)
    frames = []
    for i, az in enumerate(azs):
        m = c2w(az + 7.0 * (split != "train"))
        png(os.path.join(HERE, split, "r_%d.png" % i), render(m))
        frames.append({"file_path": "./%s/r_%d" % (split, i), "transform_matrix": m})
    with open(os.path.join(HERE, "transforms_%s.json" % split), "w") as f:
        json.dump({"camera_angle_x": ANGLE_X, "frames": frames}, f, indent=1)
