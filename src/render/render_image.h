/* Rendering a whole view: one plain ray per pixel (the DSK is a training-time
 * model of the blur and is not used), tone-mapped, as the published test renders. */
#ifndef DN_RENDER_IMAGE_H
#define DN_RENDER_IMAGE_H
#include "../model/tonemap.h"
#include "render_rays.h"

#define RENDER_CHUNK_MAX 4096
/* The chunk of rays to allocate a RenderWork for (render_work_alloc) to render views. */
int render_chunk_rays(const RenderSetup *s);

/* c2w: 3x4; K: 3x3 row-major; work: allocated for the setup (any capacity).
 * rgb: H x W x 3 tone-mapped colour; depth (may be NULL): H x W NDC/metric depth.
 * 0, or -1 when out of memory (nothing rendered). */
int render_image(const RenderSetup *s, const Tonemap *tm, const real *P, RenderWork *work, const real *c2w,
                 const double *K, int H, int W, float *rgb, float *depth);
/* The same, calling stop() (if non-NULL) before each chunk of rays (the work's
 * capacity, at most RENDER_CHUNK_MAX; a fraction of a second): when it returns non-zero, render_image_until returns 1
 * at once, rgb and depth then incomplete. 0: the whole view was rendered; -1: out of
 * memory for the tone curve's work, nothing rendered. */
int render_image_until(const RenderSetup *s, const Tonemap *tm, const real *P, RenderWork *work, const real *c2w,
                       const double *K, int H, int W, float *rgb, float *depth, int (*stop)(void));

#endif
