/* Rendering rays with the hash backbone: march the ray at a fixed step in t,
 * skip samples in empty cells of the occupancy grid, evaluate all kept
 * samples as one structure-of-arrays batch, composite front to back with
 * early termination (transmittance < 1e-4), and in NDC a final sample at the
 * far end with alpha 1 (as the published renderer's last sample; a box has
 * none, so the background shows behind the scene). Backward reaches
 * each ray's origin and direction through sample positions, interval lengths
 * (|d|), the NDC map and the view direction. Called through render_forward /
 * render_backward when RenderSetup.hash is set. */
#ifndef DN_HASH_RENDER_H
#define DN_HASH_RENDER_H
#include "../model/hash_field.h"
#include "render_rays.h"

typedef struct HashRenderWork {
    int R, per_ray, N;             /* ray capacity, max samples per ray, sample capacity */
    int *count, *used, *off;       /* per ray: kept samples, samples composited, first sample */
    real *t, *pts, *sh_s, *sigma, *rgb; /* per sample */
    real *dsigma, *drgb, *dpts, *dsh_s;
    real *sh, *dsh;                /* per ray: SH of the view direction */
    real *ray_T;                   /* per ray: transmittance left */
    real *noise;                   /* per sample (training): raw density noise */
    int total;                     /* samples in the last forward */
    HashFieldWork fw;
} HashRenderWork;

int hash_render_alloc(RenderWork *w, const RenderSetup *s, int R, int for_training);
void hash_render_free(RenderWork *w);
void hash_render_forward(const RenderSetup *s, const real *P, RenderWork *w, int nr, const real *o, const real *d,
                         const RenderRng *rng);
void hash_render_backward(const RenderSetup *s, const real *P, real *G, RenderWork *w, int nr, const real *o,
                          const real *d, const real *drgb, real *d_o, real *d_d);

#endif
