#include "../core/mem.h"
#include "prop_field.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "trunc_exp.h"
#include "../core/vexp.h"


void prop_field_register(PropField *f, ParamSet *ps, const PropFieldOptions *o) {
    memset(f, 0, sizeof *f);
    f->grid.L = o->levels;
    f->grid.F = 2;
    f->grid.log2T = o->log2_size;
    f->grid.base_res = o->base_res;
    f->grid.finest_res = o->finest_res;
    hashgrid_register(&f->grid, ps, "prop.encoding");
    tiny_mlp_register(&f->mlp, ps, "prop.density", f->grid.out_dim, o->hidden, 1, 1);
    memcpy(f->lo, o->lo, sizeof f->lo);
    memcpy(f->hi, o->hi, sizeof f->hi);
}

void prop_field_init(const PropField *f, real *P, uint64_t seed, uint64_t stream) {
    hashgrid_init(&f->grid, P, seed, stream);
    tiny_mlp_init(&f->mlp, P, seed, stream + 1);
}

int prop_field_work_alloc(PropFieldWork *w, const PropField *f, int cap, int for_training) {
    memset(w, 0, sizeof *w);
    w->cap = cap;
    size_t n = (size_t)cap, E = (size_t)f->grid.out_dim;
#define A(fl, k) if (!(w->fl = dn_alloc_real(k))) goto fail
    A(x01, n * 3); A(enc, n * E); A(act, tiny_mlp_act_floats(&f->mlp, cap)); A(raw, n);
    if (for_training) {
        A(draw, n); A(denc, n * E); A(scratch, tiny_mlp_scratch_floats(&f->mlp, cap));
    }
#undef A
    return 0;
fail:
    prop_field_work_free(w);
    return -1;
}

void prop_field_work_free(PropFieldWork *w) {
    real **p[] = {&w->x01, &w->enc, &w->act, &w->raw, &w->draw, &w->denc, &w->scratch};
    dn_free_reals(p, sizeof p / sizeof p[0]);
}

void prop_field_forward(const PropField *f, const real *P, PropFieldWork *w, const real *pts, int n, real *sigma) {
    real scale[3], lo[3];
    for (int c = 0; c < 3; c++) {
        lo[c] = (real)f->lo[c];
        scale[c] = (real)(1.0 / (f->hi[c] - f->lo[c]));
    }
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; i++)
        for (int c = 0; c < 3; c++) w->x01[3 * (size_t)i + c] = (pts[3 * (size_t)i + c] - lo[c]) * scale[c];
    const int E = f->grid.out_dim;
    hashgrid_forward(&f->grid, P, w->x01, n, w->enc, E, NULL);
    tiny_mlp_forward(&f->mlp, P, w->enc, E, n, w->act, w->raw, 1);
    dn_exp_real(w->raw, n, 1, sigma);
}

void prop_field_backward_local(const PropField *f, const real *P, PropFieldWork *w, int n, const real *dsigma) {
    const int E = f->grid.out_dim;
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; i++) w->draw[i] = dsigma[i] * (real)trunc_exp_grad(w->raw[i]);
    tiny_mlp_backward(&f->mlp, P, NULL, w->enc, E, n, w->act, w->draw, 1, w->denc, E, w->scratch);
}

void prop_field_backward_finish(const PropField *f, const real *P, real *G, PropFieldWork *w, int n) {
    const int E = f->grid.out_dim;
    tiny_mlp_backward_reduce(&f->mlp, G, n, w->scratch);
    hashgrid_backward(&f->grid, P, G, w->x01, n, w->denc, E, NULL, NULL);
}

void prop_field_backward(const PropField *f, const real *P, real *G, PropFieldWork *w, int n, const real *dsigma) {
    prop_field_backward_local(f, P, w, n, dsigma);
    prop_field_backward_finish(f, P, G, w, n);
}
