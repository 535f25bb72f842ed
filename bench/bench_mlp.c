/* Throughput of the published-size NeRF MLP (D=8, W=256, inputs 63 + 27, use_viewdirs)
 * forward + backward, next to plain OpenBLAS sgemm on the same shapes, so the gap
 * between the network and the GEMM roofline of this machine is visible.
 * Usage: bench_mlp [n_rows (65536)] [reps (3)]
 * FLOPs: 2*in*out per linear per row forward; backward 2x that (dW and dX), minus dX
 * of the first layer; the "with dinput" line also counts that dX. */
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include "../src/core/gemm.h"
#include "../src/core/rng.h"
#include "../src/model/nerf_mlp.h"

static double lin_flops(const Linear *L) { return 2.0 * L->in * L->out; }

static double bench_gemm(int tA, int tB, int M, int N, int K, int reps) {
    real *A = malloc(sizeof(real) * (size_t)M * K), *B = malloc(sizeof(real) * (size_t)K * N);
    real *C = malloc(sizeof(real) * (size_t)M * N);
    for (size_t i = 0; i < (size_t)M * K; i++) A[i] = (real)(i % 7) * 0.1f;
    for (size_t i = 0; i < (size_t)K * N; i++) B[i] = (real)(i % 5) * 0.1f;
    int lda = tA ? M : K, ldb = tB ? K : N;
    dn_gemm(tA, tB, M, N, K, 1, A, lda, B, ldb, 0, C, N); /* warm-up */
    double t0 = omp_get_wtime();
    for (int r = 0; r < reps; r++) dn_gemm(tA, tB, M, N, K, 1, A, lda, B, ldb, 0, C, N);
    double t = (omp_get_wtime() - t0) / reps;
    free(A), free(B), free(C);
    return 2.0 * M * N * K / t * 1e-9;
}

int main(int argc, char **argv) {
    int n = argc > 1 ? atoi(argv[1]) : 65536, reps = argc > 2 ? atoi(argv[2]) : 3;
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
    double dx_first = 2.0 * in_ch * W;
    double bwd = 2 * fwd - dx_first;

    /* warm-up (page faults of act/scratch) */
    nerf_mlp_forward(&m, ps.data, in, n, act, raw);
    nerf_mlp_backward(&m, ps.data, ps.grad, in, n, act, draw, NULL, scratch);

    double tf = 0, tb = 0, tbd = 0;
    for (int r = 0; r < reps; r++) {
        double t0 = omp_get_wtime();
        nerf_mlp_forward(&m, ps.data, in, n, act, raw);
        double t1 = omp_get_wtime();
        nerf_mlp_backward(&m, ps.data, ps.grad, in, n, act, draw, NULL, scratch);
        double t2 = omp_get_wtime();
        nerf_mlp_backward(&m, ps.data, ps.grad, in, n, act, draw, din, scratch);
        double t3 = omp_get_wtime();
        tf += t1 - t0, tb += t2 - t1, tbd += t3 - t2;
    }
    tf /= reps, tb /= reps, tbd /= reps;
    printf("bench_mlp: n=%d rows, D=%d W=%d in=%d+%d, use_viewdirs, %d threads, float\n", n, D, W, in_ch, in_views,
           omp_get_max_threads());
    printf("  forward            %8.1f ms  %10.0f samples/s  %7.1f GFLOP/s\n", tf * 1e3, n / tf, fwd * n / tf * 1e-9);
    printf("  backward           %8.1f ms  %10.0f samples/s  %7.1f GFLOP/s\n", tb * 1e3, n / tb, bwd * n / tb * 1e-9);
    printf("  forward+backward   %8.1f ms  %10.0f samples/s  %7.1f GFLOP/s\n", (tf + tb) * 1e3, n / (tf + tb),
           (fwd + bwd) * n / (tf + tb) * 1e-9);
    printf("  backward w/ dinput %8.1f ms  %10.0f samples/s  %7.1f GFLOP/s\n", tbd * 1e3, n / tbd,
           (bwd + dx_first) * n / tbd * 1e-9);
    printf("  sgemm %dx256x256 Y=XW^T (fwd)   %7.1f GFLOP/s\n", n, bench_gemm(0, 1, n, W, W, reps));
    printf("  sgemm %dx256x256 dX=dY W (bwd)  %7.1f GFLOP/s\n", n, bench_gemm(0, 0, n, W, W, reps));
    printf("  sgemm 256x256x%d dW=dY^T X      %7.1f GFLOP/s\n", n, bench_gemm(1, 0, W, W, n, reps));
    free(in), free(draw), free(raw), free(din), free(act), free(scratch);
    params_free(&ps);
    return 0;
}
