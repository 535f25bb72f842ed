/* Throughput of the published-size NeRF MLP (D=8, W=256, inputs 63 + 27, use_viewdirs)
 * forward + backward, next to plain OpenBLAS sgemm on the same shapes, so the gap
 * between the network and the GEMM roofline of this machine is visible.
 * Usage: bench_mlp [n_rows (65536)] [reps (5)]
 * FLOPs: 2*in*out per linear per row forward; backward 2x that (dW and dX), minus the
 * dX blocks that only feed d input (layer 0, the input part of the skip layer, the
 * view-encoding part of views_linears[0]); the "w/ dinput" line counts those too
 * (the training step always asks for d input). */
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include "../src/core/gemm.h"
#include "../src/core/rng.h"
#include "../src/model/nerf_mlp.h"

static double lin_flops(const Linear *L) { return 2.0 * L->in * L->out; }

typedef struct {
    int tA, tB, M, N, K;
    real *A, *B, *C;
} GemmCase;

static void gemm_setup(GemmCase *g, int tA, int tB, int M, int N, int K) {
    g->tA = tA, g->tB = tB, g->M = M, g->N = N, g->K = K;
    g->A = malloc(sizeof(real) * (size_t)M * K), g->B = malloc(sizeof(real) * (size_t)K * N);
    g->C = malloc(sizeof(real) * (size_t)M * N);
    for (size_t i = 0; i < (size_t)M * K; i++) g->A[i] = (real)(i % 7) * 0.1f;
    for (size_t i = 0; i < (size_t)K * N; i++) g->B[i] = (real)(i % 5) * 0.1f;
}

static double gemm_time(const GemmCase *g) {
    double t0 = omp_get_wtime();
    dn_gemm(g->tA, g->tB, g->M, g->N, g->K, 1, g->A, g->tA ? g->M : g->K, g->B, g->tB ? g->K : g->N, 0, g->C, g->N);
    return omp_get_wtime() - t0;
}

static double gemm_gflops(const GemmCase *g, double t) { return 2.0 * g->M * g->N * g->K / t * 1e-9; }

static double dmin(double a, double b) { return a < b ? a : b; }

int main(int argc, char **argv) {
    int n = argc > 1 ? atoi(argv[1]) : 65536, reps = argc > 2 ? atoi(argv[2]) : 5;
    if (n <= 0 || reps <= 0) {
        fprintf(stderr, "bench_mlp: usage: bench_mlp [n_rows] [reps]\n");
        return 1;
    }
    const int D = 8, W = 256, in_ch = 63, in_views = 27, ldin = in_ch + in_views;
    ParamSet ps;
    NerfMlp m;
    params_init(&ps);
    nerf_mlp_register(&m, &ps, "mlp_coarse", D, W, in_ch, in_views, 1);
    if (params_alloc(&ps) != 0) {
        fprintf(stderr, "bench_mlp: out of memory\n");
        return 1;
    }
    nerf_mlp_init(&m, ps.data, 1, RNG_STREAM_INIT);
    real *in = malloc(sizeof(real) * (size_t)n * ldin), *draw = malloc(sizeof(real) * (size_t)n * 4);
    real *raw = malloc(sizeof(real) * (size_t)n * 4), *din = malloc(sizeof(real) * (size_t)n * ldin);
    real *act = malloc(sizeof(real) * nerf_mlp_act_floats(&m, n));
    real *scratch = malloc(sizeof(real) * nerf_mlp_scratch_floats(&m, n));
    if (!in || !draw || !raw || !din || !act || !scratch) {
        fprintf(stderr, "bench_mlp: out of memory for n=%d\n", n);
        return 1;
    }
    for (size_t i = 0; i < (size_t)n * ldin; i++) in[i] = (real)(2 * rng_uniform(2, 1, i) - 1);
    for (size_t i = 0; i < (size_t)n * 4; i++) draw[i] = (real)(rng_normal(2, 2, i) * 1e-3);

    double fwd = 0;
    for (int i = 0; i < D; i++) fwd += lin_flops(&m.pts[i]);
    fwd += lin_flops(&m.feature) + lin_flops(&m.alpha) + lin_flops(&m.views) + lin_flops(&m.rgb);
    double dx_in = 2.0 * in_ch * W * (m.skip + 1 < D ? 2 : 1) + 2.0 * in_views * (W / 2);
    double bwd = 2 * fwd - dx_in;

    GemmCase gc[3];
    gemm_setup(&gc[0], 0, 1, n, W, W); /* forward-like Y = X W^T */
    gemm_setup(&gc[1], 0, 0, n, W, W); /* dX = dY W */
    gemm_setup(&gc[2], 1, 0, W, W, n); /* dW = dY^T X */
    /* warm-up (page faults of act/scratch) */
    nerf_mlp_forward(&m, ps.data, in, n, act, raw);
    nerf_mlp_backward(&m, ps.data, ps.grad, in, n, act, draw, din, scratch);
    for (int g = 0; g < 3; g++) gemm_time(&gc[g]);

    /* MLP and reference GEMMs interleaved, best of reps each: the machine may be
     * shared, and the minimum is the least disturbed run of both. */
    double tf = 1e30, tb = 1e30, tbd = 1e30, tg[3] = {1e30, 1e30, 1e30};
    for (int r = 0; r < reps; r++) {
        double t0 = omp_get_wtime();
        nerf_mlp_forward(&m, ps.data, in, n, act, raw);
        double t1 = omp_get_wtime();
        nerf_mlp_backward(&m, ps.data, ps.grad, in, n, act, draw, NULL, scratch);
        double t2 = omp_get_wtime();
        nerf_mlp_backward(&m, ps.data, ps.grad, in, n, act, draw, din, scratch);
        double t3 = omp_get_wtime();
        tf = dmin(tf, t1 - t0), tb = dmin(tb, t2 - t1), tbd = dmin(tbd, t3 - t2);
        for (int g = 0; g < 3; g++) tg[g] = dmin(tg[g], gemm_time(&gc[g]));
    }
    printf("bench_mlp: n=%d rows, D=%d W=%d in=%d+%d, use_viewdirs, %d threads, float, best of %d\n", n, D, W, in_ch,
           in_views, omp_get_max_threads(), reps);
    printf("  forward            %8.1f ms  %10.0f samples/s  %7.1f GFLOP/s\n", tf * 1e3, n / tf, fwd * n / tf * 1e-9);
    printf("  backward           %8.1f ms  %10.0f samples/s  %7.1f GFLOP/s\n", tb * 1e3, n / tb, bwd * n / tb * 1e-9);
    printf("  forward+backward   %8.1f ms  %10.0f samples/s  %7.1f GFLOP/s\n", (tf + tb) * 1e3, n / (tf + tb),
           (fwd + bwd) * n / (tf + tb) * 1e-9);
    printf("  backward w/ dinput %8.1f ms  %10.0f samples/s  %7.1f GFLOP/s\n", tbd * 1e3, n / tbd,
           (bwd + dx_in) * n / tbd * 1e-9);
    printf("  sgemm %dx256x256 Y=XW^T (fwd)   %7.1f GFLOP/s\n", n, gemm_gflops(&gc[0], tg[0]));
    printf("  sgemm %dx256x256 dX=dY W (bwd)  %7.1f GFLOP/s\n", n, gemm_gflops(&gc[1], tg[1]));
    printf("  sgemm 256x256x%d dW=dY^T X      %7.1f GFLOP/s\n", n, gemm_gflops(&gc[2], tg[2]));
    for (int g = 0; g < 3; g++) free(gc[g].A), free(gc[g].B), free(gc[g].C);
    free(in), free(draw), free(raw), free(din), free(act), free(scratch);
    params_free(&ps);
    return 0;
}
