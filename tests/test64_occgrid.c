/* Occupancy grid: conservative occupancy on synthetic fields (Gaussian blobs,
 * a thin slab), the sampling pattern of an update, EMA decay, marching against
 * a sample-by-sample reference, determinism (seed, thread count), checkpoint
 * state, and the update / march times. All checks are exact (bits, counts,
 * float EMA values, marched t) except the fraction bounds stated below. */
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "../src/core/rng.h"
#include "../src/render/occgrid.h"
#include "testutil.h"

/* CPU time of this thread: the machine is shared, so wall time would measure the load */
static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* ---- synthetic fields (on the unit cube) ---- */
typedef struct {
    int nb;
    double c[4][3], s[4], amp[4];
    int slab;           /* thin slab instead of blobs */
    double n[3], off, w, slab_amp;
    double scale;       /* multiplies the field (0 = field off) */
} Field;

static double field_at(const Field *f, const double *x) {
    double v = 0;
    if (f->slab) {
        double dd = f->n[0] * x[0] + f->n[1] * x[1] + f->n[2] * x[2] - f->off;
        v = fabs(dd) < 0.5 * f->w ? f->slab_amp : 0;
    } else {
        for (int b = 0; b < f->nb; b++) {
            double r2 = 0;
            for (int c = 0; c < 3; c++) r2 += (x[c] - f->c[b][c]) * (x[c] - f->c[b][c]);
            v += f->amp[b] * exp(-r2 / (2 * f->s[b] * f->s[b]));
        }
    }
    return v * f->scale;
}

static void field_fn(void *ctx, const real *pts, int n, real *sigma) {
    const Field *f = ctx;
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; i++) {
        double x[3] = {pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]};
        sigma[i] = (real)field_at(f, x);
    }
}

static Field blobs(void) {
    Field f = {0};
    f.nb = 3;
    double c[3][3] = {{0.3, 0.35, 0.4}, {0.7, 0.6, 0.3}, {0.5, 0.7, 0.75}};
    double s[3] = {0.05, 0.03, 0.04}, a[3] = {10, 50, 2};
    memcpy(f.c, c, sizeof c);
    memcpy(f.s, s, sizeof s);
    memcpy(f.amp, a, sizeof a);
    f.scale = 1;
    return f;
}

static void trivial_fn(void *ctx, const real *pts, int n, real *sigma) {
    (void)ctx;
    (void)pts;
    for (int i = 0; i < n; i++) sigma[i] = 0;
}

/* (a) conservative occupancy. Guarantee (after one update that sampled every
 * cell, any jitter): x is occupied whenever {sigma > thr} contains an
 * axis-aligned cube of side two cells around x (that cube contains a whole
 * cell of x's 26-neighbourhood, whose sample then exceeds thr). Blob
 * superlevel sets are balls of radius >= 10 cells, so this holds except in a
 * shell of ~4 h^2 / r <= 0.4 cells at their surface, where the dilation
 * still covers it in practice: we test points there too and require none
 * missed. */
static void test_blobs(OccGrid *gp) {
    OccGrid g;
    CHECK(occgrid_alloc(&g, 128, 0.01, 0.95) == 0);
    Field f = blobs();
    CHECK(occgrid_occupancy(&g) == 1.0); /* nothing skipped before the first update */
    occgrid_update(&g, field_fn, &f, 7, 0);
    long tested = 0, missed = 0;
    real p[3];
    for (long i = 0; i < 250000; i++) { /* uniform points */
        double x[3];
        for (int c = 0; c < 3; c++) x[c] = rng_uniform(11, c, i);
        if (!(field_at(&f, x) > g.threshold)) continue;
        for (int c = 0; c < 3; c++) p[c] = (real)x[c];
        tested++;
        missed += !occgrid_occupied(&g, p);
    }
    long shell = 0;
    for (int b = 0; b < f.nb; b++) { /* points just inside each blob's threshold sphere */
        double r = f.s[b] * sqrt(2 * log(f.amp[b] / g.threshold));
        for (long i = 0; i < 70000; i++) {
            double u[3], len = 0, x[3];
            for (int c = 0; c < 3; c++) {
                u[c] = rng_normal(12 + b, c, i);
                len += u[c] * u[c];
            }
            len = sqrt(len);
            double rr = r * (1 - 1e-4 * rng_uniform(13, b, i));
            for (int c = 0; c < 3; c++) x[c] = f.c[b][c] + rr * u[c] / len;
            if (!(field_at(&f, x) > g.threshold)) continue;
            for (int c = 0; c < 3; c++) p[c] = (real)x[c];
            shell++;
            missed += !occgrid_occupied(&g, p);
        }
    }
    double occ = occgrid_occupancy(&g);
    printf("blobs 128^3: %ld interior + %ld surface points with sigma > thr, %ld not occupied; occupancy %.4f\n",
           tested, shell, missed, occ);
    CHECK(tested > 1000 && shell > 180000);
    CHECK(missed == 0);
    CHECK(occ < 0.5); /* the blobs fill ~3% of the cube: most of it must be free */
    /* the bits are exactly the dilated threshold test of the EMA */
    long bad = 0;
    const int R = g.res;
    for (int z = 0; z < R; z++)
        for (int y = 0; y < R; y++)
            for (int x = 0; x < R; x++) {
                int want = 0;
                for (int dz = -1; dz <= 1; dz++)
                    for (int dy = -1; dy <= 1; dy++)
                        for (int dx = -1; dx <= 1; dx++) {
                            int X = x + dx, Y = y + dy, Z = z + dz;
                            if (X < 0 || Y < 0 || Z < 0 || X >= R || Y >= R || Z >= R) continue;
                            want |= g.density[X + R * (Y + R * Z)] > g.threshold;
                        }
                real q[3] = {(real)((x + 0.5) / R), (real)((y + 0.5) / R), (real)((z + 0.5) / R)};
                bad += occgrid_occupied(&g, q) != want;
            }
    CHECK(bad == 0);
    /* outside the cube, NaN: not occupied; the closed upper face belongs to the last cell */
    real out1[3] = {(real)-1e-9, 0.5, 0.5}, out2[3] = {0.5, (real)1.0000001, 0.5}, nanp[3] = {(real)NAN, 0.5, 0.5};
    CHECK(!occgrid_occupied(&g, out1) && !occgrid_occupied(&g, out2) && !occgrid_occupied(&g, nanp));
    real one[3] = {1, 1, 1};
    CHECK(!occgrid_occupied(&g, one));
    *gp = g; /* kept for the marching test */
    OccGrid h;
    CHECK(occgrid_alloc(&h, 8, 0.01, 0.95) == 0);
    h.density[0] = 1;
    occgrid_update(&h, trivial_fn, NULL, 1, 0);
    CHECK(occgrid_occupancy(&h) == 8.0 / 512); /* one corner cell dilated: 2x2x2 */
    occgrid_fill(&h);
    CHECK(occgrid_occupied(&h, one) && occgrid_occupancy(&h) == 1.0);
    occgrid_free(&h);
    /* threshold 0: any positive density; negative: the default */
    CHECK(occgrid_alloc(&h, 8, 0, 0.95) == 0 && h.threshold == 0);
    h.density[0] = 1e-30f;
    occgrid_rebuild_bits(&h);
    CHECK(occgrid_occupancy(&h) == 8.0 / 512);
    occgrid_free(&h);
    CHECK(occgrid_alloc(&h, 8, -1, 2) == 0 && h.threshold == 0.01 && h.decay == 0.95);
    occgrid_free(&h);
}

/* A slab 0.3 cells thick (oblique), amplitude 1: one jittered sample rarely
 * hits it, so a single update is not conservative; the guarantee here rests on
 * the EMA's memory (a hit stays above thr for ~90 updates) and the dilation
 * (a point of the slab is covered once any of its 27 neighbour cells was hit). */
static void test_slab(void) {
    OccGrid g;
    CHECK(occgrid_alloc(&g, 64, 0.01, 0.95) == 0);
    Field f = {0};
    f.slab = 1;
    double n[3] = {0.36, 0.48, 0.8}; /* unit */
    memcpy(f.n, n, sizeof n);
    f.off = 0.61;
    f.w = 0.3 / 64;
    f.slab_amp = 1;
    f.scale = 1;
    long missed1 = 0, missed = 0, tested = 0;
    for (int u = 0; u < 16; u++) {
        occgrid_update(&g, field_fn, &f, 3, (uint64_t)u);
        if (u == 0 || u == 15) {
            long m = 0;
            tested = 0;
            for (long i = 0; i < 200000; i++) {
                double x[3], s = (rng_uniform(21, 3, i) - 0.5) * f.w * 0.999;
                for (int c = 0; c < 3; c++) x[c] = rng_uniform(21, c, i);
                double dd = n[0] * x[0] + n[1] * x[1] + n[2] * x[2] - f.off;
                for (int c = 0; c < 3; c++) x[c] += (s - dd) * n[c];
                if (!(field_at(&f, x) > g.threshold)) continue;
                if (x[0] < 0 || x[0] > 1 || x[1] < 0 || x[1] > 1 || x[2] < 0 || x[2] > 1) continue;
                real p[3] = {(real)x[0], (real)x[1], (real)x[2]};
                tested++;
                m += !occgrid_occupied(&g, p);
            }
            if (u == 0) missed1 = m;
            else missed = m;
        }
    }
    double occ = occgrid_occupancy(&g);
    printf("slab 64^3 (0.3 cells): %ld points; not occupied after 1 update %ld, after 16 updates %ld; occupancy %.4f\n",
           tested, missed1, missed, occ);
    CHECK(tested > 150000);
    CHECK(missed == 0);
    CHECK(occ < 0.15); /* slab + one cell either side: ~3.5 cells of 64 across */
    occgrid_free(&g);
}

/* Which cells an update samples: every cell during warm-up, then each
 * occupied cell plus a 1/4 fraction of the others; one point per cell, inside it. */
typedef struct {
    int R;
    int *hits;
    long outside;
    const Field *f;
} Recorder;

static void record_fn(void *ctx, const real *pts, int n, real *sigma) {
    Recorder *r = ctx;
    for (int i = 0; i < n; i++) {
        const real *p = pts + 3 * i;
        if (!(p[0] >= 0 && p[0] <= 1 && p[1] >= 0 && p[1] <= 1 && p[2] >= 0 && p[2] <= 1)) {
            r->outside++;
            continue;
        }
        int ix[3];
        for (int c = 0; c < 3; c++) {
            ix[c] = (int)(p[c] * r->R);
            if (ix[c] >= r->R) ix[c] = r->R - 1;
        }
        r->hits[ix[0] + r->R * (ix[1] + r->R * ix[2])]++;
    }
    field_fn((void *)r->f, pts, n, sigma);
}

static void test_sampling(void) {
    OccGrid g;
    const int R = 32, N = R * R * R;
    CHECK(occgrid_alloc(&g, R, 0.01, 0.95) == 0);
    g.full_updates = 2;
    g.batch = 1000; /* several batches, one partial */
    Field f = blobs();
    Recorder rec = {R, calloc(N, sizeof(int)), 0, &f};
    for (int u = 0; u < 2; u++) {
        memset(rec.hits, 0, N * sizeof(int));
        occgrid_update(&g, record_fn, &rec, 5, (uint64_t)u);
        long once = 0;
        for (int i = 0; i < N; i++) once += rec.hits[i] == 1;
        CHECK(once == N);
    }
    uint8_t *was = malloc(N);
    for (int i = 0; i < N; i++) was[i] = (g.bits[i >> 6] >> (i & 63)) & 1;
    memset(rec.hits, 0, N * sizeof(int));
    occgrid_update(&g, record_fn, &rec, 5, 2);
    long occ_missed = 0, multi = 0, free_n = 0, free_hit = 0;
    for (int i = 0; i < N; i++) {
        multi += rec.hits[i] > 1;
        if (was[i]) occ_missed += rec.hits[i] != 1;
        else {
            free_n++;
            free_hit += rec.hits[i];
        }
    }
    double frac = (double)free_hit / (double)free_n;
    printf("post-warm-up update: %ld free cells, sampled fraction %.4f\n", free_n, frac);
    CHECK(rec.outside == 0 && multi == 0 && occ_missed == 0);
    /* binomial with n ~ 3e4: sd ~ 0.0025, so +-0.02 is ~8 sd */
    CHECK(fabs(frac - 0.25) < 0.02);
    free(was);
    free(rec.hits);
    occgrid_free(&g);
}

/* (c) EMA: a constant field of 1 then zero; the EMA equals the float iteration
 * decay * old exactly, and all cells turn free on the first update where it is
 * <= thr (update 91: 0.95^90 < 0.01 < 0.95^89), not before. */
static void test_decay(void) {
    OccGrid g;
    const int R = 16, N = R * R * R;
    CHECK(occgrid_alloc(&g, R, 0.01, 0.95) == 0);
    Field f = blobs();
    f.nb = 1;
    f.s[0] = 1e9; /* constant 1 */
    f.amp[0] = 1;
    occgrid_update(&g, field_fn, &f, 1, 0);
    float want = 1.0f;
    long bad = 0;
    for (int i = 0; i < N; i++) bad += g.density[i] != want;
    CHECK(bad == 0 && occgrid_occupancy(&g) == 1.0);
    f.scale = 0;
    int n_free = -1;
    for (int u = 1; u <= 120; u++) {
        occgrid_update(&g, field_fn, &f, 1, (uint64_t)u);
        want = (float)g.decay * want;
        bad = 0;
        for (int i = 0; i < N; i++) bad += g.density[i] != want;
        CHECK(bad == 0);
        double occ = occgrid_occupancy(&g);
        if ((double)want > g.threshold) CHECK(occ == 1.0);
        else CHECK(occ == 0.0);
        if (occ == 0.0 && n_free < 0) n_free = u;
    }
    printf("EMA: all cells free after %d zero-field updates\n", n_free);
    CHECK(n_free == 90);
    /* a new sample above the decayed value wins (max) */
    f.scale = 5e-3;
    float before = g.density[0];
    occgrid_update(&g, field_fn, &f, 1, 200);
    CHECK(g.density[0] == fmaxf((float)g.decay * before, 5e-3f));
    /* excluded (negative) cells are never sampled, changed or occupied */
    g.density[5] = -1;
    f.scale = 1;
    occgrid_update(&g, field_fn, &f, 1, 201);
    CHECK(g.density[5] == -1.0f && !((g.bits[0] >> 5) & 1) && ((g.bits[0] >> 4) & 1));
    occgrid_free(&g);
}

/* (d) determinism and checkpoint state */
static void run_updates(OccGrid *g, const Field *f, uint64_t seed, int nthreads) {
    int old = omp_get_max_threads();
    omp_set_num_threads(nthreads);
    occgrid_alloc(g, 64, 0.01, 0.95);
    g->full_updates = 2;
    for (int u = 0; u < 4; u++) occgrid_update(g, field_fn, (void *)f, seed, (uint64_t)(100 + u));
    omp_set_num_threads(old);
}

static void test_determinism(void) {
    Field f = blobs();
    OccGrid a, b, c;
    run_updates(&a, &f, 42, 2);
    run_updates(&b, &f, 42, 1);
    run_updates(&c, &f, 43, 2);
    size_t N = 64 * 64 * 64, W = N / 64;
    CHECK(memcmp(a.bits, b.bits, W * 8) == 0);
    CHECK(memcmp(a.density, b.density, N * 4) == 0);
    CHECK(memcmp(a.density, c.density, N * 4) != 0); /* other jitter, other samples */
    /* state round trip */
    size_t n = occgrid_state_size(&a);
    CHECK(n == N + 2);
    float *buf = malloc(n * sizeof(float));
    occgrid_save(&a, buf);
    OccGrid d;
    occgrid_alloc(&d, 64, 0.01, 0.95);
    DnErr err;
    CHECK(occgrid_load(&d, buf, n, &err) == 0);
    CHECK(d.updates == 4 && memcmp(a.bits, d.bits, W * 8) == 0 && memcmp(a.density, d.density, N * 4) == 0);
    CHECK(occgrid_load(&d, buf, n - 1, &err) == -1 && strstr(err.msg, "occgrid"));
    buf[0] = 32;
    CHECK(occgrid_load(&d, buf, n, &err) == -1);
    /* a state saved before any update loads as all occupied */
    OccGrid e;
    occgrid_alloc(&e, 64, 0.01, 0.95);
    occgrid_save(&e, buf);
    CHECK(occgrid_load(&d, buf, n, &err) == 0 && occgrid_occupancy(&d) == 1.0);
    free(buf);
    occgrid_free(&a);
    occgrid_free(&b);
    occgrid_free(&c);
    occgrid_free(&d);
    occgrid_free(&e);
}

/* (b) marching against the sample-by-sample definition, exactly. */
static int march_ref(const OccGrid *g, const real *o, const real *d, const real *lo, const real *hi, real t0, real t1,
                     real dt, real jitter, real *t_out, int max) {
    int n = 0;
    for (long k = 0; n < max; k++) {
        real t = t0 + ((real)k + jitter) * dt;
        if (!(t < t1)) break;
        real p[3];
        for (int c = 0; c < 3; c++) p[c] = (o[c] - lo[c]) / (hi[c] - lo[c]) + t * (d[c] / (hi[c] - lo[c])); /* the header's formula */
        if (!g || occgrid_occupied(g, p)) t_out[n++] = t;
    }
    return n;
}

static void test_march(OccGrid *gp) {
    OccGrid g = *gp;
    Field f = blobs();
    const real lo[3] = {-1, -0.5, -1}, hi[3] = {1, 1.5, 0.5};
    const int MAXS = 40000;
    real *ta = malloc(MAXS * sizeof(real)), *tb = malloc(MAXS * sizeof(real));
    long mism = 0, order = 0, total = 0, rays = 0, trunc_bad = 0, total_full = 0;
    OccGrid full;
    CHECK(occgrid_alloc(&full, 128, 0.01, 0.95) == 0); /* all occupied before any update */
    const real dts[4] = {(real)1e-3, (real)(1.0 / 300), (real)0.02, (real)0.3};
    for (int r = 0; r < 4000; r++) {
        real o[3], d[3];
        for (int c = 0; c < 3; c++) {
            o[c] = (real)(lo[c] - 1 + (hi[c] - lo[c] + 2) * rng_uniform(31, c, r));
            d[c] = (real)rng_normal(32, c, r);
        }
        if (r % 10 == 1) d[r % 3] = 0; /* axis-parallel in one or two axes */
        if (r % 10 == 2) d[0] = d[1] = 0;
        if (r % 50 == 3) d[0] = d[1] = d[2] = 0; /* a point */
        if (r % 10 == 4) /* through a blob centre */
            for (int c = 0; c < 3; c++) d[c] = (real)(lo[c] + f.c[r % 3][c] * (hi[c] - lo[c])) - o[c];
        real jit = r % 7 == 0 ? 0 : r % 7 == 1 ? (real)0.99999994 : (real)rng_uniform(33, 0, r);
        real dt = dts[r % 4], t0 = (real)(r % 3 == 0 ? -0.5 : 0.1), t1 = (real)4;
        int max = r % 13 == 0 ? 17 : MAXS;
        int na = occgrid_march(&g, o, d, lo, hi, t0, t1, dt, jit, ta, max);
        int nb = march_ref(&g, o, d, lo, hi, t0, t1, dt, jit, tb, max);
        rays++;
        total += nb;
        if (na != nb || memcmp(ta, tb, (size_t)na * sizeof(real)) != 0) mism++;
        for (int i = 1; i < na; i++) order += !(ta[i] > ta[i - 1]);
        if (max == 17) trunc_bad += na > 17;
        /* all occupied: exactly the samples inside the box (the clip's margins) */
        na = occgrid_march(&full, o, d, lo, hi, t0, t1, dt, jit, ta, max);
        nb = march_ref(&full, o, d, lo, hi, t0, t1, dt, jit, tb, max);
        mism += na != nb || memcmp(ta, tb, (size_t)na * sizeof(real)) != 0;
        total_full += nb;
        /* g = NULL: every step */
        if (r % 20 == 0) {
            int n0 = occgrid_march(NULL, o, d, lo, hi, t0, t1, dt, jit, ta, MAXS);
            int n1 = march_ref(NULL, o, d, lo, hi, t0, t1, dt, jit, tb, MAXS);
            long want = 0;
            while (t0 + ((real)want + jit) * dt < t1) want++;
            mism += n0 != n1 || n0 != want || memcmp(ta, tb, (size_t)n0 * sizeof(real)) != 0;
            mism += ta[0] != t0 + jit * dt;
            mism += occgrid_march(NULL, o, d, lo, hi, t0, t1, dt, jit, ta, 5) != 5;
        }
    }
    printf("march: %ld rays, %ld kept samples (%ld with all occupied), %ld mismatches with the reference\n", rays, total,
           total_full, mism);
    CHECK(mism == 0 && order == 0 && trunc_bad == 0 && total > 10000 && total_full > 3 * total);
    occgrid_free(&full);
    /* degenerate arguments */
    real o[3] = {0, 0, 0}, d[3] = {0, 0, 1};
    CHECK(occgrid_march(&g, o, d, lo, hi, 0, 1, 0, 0.5, ta, 10) == 0);
    CHECK(occgrid_march(&g, o, d, lo, hi, 1, 0, 0.1, 0.5, ta, 10) == 0);
    CHECK(occgrid_march(&g, o, d, lo, hi, 0, 1, 0.1, 0.5, ta, 0) == 0);
    CHECK(occgrid_march(&g, o, d, lo, hi, 0, (real)INFINITY, (real)0.01, 0.5, ta, MAXS) ==
          march_ref(&g, o, d, lo, hi, 0, 10, (real)0.01, 0.5, tb, MAXS)); /* stops at the box */

    /* speed: rays along z through the blobs, 256 and 1024 steps over the box */
    for (int ns = 256; ns <= 1024; ns *= 4) {
        double t_a = now();
        long steps = 0, kept = 0;
        for (int r = 0; r < 20000; r++) {
            real oo[3] = {(real)(-1 + 2 * rng_uniform(41, 0, r)), (real)(-0.5 + 2 * rng_uniform(41, 1, r)), -1};
            real dd[3] = {(real)(0.2 * rng_normal(42, 0, r)), (real)(0.2 * rng_normal(42, 1, r)), 1};
            kept += occgrid_march(&g, oo, dd, lo, hi, 0, (real)1.5, (real)(1.5 / ns), 0.5, ta, MAXS);
            steps += ns;
        }
        double el = now() - t_a;
        printf("march speed, %d steps per ray: %.1f ns per step (%.2f us per ray, %.1f%% kept)\n", ns,
               1e9 * el / steps, 1e6 * el / 20000, 100.0 * kept / steps);
    }
    free(ta);
    free(tb);
}

/* single-thread CPU time (the shared machine's wall time measures its load);
 * the passes are OpenMP-parallel over cells */
static void test_timing(void) {
    OccGrid g;
    CHECK(occgrid_alloc(&g, 128, 0.01, 0.95) == 0);
    double t_a = now();
    occgrid_update(&g, trivial_fn, NULL, 1, 0);
    double full = now() - t_a;
    g.full_updates = 1;
    for (int i = 0; i < 128 * 128 * 128; i += 97) g.density[i] = 1; /* some occupied cells */
    occgrid_rebuild_bits(&g);
    t_a = now();
    occgrid_update(&g, trivial_fn, NULL, 1, 2);
    double part = now() - t_a;
    t_a = now();
    occgrid_rebuild_bits(&g);
    double bits = now() - t_a;
    printf("update 128^3, trivial density_fn, 1 thread: all cells %.1f ms, 1/4 + occupied (%.1f%%) %.1f ms; bit rebuild %.1f ms\n",
           1e3 * full, 100 * occgrid_occupancy(&g), 1e3 * part, 1e3 * bits);
    occgrid_free(&g);
}

int main(void) {
    /* one thread except where thread counts are compared: on the shared machine
     * a descheduled OpenMP thread stalls every barrier */
    int nt = omp_get_max_threads();
    omp_set_num_threads(1);
    OccGrid g;
    test_blobs(&g);
    test_march(&g);
    occgrid_free(&g);
    test_slab();
    test_sampling();
    test_decay();
    omp_set_num_threads(nt > 1 ? nt : 2);
    test_determinism();
    omp_set_num_threads(1);
    test_timing();
    return tu_finish("test64_occgrid");
}
