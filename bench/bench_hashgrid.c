/* Throughput of the hash encoding (float build) at the instant-ngp layout:
 * 16 levels x 2 features, base 16, finest 2048, log2T 14..19, uniformly random
 * points (the worst case for the caches: real ray samples are coherent).
 * Usage: bench_hashgrid [n (262144)] [reps (5)] [threads (2)]
 * Reports the best of reps for forward (with and without dfdx), backward to the
 * table, and backward to the table and x: wall-clock Mpoints/s, and in brackets
 * Mpoints per CPU-second of the process (on a machine shared with other jobs the
 * wall figure mostly measures the share of the cores this process got; threads x
 * the bracketed figure is what the cores would give if not shared). */
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "../src/core/rng.h"
#include "../src/model/hashgrid.h"

static double best(double a, double b) { return a < b ? a : b; }

static double cpu_now(void) {
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

typedef struct {
    double wall, cpu;
} Best;

static void timed_start(double *w, double *c) { *w = omp_get_wtime(), *c = cpu_now(); }

static void timed_end(Best *b, double w, double c) {
    b->wall = best(b->wall, omp_get_wtime() - w), b->cpu = best(b->cpu, cpu_now() - c);
}

int main(int argc, char **argv) {
    int n = argc > 1 ? atoi(argv[1]) : 262144, reps = argc > 2 ? atoi(argv[2]) : 5;
    int threads = argc > 3 ? atoi(argv[3]) : 2;
    if (n <= 0 || reps <= 0 || threads <= 0) {
        fprintf(stderr, "bench_hashgrid: usage: bench_hashgrid [n] [reps] [threads]\n");
        return 1;
    }
    omp_set_num_threads(threads);
    const int L = 16, F = 2, od = L * F;
    real *x = malloc(sizeof(real) * (size_t)n * 3), *out = malloc(sizeof(real) * (size_t)n * od);
    real *dfdx = malloc(sizeof(real) * (size_t)n * od * 3), *dout = malloc(sizeof(real) * (size_t)n * od);
    real *dx = malloc(sizeof(real) * (size_t)n * 3);
    if (!x || !out || !dfdx || !dout || !dx) {
        fprintf(stderr, "bench_hashgrid: out of memory for n=%d\n", n);
        return 1;
    }
    for (size_t i = 0; i < (size_t)n * 3; i++) x[i] = (real)rng_uniform(3, 1, i), dx[i] = 0;
    for (size_t i = 0; i < (size_t)n * od; i++) dout[i] = (real)rng_normal(3, 2, i);
    printf("hashgrid: n=%d, %d threads, best of %d; L=%d F=%d base 16 finest 2048; Mpoints/s\n", n, threads, reps, L, F);
    printf("log2T dense tableMB |  fwd          fwd+dfdx     bwd(G)       bwd(G+dx)    | fwd+dfdx+bwd(G+dx)\n");
    for (int log2T = 14; log2T <= 19; log2T++) {
        HashGrid g = {0};
        ParamSet ps;
        g.L = L, g.F = F, g.log2T = log2T, g.base_res = 16, g.finest_res = 2048;
        params_init(&ps);
        hashgrid_register(&g, &ps, "hash");
        if (params_alloc(&ps) != 0) {
            fprintf(stderr, "bench_hashgrid: out of memory for the table\n");
            return 1;
        }
        hashgrid_init(&g, ps.data, 1, RNG_STREAM_INIT);
        int nd = 0;
        for (int l = 0; l < L; l++) nd += g.dense[l];
        Best b[4] = {{1e30, 1e30}, {1e30, 1e30}, {1e30, 1e30}, {1e30, 1e30}};
        hashgrid_forward(&g, ps.data, x, n, out, od, dfdx); /* page faults */
        hashgrid_backward(&g, ps.data, ps.grad, x, n, dout, od, dfdx, dx);
        for (int r = 0; r < reps; r++) {
            double w, c;
            timed_start(&w, &c);
            hashgrid_forward(&g, ps.data, x, n, out, od, NULL);
            timed_end(&b[0], w, c);
            timed_start(&w, &c);
            hashgrid_forward(&g, ps.data, x, n, out, od, dfdx);
            timed_end(&b[1], w, c);
            timed_start(&w, &c);
            hashgrid_backward(&g, ps.data, ps.grad, x, n, dout, od, NULL, NULL);
            timed_end(&b[2], w, c);
            timed_start(&w, &c);
            hashgrid_backward(&g, ps.data, ps.grad, x, n, dout, od, dfdx, dx);
            timed_end(&b[3], w, c);
        }
        printf("%5d %5d %7.1f |", log2T, nd, g.table_floats * sizeof(real) / 1048576.0);
        for (int k = 0; k < 4; k++) printf(" %5.2f (%4.2f)", n / b[k].wall * 1e-6, n / b[k].cpu * 1e-6);
        printf(" | %5.2f (%4.2f)\n", n / (b[1].wall + b[3].wall) * 1e-6, n / (b[1].cpu + b[3].cpu) * 1e-6);
        params_free(&ps);
    }
    free(x), free(out), free(dfdx), free(dout), free(dx);
    return 0;
}
