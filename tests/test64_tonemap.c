/* Tone mapping: golden gamma and learned-curve cases (float64), gamma edge cases,
 * and finite-difference checks of the gamma and learned tone maps. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/model/tonemap.h"
#include "testutil.h"

static double loss_of(const Tonemap *t, const real *P, const real *x, int n, const real *dy, real *act, real *y) {
    tonemap_forward(t, P, x, n, act, y);
    double s = 0;
    for (int i = 0; i < n; i++) s += (double)y[i] * dy[i];
    return s;
}

/* Central differences of loss = sum(y * dy) w.r.t. buf[0..m) against the analytic grad g. */
static void fd_check(const char *label, const Tonemap *t, real *P, real *x, int n, const real *dy, real *act,
                     real *y, real *buf, size_t m, const real *g) {
    const double eps = 1e-6;
    double maxe = 0, maxg = 0;
    for (size_t j = 0; j < m; j++) {
        real keep = buf[j];
        buf[j] = keep + eps;
        double lp = loss_of(t, P, x, n, dy, act, y);
        buf[j] = keep - eps;
        double lm = loss_of(t, P, x, n, dy, act, y);
        buf[j] = keep;
        double fd = (lp - lm) / (2 * eps);
        if (fabs(fd - g[j]) > maxe) maxe = fabs(fd - g[j]);
        if (fabs(g[j]) > maxg) maxg = fabs(g[j]);
    }
    /* central differences in double: truncation ~eps^2, round-off ~1e-16/eps = 1e-10 */
    double rel = maxg > 0 ? maxe / maxg : maxe;
    int ok = rel < 1e-6 && maxg > 0;
    printf("%-44s %s  n=%zu max|fd-an|/max|an| = %.3g\n", label, ok ? "ok  " : "FAIL", m, rel);
    if (!ok) tu_failures++;
}

static void test_gamma_golden(void) {
    size_t n;
    real *x = tu_load("tonemap_gamma", "x", &n);
    double *y = tu_load_f64("tonemap_gamma", "y", NULL);
    double *g = tu_load_f64("tonemap_gamma", "grad.x", NULL);
    real *yo = malloc(n * sizeof(real)), *dy = malloc(n * sizeof(real)), *dx = malloc(n * sizeof(real));
    Tonemap t;
    ParamSet ps;
    params_init(&ps);
    tonemap_register(&t, &ps, TONEMAP_GAMMA);
    CHECK(ps.total == 0);
    tonemap_forward(&t, NULL, x, (int)n, NULL, yo);
    /* float64 golden, same formula: only round-off of pow, so 1e-12 would pass; 1e-9 as agreed */
    tu_close("gamma y", yo, y, n, 1e-9, 0);
    for (size_t i = 0; i < n; i++) dy[i] = 1;
    tonemap_backward(&t, NULL, NULL, x, (int)n, NULL, dy, dx);
    tu_close("gamma dy/dx", dx, g, n, 1e-9, 0);
    /* FD of the gamma map on the golden inputs (all > 0.02, far from the kink at 0) */
    for (size_t i = 0; i < n; i++) dy[i] = (real)(0.5 + rng_uniform(7, 1, i));
    tonemap_backward(&t, NULL, NULL, x, (int)n, NULL, dy, dx);
    real *act = NULL;
    fd_check("gamma FD d/dx", &t, NULL, x, (int)n, dy, act, yo, x, n, dx);
    free(x); free(y); free(g); free(yo); free(dy); free(dx);
}

static void test_gamma_edges(void) {
    real x[4] = {0, -0.5, (real)1e-30, 1}, y[4], dy[4] = {1, 1, 1, 1}, dx[4];
    Tonemap t;
    ParamSet ps;
    params_init(&ps);
    tonemap_register(&t, &ps, TONEMAP_GAMMA);
    tonemap_forward(&t, NULL, x, 4, NULL, y);
    tonemap_backward(&t, NULL, NULL, x, 4, NULL, dy, dx);
    CHECK(y[0] == 0 && dx[0] == 0);
    CHECK(y[1] == 0 && dx[1] == 0);
    CHECK(isfinite(y[2]) && isfinite(dx[2]) && y[2] > 0);
    CHECK(y[3] == 1 && fabs(dx[3] - 1 / 2.2) < 1e-15);
    /* in place: dx may alias dy */
    tonemap_backward(&t, NULL, NULL, x, 4, NULL, dy, dy);
    CHECK(fabs(dy[3] - 1 / 2.2) < 1e-15 && dy[0] == 0);
}

static void test_none(void) {
    real x[3] = {-1, 0.25, 2}, y[3], dy[3] = {3, 4, 5}, dx[3];
    Tonemap t;
    ParamSet ps;
    params_init(&ps);
    tonemap_register(&t, &ps, TONEMAP_NONE);
    CHECK(tonemap_act_floats(&t, 3) == 0);
    tonemap_forward(&t, NULL, x, 3, NULL, y);
    tonemap_backward(&t, NULL, NULL, x, 3, NULL, dy, dx);
    for (int i = 0; i < 3; i++) CHECK(y[i] == x[i] && dx[i] == dy[i]);
}

static void test_learn(void) {
    enum { N = 40 };
    Tonemap t;
    ParamSet ps;
    params_init(&ps);
    tonemap_register(&t, &ps, TONEMAP_LEARN);
    CHECK(params_alloc(&ps) == 0);
    CHECK(ps.ntensors == 8 && ps.total == (16 + 16) + (256 + 16) * 2 + (16 + 1));
    CHECK(params_find(&ps, "tonemapping.linear.0.weight") && params_find(&ps, "tonemapping.linear.6.bias"));
    tonemap_init(&t, ps.data, 3, RNG_STREAM_INIT);
    /* default nn.Linear init: |w| <= 1/sqrt(in) */
    for (int i = 0; i < 16; i++) CHECK(fabs(ps.data[t.l[0].w + i]) <= 1.0);
    for (int i = 0; i < 16 * 16; i++) CHECK(fabs(ps.data[t.l[1].w + i]) <= 0.25);
    /* biases are random too, so the hidden ReLUs are mostly active; x spans [-0.5, 1.5] */
    real x[N], y[N], dy[N], dx[N];
    for (int i = 0; i < N; i++) {
        x[i] = (real)(-0.5 + 2.0 * rng_uniform(11, 2, i));
        dy[i] = (real)(rng_normal(11, 3, i));
    }
    real *act = malloc(tonemap_act_floats(&t, N) * sizeof(real));
    tonemap_forward(&t, ps.data, x, N, act, y);
    for (int i = 0; i < N; i++) CHECK(y[i] > 0 && y[i] < 1);
    params_zero_grad(&ps);
    tonemap_backward(&t, ps.data, ps.grad, x, N, act, dy, dx);
    fd_check("learn FD params", &t, ps.data, x, N, dy, act, y, ps.data, ps.total, ps.grad);
    fd_check("learn FD input", &t, ps.data, x, N, dy, act, y, x, N, dx);
    /* formula check at one point with all-zero MLP: y = sigmoid(x) */
    for (size_t j = 0; j < ps.total; j++) ps.data[j] = 0;
    tonemap_forward(&t, ps.data, x, 1, act, y);
    CHECK(fabs(y[0] - 1 / (1 + exp(-x[0]))) < 1e-15);
    free(act);
    params_free(&ps);
}

/* Golden tonemap_learn: the published ToneMapping('learn') with its parameters,
 * y and the gradients of loss = sum(y * G) w.r.t. every parameter and x, for the
 * PyTorch init ('init') and weights x25 / shifted biases ('big', where 0.1 *
 * MLP(x) is far from zero, so a wrong residual scale or layer order shows).
 * Tolerances: the reference is float64 and we compute the same expression in
 * double; only summation order in the 16-wide dot products differs, i.e. a few
 * ulp (1e-16) times the condition of each value (sums of up to 16 x 96 terms of
 * both signs for a weight gradient). 1e-10 relative to each tensor's largest
 * entry leaves a margin of ~1e5 over that round-off, while a wrong layout (W vs
 * W^T), activation or scale gives errors of order 1. y is compared per element
 * (values in (0, 1), no cancellation). */
static void test_learn_golden(const char *gc) {
    char name[128], label[192];
    size_t n, m;
    Tonemap t;
    ParamSet ps;
    params_init(&ps);
    tonemap_register(&t, &ps, TONEMAP_LEARN);
    CHECK(params_alloc(&ps) == 0);
    /* PyTorch linear.K.weight is (out, in) row-major, as our Linear: copied as is */
    for (int k = 0; k < 8; k++) {
        const char *kind = k % 2 ? "bias" : "weight";
        snprintf(name, sizeof name, "%s.param.linear.%d.%s", gc, 2 * (k / 2), kind);
        double *g = tu_load_f64("tonemap_learn", name, &m);
        snprintf(name, sizeof name, "tonemapping.linear.%d.%s", 2 * (k / 2), kind);
        const ParamTensor *pt = params_find(&ps, name);
        CHECK(pt != NULL && pt->count == m);
        if (pt && pt->count == m)
            for (size_t i = 0; i < m; i++) ps.data[pt->offset + i] = (real)g[i];
        free(g);
    }
    snprintf(name, sizeof name, "%s.x", gc);
    real *x = tu_load("tonemap_learn", name, &n);
    snprintf(name, sizeof name, "%s.G", gc);
    real *G = tu_load("tonemap_learn", name, &m);
    CHECK(m == n);
    snprintf(name, sizeof name, "%s.y", gc);
    double *yw = tu_load_f64("tonemap_learn", name, &m);
    CHECK(m == n);
    snprintf(name, sizeof name, "%s.grad.x", gc);
    double *dxw = tu_load_f64("tonemap_learn", name, &m);
    CHECK(m == n);
    real *act = malloc(tonemap_act_floats(&t, (int)n) * sizeof(real));
    real *y = malloc(n * sizeof(real)), *dx = malloc(n * sizeof(real));
    tonemap_forward(&t, ps.data, x, (int)n, act, y);
    snprintf(label, sizeof label, "learn golden %s: y", gc);
    tu_close(label, y, yw, n, 1e-10, 0);
    /* how far the curve is from sigmoid(x), i.e. how much the MLP contributes */
    double maxdev = 0;
    for (size_t i = 0; i < n; i++) {
        double d = fabs(yw[i] - 1 / (1 + exp(-(double)x[i])));
        if (d > maxdev) maxdev = d;
    }
    printf("    (%s: max |y - sigmoid(x)| = %.3g over %zu values)\n", gc, maxdev, n);
    params_zero_grad(&ps);
    tonemap_backward(&t, ps.data, ps.grad, x, (int)n, act, G, dx);
    snprintf(label, sizeof label, "learn golden %s: dloss/dx", gc);
    tu_close_norm(label, dx, dxw, n, 1e-10);
    for (int k = 0; k < 8; k++) {
        const char *kind = k % 2 ? "bias" : "weight";
        snprintf(name, sizeof name, "%s.grad.linear.%d.%s", gc, 2 * (k / 2), kind);
        double *g = tu_load_f64("tonemap_learn", name, &m);
        snprintf(name, sizeof name, "tonemapping.linear.%d.%s", 2 * (k / 2), kind);
        const ParamTensor *pt = params_find(&ps, name);
        if (pt && pt->count == m) {
            snprintf(label, sizeof label, "learn golden %s: grad %s", gc, name + 12);
            tu_close_norm(label, ps.grad + pt->offset, g, m, 1e-10);
        }
        free(g);
    }
    free(act); free(y); free(dx); free(x); free(G); free(yw); free(dxw);
    params_free(&ps);
}

int main(void) {
    test_gamma_golden();
    test_gamma_edges();
    test_none();
    test_learn();
    test_learn_golden("init");
    test_learn_golden("big");
    return tu_finish("test64_tonemap");
}
