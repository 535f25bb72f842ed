/* Throughput of the hash backbone's two networks (density 32 -> 64 -> 16, colour
 * 31 -> 64 -> 64 -> 3) with the fused row-block kernels (float, and bf16 products
 * where the CPU has AVX512-BF16: hash_mlp_bf16), next to the same network
 * built from OpenBLAS sgemm per layer (linear_forward/backward + ReLU passes), and of
 * the degree-4 SH encoding.
 * Usage: bench_tiny_mlp [n_rows (262144)] [reps (7)]
 * FLOPs: forward 2*in*out per linear per row; backward twice that (dW and dX of every
 * layer: d input is computed, as the field needs it). Best of reps (shared machine). */
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/model/sh.h"
#include "../src/model/tiny_mlp.h"

typedef struct {
    const char *name;
    int in, width, n_hidden, out;
} Shape;

static double dmin(double a, double b) { return a < b ? a : b; }

/* The per-layer GEMM network: act holds each layer's output (hidden post-ReLU). */
static void blas_forward(const TinyMlp *m, const real *P, const real *in, int n, real *act, real *out) {
    const real *x = in;
    int ldx = m->in;
    for (int l = 0; l < m->nl; l++) {
        real *y = l == m->nl - 1 ? out : act + (size_t)l * n * m->width;
        linear_forward(&m->l[l], P, x, ldx, n, y);
        if (l < m->nl - 1) relu_forward(y, (size_t)n * m->width);
        x = y, ldx = m->width;
    }
}

static void blas_backward(const TinyMlp *m, const real *P, real *G, const real *in, int n, const real *act,
                          const real *dout, real *din, real *buf) {
    const real *g = dout;
    real *b[2] = {buf, buf + (size_t)n * m->width};
    for (int l = m->nl - 1; l >= 0; l--) {
        const real *x = l == 0 ? in : act + (size_t)(l - 1) * n * m->width;
        real *dx = l == 0 ? din : b[l & 1];
        linear_backward(&m->l[l], P, G, x, l == 0 ? m->in : m->width, n, g, dx, l == 0 ? m->in : m->width, 0);
        if (l > 0) relu_backward(x, dx, (size_t)n * m->width);
        g = dx;
    }
}

int main(int argc, char **argv) {
    int n = argc > 1 ? atoi(argv[1]) : 262144, reps = argc > 2 ? atoi(argv[2]) : 7;
    if (n <= 0 || reps <= 0) {
        fprintf(stderr, "bench_tiny_mlp: usage: bench_tiny_mlp [n_rows] [reps]\n");
        return 1;
    }
    const Shape shapes[2] = {{"density", 32, 64, 1, 16}, {"color", 31, 64, 2, 3}};
    printf("bench_tiny_mlp: n=%d rows, %d threads, float, best of %d\n", n, omp_get_max_threads(), reps);
    for (int s = 0; s < 2; s++) {
        const Shape *sh = &shapes[s];
        ParamSet ps;
        TinyMlp m;
        params_init(&ps);
        tiny_mlp_register(&m, &ps, sh->name, sh->in, sh->width, sh->n_hidden, sh->out);
        if (params_alloc(&ps) != 0) return 1;
        tiny_mlp_init(&m, ps.data, 1, RNG_STREAM_INIT);
        real *in = malloc(sizeof(real) * (size_t)n * sh->in), *dout = malloc(sizeof(real) * (size_t)n * sh->out);
        real *out = malloc(sizeof(real) * (size_t)n * sh->out), *din = malloc(sizeof(real) * (size_t)n * sh->in);
        real *act = malloc(sizeof(real) * ((size_t)n * sh->width * sh->n_hidden));
        real *scratch = malloc(sizeof(real) * tiny_mlp_scratch_floats(&m, n));
        real *buf = malloc(sizeof(real) * 2 * (size_t)n * sh->width);
        if (!in || !dout || !out || !din || !act || !scratch || !buf) {
            fprintf(stderr, "bench_tiny_mlp: out of memory for n=%d\n", n);
            return 1;
        }
        for (size_t i = 0; i < (size_t)n * sh->in; i++) in[i] = (real)(2 * rng_uniform(2, 1, i) - 1);
        for (size_t i = 0; i < (size_t)n * sh->out; i++) dout[i] = (real)(rng_normal(2, 2, i) * 1e-3);
        double fwd = 0;
        for (int l = 0; l < m.nl; l++) fwd += 2.0 * m.l[l].in * m.l[l].out;
        const double bwd = 2 * fwd;
        double t[6] = {1e30, 1e30, 1e30, 1e30, 1e30, 1e30};
        const int nk = tiny_mlp_bf16_available() ? 6 : 4;
        for (int r = 0; r <= reps; r++) { /* r = 0: warm-up (page faults) */
            if (nk == 6) {
                m.bf16 = 1;
                double b0 = omp_get_wtime();
                tiny_mlp_forward(&m, ps.data, in, sh->in, n, act, out, sh->out);
                double b1 = omp_get_wtime();
                tiny_mlp_backward(&m, ps.data, ps.grad, in, sh->in, n, act, dout, sh->out, din, sh->in, scratch);
                double b2 = omp_get_wtime();
                m.bf16 = 0;
                if (r) t[4] = dmin(t[4], b1 - b0), t[5] = dmin(t[5], b2 - b1);
            }
            double t0 = omp_get_wtime();
            tiny_mlp_forward(&m, ps.data, in, sh->in, n, act, out, sh->out);
            double t1 = omp_get_wtime();
            tiny_mlp_backward(&m, ps.data, ps.grad, in, sh->in, n, act, dout, sh->out, din, sh->in, scratch);
            double t2 = omp_get_wtime();
            blas_forward(&m, ps.data, in, n, act, out);
            double t3 = omp_get_wtime();
            blas_backward(&m, ps.data, ps.grad, in, n, act, dout, din, buf);
            double t4 = omp_get_wtime();
            if (r == 0) continue;
            t[0] = dmin(t[0], t1 - t0), t[1] = dmin(t[1], t2 - t1), t[2] = dmin(t[2], t3 - t2),
            t[3] = dmin(t[3], t4 - t3);
        }
        const char *what[6] = {"fused forward",       "fused backward",     "sgemm/layer forward",
                               "sgemm/layer backward", "fused bf16 forward", "fused bf16 backward"};
        printf("  %s %d -> %d x%d -> %d\n", sh->name, sh->in, sh->width, sh->n_hidden, sh->out);
        for (int k = 0; k < nk; k++)
            printf("    %-22s %8.2f ms  %7.1f Mrows/s  %7.1f GFLOP/s\n", what[k], t[k] * 1e3, n / t[k] * 1e-6,
                   (k & 1 ? bwd : fwd) * n / t[k] * 1e-9);
        free(in), free(dout), free(out), free(din), free(act), free(scratch), free(buf);
        params_free(&ps);
    }
    /* SH degree 4 of unit directions */
    real *d = malloc(sizeof(real) * 3 * (size_t)n), *o = malloc(sizeof(real) * 16 * (size_t)n);
    real *dd = calloc(3 * (size_t)n, sizeof(real));
    for (int i = 0; i < n; i++) d[3 * i] = (real)0.6, d[3 * i + 1] = (real)0.0, d[3 * i + 2] = (real)0.8;
    double tf = 1e30, tb = 1e30;
    for (int r = 0; r <= reps; r++) {
        double t0 = omp_get_wtime();
        sh_forward(d, n, 4, o, 16);
        double t1 = omp_get_wtime();
        sh_backward(d, n, 4, o, 16, dd);
        double t2 = omp_get_wtime();
        if (r) tf = dmin(tf, t1 - t0), tb = dmin(tb, t2 - t1);
    }
    printf("  sh degree 4: forward %.2f ms (%.1f Mrows/s), backward %.2f ms (%.1f Mrows/s)\n", tf * 1e3,
           n / tf * 1e-6, tb * 1e3, n / tb * 1e-6);
    free(d), free(o), free(dd);
    return 0;
}
