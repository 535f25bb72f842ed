/* Rendering a chunk of rays with the published NeRF pipeline (mlp backbone):
 * viewdir = d/|d| (world); NDC map (forward-facing scenes); N_samples stratified
 * depths through the coarse MLP; N_importance depths from sample_pdf (not
 * differentiated, as published) merged and sorted with the coarse ones through
 * the fine MLP. Backward goes all the way to each ray's world origin and
 * direction (sample positions, NDC map, interval lengths, view direction), which
 * is how the DSK learns. */
#ifndef DN_RENDER_RAYS_H
#define DN_RENDER_RAYS_H
#include <stdint.h>
#include "../model/nerf_mlp.h"
#include "volume.h"

struct HashField;
struct PropField;
struct OccGrid;
struct HashRenderWork;

typedef struct {
    const NerfMlp *coarse, *fine; /* fine NULL when N_importance == 0 */
    /* hash backbone (non-NULL field): one marched rendering, no coarse/fine */
    const struct HashField *hash;
    const struct OccGrid *occ;    /* empty-space skipping; NULL: none */
    double march_step;            /* step in t (NDC t in [0,1], or scene units) */
    /* proposal sampler (non-NULL prop): prop_samples bins of the proposal field
     * over [near, far] place prop_fine samples of the field (no marching, no
     * occupancy grid, no train_early_stop) */
    const struct PropField *prop;
    int prop_samples, prop_fine;
    double prop_padding;          /* added to every bin's weight before sampling */
    int train_early_stop;         /* training: probe densities first, evaluate no sample behind T < 1e-4 */
    int N_samples, N_importance;
    int multires, multires_views, use_viewdirs;
    int ndc;                      /* map rays to NDC (near plane 1) */
    double H, W, focal;           /* for the NDC map */
    double near, far;             /* sampling range (0, 1 in NDC) */
    int lindisp;
    VolumeOpts vol;               /* rmnear set only at test time */
    int perturb;                  /* stratified jitter (training) */
    double raw_noise_std;         /* density noise (training) */
} RenderSetup;

/* Per-chunk buffers, allocated once for a capacity of R rays. */
typedef struct {
    int R, S, Nf, in_dim, vdim;
    real *v, *on, *dn;               /* R x 3: view dir, NDC origin, NDC direction */
    real *vemb;                      /* R x vdim */
    real *zc, *zf, *zs;              /* R x S, R x Nf, R x N_importance (before merging) */
    real *pts;                       /* R x Nf x 3 (reused for both passes) */
    real *inp_c, *inp_f;             /* R x S x in_dim, R x Nf x in_dim */
    real *act_c, *act_f;
    real *raw_c, *raw_f;             /* R x S x 4, R x Nf x 4 */
    real *cache_c, *cache_f;
    real *w_c, *w_f;                 /* weights */
    real *noise_c, *noise_f;         /* R x S, R x Nf */
    real *u;                         /* R x max(S, N_importance) uniforms */
    real *rgb_c, *rgb_f;             /* R x 3 */
    real *depth_c, *depth_f, *acc_c, *acc_f; /* R */
    real *draw, *dinp, *scratch;     /* backward, sized for the fine pass */
    real *dpts, *dvemb_acc, *don, *ddn, *dv; /* backward per ray */
    int noise_used;                  /* the last forward drew density noise */
    struct HashRenderWork *hw;       /* hash backbone buffers */
    int need_ray_grad;               /* set before a training forward whose backward wants d o, d d */
    /* hash backbone: weight of each ray's distortion loss in the backward
     * (0: off; set by the caller before render_backward) */
    real dist_scale;
    /* hash backbone with a proposal field: weight of each ray's interlevel loss
     * in the backward (0: the proposal field gets no gradient) */
    real prop_scale;
} RenderWork;

int render_work_alloc(RenderWork *w, const RenderSetup *s, int R, int for_training);
void render_work_free(RenderWork *w);

/* Randomness of a training step: every draw is keyed by (seed, step, global ray id). */
typedef struct {
    uint64_t seed, step;
    int64_t ray_base; /* global id of ray 0 of the chunk */
} RenderRng;

/* Forward for nr <= R rays with world origins o and directions d (nr x 3).
 * rng NULL: deterministic (test time: no jitter, no noise, det sample_pdf).
 * Results: w->rgb_f (fine, or coarse if no fine) and w->rgb_c, depth, acc. */
void render_forward(const RenderSetup *s, const real *P, RenderWork *w, int nr, const real *o, const real *d,
                    const RenderRng *rng);
/* The rendered colour of the final pass (fine, or coarse when there is none). */
const real *render_final_rgb(const RenderSetup *s, const RenderWork *w);
const real *render_final_depth(const RenderSetup *s, const RenderWork *w);

/* Backward from d(final rgb) and d(coarse rgb) (nr x 3; drgb_c ignored without a
 * fine pass). Accumulates parameter gradients into G and writes d o, d d (nr x 3;
 * may be NULL when not needed). */
void render_backward(const RenderSetup *s, const real *P, real *G, RenderWork *w, int nr, const real *o,
                     const real *d, const real *drgb_final, const real *drgb_c, real *d_o, real *d_d);
/* render_backward in two calls. Where render_concurrent_chunks(s) is 1 (the hash
 * backbone), _local writes only w and so may run for chunks of rays in works of
 * their own at the same time; _finish then adds a chunk's gradients into G and
 * writes d o, d d, chunk after chunk in a fixed order (the bits of render_backward
 * chunk after chunk). Elsewhere _local is the whole backward and _finish nothing. */
int render_concurrent_chunks(const RenderSetup *s);
void render_backward_local(const RenderSetup *s, const real *P, real *G, RenderWork *w, int nr, const real *o,
                           const real *d, const real *drgb_final, const real *drgb_c, real *d_o, real *d_d);
void render_backward_finish(const RenderSetup *s, const real *P, real *G, RenderWork *w, int nr, const real *o,
                            const real *d, real *d_o, real *d_d);

#endif
