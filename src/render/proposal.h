/* The proposal sampler's per-ray arithmetic (mip-NeRF 360, nerfacto): P bins of
 * equal width over [t0, t1] with the proposal field's densities -> weights ->
 * a histogram (each bin padded, so no part of the ray is left out) -> N intervals of the main field by inverse transform sampling; and
 * the interlevel loss that teaches the proposal field to bound the main
 * field's weights (no gradient reaches the main field). Written over one ray;
 * the renderer runs them per ray in parallel. */
#ifndef DN_PROPOSAL_H
#define DN_PROPOSAL_H
#include "../core/real.h"

/* most proposal bins (config prop_samples) */
#define PROP_MAX_BINS 1024

/* w_i = T_i alpha_i, alpha_i = 1 - exp(-sigma_i x), x = bin width x |d|. */
void prop_weights(const real *sigma, int P, real x, real *w);
/* N intervals from the histogram of w + pad over the P bins [t0 + i D, t0 + (i+1) D]
 * (D = (t1 - t0) / P; pad: nerfstudio's histogram_padding): N + 1 edges at the quantiles u_j = (j + jit) / (N + 1)
 * (jit in [0, 1): training; 0.5 at test). Outputs each interval's midpoint t
 * and length dt (N each; sorted, contiguous). */
void prop_resample(const real *w, int P, double pad, double t0, double t1, int N, double jit, real *t, real *dt);
/* Interlevel loss of one ray: fine intervals [t_k - dt_k / 2, t_k + dt_k / 2]
 * with weights wf (k < n), proposal weights wp over the P bins:
 * L = sum_k max(0, wf_k - B_k)^2 / (wf_k + eps), B_k = sum of wp over the bins
 * the interval overlaps (the outer bound). Adds scale x d L / d wp to dwp
 * (wf is held constant: a stop-gradient) and returns L. */
double prop_interlevel(const real *t, const real *dt, const real *wf, int n, const real *wp, int P, double t0,
                       double t1, double scale, real *dwp);
/* d sigma (P) of the bins from d w (P), for prop_weights' forward. */
void prop_weights_backward(const real *sigma, int P, real x, const real *dw, real *dsigma);

#endif
