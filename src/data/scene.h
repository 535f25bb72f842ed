/* A loaded scene, whatever its format (LLFF, Blender / instant-ngp): views,
 * images, cameras, split and render path. */
#ifndef DN_SCENE_H
#define DN_SCENE_H

typedef struct {
    int n;                  /* views */
    int H, W;
    double focal;           /* = fx (kept for the NDC code, which assumes fx = fy) */
    double fx, fy, cx, cy;  /* intrinsics in pixels (LLFF: focal, focal, W/2, H/2) */
    double near, far;       /* the loader's sampling bounds when not in NDC; < 0: unknown */
    int ndc_ok;             /* 1: forward-facing, NDC applies (LLFF); 0: rays in world space (Blender) */
    const char *format;     /* "llff", "blender" (NeRF synthetic) or "instant-ngp" */
    double *poses;          /* n x 3 x 4 camera-to-world, OpenGL axes [right, up, back] */
    double *bds;            /* n x 2 depth bounds (LLFF, scaled); NULL for Blender */
    float *images;          /* n x H x W x 3 in [0, 1] */
    char **names;           /* n image file names */
    int n_render;
    double *render_poses;   /* n_render x 3 x 4: the spiral (LLFF) or circle (Blender) path */
    int n_train, n_test;
    int *i_train, *i_test;  /* LLFF: test = arange(n)[::llffhold], train = the rest */
} Scene;

void scene_free(Scene *s);

#endif
