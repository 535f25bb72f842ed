/* Volume rendering of one ray (published raw2outputs of Deblur-NeRF):
 * c_i = rgb_act(raw_i[0:3]); sigma_i = sigma_act(raw_i[3] + noise_i) for i < S-1;
 * delta_i = (z_{i+1} - z_i) |d|; alpha_i = 1 - exp(-sigma_i delta_i); alpha_{S-1} = 1;
 * w_i = alpha_i prod_{j<i} (1 - alpha_j + 1e-10); rgb = sum w c (+ 1 - acc if white_bkgd);
 * depth = sum w z; acc = sum w. */
#ifndef DN_VOLUME_H
#define DN_VOLUME_H
#include "../core/real.h"

typedef enum { RGB_ACT_SIGMOID = 0, RGB_ACT_EXP, RGB_ACT_NONE } RgbAct;
typedef enum { SIGMA_ACT_RELU = 0, SIGMA_ACT_EXP, SIGMA_ACT_SOFTPLUS } SigmaAct;

typedef struct {
    RgbAct rgb_act;
    SigmaAct sigma_act;
    int white_bkgd;
    real rmnear; /* > 0: sigma_i = 0 where z_{i+1} <= rmnear (render_rmnearplane / 128, test time) */
} VolumeOpts;

/* Floats of per-ray cache that backward needs (S samples). */
int volume_cache_floats(int S);
/* raw: S x 4; z: S; d: ray direction (3) used for |d|; noise: S-1 or NULL.
 * Outputs rgb (3), depth, acc, weights (S); cache for backward. */
void volume_forward(const VolumeOpts *o, const real *raw, const real *z, const real *d, int S,
                    const real *noise, real *rgb, real *depth, real *acc, real *weights, real *cache);
/* From d rgb (3), d depth, d weights (S, or NULL), writes d raw (S x 4) and ADDS d |d|
 * contributions into dd (3). z is treated as constant. */
void volume_backward(const VolumeOpts *o, const real *raw, const real *z, const real *d, int S,
                     const real *noise, const real *cache, const real *drgb, real ddepth,
                     const real *dweights, real *draw, real *dd);

#endif
