/* Rendering a whole view: one plain ray per pixel (the DSK is a training-time
 * model of the blur and is not used), tone-mapped, as the published test renders. */
#ifndef DN_RENDER_IMAGE_H
#define DN_RENDER_IMAGE_H
#include "../model/tonemap.h"
#include "render_rays.h"

/* c2w: 3x4; K: 3x3 row-major; work: allocated for the setup (any capacity).
 * rgb: H x W x 3 tone-mapped colour; depth (may be NULL): H x W NDC/metric depth. */
void render_image(const RenderSetup *s, const Tonemap *tm, const real *P, RenderWork *work, const real *c2w,
                  const double *K, int H, int W, float *rgb, float *depth);

#endif
