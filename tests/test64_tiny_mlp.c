/* Tiny MLPs (double build): the field's two networks (density 32 -> 64 -> 16,
 * colour 31 -> 64 -> 64 -> 3) and an odd shape (7 -> 32 -> 32 -> 32 -> 5), with row
 * strides wider than the rows and n not a multiple of the row block.
 * 1. Central differences (eps 1e-6) of L = sum(out * g) in every input entry and in
 *    every bias plus sampled weights: out is piecewise linear in each single entry, so
 *    FD is exact up to round-off ~1e-16 |L| / eps; compared to 1e-6 relative norm-wise.
 * 2. Main (vectorised) path against the plain-loop path: same sums in other orders
 *    and with FMA, so ~1e-16 * K; 1e-12 relative norm-wise.
 * 3. Determinism: two runs bit-identical, and 1 vs 2 threads bit-identical for the
 *    forward AND the gradients (row partitions depend only on n, not on threads). */
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/model/tiny_mlp.h"
#include "testutil.h"

typedef struct {
    const char *name;
    int in, width, n_hidden, out;
} Shape;

typedef struct {
    TinyMlp m;
    ParamSet ps;
    int n, ldi, ldo, lddin;
    real *in, *g, *act, *out, *din, *scratch;
} Net;

static void net_make(Net *t, const Shape *s, int n) {
    params_init(&t->ps);
    tiny_mlp_register(&t->m, &t->ps, s->name, s->in, s->width, s->n_hidden, s->out);
    if (params_alloc(&t->ps) != 0) exit(1);
    tiny_mlp_init(&t->m, t->ps.data, 3, RNG_STREAM_INIT);
    t->n = n, t->ldi = s->in + 3, t->ldo = s->out + 2, t->lddin = s->in + 5;
    t->in = malloc(sizeof(real) * (size_t)n * t->ldi);
    t->g = malloc(sizeof(real) * (size_t)n * t->ldo);
    t->out = malloc(sizeof(real) * (size_t)n * t->ldo);
    t->din = malloc(sizeof(real) * (size_t)n * t->lddin);
    t->act = malloc(sizeof(real) * (tiny_mlp_act_floats(&t->m, n) + 1));
    t->scratch = malloc(sizeof(real) * tiny_mlp_scratch_floats(&t->m, n));
    for (size_t i = 0; i < (size_t)n * t->ldi; i++) t->in[i] = (real)(2 * rng_uniform(4, 1, i) - 1);
    for (size_t i = 0; i < (size_t)n * t->ldo; i++) t->g[i] = (real)rng_normal(4, 2, i);
}

static void net_free(Net *t) {
    free(t->in), free(t->g), free(t->out), free(t->din), free(t->act), free(t->scratch);
    params_free(&t->ps);
}

static double loss_rows(const Net *t, const real *in, int r0, int nr, real *act, real *out) {
    tiny_mlp_forward(&t->m, t->ps.data, in, t->ldi, nr, act, out, t->ldo);
    double s = 0;
    for (int r = 0; r < nr; r++)
        for (int o = 0; o < t->m.out; o++)
            s += (double)out[(size_t)r * t->ldo + o] * t->g[(size_t)(r0 + r) * t->ldo + o];
    return s;
}

static void fd_check(const Shape *s) {
    Net t;
    const int n = 61;
    net_make(&t, s, n);
    const double eps = 1e-6;
    char label[96];
    params_zero_grad(&t.ps);
    tiny_mlp_forward(&t.m, t.ps.data, t.in, t.ldi, n, t.act, t.out, t.ldo);
    tiny_mlp_backward(&t.m, t.ps.data, t.ps.grad, t.in, t.ldi, n, t.act, t.g, t.ldo, t.din, t.lddin, t.scratch);
    /* d input: rows are independent, so perturb one row and run it alone */
    real row[80], act1[4 * TINY_MAX_WIDTH], out1[80];
    double *num = malloc(sizeof(double) * n * s->in);
    real *got = malloc(sizeof(real) * n * s->in);
    for (int r = 0; r < n; r++)
        for (int j = 0; j < s->in; j++) {
            memcpy(row, t.in + (size_t)r * t.ldi, sizeof(real) * t.ldi);
            row[j] += eps;
            double lp = loss_rows(&t, row, r, 1, act1, out1);
            row[j] -= 2 * eps;
            double lm = loss_rows(&t, row, r, 1, act1, out1);
            num[r * s->in + j] = (lp - lm) / (2 * eps);
            got[r * s->in + j] = t.din[(size_t)r * t.lddin + j];
        }
    snprintf(label, sizeof label, "%s FD d input", s->name);
    tu_close_norm(label, got, num, (size_t)n * s->in, 1e-6);
    free(num), free(got);
    /* parameters: every bias, 150 sampled entries per weight */
    real *act = malloc(sizeof(real) * (tiny_mlp_act_floats(&t.m, n) + 1)), *out = malloc(sizeof(real) * n * t.ldo);
    for (int k = 0; k < t.ps.ntensors; k++) {
        const ParamTensor *pt = &t.ps.t[k];
        int cnt = pt->ndim == 1 ? (int)pt->count : 150;
        double *pn = malloc(sizeof(double) * cnt);
        real *pg = malloc(sizeof(real) * cnt);
        for (int e = 0; e < cnt; e++) {
            size_t i = pt->offset + (pt->ndim == 1 ? (size_t)e : (size_t)(rng_uniform(9, k, e) * pt->count));
            real p0 = t.ps.data[i];
            t.ps.data[i] = p0 + eps;
            double lp = loss_rows(&t, t.in, 0, n, act, out);
            t.ps.data[i] = p0 - eps;
            double lm = loss_rows(&t, t.in, 0, n, act, out);
            t.ps.data[i] = p0;
            pn[e] = (lp - lm) / (2 * eps);
            pg[e] = t.ps.grad[i];
        }
        snprintf(label, sizeof label, "%s FD %s", s->name, pt->name);
        tu_close_norm(label, pg, pn, cnt, 1e-6);
        free(pn), free(pg);
    }
    free(act), free(out);
    net_free(&t);
}

/* Gradient run: G pre-filled (backward accumulates), returns the grad buffer copy. */
static void run(Net *t, int threads, int scalar, real *out, real *act, real *G, real *din) {
    omp_set_num_threads(threads);
    for (size_t i = 0; i < t->ps.total; i++) t->ps.grad[i] = (real)0.5;
    for (size_t i = 0; i < (size_t)t->n * t->lddin; i++) din[i] = (real)7; /* padding must survive */
    if (scalar) {
        tiny_mlp_forward_scalar(&t->m, t->ps.data, t->in, t->ldi, t->n, act, out, t->ldo);
        tiny_mlp_backward_scalar(&t->m, t->ps.data, t->ps.grad, t->in, t->ldi, t->n, act, t->g, t->ldo, din,
                                 t->lddin, t->scratch);
    } else {
        tiny_mlp_forward(&t->m, t->ps.data, t->in, t->ldi, t->n, act, out, t->ldo);
        tiny_mlp_backward(&t->m, t->ps.data, t->ps.grad, t->in, t->ldi, t->n, act, t->g, t->ldo, din, t->lddin,
                          t->scratch);
    }
    memcpy(G, t->ps.grad, sizeof(real) * t->ps.total);
}

static void to_double(double *d, const real *a, size_t n) {
    for (size_t i = 0; i < n; i++) d[i] = a[i];
}

static void paths_and_determinism(const Shape *s, int n) {
    Net t;
    net_make(&t, s, n);
    const size_t no = (size_t)n * t.ldo, na = tiny_mlp_act_floats(&t.m, n) + 1, nd = (size_t)n * t.lddin,
                 np = t.ps.total;
    real *o[4], *a[4], *G[4], *d[4];
    for (int k = 0; k < 4; k++) {
        o[k] = calloc(no, sizeof(real)), a[k] = calloc(na, sizeof(real));
        G[k] = malloc(sizeof(real) * np), d[k] = malloc(sizeof(real) * nd);
    }
    run(&t, 2, 0, o[0], a[0], G[0], d[0]);
    run(&t, 2, 0, o[1], a[1], G[1], d[1]);
    run(&t, 1, 0, o[2], a[2], G[2], d[2]);
    run(&t, 2, 1, o[3], a[3], G[3], d[3]);
    char label[96];
    int same_runs = !memcmp(o[0], o[1], no * sizeof(real)) && !memcmp(a[0], a[1], na * sizeof(real)) &&
                    !memcmp(G[0], G[1], np * sizeof(real)) && !memcmp(d[0], d[1], nd * sizeof(real));
    int same_thr = !memcmp(o[0], o[2], no * sizeof(real)) && !memcmp(a[0], a[2], na * sizeof(real)) &&
                   !memcmp(G[0], G[2], np * sizeof(real)) && !memcmp(d[0], d[2], nd * sizeof(real));
    printf("%s n=%d: two runs bit-identical %s, 1 vs 2 threads bit-identical %s\n", s->name, n,
           same_runs ? "ok" : "FAIL", same_thr ? "ok" : "FAIL");
    CHECK(same_runs);
    CHECK(same_thr);
    int pad_ok = 1;
    for (int r = 0; r < n; r++)
        for (int j = s->in; j < t.lddin; j++) pad_ok &= d[0][(size_t)r * t.lddin + j] == 7;
    CHECK(pad_ok);
    double *ref = malloc(sizeof(double) * (nd > np ? (nd > na ? nd : na) : (np > na ? np : na)));
    to_double(ref, o[3], no);
    snprintf(label, sizeof label, "%s n=%d vec vs scalar out", s->name, n);
    tu_close_norm(label, o[0], ref, no, 1e-12);
    to_double(ref, a[3], na);
    snprintf(label, sizeof label, "%s n=%d vec vs scalar act", s->name, n);
    tu_close_norm(label, a[0], ref, na, 1e-12);
    to_double(ref, G[3], np);
    for (size_t i = 0; i < np; i++) ref[i] -= 0.5, G[0][i] -= (real)0.5;
    snprintf(label, sizeof label, "%s n=%d vec vs scalar grads", s->name, n);
    tu_close_norm(label, G[0], ref, np, 1e-12);
    to_double(ref, d[3], nd);
    snprintf(label, sizeof label, "%s n=%d vec vs scalar d input", s->name, n);
    tu_close_norm(label, d[0], ref, nd, 1e-12);
    free(ref);
    for (int k = 0; k < 4; k++) free(o[k]), free(a[k]), free(G[k]), free(d[k]);
    net_free(&t);
}

int main(void) {
    const Shape shapes[3] = {
        {"density", 32, 64, 1, 16}, {"color", 31, 64, 2, 3}, {"odd", 7, 32, 3, 5}};
    for (int k = 0; k < 3; k++) fd_check(&shapes[k]);
    for (int k = 0; k < 3; k++) {
        paths_and_determinism(&shapes[k], 1000);
        paths_and_determinism(&shapes[k], 4000);
    }
    /* n = 1 and n = 0 are legal; n = 0 touches nothing */
    paths_and_determinism(&shapes[1], 1);
    Net t;
    net_make(&t, &shapes[1], 1);
    params_zero_grad(&t.ps);
    t.out[0] = 3;
    tiny_mlp_forward(&t.m, t.ps.data, t.in, t.ldi, 0, t.act, t.out, t.ldo);
    tiny_mlp_backward(&t.m, t.ps.data, t.ps.grad, t.in, t.ldi, 0, t.act, t.g, t.ldo, t.din, t.lddin, t.scratch);
    int untouched = t.out[0] == 3;
    for (size_t i = 0; i < t.ps.total; i++) untouched &= t.ps.grad[i] == 0;
    CHECK(untouched);
    net_free(&t);
    return tu_finish("test64_tiny_mlp");
}
