/* The fast backbone's radiance field (instant-ngp NeRF network): position ->
 * hash encoding -> density MLP (16 outputs; density = trunc_exp(first)) and
 * [SH(view dir), other 15 outputs] -> colour MLP -> rgb activation (linear
 * colour; sigmoid as instant-ngp, or the published rgb_activate exp / none).
 * Positions are mapped from the box [lo, hi] (the NDC cube, or a scene box)
 * to [0,1]^3. Backward reaches positions and view directions (for the DSK). */
#ifndef DN_HASH_FIELD_H
#define DN_HASH_FIELD_H
#include <stddef.h>
#include "hashgrid.h"
#include "tiny_mlp.h"

/* The colour MLP's output activation (the published rgb_activate). */
typedef enum { HASH_RGB_SIGMOID = 0, HASH_RGB_EXP, HASH_RGB_NONE } HashRgbAct;

typedef struct HashField {
    HashGrid grid;
    TinyMlp density, color;
    int sh_degree, sh_dim, geo_dim; /* geo_dim: density outputs (first is density) */
    HashRgbAct rgb_act;
    double lo[3], hi[3];
    /* coarse-to-fine (BARF-style): level l's features are scaled by level_w[l]
     * (all 1 unless hash_field_set_anneal lowered them) */
    real level_w[HASH_MAX_LEVELS];
    int annealed; /* some level_w < 1 */
} HashField;

typedef struct {
    int levels, features, log2_size;
    double base_res, finest_res;
    int density_hidden, density_layers, geo_features; /* geo_features outputs besides density */
    int color_hidden, color_layers, sh_degree;
    double lo[3], hi[3];
    HashRgbAct rgb_act;
} HashFieldOptions;

void hash_field_register(HashField *f, ParamSet *ps, const HashFieldOptions *o);
/* Coarse-to-fine progress t in [0, 1]: with a = 1 + (L - 1) t, level l gets the
 * weight (1 - cos(pi clamp(a - l, 0, 1))) / 2 (level 0 always 1, every level at
 * t = 1), as BARF's positional-encoding schedule. */
void hash_field_set_anneal(HashField *f, double t);
void hash_field_init(const HashField *f, real *P, uint64_t seed, uint64_t stream);

/* Per-sample work buffers for n samples. */
typedef struct {
    int cap;
    real *x01, *enc, *dfdx, *act_d, *geo, *cin, *act_c, *craw;
    real *denc, *dgeo, *dcin, *scratch, *scratch_c, *dx01; /* scratch: the density MLP's, scratch_c the colour's */
} HashFieldWork;
int hash_field_work_alloc(HashFieldWork *w, const HashField *f, int cap, int for_training);
void hash_field_work_free(HashFieldWork *w);

/* pts: n x 3 (box coordinates); sh: per-sample SH rows (n x sh_dim, stride ldsh) of the
 * view directions (the caller encodes once per ray). Outputs sigma (n), rgb (n x 3).
 * noise: NULL, or n values added to the raw density before its activation (the
 * published raw_noise_std; with trunc_exp it scales sigma by exp(noise)); the
 * backward then differentiates the noisy density. */
void hash_field_forward(const HashField *f, const real *P, HashFieldWork *w, const real *pts, int n, const real *sh,
                        int ldsh, const real *noise, real *sigma, real *rgb, int need_dx);
/* hash_field_forward in two halves: the density (encoding, density MLP, noise)
 * of n samples, then the colour of n rows whose density-MLP outputs are rows
 * rows[i] of the first half (NULL: row i), with SH row i of sh. Between the
 * two the caller may drop samples it does not need the colour of (inference:
 * those behind the point where the ray turned opaque). */
void hash_field_forward_density(const HashField *f, const real *P, HashFieldWork *w, const real *pts, int n,
                                const real *noise, real *sigma, int need_dx);
void hash_field_forward_color(const HashField *f, const real *P, HashFieldWork *w, const int *rows, int n,
                              const real *sh, int ldsh, real *rgb);
/* Only the density (for the occupancy grid): pts in [0,1]^3 already. */
void hash_field_density01(const HashField *f, const real *P, HashFieldWork *w, const real *p01, int n, real *sigma);
/* Only the density, pts in box coordinates (mapped as hash_field_forward does). */
void hash_field_density(const HashField *f, const real *P, HashFieldWork *w, const real *pts, int n, real *sigma);
/* From d sigma (n), d rgb (n x 3): parameter gradients into G; d pts (n x 3, overwritten)
 * if dpts is non-NULL; d sh (n x sh_dim, stride lddsh, overwritten) if dsh is non-NULL. */
void hash_field_backward(const HashField *f, const real *P, real *G, HashFieldWork *w, const real *pts, int n,
                         const real *sh, int ldsh, const real *sigma, const real *rgb, const real *dsigma,
                         const real *drgb, real *dpts, real *dsh, int lddsh);
/* hash_field_backward in two halves: _local writes only w (the MLPs' products,
 * d sh, d enc; nothing into G), so chunks of samples in works of their own may
 * run it concurrently; _finish then adds the chunk's gradients into G (the MLPs',
 * then the tables') and writes d pts (if non-NULL). Called in the same order as
 * hash_field_backward's steps they give its bits. */
void hash_field_backward_local(const HashField *f, const real *P, HashFieldWork *w, int n, const real *rgb,
                               const real *dsigma, const real *drgb, real *dsh, int lddsh);
void hash_field_backward_finish(const HashField *f, const real *P, real *G, HashFieldWork *w, int n, real *dpts);

#endif
