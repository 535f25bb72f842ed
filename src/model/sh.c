/* Real spherical harmonics as polynomials in (x, y, z), in the form tiny-cuda-nn
 * evaluates them: Y_l^m = A_l^m Q_l^|m|(z) T_m(x, y), with
 *   Q_l^m = d^m P_l / dz^m               (Legendre derivative: a polynomial in z),
 *   T_m = Re (x + i y)^m (m >= 0), Im (x + i y)^|m| (m < 0),
 *   A_l^m = K_l^m for m = 0, sqrt(2) (-1)^m K_l^|m| otherwise (Condon-Shortley phase),
 *   K_l^m = sqrt((2l+1)/(4 pi) (l-m)!/(l+m)!), coefficient index l^2 + l + m.
 * On the unit sphere this is the standard real SH basis; off it, the polynomial is
 * the same one tcnn differentiates (x, y, z treated as independent), so the
 * backward matches tcnn's dy_dx. The derivative identities are exact:
 *   d Q_l^m / dz = Q_l^{m+1},  d (x+iy)^m / dx = m (x+iy)^{m-1},  d/dy = i m (x+iy)^{m-1}. */
#include "sh.h"
#include <math.h>
#include <pthread.h>
#include <stddef.h>

#define SH_MAX_DEGREE 8

int sh_dim(int degree) { return degree * degree; }

typedef struct {
    real A[SH_MAX_DEGREE * SH_MAX_DEGREE];      /* per coefficient */
    real ra[SH_MAX_DEGREE][SH_MAX_DEGREE];      /* Q recurrence: (2l-1)/(l-m) */
    real rb[SH_MAX_DEGREE][SH_MAX_DEGREE];      /* (l+m-1)/(l-m) */
    real qmm[SH_MAX_DEGREE];                    /* Q_m^m = (2m-1)!! */
} ShConst;

static void sh_consts(int D, ShConst *c) {
    for (int l = 0; l < D; l++)
        for (int m = -l; m <= l; m++) {
            int am = m < 0 ? -m : m;
            double ratio = 1; /* (l-|m|)! / (l+|m|)! */
            for (int k = l - am + 1; k <= l + am; k++) ratio /= k;
            double K = sqrt((2.0 * l + 1) / (4 * DN_PI) * ratio);
            c->A[l * l + l + m] = (real)(m == 0 ? K : sqrt(2.0) * ((am & 1) ? -K : K));
        }
    double df = 1;
    for (int m = 0; m < D; m++) {
        c->qmm[m] = (real)df;
        df *= 2 * m + 1;
        for (int l = m + 2; l < D; l++) {
            c->ra[l][m] = (real)((2.0 * l - 1) / (l - m));
            c->rb[l][m] = (real)((double)(l + m - 1) / (l - m));
        }
    }
}

/* The constants of every degree, computed once: sh_forward / sh_backward are
 * called per ray (n = 1) in the renderer's per-ray loops, which recomputed
 * them (square roots and factorial loops) for every ray. */
static ShConst sh_table[SH_MAX_DEGREE + 1];
static pthread_once_t sh_table_once = PTHREAD_ONCE_INIT;

static void sh_table_init(void) {
    for (int D = 1; D <= SH_MAX_DEGREE; D++) sh_consts(D, &sh_table[D]);
}

static const ShConst *sh_consts_of(int D) {
    pthread_once(&sh_table_once, sh_table_init);
    return &sh_table[D];
}

/* Q[l][m] for 0 <= m <= l < D, and Q[l][l+1] = 0 (for d/dz). */
static inline void sh_q(const ShConst *c, int D, real z, real Q[SH_MAX_DEGREE][SH_MAX_DEGREE + 1]) {
    for (int m = 0; m < D; m++) {
        Q[m][m] = c->qmm[m];
        Q[m][m + 1] = 0;
        if (m + 1 < D) Q[m + 1][m] = (real)(2 * m + 1) * z * c->qmm[m];
        for (int l = m + 2; l < D; l++) Q[l][m] = c->ra[l][m] * z * Q[l - 1][m] - c->rb[l][m] * Q[l - 2][m];
    }
}

/* Cm[m] + i Sm[m] = (x + i y)^m */
static inline void sh_cs(int D, real x, real y, real *Cm, real *Sm) {
    Cm[0] = 1, Sm[0] = 0;
    for (int m = 1; m < D; m++) {
        Cm[m] = x * Cm[m - 1] - y * Sm[m - 1];
        Sm[m] = x * Sm[m - 1] + y * Cm[m - 1];
    }
}

/* Degree 4 (the one the field uses), unrolled from the same recurrences. */
static inline void sh4_row(const real *A, real x, real y, real z, real *o) {
    real z2 = z * z, xy = x * y, x2y2 = x * x - y * y;
    real c3 = x * x2y2 - y * (2 * xy), s3 = x * (2 * xy) + y * x2y2;
    /* Q_l^m(z): Q10 = z, Q20 = (3z^2-1)/2, Q21 = 3z, Q30 = (5z^3-3z)/2, Q31 = (15z^2-3)/2, Q32 = 15z */
    real q20 = (real)1.5 * z2 - (real)0.5, q31 = (real)7.5 * z2 - (real)1.5;
    real q30 = z * ((real)2.5 * z2 - (real)1.5);
    o[0] = A[0];
    o[1] = A[1] * y, o[2] = A[2] * z, o[3] = A[3] * x;
    o[4] = A[4] * 3 * (2 * xy), o[5] = A[5] * 3 * z * y, o[6] = A[6] * q20, o[7] = A[7] * 3 * z * x;
    o[8] = A[8] * 3 * x2y2;
    o[9] = A[9] * 15 * s3, o[10] = A[10] * 15 * z * (2 * xy), o[11] = A[11] * q31 * y, o[12] = A[12] * q30;
    o[13] = A[13] * q31 * x, o[14] = A[14] * 15 * z * x2y2, o[15] = A[15] * 15 * c3;
}

/* d/dx, d/dy, d/dz of sh4_row, contracted with g. */
static inline void sh4_row_backward(const real *A, real x, real y, real z, const real *g, real *gx, real *gy,
                                    real *gz) {
    real z2 = z * z, xy = x * y, x2y2 = x * x - y * y, q31 = (real)7.5 * z2 - (real)1.5;
    real w[16];
    for (int k = 1; k < 16; k++) w[k] = g[k] * A[k];
    *gx = w[3] + 6 * w[4] * y + 3 * w[7] * z + 6 * w[8] * x + 90 * w[9] * xy + 30 * w[10] * y * z + w[13] * q31 +
          30 * w[14] * z * x + 45 * w[15] * x2y2;
    *gy = w[1] + 6 * w[4] * x + 3 * w[5] * z - 6 * w[8] * y + 45 * w[9] * x2y2 + 30 * w[10] * x * z + w[11] * q31 -
          30 * w[14] * z * y - 90 * w[15] * xy;
    *gz = w[2] + 3 * w[5] * y + 3 * w[6] * z + 3 * w[7] * x + 30 * w[10] * xy + 15 * w[11] * z * y + w[12] * q31 +
          15 * w[13] * z * x + 15 * w[14] * x2y2;
}

static void sh_row(const ShConst *c, int D, real x, real y, real z, real *o) {
    real Q[SH_MAX_DEGREE][SH_MAX_DEGREE + 1], Cm[SH_MAX_DEGREE], Sm[SH_MAX_DEGREE];
    sh_q(c, D, z, Q);
    sh_cs(D, x, y, Cm, Sm);
    for (int l = 0; l < D; l++) {
        const real *A = c->A + l * l + l;
        real *ol = o + l * l + l;
        ol[0] = A[0] * Q[l][0];
        for (int m = 1; m <= l; m++) {
            ol[m] = A[m] * Q[l][m] * Cm[m];
            ol[-m] = A[-m] * Q[l][m] * Sm[m];
        }
    }
}

static int sh_clamp_degree(int degree) { return degree < 1 ? 1 : degree > SH_MAX_DEGREE ? SH_MAX_DEGREE : degree; }

static inline void sh_forward_one(const ShConst *c, int D, const real *di, real *o) {
    if (D == 4)
        sh4_row(c->A, di[0], di[1], di[2], o);
    else
        sh_row(c, D, di[0], di[1], di[2], o);
}

/* The renderer calls these per ray (n = 1) from inside its own parallel
 * loops: small n runs without an OpenMP region, whose set-up, even with a
 * false if clause, cost 5120 calls per training step (2% of it). */
void sh_forward(const real *d, int n, int degree, real *out, int ldo) {
    const int D = sh_clamp_degree(degree);
    const ShConst *c = sh_consts_of(D);
    if (n < 8192) {
        for (int i = 0; i < n; i++) sh_forward_one(c, D, d + 3 * (size_t)i, out + (size_t)i * ldo);
        return;
    }
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; i++) sh_forward_one(c, D, d + 3 * (size_t)i, out + (size_t)i * ldo);
}

static inline void sh_backward_one(const ShConst *c, int D, const real *di, const real *g, real *ddi) {
    real Q[SH_MAX_DEGREE][SH_MAX_DEGREE + 1], Cm[SH_MAX_DEGREE], Sm[SH_MAX_DEGREE];
    if (D == 4) {
        real gx, gy, gz;
        sh4_row_backward(c->A, di[0], di[1], di[2], g, &gx, &gy, &gz);
        ddi[0] += gx, ddi[1] += gy, ddi[2] += gz;
        return;
    }
    sh_q(c, D, di[2], Q);
    sh_cs(D, di[0], di[1], Cm, Sm);
    real gx = 0, gy = 0, gz = 0;
    for (int l = 1; l < D; l++) {
        const real *A = c->A + l * l + l, *gl = g + l * l + l;
        gz += gl[0] * A[0] * Q[l][1];
        for (int m = 1; m <= l; m++) {
            real wc = gl[m] * A[m], ws = gl[-m] * A[-m];
            real q = Q[l][m], mq = (real)m * q;
            /* d/dx: C_m -> m C_{m-1}, S_m -> m S_{m-1}; d/dy: C_m -> -m S_{m-1}, S_m -> m C_{m-1} */
            gx += mq * (wc * Cm[m - 1] + ws * Sm[m - 1]);
            gy += mq * (ws * Cm[m - 1] - wc * Sm[m - 1]);
            gz += Q[l][m + 1] * (wc * Cm[m] + ws * Sm[m]);
        }
    }
    ddi[0] += gx, ddi[1] += gy, ddi[2] += gz;
}

void sh_backward(const real *d, int n, int degree, const real *dout, int ldo, real *dd) {
    const int D = sh_clamp_degree(degree);
    const ShConst *c = sh_consts_of(D);
    if (n < 8192) {
        for (int i = 0; i < n; i++) sh_backward_one(c, D, d + 3 * (size_t)i, dout + (size_t)i * ldo, dd + 3 * (size_t)i);
        return;
    }
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; i++) sh_backward_one(c, D, d + 3 * (size_t)i, dout + (size_t)i * ldo, dd + 3 * (size_t)i);
}
