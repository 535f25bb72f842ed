/* Rendering rays with the hash backbone: march the ray at a fixed step in t,
 * skip samples in empty cells of the occupancy grid (or, with a proposal
 * field, place prop_fine samples where its weights are: render/proposal.h;
 * each sample keeps its own interval length), evaluate all kept
 * samples as one structure-of-arrays batch, composite front to back with
 * early termination (transmittance < 1e-4; in training, with train_early_stop,
 * a density-only probe cuts the batch there first), and in NDC a final sample at the
 * far end with alpha 1 (as the published renderer's last sample; a box has
 * none, so the background shows behind the scene). Backward reaches
 * each ray's origin and direction through sample positions, interval lengths
 * (|d|), the NDC map and the view direction. Called through render_forward /
 * render_backward when RenderSetup.hash is set. */
#ifndef DN_HASH_RENDER_H
#define DN_HASH_RENDER_H
#include "../model/hash_field.h"
#include "../model/prop_field.h"
#include "render_rays.h"

typedef struct HashRenderWork {
    int R, per_ray, N;             /* ray capacity, max samples per ray, sample capacity */
    int *count, *used, *off;       /* per ray: kept samples, samples composited, first sample */
    unsigned char *far;            /* per ray: its last kept sample is NDC's far end (alpha 1) */
    unsigned char *probe;          /* per ray (training): probed by train_early_stop */
    real *t, *pts, *sh_s, *sigma, *rgb; /* per sample */
    real *dts;                     /* per sample: its interval in t (march_step, or the proposal's) */
    real *dsigma, *drgb, *dpts, *dsh_s;
    real *sh, *dsh;                /* per ray: SH of the view direction */
    real *ray_T;                   /* per ray: transmittance left */
    real *noise;                   /* per sample (training): raw density noise */
    real *dist;                    /* per ray (training): distortion loss of the last backward with dist_scale > 0 */
    /* inference rounds only: per sample its weight, per ray its first colour row
     * (coff[nr]: the round's colour rows), per colour row its density row */
    real *wk;
    int *coff, *rows;
    /* proposal sampler (RenderSetup.prop): P0 bins per ray; per bin its point,
     * density and weight; training: d weight, d density; per fine sample its
     * weight; per ray the interlevel loss of the last backward */
    int P0;
    real *p_pts, *p_sigma, *p_w, *p_dw, *p_ds, *wf, *il;
    PropFieldWork pw;
    int total;                     /* samples in the last forward */
    int probe_total;               /* training: density-only samples of the last forward's probe */
    HashFieldWork fw;
} HashRenderWork;

int hash_render_alloc(RenderWork *w, const RenderSetup *s, int R, int for_training);
void hash_render_free(RenderWork *w);
void hash_render_forward(const RenderSetup *s, const real *P, RenderWork *w, int nr, const real *o, const real *d,
                         const RenderRng *rng);
/* mip-NeRF 360's distortion loss of each ray of the last forward, on the
 * composited samples, with depths normalised to [0, 1] over [near, far]:
 * L = sum_ij w_i w_j |m_i - m_j| + 1/3 sum_i w_i^2 s_i (s = the step; 0 for
 * NDC's far-end sample). It pulls each ray's weight into one short interval:
 * fewer floaters and no semi-transparent haze. out: nr values. */
void hash_render_distortion(const RenderSetup *s, const RenderWork *w, int nr, real *out);
/* Backward; with w->dist_scale > 0 it adds dist_scale x d L / d(density) of
 * every ray (and stores each ray's L in hw->dist); with a proposal field and
 * w->prop_scale > 0, prop_scale x the interlevel loss's gradient into the
 * proposal field's parameters (each ray's loss in hw->il). */
void hash_render_backward(const RenderSetup *s, const real *P, real *G, RenderWork *w, int nr, const real *o,
                          const real *d, const real *drgb, real *d_o, real *d_d);
/* hash_render_backward in two halves (the same bits in sequence): _local writes
 * only w (ray_grad: d o / d d will be wanted), so chunks of rays in works of their
 * own may run it concurrently; _finish adds the chunk's gradients into G and writes
 * d o, d d. */
void hash_render_backward_local(const RenderSetup *s, const real *P, RenderWork *w, int nr, const real *drgb,
                                int ray_grad);
void hash_render_backward_finish(const RenderSetup *s, const real *P, real *G, RenderWork *w, int nr, const real *o,
                                 const real *d, real *d_o, real *d_d);

#endif
