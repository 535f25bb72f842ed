#include "../core/mem.h"
#include "hash_field.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "sh.h"
#include "trunc_exp.h"
#include "../core/vexp.h"


void hash_field_register(HashField *f, ParamSet *ps, const HashFieldOptions *o) {
    memset(f, 0, sizeof *f);
    f->grid.L = o->levels;
    f->grid.F = o->features;
    f->grid.log2T = o->log2_size;
    f->grid.base_res = o->base_res;
    f->grid.finest_res = o->finest_res;
    hashgrid_register(&f->grid, ps, "field.encoding");
    f->geo_dim = 1 + o->geo_features;
    tiny_mlp_register(&f->density, ps, "field.density", f->grid.out_dim, o->density_hidden, o->density_layers,
                      f->geo_dim);
    f->sh_degree = o->sh_degree;
    f->sh_dim = sh_dim(o->sh_degree);
    tiny_mlp_register(&f->color, ps, "field.color", f->sh_dim + o->geo_features, o->color_hidden, o->color_layers, 3);
    memcpy(f->lo, o->lo, sizeof f->lo);
    memcpy(f->hi, o->hi, sizeof f->hi);
    f->rgb_act = o->rgb_act;
    hash_field_set_anneal(f, 1.0);
}

void hash_field_set_anneal(HashField *f, double t) {
    const int L = f->grid.L;
    const double a = 1 + (L - 1) * (t < 0 ? 0 : t > 1 ? 1 : t);
    f->annealed = 0;
    for (int l = 0; l < HASH_MAX_LEVELS; l++) {
        double x = a - l;
        x = x < 0 ? 0 : x > 1 ? 1 : x;
        f->level_w[l] = l < L ? (real)(0.5 * (1 - cos(x * 3.14159265358979323846))) : (real)1;
        if (l < L && f->level_w[l] != 1) f->annealed = 1;
    }
}

/* enc (n rows, stride ld) *= the level weights */
static void scale_levels(const HashField *f, real *enc, int n, int ld) {
    if (!f->annealed) return;
    const int L = f->grid.L, F = f->grid.F;
#pragma omp parallel for schedule(static) if (n > 4096)
    for (int i = 0; i < n; i++)
        for (int l = 0; l < L; l++)
            for (int k = 0; k < F; k++) enc[(size_t)i * ld + l * F + k] *= f->level_w[l];
}

void hash_field_init(const HashField *f, real *P, uint64_t seed, uint64_t stream) {
    hashgrid_init(&f->grid, P, seed, stream);
    tiny_mlp_init(&f->density, P, seed, stream + 1);
    tiny_mlp_init(&f->color, P, seed, stream + 2);
}

int hash_field_work_alloc(HashFieldWork *w, const HashField *f, int cap, int for_training) {
    memset(w, 0, sizeof *w);
    w->cap = cap;
    size_t n = (size_t)cap, E = f->grid.out_dim, cin = f->color.in;
#define A(fl, k) if (!(w->fl = dn_alloc_real(k))) goto fail
    A(x01, n * 3); A(enc, n * E);
    A(act_d, tiny_mlp_act_floats(&f->density, cap));
    A(geo, n * f->geo_dim); A(cin, n * cin);
    A(act_c, tiny_mlp_act_floats(&f->color, cap));
    A(craw, n * 3);
    if (for_training) {
        A(dfdx, n * E * 3);
        A(denc, n * E); A(dgeo, n * f->geo_dim); A(dcin, n * cin); A(dx01, n * 3);
        A(scratch, tiny_mlp_scratch_floats(&f->density, cap)); A(scratch_c, tiny_mlp_scratch_floats(&f->color, cap));
    }
#undef A
    return 0;
fail:
    hash_field_work_free(w);
    return -1;
}

void hash_field_work_free(HashFieldWork *w) {
    real **p[] = {&w->x01, &w->enc, &w->dfdx, &w->act_d, &w->geo, &w->cin, &w->act_c, &w->craw,
                  &w->denc, &w->dgeo, &w->dcin, &w->scratch, &w->scratch_c, &w->dx01};
    dn_free_reals(p, sizeof p / sizeof p[0]);
}

/* Box coordinates -> [0,1]^3 (the encoding's domain). */
static void box_to_unit(const HashField *f, const real *pts, int n, real *x01) {
    real scale[3], lo[3];
    for (int c = 0; c < 3; c++) {
        lo[c] = (real)f->lo[c];
        scale[c] = (real)(1.0 / (f->hi[c] - f->lo[c]));
    }
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; i++)
        for (int c = 0; c < 3; c++) x01[3 * i + c] = (pts[3 * i + c] - lo[c]) * scale[c];
}

/* The density half on points already in [0,1]^3: encoding (and d features / d x
 * into dfdx unless NULL), density MLP, raw noise (NULL: none), sigma. */
static void density_half(const HashField *f, const real *P, HashFieldWork *w, const real *p01, int n,
                         const real *noise, real *sigma, real *dfdx) {
    const int E = f->grid.out_dim, G = f->geo_dim;
    hashgrid_forward(&f->grid, P, p01, n, w->enc, E, dfdx);
    scale_levels(f, w->enc, n, E); /* dfdx stays unscaled: the backward scales d enc instead */
    tiny_mlp_forward(&f->density, P, w->enc, E, n, w->act_d, w->geo, G);
    if (noise) { /* kept: the backward's trunc_exp sees it */
#pragma omp parallel for schedule(static)
        for (int i = 0; i < n; i++) w->geo[(size_t)i * G] += noise[i];
    }
    dn_exp_real(w->geo, n, G, sigma);
}

void hash_field_density01(const HashField *f, const real *P, HashFieldWork *w, const real *p01, int n, real *sigma) {
    density_half(f, P, w, p01, n, NULL, sigma, NULL);
}

void hash_field_density(const HashField *f, const real *P, HashFieldWork *w, const real *pts, int n, real *sigma) {
    box_to_unit(f, pts, n, w->x01);
    hash_field_density01(f, P, w, w->x01, n, sigma);
}

void hash_field_forward_density(const HashField *f, const real *P, HashFieldWork *w, const real *pts, int n,
                                const real *noise, real *sigma, int need_dx) {
    box_to_unit(f, pts, n, w->x01);
    density_half(f, P, w, w->x01, n, noise, sigma, need_dx ? w->dfdx : NULL);
}

void hash_field_forward_color(const HashField *f, const real *P, HashFieldWork *w, const int *rows, int n,
                              const real *sh, int ldsh, real *rgb) {
    const int G = f->geo_dim, C = f->color.in, S = f->sh_dim;
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; i++) {
        real *ci = w->cin + (size_t)i * C;
        memcpy(ci, sh + (size_t)i * ldsh, sizeof(real) * S);
        memcpy(ci + S, w->geo + (size_t)(rows ? rows[i] : i) * G + 1, sizeof(real) * (G - 1));
    }
    tiny_mlp_forward(&f->color, P, w->cin, C, n, w->act_c, w->craw, 3);
    const HashRgbAct act = f->rgb_act;
    const long n3 = 3 * (long)n;
    if (act == HASH_RGB_SIGMOID)
        dn_sigmoid_real(w->craw, n3, rgb);
    else if (act == HASH_RGB_EXP)
        dn_exp_real(w->craw, n3, 1, rgb);
    else
        memcpy(rgb, w->craw, sizeof(real) * (size_t)n3);
}

void hash_field_forward(const HashField *f, const real *P, HashFieldWork *w, const real *pts, int n, const real *sh,
                        int ldsh, const real *noise, real *sigma, real *rgb, int need_dx) {
    hash_field_forward_density(f, P, w, pts, n, noise, sigma, need_dx);
    hash_field_forward_color(f, P, w, NULL, n, sh, ldsh, rgb);
}

void hash_field_backward_local(const HashField *f, const real *P, HashFieldWork *w, int n, const real *rgb,
                               const real *dsigma, const real *drgb, real *dsh, int lddsh) {
    const int E = f->grid.out_dim, G = f->geo_dim, C = f->color.in, S = f->sh_dim;
    /* d craw = d rgb * act'(craw) from the outputs (sigmoid s (1 - s), exp e,
     * none 1), kept in craw's buffer (forward values no longer needed) */
    const HashRgbAct act = f->rgb_act;
#pragma omp parallel for schedule(static)
    for (int i = 0; i < 3 * n; i++)
        w->craw[i] = act == HASH_RGB_SIGMOID ? drgb[i] * rgb[i] * (1 - rgb[i]) : act == HASH_RGB_EXP ? drgb[i] * rgb[i]
                                                                                                      : drgb[i];
    tiny_mlp_backward(&f->color, P, NULL, w->cin, C, n, w->act_c, w->craw, 3, w->dcin, C, w->scratch_c);
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; i++) {
        const real *dci = w->dcin + (size_t)i * C;
        real *dg = w->dgeo + (size_t)i * G;
        double g0 = w->geo[(size_t)i * G];
        dg[0] = dsigma[i] * (real)trunc_exp_grad(g0);
        memcpy(dg + 1, dci + S, sizeof(real) * (G - 1));
        if (dsh) memcpy(dsh + (size_t)i * lddsh, dci, sizeof(real) * S);
    }
    tiny_mlp_backward(&f->density, P, NULL, w->enc, E, n, w->act_d, w->dgeo, G, w->denc, E, w->scratch);
    scale_levels(f, w->denc, n, E); /* d enc = w * d (w enc) */
}

void hash_field_backward_finish(const HashField *f, const real *P, real *Gr, HashFieldWork *w, int n, real *dpts) {
    const int E = f->grid.out_dim;
    tiny_mlp_backward_reduce(&f->color, Gr, n, w->scratch_c);
    tiny_mlp_backward_reduce(&f->density, Gr, n, w->scratch);
    if (dpts) memset(w->dx01, 0, sizeof(real) * 3 * (size_t)n);
    hashgrid_backward(&f->grid, P, Gr, w->x01, n, w->denc, E, dpts ? w->dfdx : NULL, dpts ? w->dx01 : NULL);
    if (dpts) {
        real scale[3];
        for (int c = 0; c < 3; c++) scale[c] = (real)(1.0 / (f->hi[c] - f->lo[c]));
#pragma omp parallel for schedule(static)
        for (int i = 0; i < n; i++)
            for (int c = 0; c < 3; c++) dpts[3 * i + c] = w->dx01[3 * i + c] * scale[c];
    }
}

void hash_field_backward(const HashField *f, const real *P, real *Gr, HashFieldWork *w, const real *pts, int n,
                         const real *sh, int ldsh, const real *sigma, const real *rgb, const real *dsigma,
                         const real *drgb, real *dpts, real *dsh, int lddsh) {
    hash_field_backward_local(f, P, w, n, rgb, dsigma, drgb, dsh, lddsh);
    hash_field_backward_finish(f, P, Gr, w, n, dpts);
    (void)pts;
    (void)sh;
    (void)ldsh;
    (void)sigma;
}
