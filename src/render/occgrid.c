/* Occupancy grid (instant-ngp density grid, one cascade over the unit cube).
 *
 * Update, as instant-ngp's update_density_grid_nerf / ema_grid_samples_nerf:
 * every cell decays (EMA <- decay * EMA) and a sampled cell takes the max with
 * its new sample, i.e. EMA = max(decay * old, sample) for sampled cells and
 * decay * old for the others; negative cells (instant-ngp's "untrained" mark)
 * stay as they are. The first full_updates updates sample every cell; later
 * ones a random uniform_frac of the cells plus every occupied cell (instant-ngp
 * draws 1/4 uniform + 1/4 "non-uniform" samples that prefer cells with
 * density; sampling all occupied cells is the deterministic form of that and
 * keeps the cells the renderer relies on fresh).
 *
 * Bits: EMA > threshold, dilated by one cell (3x3x3). One jittered sample per
 * cell can miss a feature that only covers part of a cell; dilation makes the
 * grid conservative for any feature that fills at least one whole cell of the
 * 26-neighbourhood (and for thin features whose neighbouring cells were hit by
 * a sample within the EMA's memory), at the cost of a shell of one cell of
 * extra samples around every occupied region. */
#include "occgrid.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "../core/rng.h"

#define DEF_THRESHOLD 0.01
#define DEF_DECAY 0.95
#define DEF_BATCH 65536
/* Margin of the marching box clip, in unit-cube units: how far the `real`
 * p01 of a sample may be from the same point in double (~1e-7 times |oa| and
 * |t db|), so it holds while the ray's origin and the marched span stay within
 * a few hundred box sizes of the box. */
#define SKIP_MARGIN 1e-4

static size_t n_cells(const OccGrid *g) { return (size_t)g->res * g->res * g->res; }
static size_t n_words(const OccGrid *g) { return (n_cells(g) + 63) / 64; }

int occgrid_alloc(OccGrid *g, int res, double threshold, double decay) {
    memset(g, 0, sizeof *g);
    if (res <= 0 || res > 1024) return -1;
    g->res = res;
    g->threshold = threshold >= 0 ? threshold : DEF_THRESHOLD; /* 0: any positive density */
    g->decay = (decay > 0 && decay <= 1) ? decay : DEF_DECAY;
    g->full_updates = 16;
    g->uniform_frac = 0.25;
    size_t N = n_cells(g);
    g->batch = g->batch_cap = N < DEF_BATCH ? (int)N : DEF_BATCH;
    g->density = calloc(N, sizeof(float));
    g->bits = calloc(n_words(g), sizeof(uint64_t));
    g->pts = malloc((size_t)g->batch_cap * 3 * sizeof(real));
    g->sigma = malloc((size_t)g->batch_cap * sizeof(real));
    g->cell = malloc((size_t)g->batch_cap * sizeof(uint32_t));
    g->m0 = malloc(N);
    g->m1 = malloc(N);
    if (!g->density || !g->bits || !g->pts || !g->sigma || !g->cell || !g->m0 || !g->m1) {
        occgrid_free(g);
        return -1;
    }
    occgrid_fill(g);
    return 0;
}

void occgrid_free(OccGrid *g) {
    free(g->density);
    free(g->bits);
    free(g->pts);
    free(g->sigma);
    free(g->cell);
    free(g->m0);
    free(g->m1);
    memset(g, 0, sizeof *g);
}

/* Packs a byte mask into the bitfield (bits past the last cell stay 0). */
static void pack_bits(OccGrid *g, const uint8_t *m) {
    const size_t N = n_cells(g), W = n_words(g);
#pragma omp parallel for schedule(static)
    for (size_t w = 0; w < W; w++) {
        uint64_t v = 0;
        size_t b0 = w * 64, b1 = b0 + 64 < N ? b0 + 64 : N;
        for (size_t i = b0; i < b1; i++) v |= (uint64_t)(m[i] != 0) << (i - b0);
        g->bits[w] = v;
    }
}

void occgrid_fill(OccGrid *g) {
    const size_t N = n_cells(g);
#pragma omp parallel for schedule(static)
    for (size_t i = 0; i < N; i++) g->m0[i] = !(g->density[i] < 0);
    pack_bits(g, g->m0);
}

void occgrid_rebuild_bits(OccGrid *g) {
    const int R = g->res;
    const size_t N = n_cells(g), RR = (size_t)R * R;
    const double thr = g->threshold;
    uint8_t *a = g->m0, *b = g->m1;
#pragma omp parallel for schedule(static)
    for (size_t i = 0; i < N; i++) a[i] = (double)g->density[i] > thr;
    /* separable 3x3x3 dilation: x (a -> b), y (b -> a), z (a -> b) */
#pragma omp parallel for schedule(static)
    for (size_t row = 0; row < RR; row++) {
        const uint8_t *s = a + row * R;
        uint8_t *o = b + row * R;
        for (int x = 0; x < R; x++) o[x] = s[x] | (x > 0 ? s[x - 1] : 0) | (x + 1 < R ? s[x + 1] : 0);
    }
#pragma omp parallel for schedule(static)
    for (size_t row = 0; row < RR; row++) {
        const int y = (int)(row % R);
        const uint8_t *s = b + row * R, *sm = y > 0 ? s - R : NULL, *sp = y + 1 < R ? s + R : NULL;
        uint8_t *o = a + row * R;
        for (int x = 0; x < R; x++) o[x] = s[x] | (sm ? sm[x] : 0) | (sp ? sp[x] : 0);
    }
#pragma omp parallel for schedule(static)
    for (size_t row = 0; row < RR; row++) {
        const int z = (int)(row / R);
        const uint8_t *s = a + row * R, *sm = z > 0 ? s - RR : NULL, *sp = z + 1 < R ? s + RR : NULL;
        uint8_t *o = b + row * R;
        const float *dn = g->density + row * R;
        for (int x = 0; x < R; x++) o[x] = (s[x] | (sm ? sm[x] : 0) | (sp ? sp[x] : 0)) & !(dn[x] < 0);
    }
    pack_bits(g, b);
}

static int bit_at(const OccGrid *g, size_t i) { return (int)((g->bits[i >> 6] >> (i & 63)) & 1u); }

void occgrid_update(OccGrid *g, OccDensityFn fn, void *ctx, uint64_t seed, uint64_t step) {
    const int R = g->res;
    const size_t N = n_cells(g);
    const uint64_t stream = RNG_STREAM_OCC + step;
    const int full = g->updates < g->full_updates;
    const double frac = g->uniform_frac;
    const float decay = (float)g->decay;
    uint8_t *sel = g->m0;
    /* which cells to sample (one 64-bit draw: 16-bit uniforms for 4 cells);
     * every non-excluded cell decays */
    const uint64_t cut = (uint64_t)(frac * 65536.0 + 0.5);
#pragma omp parallel for schedule(static)
    for (size_t q = 0; q < (N + 3) / 4; q++) {
        uint64_t r = full ? 0 : rng_bits(seed, stream, 2 * (uint64_t)q + 1);
        for (size_t i = 4 * q; i < 4 * q + 4 && i < N; i++, r >>= 16) {
            float v = g->density[i];
            if (v < 0) {
                sel[i] = 0;
                continue;
            }
            sel[i] = full || bit_at(g, i) || (r & 0xFFFF) < cut;
            g->density[i] = decay * v;
        }
    }
    const real inv = (real)1 / (real)R;
    const double u21 = 1.0 / 2097152.0;
    const int B = g->batch > 0 && g->batch < g->batch_cap ? g->batch : g->batch_cap;
    size_t i = 0;
    while (i < N) {
        int n = 0;
        for (; i < N && n < B; i++)
            if (sel[i]) g->cell[n++] = (uint32_t)i;
        if (n == 0) break;
#pragma omp parallel for schedule(static)
        for (int j = 0; j < n; j++) {
            uint32_t c = g->cell[j];
            /* one 64-bit draw gives the three 21-bit jitters */
            uint64_t r = rng_bits(seed, stream, 2 * (uint64_t)c);
            int x = (int)(c % R), y = (int)((c / R) % R), z = (int)(c / ((size_t)R * R));
            real *p = g->pts + 3 * (size_t)j;
            p[0] = ((real)x + (real)((double)(r & 0x1FFFFF) * u21)) * inv;
            p[1] = ((real)y + (real)((double)((r >> 21) & 0x1FFFFF) * u21)) * inv;
            p[2] = ((real)z + (real)((double)((r >> 42) & 0x1FFFFF) * u21)) * inv;
        }
        fn(ctx, g->pts, n, g->sigma);
        for (int j = 0; j < n; j++) {
            float s = (float)g->sigma[j];
            float *e = g->density + g->cell[j];
            if (s > *e) *e = s; /* NaN never wins */
        }
    }
    g->updates++;
    occgrid_rebuild_bits(g);
}

/* Cell index of p01, or -1 outside [0,1]^3 (NaN included). */
static inline long cell_of(int R, real px, real py, real pz) {
    if (!(px >= 0 && px <= 1 && py >= 0 && py <= 1 && pz >= 0 && pz <= 1)) return -1;
    int x = (int)(px * (real)R), y = (int)(py * (real)R), z = (int)(pz * (real)R);
    if (x >= R) x = R - 1;
    if (y >= R) y = R - 1;
    if (z >= R) z = R - 1;
    return (long)x + (long)R * ((long)y + (long)R * z);
}

int occgrid_occupied(const OccGrid *g, const real *p) {
    long c = cell_of(g->res, p[0], p[1], p[2]);
    return c >= 0 && bit_at(g, (size_t)c);
}

double occgrid_occupancy(const OccGrid *g) {
    const size_t W = n_words(g);
    long long cnt = 0;
    for (size_t w = 0; w < W; w++) cnt += __builtin_popcountll(g->bits[w]);
    return (double)cnt / (double)n_cells(g);
}

/* Largest k with t0 + (k + jitter) dt <= t (in double), clamped to [lo, hi]. */
static long long k_before(double t, double t0, double dt, double jitter, long long lo, long long hi) {
    double k = floor((t - t0) / dt - jitter);
    if (!(k > (double)lo)) return lo; /* NaN too */
    if (k >= (double)hi) return hi;
    return (long long)k;
}

/* The ray o + t d in unit-cube coordinates: p01 = oa + t db. */
static void unit_ray(const real *o, const real *d, const real *lo, const real *hi, real *oa, real *db) {
    for (int c = 0; c < 3; c++) {
        real ext = hi[c] - lo[c];
        oa[c] = (o[c] - lo[c]) / ext;
        db[c] = d[c] / ext;
    }
}

/* Sample by sample (a per-cell DDA skip costs more than it saves at the ~2
 * samples per cell of the default march_step); only the parts of the ray
 * outside the box are skipped, with a margin (SKIP_MARGIN in p01, one sample
 * in k) so the result equals the sample-by-sample test. */
int occgrid_march(const OccGrid *g, const real *o, const real *d, const real *lo, const real *hi, real t0, real t1,
                  real dt, real jitter, real *t_out, int max) {
    if (max <= 0 || !(dt > 0)) return 0;
    int n = 0;
    long long k = 0, kend = 1ll << 60;
    real oa[3] = {0, 0, 0}, db[3] = {0, 0, 0};
    if (g) {
        const double mg = SKIP_MARGIN;
        double te = -INFINITY, tx = INFINITY; /* the ray inside the box grown by mg */
        unit_ray(o, d, lo, hi, oa, db);
        for (int c = 0; c < 3; c++) {
            double a = oa[c], b = db[c];
            if (b == 0) {
                if (!(a >= -mg && a <= 1 + mg)) return 0;
            } else {
                double ta = (-mg - a) / b, tb = (1 + mg - a) / b;
                if (ta > tb) {
                    double s = ta;
                    ta = tb;
                    tb = s;
                }
                if (ta > te) te = ta;
                if (tb < tx) tx = tb;
            }
        }
        if (!(te <= tx)) return 0; /* misses the box (NaN too) */
        if (te > -INFINITY) k = k_before(te, t0, dt, jitter, 0, kend) - 1;
        if (k < 0) k = 0;
        if (tx < INFINITY) kend = k_before(tx, t0, dt, jitter, -1, kend) + 2;
    }
    const int R = g ? g->res : 0;
    for (; k < kend && n < max; k++) {
        real t = t0 + ((real)k + jitter) * dt;
        if (!(t < t1)) break;
        if (g) {
            long c = cell_of(R, oa[0] + t * db[0], oa[1] + t * db[1], oa[2] + t * db[2]);
            if (c < 0 || !bit_at(g, (size_t)c)) continue;
        }
        t_out[n++] = t;
    }
    return n;
}

double occgrid_thickness(const OccGrid *g, const real *o, const real *d, const real *lo, const real *hi, const real *t,
                         int n) {
    real oa[3], db[3];
    unit_ray(o, d, lo, hi, oa, db);
    double sum = 0;
    for (int i = 0; i < n; i++) {
        long c = cell_of(g->res, oa[0] + t[i] * db[0], oa[1] + t[i] * db[1], oa[2] + t[i] * db[2]);
        if (c >= 0 && g->density[c] > 0) sum += g->density[c];
    }
    return sum;
}

size_t occgrid_state_size(const OccGrid *g) { return 2 + n_cells(g); }

void occgrid_save(const OccGrid *g, float *buf) {
    buf[0] = (float)g->res;
    buf[1] = (float)g->updates; /* exact up to 2^24 updates */
    memcpy(buf + 2, g->density, n_cells(g) * sizeof(float));
}

int occgrid_load(OccGrid *g, const float *buf, size_t n, DnErr *err) {
    if (n != occgrid_state_size(g)) return dn_fail(err, "occgrid: state has %zu values, want %zu", n, occgrid_state_size(g));
    if (buf[0] != (float)g->res) return dn_fail(err, "occgrid: state resolution %g, grid %d", (double)buf[0], g->res);
    if (!(buf[1] >= 0)) return dn_fail(err, "occgrid: bad update count %g", (double)buf[1]);
    g->updates = (long long)buf[1];
    memcpy(g->density, buf + 2, n_cells(g) * sizeof(float));
    if (g->updates == 0)
        occgrid_fill(g);
    else
        occgrid_rebuild_bits(g);
    return 0;
}
