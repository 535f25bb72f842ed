#include "hashgrid.h"
#include <math.h>
#include <stdio.h>
#ifdef _OPENMP
#include <omp.h>
#endif
#include "../core/rng.h"
#if defined(__AVX512F__) && !defined(DN_REAL_IS_DOUBLE) && !defined(DN_SCALAR_KERNELS)
/* AVX-512 forms of the F = 2 forward and backward (the production layout) */
#include <immintrin.h>
#include <string.h>
#define HG_VEC2 1
#endif

/* Conventions (documented for the integrator and the tests):
 * - Level l has resolution N_l = floor(base * b^l + 1e-6) (the epsilon keeps the
 *   finest level at finest_res when b^(L-1) rounds just below it) and vertices
 *   0..N_l on each axis, i.e. (N_l+1)^3 of them.
 * - A point x in [0,1] maps to p = x * N_l (no half-cell offset, as in the paper
 *   and the header; tcnn uses x * (N_l' - 1) + 0.5). Cell c = floor(p) clamped to
 *   N_l - 1 (so x = 1 uses the last cell with fraction 1), fraction f = p - c.
 *   p is computed in double in both builds: x * N_l is then exact, and the float
 *   build loses no accuracy in the fraction at fine levels.
 * - Coordinates outside [0,1] (and NaN) are clamped; d out / d x on a clamped
 *   axis is 0. At exactly 0 or 1 the one-sided derivative is used.
 * - Dense level: index = ix + iy R + iz R^2 with R = N_l + 1. Hashed level:
 *   (ix ^ iy * 2654435761 ^ iz * 805459861) mod 2^log2T in uint32 arithmetic.
 * - Table layout: level after level; entry e of level l holds F features at
 *   level_off[l] + e * F.
 * - dfdx layout: dfdx[((i * out_dim) + l * F + f) * 3 + axis]. */

#define PRIME_Y 2654435761u
#define PRIME_Z 805459861u

/* Points per block. Levels are visited one after another for a block, so one
 * level's table is hot at a time; 64 points keep the scratch in L1 and let the
 * prefetches of a block's 512 corners land before the second pass (measured:
 * 64 beat 32, 128 and 256 on random points). */
#define HG_BLOCK 64
/* Blocks per span of the forward (forward_range): a render 3% faster on one
 * thread (8 and 64 alike; bench_render on fern). */
#define HG_SPAN 8

void hashgrid_register(HashGrid *g, ParamSet *ps, const char *prefix) {
    if (g->L < 1) g->L = 1;
    if (g->L > HASH_MAX_LEVELS) g->L = HASH_MAX_LEVELS;
    if (g->F < 1) g->F = 1;
    if (g->log2T < 1) g->log2T = 1;
    if (g->log2T > 30) g->log2T = 30;
    if (!(g->base_res >= 1)) g->base_res = 1;
    if (!(g->finest_res >= g->base_res)) g->finest_res = g->base_res;
    double lb = g->L > 1 ? (log(g->finest_res) - log(g->base_res)) / (g->L - 1) : 0.0;
    uint64_t T = 1ull << g->log2T;
    size_t off = 0;
    for (int l = 0; l < g->L; l++) {
        double r = floor(g->base_res * exp(lb * l) + 1e-6);
        if (r < 1) r = 1;
        if (r > 1 << 30) r = 1 << 30;
        int N = (int)r;
        uint64_t R = (uint64_t)N + 1, dense = R * R * R;
        g->res[l] = N;
        g->dense[l] = dense <= T;
        g->size[l] = (uint32_t)(g->dense[l] ? dense : T);
        g->level_off[l] = off;
        off += (size_t)g->size[l] * g->F;
    }
    g->table_floats = off;
    g->out_dim = g->L * g->F;
    char name[PARAM_NAME_LEN];
    snprintf(name, sizeof name, "%s.table", prefix);
    int shape[1] = {(int)off};
    g->table = params_add(ps, name, 1, shape);
}

void hashgrid_init(const HashGrid *g, real *P, uint64_t seed, uint64_t stream) {
    real *t = P + g->table;
    long long n = (long long)g->table_floats;
#pragma omp parallel for schedule(static) if (n > 65536)
    for (long long i = 0; i < n; i++) t[i] = (real)((2 * rng_uniform(seed, stream, (uint64_t)i) - 1) * 1e-4);
}

/* Per-block scratch of one level, structure of arrays so the first pass
 * vectorises: corner indices (bit 0 = x+1, bit 1 = y+1, bit 2 = z+1),
 * fractions, and d p / d x (N, or 0 on a clamped axis). */
typedef struct {
    uint32_t idx[8][HG_BLOCK];
    real f[3][HG_BLOCK], s[3][HG_BLOCK];
} LevelBlock;

/* One axis of a block of points (contiguous: see soa_block). The selects
 * below only vectorise when GCC may assume comparisons do not trap. */
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((optimize("no-trapping-math")))
#endif
static void axis_prep(const real *restrict xa, int cnt, double Nd, double top, uint32_t *restrict c,
                             real *restrict f, real *restrict s) {
#if !defined(DN_REAL_IS_DOUBLE) && defined(__FMA__)
    /* In float with the product's rounding error from an FMA: hi + lo = x N
     * exactly, hi - floor(hi) is exact, so (hi - fl) + lo is the exact
     * fraction rounded once, as the float of the double computation below:
     * the same bits, in 16 lanes instead of 8. When hi rounded up onto an
     * integer the fraction comes out negative and the cell is one lower. */
    const float Nf = (float)Nd, tf = (float)top;
    for (int b = 0; b < cnt; b++) {
        float v = xa[b];
        int inside = (v >= 0.0f) & (v <= 1.0f);
        v = v > 0.0f ? v : 0.0f; /* NaN -> 0 */
        v = v < 1.0f ? v : 1.0f;
        const float hi = v * Nf, lo = fmaf(v, Nf, -hi);
        float fl = floorf(hi);
        fl = (hi - fl) + lo < 0.0f ? fl - 1.0f : fl;
        fl = fl < tf ? fl : tf; /* x = 1: last cell, fraction 1 */
        c[b] = (uint32_t)(int32_t)fl;
        f[b] = (hi - fl) + lo;
        s[b] = Nf * (real)inside;
    }
#else
    for (int b = 0; b < cnt; b++) {
        double v = (double)xa[b];
        int inside = (v >= 0.0) & (v <= 1.0);
        v = v > 0.0 ? v : 0.0; /* NaN -> 0 */
        v = v < 1.0 ? v : 1.0;
        double p = v * Nd, fl = floor(p);
        fl = fl < top ? fl : top; /* x = 1: last cell, fraction 1 */
        c[b] = (uint32_t)(int32_t)fl;
        f[b] = (real)(p - fl);
        s[b] = (real)Nd * (real)inside;
    }
#endif
}

/* Points i0..i1 (rows of 3) as three contiguous rows of ld: read with
 * stride 3, GCC peels the last 16 points of every axis into 8-wide and
 * scalar code (the vector loop would read past the row's end), about half of
 * axis_prep's time; transposed once per span, the levels read them in
 * vectors. */
static void soa_block(const real *x, int i0, int i1, real *xs, int ld) {
    for (int i = i0; i < i1; i++) {
        const real *p = x + (size_t)i * 3;
        xs[i - i0] = p[0], xs[ld + i - i0] = p[1], xs[2 * ld + i - i0] = p[2];
    }
}

/* First pass over a block: cells, fractions and corner indices; then the
 * corners' cache lines are prefetched so that the second pass finds them in
 * cache (the gathers are otherwise latency bound on hashed levels). */
static inline void level_prep(const HashGrid *g, int l, const real *tab, const real *xs, int ldx, int cnt,
                              LevelBlock *restrict lb, int write) {
    const int N = g->res[l], F = g->F;
    const double Nd = (double)N, top = (double)(N - 1);
    const uint32_t R = (uint32_t)N + 1, RR = R * R, mask = g->size[l] - 1;
    uint32_t cx[HG_BLOCK], cy[HG_BLOCK], cz[HG_BLOCK];
    axis_prep(xs, cnt, Nd, top, cx, lb->f[0], lb->s[0]);
    axis_prep(xs + ldx, cnt, Nd, top, cy, lb->f[1], lb->s[1]);
    axis_prep(xs + 2 * ldx, cnt, Nd, top, cz, lb->f[2], lb->s[2]);
    if (g->dense[l]) {
        for (int b = 0; b < cnt; b++) {
            uint32_t i = cx[b] + R * cy[b] + RR * cz[b];
            lb->idx[0][b] = i, lb->idx[1][b] = i + 1, lb->idx[2][b] = i + R, lb->idx[3][b] = i + R + 1;
            lb->idx[4][b] = i + RR, lb->idx[5][b] = i + RR + 1, lb->idx[6][b] = i + RR + R;
            lb->idx[7][b] = i + RR + R + 1;
        }
    } else {
        for (int b = 0; b < cnt; b++) {
            uint32_t x0 = cx[b], x1 = cx[b] + 1;
            uint32_t y0 = cy[b] * PRIME_Y, y1 = y0 + PRIME_Y;
            uint32_t z0 = cz[b] * PRIME_Z, z1 = z0 + PRIME_Z;
            lb->idx[0][b] = (x0 ^ y0 ^ z0) & mask, lb->idx[1][b] = (x1 ^ y0 ^ z0) & mask;
            lb->idx[2][b] = (x0 ^ y1 ^ z0) & mask, lb->idx[3][b] = (x1 ^ y1 ^ z0) & mask;
            lb->idx[4][b] = (x0 ^ y0 ^ z1) & mask, lb->idx[5][b] = (x1 ^ y0 ^ z1) & mask;
            lb->idx[6][b] = (x0 ^ y1 ^ z1) & mask, lb->idx[7][b] = (x1 ^ y1 ^ z1) & mask;
        }
    }
    for (int b = 0; b < cnt; b++)
        for (int j = 0; j < 8; j++) {
            if (write)
                __builtin_prefetch(tab + (size_t)lb->idx[j][b] * F, 1, 3);
            else
                __builtin_prefetch(tab + (size_t)lb->idx[j][b] * F, 0, 3);
        }
}

/* Second pass. F is a literal at the call sites that matter so the feature
 * loops unroll. Interpolation by successive lerps: the value and the three
 * partial derivatives share the x- and y-lerps. */
static inline void level_forward(const HashGrid *g, int l, const real *tab, int i0, int is, int i1,
                                 const LevelBlock *lb, real *out, int ldo, real *dfdx, const int F) {
    const int od = g->out_dim;
    for (int i = is; i < i1; i++) { /* the block starts at i0, this call at is */
        const int b = i - i0;
        const real f[3] = {lb->f[0][b], lb->f[1][b], lb->f[2][b]}, s[3] = {lb->s[0][b], lb->s[1][b], lb->s[2][b]};
        real *o = out + (size_t)i * ldo + l * F;
        real *d = dfdx ? dfdx + ((size_t)i * od + (size_t)l * F) * 3 : NULL;
        for (int k = 0; k < F; k++) {
            real v[8];
            for (int j = 0; j < 8; j++) v[j] = tab[(size_t)lb->idx[j][b] * F + k];
            /* lerp along x for the 4 (y, z) edges */
            real e0 = v[1] - v[0], e1 = v[3] - v[2], e2 = v[5] - v[4], e3 = v[7] - v[6];
            real a0 = v[0] + f[0] * e0, a1 = v[2] + f[0] * e1, a2 = v[4] + f[0] * e2, a3 = v[6] + f[0] * e3;
            /* along y */
            real ey0 = a1 - a0, ey1 = a3 - a2;
            real b0 = a0 + f[1] * ey0, b1 = a2 + f[1] * ey1;
            real ez = b1 - b0;
            o[k] = b0 + f[2] * ez;
            if (d) {
                real dx0 = e0 + f[1] * (e1 - e0), dx1 = e2 + f[1] * (e3 - e2);
                d[k * 3 + 0] = s[0] * (dx0 + f[2] * (dx1 - dx0));
                d[k * 3 + 1] = s[1] * (ey0 + f[2] * (ey1 - ey0));
                d[k * 3 + 2] = s[2] * ez;
            }
        }
    }
}

#ifdef HG_VEC2
/* v[0..7] of eight points, each twice: the lane pair (2p, 2p + 1) of point p */
static inline __m512 pair_lanes(const real *v) {
    const __m512i dup = _mm512_set_epi32(7, 7, 6, 6, 5, 5, 4, 4, 3, 3, 2, 2, 1, 1, 0, 0);
    return _mm512_permutexvar_ps(dup, _mm512_castps256_ps512(_mm256_loadu_ps(v)));
}

/* a corner's two features as one 64-bit word (may_alias: the table is float) */
typedef long long __attribute__((may_alias)) hg_u64;

/* level_forward for F = 2, eight points at a time: one 64-bit load fetches
 * both features of a corner of a point (the scalar loop makes two loads per
 * corner and point and cannot vectorise the indexed reads). Lane 2p + k holds
 * point p, feature k. The same multiplies and adds in the same order as
 * level_forward (no FMA: the C code is not contracted either), so the bits are
 * the same. Returns the points done (a multiple of 8); the caller finishes the
 * rest. */
static inline int level_forward2_vec(const HashGrid *g, int l, const real *tab, int i0, int i1,
                                     const LevelBlock *lb, real *out, int ldo, real *dfdx) {
    const int od = g->out_dim, cnt = i1 - i0;
    int b = 0;
    for (; b + 8 <= cnt; b += 8) {
        __m512 v[8];
        /* eight 64-bit loads per corner, inserted into the vector two by two
         * (AVX-512F's 128-bit insert): on this Zen 5 faster than one VPGATHERDQ
         * (bench_hashgrid forward at 2^17 +4-6%, a bench_render view -3-6%),
         * the same values */
        const hg_u64 *t64 = (const hg_u64 *)(const void *)tab;
        for (int j = 0; j < 8; j++) {
            const uint32_t *ix = &lb->idx[j][b];
            __m512i z = _mm512_castsi128_si512(_mm_set_epi64x(t64[ix[1]], t64[ix[0]]));
            z = _mm512_inserti32x4(z, _mm_set_epi64x(t64[ix[3]], t64[ix[2]]), 1);
            z = _mm512_inserti32x4(z, _mm_set_epi64x(t64[ix[5]], t64[ix[4]]), 2);
            z = _mm512_inserti32x4(z, _mm_set_epi64x(t64[ix[7]], t64[ix[6]]), 3);
            v[j] = _mm512_castsi512_ps(z);
        }
        const __m512 f0 = pair_lanes(&lb->f[0][b]);
        const __m512 f1 = pair_lanes(&lb->f[1][b]);
        const __m512 f2 = pair_lanes(&lb->f[2][b]);
        const __m512 e0 = _mm512_sub_ps(v[1], v[0]), e1 = _mm512_sub_ps(v[3], v[2]);
        const __m512 e2 = _mm512_sub_ps(v[5], v[4]), e3 = _mm512_sub_ps(v[7], v[6]);
        const __m512 a0 = _mm512_add_ps(v[0], _mm512_mul_ps(f0, e0)), a1 = _mm512_add_ps(v[2], _mm512_mul_ps(f0, e1));
        const __m512 a2 = _mm512_add_ps(v[4], _mm512_mul_ps(f0, e2)), a3 = _mm512_add_ps(v[6], _mm512_mul_ps(f0, e3));
        const __m512 ey0 = _mm512_sub_ps(a1, a0), ey1 = _mm512_sub_ps(a3, a2);
        const __m512 b0 = _mm512_add_ps(a0, _mm512_mul_ps(f1, ey0)), b1 = _mm512_add_ps(a2, _mm512_mul_ps(f1, ey1));
        const __m512 ez = _mm512_sub_ps(b1, b0);
        float o[16];
        _mm512_storeu_ps(o, _mm512_add_ps(b0, _mm512_mul_ps(f2, ez)));
        for (int p = 0; p < 8; p++) memcpy(out + (size_t)(i0 + b + p) * ldo + l * 2, o + 2 * p, 2 * sizeof(float));
        if (dfdx) {
            const __m512 s0 = pair_lanes(&lb->s[0][b]);
            const __m512 s1 = pair_lanes(&lb->s[1][b]);
            const __m512 s2 = pair_lanes(&lb->s[2][b]);
            const __m512 dx0 = _mm512_add_ps(e0, _mm512_mul_ps(f1, _mm512_sub_ps(e1, e0)));
            const __m512 dx1 = _mm512_add_ps(e2, _mm512_mul_ps(f1, _mm512_sub_ps(e3, e2)));
            float dx[16], dy[16], dz[16];
            _mm512_storeu_ps(dx, _mm512_mul_ps(s0, _mm512_add_ps(dx0, _mm512_mul_ps(f2, _mm512_sub_ps(dx1, dx0)))));
            _mm512_storeu_ps(dy, _mm512_mul_ps(s1, _mm512_add_ps(ey0, _mm512_mul_ps(f2, _mm512_sub_ps(ey1, ey0)))));
            _mm512_storeu_ps(dz, _mm512_mul_ps(s2, ez));
            for (int p = 0; p < 8; p++) {
                real *d = dfdx + ((size_t)(i0 + b + p) * od + (size_t)l * 2) * 3;
                d[0] = dx[2 * p], d[1] = dy[2 * p], d[2] = dz[2 * p];
                d[3] = dx[2 * p + 1], d[4] = dy[2 * p + 1], d[5] = dz[2 * p + 1];
            }
        }
    }
    return b;
}
#endif

static inline void level_backward(const HashGrid *g, int l, real *gt, int i0, int i1, const LevelBlock *lb,
                                  const real *dout, int ldo, const int F) {
    for (int i = i0; i < i1; i++) {
        const int b = i - i0;
        const real f[3] = {lb->f[0][b], lb->f[1][b], lb->f[2][b]};
        real w[8];
        real gx = 1 - f[0], gy = 1 - f[1], gz = 1 - f[2];
        real w00 = gy * gz, w10 = f[1] * gz, w01 = gy * f[2], w11 = f[1] * f[2];
        w[0] = gx * w00, w[1] = f[0] * w00, w[2] = gx * w10, w[3] = f[0] * w10;
        w[4] = gx * w01, w[5] = f[0] * w01, w[6] = gx * w11, w[7] = f[0] * w11;
        const real *go = dout + (size_t)i * ldo + l * F;
#ifdef HG_VEC2
        if (F == 2) {
            /* both features of a corner in one 64-bit load, multiply, add and store */
            const __m128 gv = _mm_castsi128_ps(_mm_loadl_epi64((const __m128i *)go));
            for (int j = 0; j < 8; j++) {
                real *t = gt + (size_t)lb->idx[j][b] * 2;
                __m128 v = _mm_castsi128_ps(_mm_loadl_epi64((const __m128i *)t));
                v = _mm_add_ps(v, _mm_mul_ps(_mm_set1_ps(w[j]), gv));
                _mm_storel_epi64((__m128i *)t, _mm_castps_si128(v));
            }
            continue;
        }
#endif
        for (int j = 0; j < 8; j++) {
            real *t = gt + (size_t)lb->idx[j][b] * F;
            for (int k = 0; k < F; k++) t[k] += w[j] * go[k];
        }
    }
}

/* Points i0..i1 in blocks of HG_BLOCK, level after level: one level's table
 * (1 MB at 2^17 x 2 floats) stays in L2 for all the blocks of the range
 * instead of all levels' tables passing through it for every block. */
static void forward_range(const HashGrid *g, const real *P, const real *x, int i0, int i1, real *out, int ldo,
                          real *dfdx) {
    enum { LD = HG_BLOCK * HG_SPAN };
    LevelBlock lb;
    real xs[3 * LD];
    soa_block(x, i0, i1, xs, LD);
    for (int l = 0; l < g->L; l++) {
        const real *tab = P + g->table + g->level_off[l];
        for (int b0 = i0; b0 < i1; b0 += HG_BLOCK) {
            const int b1 = b0 + HG_BLOCK < i1 ? b0 + HG_BLOCK : i1;
            level_prep(g, l, tab, xs + (b0 - i0), LD, b1 - b0, &lb, 0);
            switch (g->F) {
            case 1: level_forward(g, l, tab, b0, b0, b1, &lb, out, ldo, dfdx, 1); break;
            case 2: {
#ifdef HG_VEC2
                const int done = level_forward2_vec(g, l, tab, b0, b1, &lb, out, ldo, dfdx);
                if (b0 + done < b1) level_forward(g, l, tab, b0, b0 + done, b1, &lb, out, ldo, dfdx, 2);
#else
                level_forward(g, l, tab, b0, b0, b1, &lb, out, ldo, dfdx, 2);
#endif
                break;
            }
            case 4: level_forward(g, l, tab, b0, b0, b1, &lb, out, ldo, dfdx, 4); break;
            default: level_forward(g, l, tab, b0, b0, b1, &lb, out, ldo, dfdx, g->F); break;
            }
        }
    }
}

void hashgrid_forward(const HashGrid *g, const real *P, const real *x, int n, real *out, int ldo, real *dfdx) {
    const int span = HG_BLOCK * HG_SPAN;
    int nb = (n + span - 1) / span;
    /* Each point's outputs depend only on that point: any thread count gives the same bits.
     * Dynamic: on a busy machine a thread that has the core takes over the spans
     * of one that was preempted instead of waiting for it at the barrier. */
#pragma omp parallel for schedule(dynamic, 1) if (nb > 1)
    for (int b = 0; b < nb; b++) {
        int i0 = b * span, i1 = i0 + span < n ? i0 + span : n;
        forward_range(g, P, x, i0, i1, out, ldo, dfdx);
    }
}

void hashgrid_backward(const HashGrid *g, const real *P, real *G, const real *x, int n, const real *dout, int ldo,
                       const real *dfdx, real *dx) {
    /* Table gradient: thread t owns levels t, t+T, ...; within a level the points
     * are visited in index order, so every entry sums its terms in the same order
     * whatever the thread count: no atomics, bit-identical results. Points go in
     * blocks so a block's dout rows are reused from cache across the thread's levels. */
#pragma omp parallel
    {
#ifdef _OPENMP
        int T = omp_get_num_threads(), t = omp_get_thread_num();
#else
        int T = 1, t = 0;
#endif
        LevelBlock lb;
        real xs[3 * HG_BLOCK];
        for (int i0 = 0; i0 < n; i0 += HG_BLOCK) {
            int i1 = i0 + HG_BLOCK < n ? i0 + HG_BLOCK : n;
            soa_block(x, i0, i1, xs, HG_BLOCK);
            for (int l = t; l < g->L; l += T) {
                real *gt = G + g->table + g->level_off[l];
                level_prep(g, l, gt, xs, HG_BLOCK, i1 - i0, &lb, 1);
                switch (g->F) {
                case 1: level_backward(g, l, gt, i0, i1, &lb, dout, ldo, 1); break;
                case 2: level_backward(g, l, gt, i0, i1, &lb, dout, ldo, 2); break;
                case 4: level_backward(g, l, gt, i0, i1, &lb, dout, ldo, 4); break;
                default: level_backward(g, l, gt, i0, i1, &lb, dout, ldo, g->F); break;
                }
            }
        }
    }
    if (dx && dfdx) {
        const int od = g->out_dim;
        /* Per point, outputs summed in index order: independent of the thread count. */
#pragma omp parallel for schedule(static) if (n > 4096)
        for (int i = 0; i < n; i++) {
            const real *go = dout + (size_t)i * ldo, *d = dfdx + (size_t)i * od * 3;
            real s0 = 0, s1 = 0, s2 = 0;
            for (int k = 0; k < od; k++) {
                s0 += go[k] * d[k * 3 + 0];
                s1 += go[k] * d[k * 3 + 1];
                s2 += go[k] * d[k * 3 + 2];
            }
            dx[(size_t)i * 3 + 0] += s0;
            dx[(size_t)i * 3 + 1] += s1;
            dx[(size_t)i * 3 + 2] += s2;
        }
    }
}
