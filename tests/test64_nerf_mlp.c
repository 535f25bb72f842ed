/* NeRF MLP (D=8, W=64, use_viewdirs) against the float64 golden `nerf_mlp`, plus
 * central-difference checks of d input and of parameter entries.
 * Golden tolerance: |got - want| <= 1e-9 |want| + 1e-12 max|want| per tensor. Both
 * sides are float64 but sum in different orders (BLAS blocking), so each entry carries
 * round-off ~1e-16 * K * (its largest terms); entries that are sums of cancelling terms
 * are tiny compared with those terms, so a purely relative bound would flag round-off.
 * The 1e-12 * scale floor is ~1e4 ulps of the tensor scale: far above round-off, far
 * below any real error (a wrong term changes entries at the scale itself). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/model/nerf_mlp.h"
#include "testutil.h"

#define PREFIX "mlp_coarse"

static double maxabs(const double *b, size_t n) {
    double m = 0;
    for (size_t i = 0; i < n; i++) m = fabs(b[i]) > m ? fabs(b[i]) : m;
    return m;
}

static void check_golden(const char *label, const real *a, const double *b, size_t n) {
    tu_close(label, a, b, n, 1e-9, 1e-12 * maxabs(b, n));
}

static double loss_of(const NerfMlp *m, const real *P, const real *in, int n, const real *G, real *act, real *raw) {
    nerf_mlp_forward(m, P, in, n, act, raw);
    double s = 0;
    for (int i = 0; i < 4 * n; i++) s += (double)raw[i] * G[i];
    return s;
}

/* FD of d input over all entries (rows are independent: perturb one row, run it alone),
 * and of `per_tensor` entries of every parameter tensor (all entries if <= 0). */
static void fd_check(const char *what, const NerfMlp *m, ParamSet *ps, const real *in, int n, const real *G,
                     int per_tensor) {
    const int ldin = m->in_ch + m->in_ch_views;
    /* raw is piecewise linear in any single input or parameter entry (each enters one
     * linear map, then ReLUs and linear maps), so central differences have no truncation
     * error away from ReLU kinks; only round-off ~1e-16 * (intermediate sums) / eps
     * remains. Parameters use eps = 1e-5 to keep that well under the 1e-6 tolerance. */
    const double eps = 1e-6, peps = 1e-5;
    real *act = malloc(sizeof(real) * nerf_mlp_act_floats(m, n));
    real *scratch = malloc(sizeof(real) * nerf_mlp_scratch_floats(m, n));
    real *raw = malloc(sizeof(real) * 4 * n), *din = malloc(sizeof(real) * n * ldin);
    real *row = malloc(sizeof(real) * ldin);
    double *num = malloc(sizeof(double) * n * ldin);
    params_zero_grad(ps);
    nerf_mlp_forward(m, ps->data, in, n, act, raw);
    nerf_mlp_backward(m, ps->data, ps->grad, in, n, act, G, din, scratch);
    for (int r = 0; r < n; r++)
        for (int j = 0; j < ldin; j++) {
            memcpy(row, in + (size_t)r * ldin, sizeof(real) * ldin);
            row[j] += eps;
            double lp = loss_of(m, ps->data, row, 1, G + 4 * r, act, raw);
            row[j] -= 2 * eps;
            double lm = loss_of(m, ps->data, row, 1, G + 4 * r, act, raw);
            num[(size_t)r * ldin + j] = (lp - lm) / (2 * eps);
        }
    char label[96];
    snprintf(label, sizeof label, "%s FD d input", what);
    tu_close_norm(label, din, num, (size_t)n * ldin, 1e-6);
    double worst = 0, wfd = 0, wan = 0, l0 = fabs(loss_of(m, ps->data, in, n, G, act, raw));
    /* entries with |grad| below 1e-3 max(1, |loss|) (e.g. behind dead ReLUs) are
     * compared absolutely against that floor. */
    double floor = 1e-3 * (l0 > 1 ? l0 : 1);
    int nchecked = 0, wt = 0;
    size_t we = 0;
    for (int t = 0; t < ps->ntensors; t++) {
        size_t cnt = ps->t[t].count, off = ps->t[t].offset;
        int k = per_tensor > 0 && (size_t)per_tensor < cnt ? per_tensor : (int)cnt;
        for (int s = 0; s < k; s++) {
            size_t e = k == (int)cnt ? (size_t)s : (size_t)(rng_uniform(11, t, s) * cnt);
            real p0 = ps->data[off + e];
            ps->data[off + e] = p0 + peps;
            double lp = loss_of(m, ps->data, in, n, G, act, raw);
            ps->data[off + e] = p0 - peps;
            double lm = loss_of(m, ps->data, in, n, G, act, raw);
            ps->data[off + e] = p0;
            double fd = (lp - lm) / (2 * peps), an = ps->grad[off + e];
            double err = fabs(fd - an) / (fabs(fd) > floor ? fabs(fd) : floor);
            if (err > worst) worst = err, wt = t, we = e, wfd = fd, wan = an;
            nchecked++;
        }
    }
    int ok = worst <= 1e-6;
    printf("%-44s %s  %d entries, worst rel err %.3g (%s[%zu] fd %.9g an %.9g, loss %.3g)\n", what,
           ok ? "ok  " : "FAIL", nchecked, worst, ps->t[wt].name, we, wfd, wan, l0);
    if (!ok) tu_failures++;
    free(act), free(scratch), free(raw), free(din), free(row), free(num);
}

static void golden_case(void) {
    ParamSet ps;
    NerfMlp m;
    params_init(&ps);
    nerf_mlp_register(&m, &ps, PREFIX, 8, 64, 63, 27, 1);
    CHECK(params_alloc(&ps) == 0);
    CHECK(ps.ntensors == 24);
    CHECK(m.pts[5].in == 64 + 63 && m.views.in == 64 + 27 && m.views.out == 32);
    char gname[128];
    for (int t = 0; t < ps.ntensors; t++) {
        size_t cnt;
        snprintf(gname, sizeof gname, "param.%s", ps.t[t].name + strlen(PREFIX) + 1);
        real *p = tu_load("nerf_mlp", gname, &cnt);
        CHECK(cnt == ps.t[t].count);
        memcpy(ps.data + ps.t[t].offset, p, sizeof(real) * (cnt < ps.t[t].count ? cnt : ps.t[t].count));
        free(p);
    }
    size_t nin, nG, nraw;
    real *in = tu_load("nerf_mlp", "input", &nin), *G = tu_load("nerf_mlp", "G", &nG);
    double *want_raw = tu_load_f64("nerf_mlp", "raw", &nraw);
    int n = (int)(nin / 90);
    CHECK(n == 64 && nG == (size_t)4 * n && nraw == (size_t)4 * n);
    real *act = malloc(sizeof(real) * nerf_mlp_act_floats(&m, n));
    real *scratch = malloc(sizeof(real) * nerf_mlp_scratch_floats(&m, n));
    real *raw = malloc(sizeof(real) * 4 * n), *din = malloc(sizeof(real) * nin);
    nerf_mlp_forward(&m, ps.data, in, n, act, raw);
    check_golden("nerf_mlp raw", raw, want_raw, nraw);
    for (size_t i = 0; i < nin; i++) din[i] = 123; /* dinput must be overwritten */
    nerf_mlp_backward(&m, ps.data, ps.grad, in, n, act, G, din, scratch);
    for (int t = 0; t < ps.ntensors; t++) {
        size_t cnt;
        snprintf(gname, sizeof gname, "grad.%s", ps.t[t].name + strlen(PREFIX) + 1);
        double *want = tu_load_f64("nerf_mlp", gname, &cnt);
        CHECK(cnt == ps.t[t].count);
        check_golden(gname, ps.grad + ps.t[t].offset, want, cnt);
        free(want);
    }
    double *want_din = tu_load_f64("nerf_mlp", "grad.input", NULL);
    check_golden("grad.input", din, want_din, nin);
    /* parameter gradients accumulate: a second backward doubles them */
    real *g1 = malloc(sizeof(real) * ps.total);
    memcpy(g1, ps.grad, sizeof(real) * ps.total);
    nerf_mlp_backward(&m, ps.data, ps.grad, in, n, act, G, NULL, scratch);
    double worst = 0;
    for (size_t i = 0; i < ps.total; i++) worst = fmax(worst, fabs(ps.grad[i] - 2 * g1[i]));
    printf("%-44s %s  max|g2 - 2 g1| = %.3g\n", "grad accumulation", worst <= 1e-12 ? "ok  " : "FAIL", worst);
    CHECK(worst <= 1e-12);
    fd_check("golden net", &m, &ps, in, 16, G, 4);
    free(g1), free(want_din), free(act), free(scratch), free(raw), free(din), free(in), free(G), free(want_raw);
    params_free(&ps);
}

/* Small random nets: every parameter and input entry by FD, for the layouts the golden
 * case does not cover (no viewdirs, no skip, skip at the last possible layer). */
static void small_case(const char *what, int D, int W, int in_ch, int in_ch_views, int viewdirs) {
    ParamSet ps;
    NerfMlp m;
    params_init(&ps);
    nerf_mlp_register(&m, &ps, "mlp_fine", D, W, in_ch, in_ch_views, viewdirs);
    CHECK(params_alloc(&ps) == 0);
    nerf_mlp_init(&m, ps.data, 5, RNG_STREAM_INIT);
    /* larger biases keep most ReLUs alive so the checks see non-zero paths */
    for (size_t i = 0; i < ps.total; i++) ps.data[i] *= 2;
    int n = 5, ldin = in_ch + in_ch_views;
    real *in = malloc(sizeof(real) * n * ldin), *G = malloc(sizeof(real) * 4 * n);
    for (int i = 0; i < n * ldin; i++) in[i] = (real)(2 * rng_uniform(9, 1, i) - 1);
    for (int i = 0; i < 4 * n; i++) G[i] = (real)rng_normal(9, 2, i);
    fd_check(what, &m, &ps, in, n, G, 0);
    free(in), free(G);
    params_free(&ps);
}

/* n = 2048 rows (the OpenMP paths: row-parallel passes, per-thread thin-head
 * partial sums) must equal the sum over 64-row chunks (serial paths) up to round-off. */
static void batch_case(void) {
    ParamSet ps;
    NerfMlp m;
    params_init(&ps);
    nerf_mlp_register(&m, &ps, "mlp", 8, 32, 63, 27, 1);
    CHECK(params_alloc(&ps) == 0);
    nerf_mlp_init(&m, ps.data, 3, RNG_STREAM_INIT);
    const int n = 2048, c = 64, ldin = 90;
    real *in = malloc(sizeof(real) * n * ldin), *G = malloc(sizeof(real) * 4 * n);
    for (int i = 0; i < n * ldin; i++) in[i] = (real)(2 * rng_uniform(4, 1, i) - 1);
    for (int i = 0; i < 4 * n; i++) G[i] = (real)rng_normal(4, 2, i);
    real *act = malloc(sizeof(real) * nerf_mlp_act_floats(&m, n));
    real *scratch = malloc(sizeof(real) * nerf_mlp_scratch_floats(&m, n));
    real *raw = malloc(sizeof(real) * 4 * n), *raw2 = malloc(sizeof(real) * 4 * n);
    real *din = malloc(sizeof(real) * n * ldin), *g1 = malloc(sizeof(real) * ps.total);
    double *ref = malloc(sizeof(double) * (n * ldin > (int)ps.total ? (size_t)n * ldin : ps.total));
    nerf_mlp_forward(&m, ps.data, in, n, act, raw);
    nerf_mlp_backward(&m, ps.data, ps.grad, in, n, act, G, din, scratch);
    memcpy(g1, ps.grad, sizeof(real) * ps.total);
    for (int i = 0; i < n * ldin; i++) ref[i] = din[i];
    params_zero_grad(&ps);
    for (int r0 = 0; r0 < n; r0 += c) {
        nerf_mlp_forward(&m, ps.data, in + (size_t)r0 * ldin, c, act, raw2 + 4 * r0);
        nerf_mlp_backward(&m, ps.data, ps.grad, in + (size_t)r0 * ldin, c, act, G + 4 * r0,
                          din + (size_t)r0 * ldin, scratch);
    }
    /* raw and d input are per-row: same operations, so equal to round-off of the
     * GEMM blocking; parameter gradients differ in summation order only. */
    double *rr = malloc(sizeof(double) * 4 * n);
    for (int i = 0; i < 4 * n; i++) rr[i] = raw[i];
    tu_close_norm("batch n=2048 vs chunks: raw", raw2, rr, (size_t)4 * n, 1e-12);
    tu_close_norm("batch n=2048 vs chunks: d input", din, ref, (size_t)n * ldin, 1e-12);
    for (size_t i = 0; i < ps.total; i++) ref[i] = g1[i];
    tu_close_norm("batch n=2048 vs chunks: all param grads", ps.grad, ref, ps.total, 1e-12);
    free(rr), free(in), free(G), free(act), free(scratch), free(raw), free(raw2), free(din), free(g1), free(ref);
    params_free(&ps);
}

int main(void) {
    golden_case();
    batch_case();
    small_case("small D=6 viewdirs (skip)", 6, 8, 5, 3, 1);
    small_case("small D=7 no viewdirs (skip)", 7, 8, 5, 3, 0);
    small_case("small D=3 viewdirs (no skip)", 3, 6, 4, 2, 1);
    return tu_finish("test64_nerf_mlp");
}
