/* One training step's loss and gradients (published NeRFAll.forward in
 * training mode + the loss of run_nerf.py): DSK rays per pixel (from
 * kernel_start_iter on) or one plain ray; coarse and fine renders blended with
 * the kernel weights in linear space, tone-mapped, compared with the blurry
 * pixel; loss = mse(fine) + mse(coarse) + align_weight * align (for paired
 * random estimates, blur_pair_split, the error product replaces the mse). Pixels are
 * processed in chunks whose activations are freed after their backward, so
 * memory does not grow with N_rand. */
#ifndef DN_STEP_H
#define DN_STEP_H
#include <stdint.h>
#include "model.h"

typedef struct {
    int B;
    const int *img_idx;   /* view of each pixel */
    const real *px, *py;  /* pixel centres (column + 0.5, row + 0.5) */
    const real *target;   /* B x 3 */
} PixelBatch;

typedef struct {
    const real *poses;    /* num_img x 3 x 4 camera-to-world */
    double H, W;
    double K[9];
} Cameras;

typedef struct {
    double loss, mse, mse0, align, psnr;
    double dist; /* distortion loss, mean over the step's rays (0 when off) */
    double interlevel; /* proposal sampler: interlevel loss, mean over the step's rays (0 without) */
    double diff;       /* diff_loss: mean over pairs and channels of the squared difference error (0: off) */
    int used_kernel, used_align;
    long long rays, samples; /* rendered in the step (samples: field evaluations) */
    long long samples_used; /* hash backbone: samples before early termination */
    long long samples_probe; /* hash backbone: density-only samples of train_early_stop's probe */
} StepStats;

/* One chunk of pixels in flight: its rays' render work and buffers. */
typedef struct {
    RenderWork rw;
    real *o, *d, *d_o, *d_d, *drgb_f, *drgb_c;        /* R x 3 */
    int p0, np, nr;                                   /* first pixel, pixels, rays */
} StepChunk;

typedef struct {
    int Bmax, P, px_chunk; /* P: the most rays per pixel; px_chunk: the most pixels per chunk */
    int R;                 /* rays per chunk */
    /* chunks rendered at once where the renderer lets chunks run concurrently
     * (render_concurrent_chunks; up to 2 per thread), else 1 */
    int nw;
    int Rc; /* rays of the largest chunk (step_chunk_rays_max): the chunk works' capacity */
    StepChunk *ch;
    real *blur_act, *rays, *kw, *drays, *dkw;          /* B x P x ...: the blur model's */
    real *lin, *lin0, *y, *y0, *dy, *dy0, *dlin, *dlin0, *tm_act, *tm_act0; /* px_chunk x 3 */
    real *rgb, *rgb0;                                 /* B x 3: the step's tone-mapped outputs */
    /* the two estimates of paired blur models (blur_pair_split): px_chunk x 3, pw_inv px_chunk */
    real *p_lin[2], *p_lin0[2], *p_y[2], *p_y0[2], *p_dy[2], *p_dy0[2], *p_dlin[2], *p_dlin0[2], *p_act[2], *p_act0[2];
    real *pw_inv[2];
} StepWork;

/* netchunk: samples per chunk (sets how many pixels are rendered at once). */
/* The rays per chunk R and the most pixels per chunk (step_work_alloc's sizes). */
void step_chunk_size(const Model *m, int Bmax, int netchunk, int *R, int *px_chunk);
int step_work_alloc(StepWork *w, const Model *m, int Bmax, int netchunk);
/* Rays of the largest chunk train_step_grad forms for batches up to Bmax (the works' capacity). */
int step_chunk_rays_max(const Model *m, int Bmax, int netchunk);
/* Chunks step_work_alloc renders at once with this many threads (StepWork.nw). */
int step_chunk_works(const Model *m, int Bmax, int netchunk, int threads);
void step_work_free(StepWork *w);

/* Zeroes the gradients, computes loss and gradients into m->ps.grad.
 * step: 0-based global step (iteration = step + 1 as published). rng_on: draw
 * jitter/perturb/noise from (seed, step); off: deterministic (golden tests). */
void train_step_grad(Model *m, const Cameras *cam, const PixelBatch *b, long long step, uint64_t seed, int rng_on,
                     StepWork *w, StepStats *st);

#endif
