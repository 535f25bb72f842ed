/* LLFF scenes as the published load_llff_data (recenter, bd_factor 0.75, no
 * spherify): poses_bounds.npy (N x 17) + images_<factor>/ (sorted png/jpg). */
#ifndef DN_LLFF_H
#define DN_LLFF_H
#include "../core/err.h"

typedef struct {
    int n;                  /* views */
    int H, W;
    double focal;           /* focal / factor */
    double *poses;          /* n x 3 x 4 camera-to-world after reorder, rescale, recentre */
    double *bds;            /* n x 2, scaled */
    float *images;          /* n x H x W x 3 in [0, 1] */
    char **names;           /* n image file names */
    int n_render;
    double *render_poses;   /* n_render x 3 x 4: the spiral path */
    int n_train, n_test;
    int *i_train, *i_test;  /* test = arange(n)[::llffhold], train = the rest */
} Scene;

typedef struct {
    int factor;                     /* 0 or 1: images/ or images_1 (see README) */
    int llffhold;                   /* > 0 */
    double render_focuspoint_scale; /* 1 */
    double render_radius_scale;     /* 1 */
    int load_images;                /* 0: poses only (H, W still read from the first image) */
} LlffOptions;

int llff_load(const char *datadir, const LlffOptions *opt, Scene *s, DnErr *err);
void scene_free(Scene *s);

#endif
