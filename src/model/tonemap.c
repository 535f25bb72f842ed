#include "tonemap.h"
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TM_W 16
#define TM_GAMMA (1.0 / 2.2)

void tonemap_register(Tonemap *t, ParamSet *ps, TonemapType type) {
    t->type = type;
    memset(t->l, 0, sizeof t->l);
    if (type != TONEMAP_LEARN) return;
    static const int in[4] = {1, TM_W, TM_W, TM_W}, out[4] = {TM_W, TM_W, TM_W, 1};
    char name[PARAM_NAME_LEN];
    for (int i = 0; i < 4; i++) {
        snprintf(name, sizeof name, "tonemapping.linear.%d", 2 * i);
        linear_register(&t->l[i], ps, name, in[i], out[i]);
    }
}

/* The published ToneMapping keeps nn.Linear's default init (no custom init is applied). */
void tonemap_init(const Tonemap *t, real *P, unsigned long long seed, unsigned long long stream) {
    if (t->type != TONEMAP_LEARN) return;
    for (int i = 0; i < 4; i++)
        linear_init_default(&t->l[i], P, seed, (uint64_t)stream ^ ((uint64_t)(i + 1) << 48));
}

/* learn: h1, h2, h3 (n x 16 each) and y (n). */
size_t tonemap_act_floats(const Tonemap *t, int n) {
    return t->type == TONEMAP_LEARN ? (size_t)n * (3 * TM_W + 1) : 0;
}

size_t tonemap_param_floats(const Tonemap *t) {
    size_t n = 0;
    if (t->type == TONEMAP_LEARN)
        for (int i = 0; i < 4; i++) n += (size_t)t->l[i].in * t->l[i].out + t->l[i].out;
    return n;
}

void tonemap_param_grads_save(const Tonemap *t, const real *G, real *out) {
    if (t->type != TONEMAP_LEARN) return;
    for (int i = 0; i < 4; i++) {
        const size_t nw = (size_t)t->l[i].in * t->l[i].out, nb = (size_t)t->l[i].out;
        memcpy(out, G + t->l[i].w, sizeof(real) * nw);
        memcpy(out + nw, G + t->l[i].b, sizeof(real) * nb);
        out += nw + nb;
    }
}

void tonemap_param_grads_restore(const Tonemap *t, real *G, const real *in) {
    if (t->type != TONEMAP_LEARN) return;
    for (int i = 0; i < 4; i++) {
        const size_t nw = (size_t)t->l[i].in * t->l[i].out, nb = (size_t)t->l[i].out;
        memcpy(G + t->l[i].w, in, sizeof(real) * nw);
        memcpy(G + t->l[i].b, in + nw, sizeof(real) * nb);
        in += nw + nb;
    }
}

static double sigmoid(double z) { return 1.0 / (1.0 + exp(-z)); }

void tonemap_forward(const Tonemap *t, const real *P, const real *x, int n, real *act, real *y) {
    switch (t->type) {
    case TONEMAP_NONE:
        if (y != x) memcpy(y, x, sizeof(real) * (size_t)n);
        return;
    case TONEMAP_GAMMA:
        /* Published x ** (1/2.2) is NaN for x < 0; we return 0 there (x = 0 gives 0 in both). */
        for (int i = 0; i < n; i++) y[i] = x[i] > 0 ? (real)pow((double)x[i], TM_GAMMA) : 0;
        return;
    case TONEMAP_LEARN: {
        real *h1 = act, *h2 = h1 + (size_t)n * TM_W, *h3 = h2 + (size_t)n * TM_W, *ys = h3 + (size_t)n * TM_W;
        real *res = malloc(sizeof(real) * (size_t)(n > 0 ? n : 1));
        linear_forward(&t->l[0], P, x, 1, n, h1);
        relu_forward(h1, (size_t)n * TM_W);
        linear_forward(&t->l[1], P, h1, TM_W, n, h2);
        relu_forward(h2, (size_t)n * TM_W);
        linear_forward(&t->l[2], P, h2, TM_W, n, h3);
        relu_forward(h3, (size_t)n * TM_W);
        if (!res) { /* no error channel: leave y untouched rather than crash */
            fprintf(stderr, "tonemap.c: out of memory in tonemap_forward\n");
            return;
        }
        linear_forward(&t->l[3], P, h3, TM_W, n, res);
        for (int i = 0; i < n; i++) {
            /* published: sigmoid(res * 0.1 + x) */
            ys[i] = (real)sigmoid((double)(real)(res[i] * (real)0.1) + (double)x[i]);
            y[i] = ys[i];
        }
        free(res);
        return;
    }
    }
}

void tonemap_backward(const Tonemap *t, const real *P, real *G, const real *x, int n,
                      const real *act, const real *dy, real *dx) {
    switch (t->type) {
    case TONEMAP_NONE:
        if (dx != dy) memcpy(dx, dy, sizeof(real) * (size_t)n);
        return;
    case TONEMAP_GAMMA:
        /* d/dx x^g = g x^(g-1), as torch's pow backward; 0 (not inf/NaN) for x <= 0. */
        for (int i = 0; i < n; i++)
            dx[i] = x[i] > 0 ? (real)(dy[i] * (TM_GAMMA * pow((double)x[i], TM_GAMMA - 1.0))) : 0;
        return;
    case TONEMAP_LEARN: {
        const real *h1 = act, *h2 = h1 + (size_t)n * TM_W, *h3 = h2 + (size_t)n * TM_W, *ys = h3 + (size_t)n * TM_W;
        size_t nn = (size_t)(n > 0 ? n : 1);
        real *dres = malloc(sizeof(real) * nn);
        real *da = malloc(sizeof(real) * nn * TM_W), *db = malloc(sizeof(real) * nn * TM_W);
        if (!dres || !da || !db) {
            fprintf(stderr, "tonemap.c: out of memory in tonemap_backward\n");
            free(dres); free(da); free(db);
            return;
        }
        for (int i = 0; i < n; i++) {
            real dz = dy[i] * ys[i] * (1 - ys[i]);
            dres[i] = (real)(dz * (real)0.1);
            dx[i] = dz; /* direct path; the MLP path is added by the first layer's backward */
        }
        linear_backward(&t->l[3], P, G, h3, TM_W, n, dres, da, TM_W, 0);
        relu_backward(h3, da, (size_t)n * TM_W);
        linear_backward(&t->l[2], P, G, h2, TM_W, n, da, db, TM_W, 0);
        relu_backward(h2, db, (size_t)n * TM_W);
        linear_backward(&t->l[1], P, G, h1, TM_W, n, db, da, TM_W, 0);
        relu_backward(h1, da, (size_t)n * TM_W);
        linear_backward(&t->l[0], P, G, x, 1, n, da, dx, 1, 1);
        free(dres); free(da); free(db);
        return;
    }
    }
}
