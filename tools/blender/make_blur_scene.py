# Builds a forward-facing room of textured objects and renders it with Cycles
# (CPU) as a Deblur-NeRF style LLFF scene: motion/ (camera-motion blur),
# defocus/ (thin-lens depth of field), sharp_all/ (a sharp render of every view)
# and render_meta.json. See tools/blender/README.md.
#
#   blender -b --python tools/blender/make_blur_scene.py -- --out OUT [options]
#
# Runs in Blender 3.4's bundled Python (bpy, mathutils, numpy).
import argparse
import colorsys
import json
import math
import os
import random
import shutil
import struct
import sys
import time
import zlib

import bpy
import numpy as np
from mathutils import Matrix, Quaternion, Vector

PROG = "make_blur_scene.py"
LAYOUTS = ("room", "garden")
MOTION_PATHS = ("linear", "curved", "shaky")
# Cycles samples an object's (and the camera's) motion at 2^motion_steps + 1 equally
# spaced times over the shutter; the non-linear paths are keyframed at exactly those times.
PATH_MOTION_STEPS = {"curved": 4, "shaky": 5}


class UsageError(Exception):
    pass


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="blender -b --python " + PROG + " --",
                                 description="Render a blurry multi-view LLFF scene (motion, defocus, sharp).")
    ap.add_argument("--out", required=True, help="output folder (must not exist or be empty, unless --force)")
    ap.add_argument("--views", type=int, help="number of views (default 34; --quick 8)")
    ap.add_argument("--width", type=int, help="images_1 width in pixels (default 420; --quick 80)")
    ap.add_argument("--height", type=int, help="images_1 height in pixels (default 280; --quick 60)")
    ap.add_argument("--spp", type=int, help="Cycles samples per pixel (default 48; --quick 8)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the scene layout, cameras and blur (default 1)")
    ap.add_argument("--hold", type=int, default=8, help="every hold-th view (0, hold, ...) is sharp in the blurry sets (default 8)")
    ap.add_argument("--max_rot_deg", type=float, default=2.5, help="motion: max rotation about each camera axis, degrees (default 2.5)")
    ap.add_argument("--max_trans", type=float, default=0.12, help="motion: max translation along each camera axis, scene units (default 0.12)")
    ap.add_argument("--fstop", type=float, default=0.06, help="defocus: Blender f-stop of the 36 mm-sensor camera (default 0.06)")
    ap.add_argument("--focal_px", type=float, help="focal length in images_1 pixels (default width / 1.2, i.e. 350 at 420)")
    ap.add_argument("--threads", type=int, default=0, help="Cycles threads (default 0: all cores)")
    ap.add_argument("--layout", choices=LAYOUTS, default="room",
                    help="scene: room (walls, ten objects; default) or garden (hedge, trees, rocks, wider rig)")
    ap.add_argument("--motion_path", choices=MOTION_PATHS, default="linear",
                    help="motion: the camera's path during the exposure: linear (default), curved "
                         "(cubic Bezier, accelerating) or shaky (sum of random sinusoids)")
    ap.add_argument("--pose_at", choices=("start", "middle"), default="start",
                    help="motion: where on the exposure path the view's (written) pose lies (default start)")
    ap.add_argument("--quick", action="store_true", help="tiny test scene: 8 views, 80x60, 8 spp (explicit options win)")
    ap.add_argument("--force", action="store_true", help="replace a non-empty --out")
    a = ap.parse_args(argv)
    q = a.quick
    a.views = a.views if a.views is not None else (8 if q else 34)
    a.width = a.width if a.width is not None else (80 if q else 420)
    a.height = a.height if a.height is not None else (60 if q else 280)
    a.spp = a.spp if a.spp is not None else (8 if q else 48)
    a.focal_px = a.focal_px if a.focal_px is not None else a.width / 1.2
    for name, lo in (("views", 1), ("width", 2), ("height", 2), ("spp", 1), ("hold", 1), ("threads", 0)):
        if getattr(a, name) < lo:
            raise UsageError("--%s must be >= %d (got %d)" % (name, lo, getattr(a, name)))
    for name in ("max_rot_deg", "max_trans", "fstop", "focal_px"):
        v = getattr(a, name)
        if not math.isfinite(v) or v < 0 or (name in ("fstop", "focal_px") and v == 0):
            raise UsageError("--%s must be a %s number (got %r)" % (name, "positive" if name in ("fstop", "focal_px") else "non-negative", v))
    return a


# --- scene ---------------------------------------------------------------------

def srgb_to_linear(c):
    return tuple(x / 12.92 if x <= 0.04045 else ((x + 0.055) / 1.055) ** 2.4 for x in c)


def rand_color(rng, s=(0.3, 0.8), v=(0.6, 1.0)):
    return srgb_to_linear(colorsys.hsv_to_rgb(rng.random(), rng.uniform(*s), rng.uniform(*v))) + (1.0,)


def palette_color(rng, hues, s=(0.3, 0.8), v=(0.6, 1.0)):
    """A random colour with its hue in one of the (lo, hi) ranges of hues (0..1, may wrap)."""
    lo, hi = hues[rng.randrange(len(hues))]
    return srgb_to_linear(colorsys.hsv_to_rgb(rng.uniform(lo, hi) % 1.0, rng.uniform(*s), rng.uniform(*v))) + (1.0,)


def make_material(name, kind, rng, scale, coords="Object", color=None):
    """Principled BSDF whose base colour is a procedural texture between random colours
    (color(rng) draws one; default rand_color, any hue)."""
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nt = m.node_tree
    bsdf = nt.nodes["Principled BSDF"]
    bsdf.inputs["Roughness"].default_value = rng.uniform(0.35, 0.8)
    bsdf.inputs["Specular"].default_value = 0.3
    tc = nt.nodes.new("ShaderNodeTexCoord")
    mp = nt.nodes.new("ShaderNodeMapping")
    mp.inputs["Rotation"].default_value = (rng.uniform(0, 6.3), rng.uniform(0, 6.3), rng.uniform(0, 6.3)) if coords == "Object" else (0, 0, 0)
    nt.links.new(tc.outputs[coords], mp.inputs["Vector"])
    color = color or rand_color
    c1, c2, c3 = color(rng), color(rng), color(rng)
    if kind == "checker":
        t = nt.nodes.new("ShaderNodeTexChecker")
        t.inputs["Color1"].default_value, t.inputs["Color2"].default_value = c1, c2
        t.inputs["Scale"].default_value = scale
        out = t.outputs["Color"]
    elif kind == "brick":
        t = nt.nodes.new("ShaderNodeTexBrick")
        t.inputs["Color1"].default_value, t.inputs["Color2"].default_value = c1, c2
        t.inputs["Mortar"].default_value = c3
        t.inputs["Scale"].default_value = scale
        t.inputs["Mortar Size"].default_value = 0.03
        out = t.outputs["Color"]
    elif kind == "magic":
        t = nt.nodes.new("ShaderNodeTexMagic")
        t.turbulence_depth = 3
        t.inputs["Scale"].default_value = scale
        out = t.outputs["Color"]
    else:
        if kind == "noise":
            t = nt.nodes.new("ShaderNodeTexNoise")
            t.inputs["Detail"].default_value = 8
            fac = t.outputs["Fac"]
        elif kind == "voronoi":
            t = nt.nodes.new("ShaderNodeTexVoronoi")
            fac = t.outputs["Distance"]
        else:  # wave
            t = nt.nodes.new("ShaderNodeTexWave")
            t.inputs["Distortion"].default_value = 4
            t.inputs["Detail"].default_value = 4
            fac = t.outputs["Fac"]
        t.inputs["Scale"].default_value = scale
        ramp = nt.nodes.new("ShaderNodeValToRGB")
        ramp.color_ramp.elements[0].color, ramp.color_ramp.elements[1].color = c1, c2
        ramp.color_ramp.elements[0].position, ramp.color_ramp.elements[1].position = 0.3, 0.7
        nt.links.new(fac, ramp.inputs["Fac"])
        out = ramp.outputs["Color"]
    nt.links.new(mp.outputs["Vector"], t.inputs["Vector"])
    nt.links.new(out, bsdf.inputs["Base Color"])
    return m


def add_plane(name, size, loc, rot, mat):
    bpy.ops.mesh.primitive_plane_add(size=1, location=loc, rotation=rot)
    o = bpy.context.active_object
    o.name = name
    o.scale = (size[0], size[1], 1)
    o.data.materials.append(mat)
    return o


def build_scene(rng, layout="room"):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if layout == "garden":
        build_garden(rng)
        return
    # Room: floor, back wall, side walls (no ceiling; the cameras look slightly down).
    add_plane("floor", (10, 14), (0, -1.5, 0), (0, 0, 0), make_material("floor", "noise", rng, 3.0))
    add_plane("back_wall", (10, 6), (0, 3.5, 3), (math.pi / 2, 0, 0), make_material("back", "brick", rng, 4.0, "Generated"))
    add_plane("left_wall", (14, 6), (-3.2, -1.5, 3), (math.pi / 2, 0, math.pi / 2), make_material("left", "voronoi", rng, 6.0))
    add_plane("right_wall", (14, 6), (3.2, -1.5, 3), (math.pi / 2, 0, -math.pi / 2), make_material("right", "wave", rng, 2.0))
    # Objects on the floor between the cameras and the back wall.
    kinds = ["sphere", "cube", "torus", "cylinder", "cone", "ico", "torus", "cube", "sphere", "monkey"]
    textures = ["checker", "noise", "voronoi", "wave", "magic", "brick"]
    placed = []
    for i, kind in enumerate(kinds):
        r = rng.uniform(0.28, 0.5)
        for _ in range(200):
            x, y = rng.uniform(-2.0, 2.0), rng.uniform(-0.8, 2.6)
            if all((x - px) ** 2 + (y - py) ** 2 > (r + pr + 0.1) ** 2 for px, py, pr in placed):
                break
        placed.append((x, y, r))
        rz = rng.uniform(0, 2 * math.pi)
        if kind == "sphere":
            bpy.ops.mesh.primitive_uv_sphere_add(radius=r, segments=48, ring_count=24, location=(x, y, r))
        elif kind == "ico":
            bpy.ops.mesh.primitive_ico_sphere_add(radius=r, subdivisions=1, location=(x, y, r))
        elif kind == "cube":
            bpy.ops.mesh.primitive_cube_add(size=1.5 * r, location=(x, y, 0.75 * r), rotation=(0, 0, rz))
        elif kind == "cylinder":
            bpy.ops.mesh.primitive_cylinder_add(radius=0.7 * r, depth=2.2 * r, vertices=48, location=(x, y, 1.1 * r))
        elif kind == "cone":
            bpy.ops.mesh.primitive_cone_add(radius1=r, depth=2 * r, vertices=48, location=(x, y, r))
        elif kind == "torus":
            bpy.ops.mesh.primitive_torus_add(major_radius=r, minor_radius=0.3 * r, location=(x, y, 1.3 * r),
                                             rotation=(rng.uniform(1.0, 1.57), 0, rz))
        else:
            bpy.ops.mesh.primitive_monkey_add(size=1.6 * r, location=(x, y, 0.8 * r), rotation=(0, 0, rz + math.pi))
            bpy.ops.object.shade_smooth()
        o = bpy.context.active_object
        o.name = "%s_%d" % (kind, i)
        if kind in ("sphere", "cylinder", "cone", "torus"):
            bpy.ops.object.shade_smooth()
        o.data.materials.append(make_material(o.name, textures[i % len(textures)], rng, rng.uniform(4, 9) / r * 0.4))
    # Lights: a soft sun from above and behind the cameras (the faces they see are
    # lit, shadows fall towards the back wall), and a pale sky for the shadows.
    sun = bpy.data.lights.new("sun", "SUN")
    sun.energy = 4.0
    sun.angle = math.radians(10)
    so = bpy.data.objects.new("sun", sun)
    so.rotation_euler = Vector((0.35, 0.75, -0.9)).to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.collection.objects.link(so)
    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (0.9, 0.92, 1.0, 1)
    bg.inputs["Strength"].default_value = 1.0
    bpy.context.scene.world = world


def hued(hues, s=(0.3, 0.8), v=(0.6, 1.0)):
    return lambda rng: palette_color(rng, hues, s, v)


GREENS = hued([(0.17, 0.42)], (0.35, 0.9), (0.15, 0.95))
BROWNS = hued([(0.04, 0.11)], (0.35, 0.75), (0.2, 0.6))
GREYS = hued([(0.0, 1.0)], (0.0, 0.12), (0.35, 0.85))
BRIGHT = hued([(0.95, 1.05), (0.12, 0.18), (0.55, 0.75), (0.8, 0.9)], (0.55, 0.95), (0.7, 1.0))


def add_box(name, size, loc, rz, mat):
    bpy.ops.mesh.primitive_cube_add(size=1, location=loc, rotation=(0, 0, rz))
    o = bpy.context.active_object
    o.name = name
    o.scale = size
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    o.data.materials.append(mat)
    return o


def add_flat(name, size, loc, rot, mat):
    """A plane with its scale applied, so that Object texture coordinates are in scene units."""
    o = add_plane(name, size, loc, rot, mat)
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    return o


def build_garden(rng):
    """An outdoor garden: lawn, a gravel path, a hedge across the back, a far backdrop of
    trees, and trees, rocks, flower pots, a bench, a ball and a bird bath on the lawn,
    in greens, browns and greys with a few bright accents; low sun from the left."""
    add_flat("lawn", (24, 26), (0, 2.0, 0), (0, 0, 0), make_material("lawn", "noise", rng, 2.2, color=GREENS))
    path_mat = make_material("gravel", "voronoi", rng, 9.0, color=GREYS)
    add_flat("gravel", (1.1, 14), (rng.uniform(-0.6, 0.6), -1.0, 0.003), (0, 0, rng.uniform(-0.25, 0.25)), path_mat)
    add_box("hedge", (13, 0.9, 1.9), (0, 5.2, 0.95), 0, make_material("hedge", "voronoi", rng, 4.0, color=GREENS))
    add_flat("backdrop", (40, 12), (0, 13.0, 5.0), (math.pi / 2, 0, 0),
             make_material("backdrop", "wave", rng, 0.12, color=GREENS))
    placed = []

    def spot(r, xr=(-2.8, 2.8), yr=(-1.3, 3.8)):
        for _ in range(300):
            x, y = rng.uniform(*xr), rng.uniform(*yr)
            if all((x - px) ** 2 + (y - py) ** 2 > (r + pr + 0.08) ** 2 for px, py, pr in placed):
                break
        placed.append((x, y, r))
        return x, y

    def finish(o, mat, smooth=True):
        if smooth:
            bpy.ops.object.shade_smooth()
        o.data.materials.append(mat)

    for i in range(3):  # trees: a trunk and a lumpy crown
        r = rng.uniform(0.45, 0.7)
        x, y = spot(r, yr=(1.0, 4.0))
        h = rng.uniform(0.9, 1.5)
        bpy.ops.mesh.primitive_cylinder_add(radius=0.12 * r / 0.5, depth=h, vertices=24, location=(x, y, h / 2))
        o = bpy.context.active_object
        o.name = "trunk_%d" % i
        finish(o, make_material(o.name, "wave", rng, rng.uniform(6, 10), color=BROWNS))
        bpy.ops.mesh.primitive_ico_sphere_add(radius=r, subdivisions=2, location=(x, y, h + 0.7 * r))
        o = bpy.context.active_object
        o.name = "crown_%d" % i
        o.scale = (1.0, rng.uniform(0.85, 1.15), rng.uniform(0.9, 1.3))
        finish(o, make_material(o.name, "voronoi", rng, rng.uniform(7, 12), color=GREENS), smooth=False)
    for i in range(4):  # rocks: flattened, faceted icospheres
        r = rng.uniform(0.22, 0.42)
        x, y = spot(r)
        bpy.ops.mesh.primitive_ico_sphere_add(radius=r, subdivisions=1, location=(x, y, 0.3 * r),
                                              rotation=(rng.uniform(0, 6.3), rng.uniform(0, 6.3), rng.uniform(0, 6.3)))
        o = bpy.context.active_object
        o.name = "rock_%d" % i
        o.scale = (rng.uniform(1.0, 1.5), rng.uniform(0.8, 1.2), rng.uniform(0.5, 0.8))
        finish(o, make_material(o.name, rng.choice(["noise", "voronoi"]), rng,
                                rng.uniform(5, 9), color=GREYS), smooth=False)
    for i in range(3):  # flower pots: tapered, with a ball of flowers on top
        r = rng.uniform(0.2, 0.3)
        x, y = spot(r)
        bpy.ops.mesh.primitive_cone_add(radius1=0.75 * r, radius2=r, depth=1.6 * r, vertices=32, location=(x, y, 0.8 * r))
        o = bpy.context.active_object
        o.name = "pot_%d" % i
        finish(o, make_material(o.name, rng.choice(["brick", "checker"]), rng, rng.uniform(6, 10), color=BROWNS))
        bpy.ops.mesh.primitive_uv_sphere_add(radius=0.85 * r, segments=32, ring_count=16, location=(x, y, 1.75 * r))
        o = bpy.context.active_object
        o.name = "flowers_%d" % i
        finish(o, make_material(o.name, "voronoi", rng, rng.uniform(14, 20), color=BRIGHT))
    # a bench: seat, back and two legs
    x, y = spot(0.8, yr=(0.5, 3.0))
    rz = rng.uniform(-0.5, 0.5)
    wood = make_material("bench", "wave", rng, 5.0, color=BROWNS)
    c, s_ = math.cos(rz), math.sin(rz)
    for name, size, (dx, dy, z) in (("seat", (1.4, 0.42, 0.06), (0, 0, 0.45)), ("back", (1.4, 0.05, 0.38), (0, 0.2, 0.75)),
                                    ("leg_l", (0.07, 0.42, 0.45), (-0.6, 0, 0.225)), ("leg_r", (0.07, 0.42, 0.45), (0.6, 0, 0.225))):
        add_box("bench_" + name, size, (x + c * dx - s_ * dy, y + s_ * dx + c * dy, z), rz, wood)
    r = rng.uniform(0.18, 0.26)  # a ball
    x, y = spot(r, yr=(-1.3, 1.0))
    bpy.ops.mesh.primitive_uv_sphere_add(radius=r, segments=48, ring_count=24, location=(x, y, r))
    o = bpy.context.active_object
    o.name = "ball"
    finish(o, make_material("ball", "checker", rng, 6.0, color=BRIGHT))
    x, y = spot(0.35)  # a bird bath: pedestal and bowl
    bpy.ops.mesh.primitive_cylinder_add(radius=0.08, depth=0.7, vertices=24, location=(x, y, 0.35))
    o = bpy.context.active_object
    o.name = "bath_pedestal"
    stone = make_material("bath", "noise", rng, 8.0, color=GREYS)
    finish(o, stone)
    bpy.ops.mesh.primitive_torus_add(major_radius=0.26, minor_radius=0.08, location=(x, y, 0.74))
    o = bpy.context.active_object
    o.name = "bath_bowl"
    finish(o, stone)
    sun = bpy.data.lights.new("sun", "SUN")
    sun.energy = 3.5
    sun.angle = math.radians(6)
    sun.color = (1.0, 0.93, 0.82)
    so = bpy.data.objects.new("sun", sun)
    so.rotation_euler = Vector((0.8, 0.45, -0.55)).to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.collection.objects.link(so)
    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (0.55, 0.7, 1.0, 1)
    bg.inputs["Strength"].default_value = 1.1
    bpy.context.scene.world = world


def setup_render(a):
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    cy = sc.cycles
    cy.device = "CPU"
    cy.samples = a.spp
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.max_bounces, cy.diffuse_bounces, cy.glossy_bounces = 3, 2, 1
    cy.transmission_bounces, cy.volume_bounces, cy.transparent_max_bounces = 0, 0, 2
    cy.caustics_reflective = cy.caustics_refractive = False
    cy.sample_clamp_indirect = 5.0
    cy.motion_blur_position = "START"  # the shutter opens at the view's pose (frame 1) and closes at frame 2
    sc.render.motion_blur_shutter = 1.0
    sc.render.resolution_x, sc.render.resolution_y = a.width, a.height
    sc.render.resolution_percentage = 100
    sc.render.pixel_aspect_x = sc.render.pixel_aspect_y = 1
    sc.render.film_transparent = False
    sc.render.dither_intensity = 0.0  # 8-bit output without added noise
    sc.render.use_persistent_data = False
    sc.render.threads_mode = "FIXED" if a.threads else "AUTO"
    if a.threads:
        sc.render.threads = a.threads
    sc.view_settings.view_transform = "Standard"  # plain sRGB encoding of the linear render
    sc.view_settings.look = "None"
    sc.view_settings.exposure = 0
    sc.view_settings.gamma = 1
    im = sc.render.image_settings
    im.file_format, im.color_mode, im.color_depth, im.compression = "PNG", "RGB", "8", 15
    sc.frame_start, sc.frame_end = 1, 2
    cam = bpy.data.cameras.new("cam")
    cam.sensor_fit = "HORIZONTAL"
    cam.sensor_width = 36.0
    cam.lens = a.focal_px * 36.0 / a.width
    cam.clip_start, cam.clip_end = 0.05, 100
    co = bpy.data.objects.new("cam", cam)
    co.rotation_mode = "QUATERNION"
    co.cycles.motion_steps = 1  # 2 camera positions, interpolated by Cycles: a linear path
    sc.collection.objects.link(co)
    sc.camera = co
    return co


# --- cameras -------------------------------------------------------------------

def look_at(eye, target):
    """Blender camera-to-world (camera looks down -Z, +Y up) with no roll."""
    back = (eye - target).normalized()
    right = Vector((0, 0, 1)).cross(back).normalized()
    up = back.cross(right)
    m = Matrix.Identity(4)
    for r in range(3):
        m[r][0], m[r][1], m[r][2], m[r][3] = right[r], up[r], back[r], eye[r]
    return m


# Camera rigs: a w x h rectangle (x across from -w/2, z up from z0) at depth y +- dy,
# looking at (0, ty, tz) jittered by +- (jx, jy, jz).
RIGS = {"room": dict(w=1.7, h=1.0, y=-5.0, dy=0.3, z0=1.5, ty=1.1, tz=0.6, jx=0.1, jy=0.2, jz=0.1),
        "garden": dict(w=2.6, h=1.1, y=-6.2, dy=0.4, z0=1.2, ty=1.6, tz=0.5, jx=0.15, jy=0.3, jz=0.1)}


def make_cameras(n, rng, layout="room"):
    """Jittered grid on a plane facing the room (x across, z up), in shuffled order
    so that the held-out views (every hold-th) spread over the rig."""
    g = RIGS[layout]
    cols = max(1, round(math.sqrt(n * g["w"] / g["h"] if layout != "room" else n * 1.7)))
    rows = max(1, math.ceil(n / cols))
    cells = [(i % cols, i // cols) for i in range(cols * rows)]
    rng.shuffle(cells)
    mats = []
    for cx, cz in cells[:n]:
        u = (cx + 0.5) / cols + rng.uniform(-0.3, 0.3) / cols
        v = (cz + 0.5) / rows + rng.uniform(-0.3, 0.3) / rows
        eye = Vector((-g["w"] / 2 + g["w"] * u, g["y"] + rng.uniform(-g["dy"], g["dy"]), g["z0"] + g["h"] * v))
        target = Vector((rng.uniform(-g["jx"], g["jx"]), g["ty"] + rng.uniform(-g["jy"], g["jy"]),
                         g["tz"] + rng.uniform(-g["jz"], g["jz"])))
        mats.append(look_at(eye, target))
    return mats


def llff_pose_row(m, H, W, f, near, far):
    """poses_bounds.npy row: 3x5 [down, right, back, centre, hwf] then near, far."""
    right = [m[r][0] for r in range(3)]
    up = [m[r][1] for r in range(3)]
    back = [m[r][2] for r in range(3)]
    p = np.zeros((3, 5))
    for r in range(3):
        p[r] = (-up[r], right[r], back[r], m[r][3], (H, W, f)[r])
    return np.concatenate([p.ravel(), [near, far]])


def view_depths(m, a, depsgraph):
    """z-depths (along the view axis) of the surfaces seen through a grid of pixel centres."""
    sc = bpy.context.scene
    gw, gh = min(a.width, 96), min(a.height, 64)
    eye = m.translation
    rot = m.to_3x3()
    fwd = -rot.col[2]
    out = []
    for j in range(gh):
        y = (j + 0.5) * a.height / gh
        for i in range(gw):
            x = (i + 0.5) * a.width / gw
            d = rot @ Vector(((x - a.width / 2) / a.focal_px, -(y - a.height / 2) / a.focal_px, -1.0))
            hit, loc, _, _, _, _ = sc.ray_cast(depsgraph, eye, d.normalized())
            if hit:
                out.append((loc - eye).dot(fwd))
    if not out:
        raise RuntimeError("a camera sees no surface (scene layout broken)")
    return np.array(out)


def motion_end_pose(m, rot_rad, trans_cam):
    """End of the exposure: the view's pose moved by a rotation about and a
    translation along its own axes (Blender camera axes: x right, y up, z back)."""
    rx, ry, rz = rot_rad
    local = Matrix.Rotation(rz, 4, "Z") @ Matrix.Rotation(ry, 4, "Y") @ Matrix.Rotation(rx, 4, "X")
    local.translation = Vector(trans_cam)
    return m @ local


def offset_pose(m, off):
    """The view's pose m moved by off = (rx, ry, rz, tx, ty, tz): the rotation Rz Ry Rx about
    and the translation along its own axes, as motion_end_pose."""
    return motion_end_pose(m, off[:3], off[3:])


def draw_path(kind, end, max_rot, max_trans, rng):
    """The exposure path of one view as a function s -> 6-vector offset (rx, ry, rz, tx, ty, tz)
    from the start pose, s in [0, 1] the fraction of the exposure, and its parameters.
    end is the view's linear draw (the end offset of a linear path)."""
    end = list(end)
    lim = [max_rot] * 3 + [max_trans] * 3
    if kind == "linear":
        return (lambda s: [s * e for e in end]), {}
    if kind == "curved":
        # Cubic Bezier from 0 to the linear end offset; the inner control points are pushed
        # off the straight line by up to the full range on each axis, so the path bends (and
        # may turn back); the curve parameter is u = 0.3 s + 0.7 s^2, so the camera
        # accelerates (speed along the curve rises 5.7 times over the exposure).
        p1 = [e / 3 + rng.uniform(-l, l) for e, l in zip(end, lim)]
        p2 = [2 * e / 3 + rng.uniform(-l, l) for e, l in zip(end, lim)]

        def f(s):
            u = 0.3 * s + 0.7 * s * s
            b1, b2, b3 = 3 * u * (1 - u) ** 2, 3 * u * u * (1 - u), u ** 3
            return [b1 * a + b2 * b + b3 * c for a, b, c in zip(p1, p2, end)]
        return f, {"bezier": [[0.0] * 6, p1, p2, end], "u_of_s": "0.3 s + 0.7 s^2"}
    # shaky: per axis, three sinusoids of 0.6..2.6 cycles per exposure with random phases and
    # amplitudes summing to half the axis range, so |offset| <= the range.
    waves = []
    for l in lim:
        w = [rng.uniform(0.2, 1.0) for _ in range(3)]
        amp = [0.5 * l * x / sum(w) for x in w]
        waves.append([(amp[k], rng.uniform(0.6, 2.6), rng.uniform(0, 2 * math.pi)) for k in range(3)])

    def f(s):
        return [sum(a * (math.sin(2 * math.pi * fr * s + ph) - math.sin(ph)) for a, fr, ph in wv) for wv in waves]
    return f, {"sinusoids": [[{"amp": a, "cycles": fr, "phase": ph} for a, fr, ph in wv] for wv in waves],
               "offset": "sum amp (sin(2 pi cycles s + phase) - sin(phase))"}


def path_keys(f, n_keys, pose_at):
    """Keyframe offsets at s = k / (n_keys - 1), relative to the view's (written) pose: the
    path's start (pose_at start) or its middle (pose_at middle) is at offset 0."""
    o = [0.0] * 6 if pose_at == "start" else f(0.5)
    return [[k / (n_keys - 1)] + [a - b for a, b in zip(f(k / (n_keys - 1)), o)] for k in range(n_keys)]


# --- output --------------------------------------------------------------------

def write_png(path, rgb):
    """8-bit RGB PNG from an H x W x 3 uint8 array (rows top to bottom)."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) +
                chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def read_png(path):
    im = bpy.data.images.load(path)
    w, h = im.size
    px = np.empty(w * h * 4, np.float32)
    im.pixels.foreach_get(px)
    bpy.data.images.remove(im)
    # 8-bit images come back as byte / 255, bottom row first
    return np.round(px.reshape(h, w, 4)[::-1, :, :3] * 255).astype(np.uint8)


def downscale2(rgb):
    """2x box filter on the 8-bit values, rounded half up; an odd last row/column is dropped."""
    h, w = rgb.shape[0] // 2 * 2, rgb.shape[1] // 2 * 2
    s = rgb[:h, :w].astype(np.uint16)
    s = s[0::2, 0::2] + s[1::2, 0::2] + s[0::2, 1::2] + s[1::2, 1::2]
    return ((s + 2) // 4).astype(np.uint8)


class Quiet:
    """Silences Blender's per-tile render log on stdout."""

    def __enter__(self):
        sys.stdout.flush()
        self.saved = os.dup(1)
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.close(null)

    def __exit__(self, *exc):
        sys.stdout.flush()
        os.dup2(self.saved, 1)
        os.close(self.saved)


def render_to(folder, name):
    sc = bpy.context.scene
    p1 = os.path.join(folder, "images_1", name)
    sc.render.filepath = p1
    sc.render.use_file_extension = False
    with Quiet():
        bpy.ops.render.render(write_still=True)
    write_png(os.path.join(folder, "images_2", name), downscale2(read_png(p1)))


def set_static(co, m):
    co.animation_data_clear()
    co.matrix_world = m
    bpy.context.scene.frame_set(1)


def set_motion(co, m0, m1):
    co.animation_data_clear()
    q0, q1 = m0.to_quaternion(), m1.to_quaternion()
    if q0.dot(q1) < 0:
        q1 = Quaternion([-c for c in q1])
    for frame, m, q in ((1, m0, q0), (2, m1, q1)):
        co.location = m.translation
        co.rotation_quaternion = q
        co.keyframe_insert("location", frame=frame)
        co.keyframe_insert("rotation_quaternion", frame=frame)
    for fc in co.animation_data.action.fcurves:
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"
    bpy.context.scene.frame_set(1)


def set_path(co, m, keys):
    """Keyframes the camera at frame 1 + s for each key [s, rx, ry, rz, tx, ty, tz]
    (offsets from m), linear in between; keys are at Cycles' motion sample times."""
    co.animation_data_clear()
    prev = None
    for k in keys:
        mk = offset_pose(m, k[1:])
        q = mk.to_quaternion()
        if prev is not None and prev.dot(q) < 0:
            q = Quaternion([-c for c in q])
        prev = q
        co.location = mk.translation
        co.rotation_quaternion = q
        co.keyframe_insert("location", frame=1 + k[0])
        co.keyframe_insert("rotation_quaternion", frame=1 + k[0])
    for fc in co.animation_data.action.fcurves:
        for kp in fc.keyframe_points:
            kp.interpolation = "LINEAR"
    bpy.context.scene.frame_set(1)


def prepare_out(out, force):
    out = os.path.abspath(out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise UsageError("%s: exists and is not a folder" % out)
    if os.path.isdir(out) and os.listdir(out) and not force:
        raise UsageError("%s: folder is not empty (use --force to replace it)" % out)
    parent = os.path.dirname(out)
    if not os.path.isdir(parent):
        raise UsageError("%s: parent folder does not exist" % parent)
    tmp = out + ".partial-%d" % os.getpid()
    for sub in ("motion", "defocus", "sharp_all"):
        for d in ("images_1", "images_2"):
            os.makedirs(os.path.join(tmp, sub, d))
    return out, tmp


def finish_out(out, tmp):
    """Moves the finished render into place, so OUT is never half-written."""
    old = None
    if os.path.isdir(out):
        old = out + ".old-%d" % os.getpid()
        os.rename(out, old)
    os.rename(tmp, out)
    if old:
        shutil.rmtree(old)


def save_npy(path, arr):
    np.save(path, np.ascontiguousarray(arr, dtype=np.float64))


def main(argv):
    a = parse_args(argv)
    out, tmp = prepare_out(a.out, a.force)
    try:
        run(a, out, tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def run(a, out, tmp):
    t0 = time.time()
    build_scene(random.Random("%d-scene" % a.seed), a.layout)
    co = setup_render(a)
    rng_cam, rng_blur = random.Random("%d-cameras" % a.seed), random.Random("%d-blur" % a.seed)
    rng_path = random.Random("%d-path" % a.seed)  # the curved / shaky shapes; rng_blur draws as for linear
    mats = make_cameras(a.views, rng_cam, a.layout)
    old_path = a.motion_path == "linear" and a.pose_at == "start"  # two keyframes, as before these options
    steps = PATH_MOTION_STEPS.get(a.motion_path, 1)
    n_keys = 2 ** steps + 1
    if not old_path:
        co.cycles.motion_steps = steps
    depsgraph = bpy.context.evaluated_depsgraph_get()
    H, W = a.height, a.width
    rows, motion, defocus = [], [], []
    max_rot = math.radians(a.max_rot_deg)
    for i, m in enumerate(mats):
        d = view_depths(m, a, depsgraph)
        lo, hi = np.percentile(d, 0.5), np.percentile(d, 99.5)
        rows.append(llff_pose_row(m, H, W, a.focal_px, 0.9 * lo, 1.1 * hi))
        # Every view draws its blur (held views too), so a view's blur does not
        # depend on --hold.
        mo = {"rot_rad": [rng_blur.uniform(-max_rot, max_rot) for _ in range(3)],
              "trans_cam": [rng_blur.uniform(-a.max_trans, a.max_trans) for _ in range(3)]}
        de = {"focus_distance": rng_blur.uniform(lo, hi), "fstop": a.fstop}
        if not old_path:
            f, params = draw_path(a.motion_path, mo["rot_rad"] + mo["trans_cam"], max_rot, a.max_trans, rng_path)
            keys = path_keys(f, n_keys, a.pose_at)
            mo = {"rot_rad": keys[-1][1:4], "trans_cam": keys[-1][4:7], "path": a.motion_path, "pose_at": a.pose_at,
                  "keys": keys, "params": params}
        held = i % a.hold == 0
        motion.append(None if held else mo)
        defocus.append(None if held else de)
    pb = np.stack(rows)
    print("%s: scene and %d camera depth ranges ready in %.1f s" % (PROG, a.views, time.time() - t0), flush=True)
    names = ["%03d.png" % i for i in range(a.views)]
    n_blur = sum(m is not None for m in motion)
    total, done = a.views + 2 * n_blur, 0

    def progress(what, i, t):
        nonlocal done
        done += 1
        print("%s: [%d/%d] %s %s  %.1f s" % (PROG, done, total, what, names[i], time.time() - t), flush=True)

    sc = bpy.context.scene
    cam = co.data
    sc.render.use_motion_blur = False
    cam.dof.use_dof = False
    for i, m in enumerate(mats):
        t = time.time()
        sc.cycles.seed = a.seed * 1000 + i
        set_static(co, m)
        render_to(os.path.join(tmp, "sharp_all"), names[i])
        progress("sharp", i, t)
    sc.render.use_motion_blur = True
    for i, m in enumerate(mats):
        if motion[i] is None:
            continue
        t = time.time()
        sc.cycles.seed = a.seed * 1000 + i
        if old_path:
            set_motion(co, m, motion_end_pose(m, motion[i]["rot_rad"], motion[i]["trans_cam"]))
        else:
            set_path(co, m, motion[i]["keys"])
        render_to(os.path.join(tmp, "motion"), names[i])
        progress("motion", i, t)
    sc.render.use_motion_blur = False
    cam.dof.use_dof = True
    cam.dof.aperture_fstop = a.fstop
    for i, m in enumerate(mats):
        if defocus[i] is None:
            continue
        t = time.time()
        sc.cycles.seed = a.seed * 1000 + i
        set_static(co, m)
        cam.dof.focus_distance = defocus[i]["focus_distance"]
        render_to(os.path.join(tmp, "defocus"), names[i])
        progress("defocus", i, t)
    # Sharp views of the blurry sets are the sharp renders themselves.
    for sub, blur in (("motion", motion), ("defocus", defocus)):
        for i in range(a.views):
            if blur[i] is None:
                for d in ("images_1", "images_2"):
                    shutil.copyfile(os.path.join(tmp, "sharp_all", d, names[i]), os.path.join(tmp, sub, d, names[i]))
        save_npy(os.path.join(tmp, sub, "poses_bounds.npy"), pb)
        open(os.path.join(tmp, sub, "hold=%d" % a.hold), "w").close()
    meta = {"seed": a.seed, "W": W, "H": H, "spp": a.spp, "views": a.views, "hold": a.hold,
            "motion": motion, "defocus": defocus,
            "layout": a.layout, "motion_path": a.motion_path, "pose_at": a.pose_at,
            "focal_px": a.focal_px, "max_rot_deg": a.max_rot_deg, "max_trans": a.max_trans,
            "generator": "tools/blender/make_blur_scene.py, Blender %s Cycles CPU" % bpy.app.version_string,
            "motion_blur": ("Cycles camera motion blur, shutter 1 frame from the view's pose (frame 1) to the "
                            "perturbed pose (frame 2); rotation about, translation along the Blender camera axes "
                            "(x right, y up, z back)") if old_path else
                           ("Cycles camera motion blur, shutter 1 frame (frames 1 to 2), camera keyframed at %d "
                            "sub-frame times 1 + s (motion[i].keys: [s, rx, ry, rz, tx, ty, tz], offsets from the "
                            "view's pose, rotation Rz Ry Rx about and translation along the Blender camera axes "
                            "x right, y up, z back), linear in between; the view's pose is the path's %s; "
                            "rot_rad / trans_cam: the offset at the end of the exposure" % (n_keys, a.pose_at)),
            "defocus_blur": "Cycles thin lens, 36 mm sensor, focus distance uniform in the view's 0.5..99.5 "
                            "percentile depth range",
            "bounds": "0.9 x / 1.1 x the 0.5 / 99.5 percentiles of z-depth over a grid of pixel centres",
            "seconds": round(time.time() - t0, 1)}
    with open(os.path.join(tmp, "render_meta.json"), "w") as f:
        json.dump(meta, f, indent=1)
        f.write("\n")
    finish_out(out, tmp)
    print("%s: wrote %s (%d views, %dx%d, %d spp) in %.1f s" % (PROG, out, a.views, W, H, a.spp, time.time() - t0),
          flush=True)


if __name__ == "__main__":
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    try:
        main(argv)
    except UsageError as e:
        print("%s: %s" % (PROG, e), file=sys.stderr, flush=True)
        sys.exit(2)
    except SystemExit:
        raise
    except Exception as e:  # one line, not a traceback, for the caller
        print("%s: %s: %s" % (PROG, type(e).__name__, e), file=sys.stderr, flush=True)
        sys.exit(1)
