/* Occupancy grid in the float build (the program's): marching equals the
 * sample-by-sample definition exactly in float arithmetic (the box clip's
 * margins are where float rounding could bite: rays from far away, grazing
 * the box faces), conservative occupancy of a blob field with float points,
 * and determinism across thread counts. Checks are exact (counts, t, bits). */
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/render/occgrid.h"
#include "testutil.h"

static const double C[2][3] = {{0.35, 0.4, 0.45}, {0.7, 0.65, 0.3}};
static const double S[2] = {0.06, 0.04}, A[2] = {5, 20};

static double blob_at(const double *x) {
    double v = 0;
    for (int b = 0; b < 2; b++) {
        double r2 = 0;
        for (int c = 0; c < 3; c++) r2 += (x[c] - C[b][c]) * (x[c] - C[b][c]);
        v += A[b] * exp(-r2 / (2 * S[b] * S[b]));
    }
    return v;
}

static void blob_fn(void *ctx, const real *pts, int n, real *sigma) {
    (void)ctx;
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; i++) {
        double x[3] = {pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]};
        sigma[i] = (real)blob_at(x);
    }
}

/* the header's definition, sample by sample */
static int march_ref(const OccGrid *g, const real *o, const real *d, const real *lo, const real *hi, real t0, real t1,
                     real dt, real jitter, real *t_out, int max) {
    int n = 0;
    for (long k = 0; n < max; k++) {
        real t = t0 + ((real)k + jitter) * dt;
        if (!(t < t1)) break;
        real p[3];
        for (int c = 0; c < 3; c++) p[c] = (o[c] - lo[c]) / (hi[c] - lo[c]) + t * (d[c] / (hi[c] - lo[c]));
        if (!g || occgrid_occupied(g, p)) t_out[n++] = t;
    }
    return n;
}

int main(void) {
    OccGrid g;
    CHECK(occgrid_alloc(&g, 64, 0.01, 0.95) == 0);
    occgrid_update(&g, blob_fn, NULL, 3, 0);

    /* conservative: points with sigma > thr (uniform, and just inside each
     * threshold sphere) are occupied; see test64_occgrid for the condition */
    long tested = 0, missed = 0;
    for (long i = 0; i < 300000; i++) {
        double x[3];
        int b = (int)(i & 1);
        if (i % 3 == 0) {
            for (int c = 0; c < 3; c++) x[c] = rng_uniform(5, c, i);
        } else {
            double u[3], len = 0, r = S[b] * sqrt(2 * log(A[b] / 0.01)) * (1 - 1e-4 * rng_uniform(6, 0, i));
            for (int c = 0; c < 3; c++) {
                u[c] = rng_normal(7, c, i);
                len += u[c] * u[c];
            }
            for (int c = 0; c < 3; c++) x[c] = C[b][c] + r * u[c] / sqrt(len);
        }
        if (!(blob_at(x) > 0.01)) continue;
        real p[3] = {(real)x[0], (real)x[1], (real)x[2]};
        tested++;
        missed += !occgrid_occupied(&g, p);
    }
    double occ = occgrid_occupancy(&g);
    printf("float blobs 64^3: %ld points with sigma > thr, %ld not occupied; occupancy %.4f\n", tested, missed, occ);
    CHECK(tested > 150000 && missed == 0 && occ < 0.5);

    /* marching, exact against the reference; boxes of several sizes, origins up
     * to ~50 box sizes away, rays grazing the faces */
    const int MAXS = 20000;
    real *ta = malloc(MAXS * sizeof(real)), *tb = malloc(MAXS * sizeof(real));
    long mism = 0, kept = 0, order = 0, kept_full = 0;
    OccGrid full;
    CHECK(occgrid_alloc(&full, 64, 0.01, 0.95) == 0); /* all occupied before any update */
    for (int r = 0; r < 6000; r++) {
        double sc = r % 3 == 0 ? 1.0 : r % 3 == 1 ? 0.01 : 30.0;
        real lo[3], hi[3], o[3], d[3];
        for (int c = 0; c < 3; c++) {
            lo[c] = (real)(sc * (rng_uniform(8, c, r) - 1));
            hi[c] = (real)(lo[c] + sc * (0.5 + rng_uniform(9, c, r)));
        }
        double far = r % 5 == 0 ? 50 : 1;
        for (int c = 0; c < 3; c++) {
            o[c] = (real)(lo[c] + (hi[c] - lo[c]) * (0.5 + far * (rng_uniform(10, c, r) - 0.5) * 3));
            /* aim at a random point of the box (or of one of its faces) */
            double u = rng_uniform(11, c, r);
            if (r % 7 == 1 && c == r % 3) u = (r & 8) ? 0 : 1;
            d[c] = (real)(lo[c] + (hi[c] - lo[c]) * u) - o[c];
        }
        if (r % 11 == 2) d[r % 3] = 0;
        double len = sqrt((double)d[0] * d[0] + (double)d[1] * d[1] + (double)d[2] * d[2]);
        real t1 = (real)(2.5 * len), dt = (real)(len / (r % 2 ? 256 : 2048));
        /* unit direction, t in world units */
        for (int c = 0; c < 3; c++) d[c] = (real)(d[c] / len);
        real jit = (real)rng_uniform(12, 0, r), t0 = (real)(r % 4 == 0 ? 0 : 0.3 * len);
        int na = occgrid_march(&g, o, d, lo, hi, t0, t1, dt, jit, ta, MAXS);
        int nb = march_ref(&g, o, d, lo, hi, t0, t1, dt, jit, tb, MAXS);
        mism += na != nb || memcmp(ta, tb, (size_t)na * sizeof(real)) != 0;
        for (int i = 1; i < na; i++) order += !(ta[i] > ta[i - 1]);
        kept += nb;
        /* all occupied: exactly the samples inside the box (the clip's margins) */
        na = occgrid_march(&full, o, d, lo, hi, t0, t1, dt, jit, ta, MAXS);
        nb = march_ref(&full, o, d, lo, hi, t0, t1, dt, jit, tb, MAXS);
        mism += na != nb || memcmp(ta, tb, (size_t)na * sizeof(real)) != 0;
        kept_full += nb;
    }
    printf("float march: 6000 rays, %ld kept samples (%ld with all occupied), %ld mismatches\n", kept, kept_full, mism);
    CHECK(mism == 0 && order == 0 && kept > 50000 && kept_full > 10 * kept);
    occgrid_free(&full);

    /* thread count does not change the grid */
    OccGrid h;
    int old = omp_get_max_threads();
    omp_set_num_threads(1);
    CHECK(occgrid_alloc(&h, 64, 0.01, 0.95) == 0);
    occgrid_update(&h, blob_fn, NULL, 3, 0);
    omp_set_num_threads(old);
    CHECK(memcmp(g.bits, h.bits, 64 * 64 * 64 / 8) == 0 && memcmp(g.density, h.density, 64 * 64 * 64 * 4) == 0);
    g.full_updates = h.full_updates = 1;
    occgrid_update(&g, blob_fn, NULL, 3, 1);
    omp_set_num_threads(1);
    occgrid_update(&h, blob_fn, NULL, 3, 1);
    omp_set_num_threads(old);
    CHECK(memcmp(g.bits, h.bits, 64 * 64 * 64 / 8) == 0 && memcmp(g.density, h.density, 64 * 64 * 64 * 4) == 0);

    free(ta);
    free(tb);
    occgrid_free(&g);
    occgrid_free(&h);
    return tu_finish("test32_occgrid");
}
