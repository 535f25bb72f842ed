/* Depths along rays: stratified coarse samples and inverse-CDF importance
 * samples (published sample_pdf). Per ray, so callers parallelise over rays. */
#ifndef DN_SAMPLE_H
#define DN_SAMPLE_H
#include "../core/real.h"

/* S depths in [near, far] (linear in depth, or in disparity if lindisp).
 * u: S uniforms in [0,1) for stratified jitter, or NULL for the fixed grid. */
void sample_stratified(int S, real near, real far, int lindisp, const real *u, real *z);
/* bins: nb bin edges (the coarse mids), weights: nb - 1 (coarse weights[1:-1]);
 * N samples; u: N uniforms, or NULL for det (u = linspace(0, 1, N)). */
void sample_pdf(const real *bins, const real *weights, int nb, int N, const real *u, real *samples);
/* Sorts the union of a (na) and b (nb) into out (na + nb). */
void merge_sorted_union(const real *a, int na, const real *b, int nb, real *out);

#endif
