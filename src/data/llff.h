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

#endif
