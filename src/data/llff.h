/* LLFF scenes as the published load_llff_data (recenter, bd_factor 0.75,
 * optional spherify): poses_bounds.npy (N x 17) + images_<factor>/ (sorted png/jpg). */
#ifndef DN_LLFF_H
#define DN_LLFF_H
#include "../core/err.h"
#include "scene.h"

typedef struct {
    int factor;                     /* 0 or 1: images/ or images_1 (see README) */
    int llffhold;                   /* > 0 */
    double render_focuspoint_scale; /* 1 */
    double render_radius_scale;     /* 1 */
    int load_images;                /* 0: poses only (H, W still read from the first image) */
    int spherify;                   /* published spherify_poses (360-degree captures; with no_ndc) */
} LlffOptions;

int llff_load(const char *datadir, const LlffOptions *opt, Scene *s, DnErr *err);

/* 1 when the smallest near bound is below half the median view's: the
 * smallest sets the NDC scale (bd_factor), so one view's stray near point
 * squashes the whole scene into the far end of the NDC depth range (COLMAP's
 * 2-view points on blurry photos). *view and *ratio (near / median near) say
 * which; 0 and nothing set otherwise. */
int llff_near_outlier(const Scene *s, int *view, double *ratio);

#endif
