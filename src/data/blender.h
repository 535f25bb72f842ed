/* Blender / instant-ngp scenes: the NeRF synthetic layout (transforms_train.json
 * and transforms_test.json, as NeRF's load_blender_data) or one instant-ngp
 * transforms.json (fl_x/fl_y/cx/cy, split every llffhold-th frame). */
#ifndef DN_BLENDER_H
#define DN_BLENDER_H
#include "../core/err.h"
#include "scene.h"

typedef struct {
    int half_res;    /* halve the images (area filter, before compositing, as NeRF) and the intrinsics */
    int white_bkgd;  /* composite RGBA on white (rgb a + 1 - a); else drop alpha (NeRF: images[..., :3]) */
    int testskip;    /* NeRF layout: every testskip-th test frame (0 or 1: all); train frames are all kept */
    int llffhold;    /* transforms.json: test = every llffhold-th frame (sorted by file_path); 0: no test views */
    int load_images; /* 0: cameras and sizes only (every image's header is still checked) */
} BlenderOptions;

/* Fills s (s->format "blender" or "instant-ngp", ndc_ok 0, bds NULL). NeRF
 * layout: near 2, far 6 (run_nerf.py); transforms.json: near = far = -1 (unknown).
 * Errors name the file and the field (frames[3].transform_matrix, ...). */
int blender_load(const char *datadir, const BlenderOptions *opt, Scene *s, DnErr *err);

/* 1 if datadir holds transforms_train.json or transforms.json. */
int blender_is_scene(const char *datadir);

/* NeRF's pose_spherical(theta, phi, radius) (degrees), as a 3x4 camera-to-world. */
void blender_pose_spherical(double theta_deg, double phi_deg, double radius, double *c2w);

#endif
