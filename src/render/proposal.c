#include "proposal.h"
#include <math.h>
#include "../core/vexp.h"

#define IL_EPS 1.1920929e-7 /* mip-NeRF 360: float32 epsilon */

void prop_weights(const real *sigma, int P, real x, real *w) {
    double e[PROP_MAX_BINS];
    dn_exp_scaled(sigma, P, -(double)x, e);
    double T = 1;
    for (int i = 0; i < P; i++) {
        const double a = 1.0 - e[i];
        w[i] = (real)(T * a);
        T *= 1 - a;
    }
}

void prop_resample(const real *w, int P, double pad, double t0, double t1, int N, double jit, real *t, real *dt) {
    double total = 0;
    for (int i = 0; i < P; i++) total += (double)w[i] + pad;
    const double D = (t1 - t0) / P, inv = 1.0 / total;
    /* edges at the quantiles, one merge over the bins (u rises with j) */
    int i = 0;
    double c0 = 0, c1 = ((double)w[0] + pad) * inv, prev = 0;
    for (int j = 0; j <= N; j++) {
        const double u = (j + jit) / (N + 1);
        while (u >= c1 && i < P - 1) {
            i++;
            c0 = c1;
            c1 += ((double)w[i] + pad) * inv;
        }
        double f = (u - c0) / (c1 - c0);
        f = f < 0 ? 0 : f > 1 ? 1 : f;
        const double e = t0 + (i + f) * D;
        if (j > 0) {
            t[j - 1] = (real)(0.5 * (prev + e));
            dt[j - 1] = (real)(e - prev);
        }
        prev = e;
    }
}

double prop_interlevel(const real *t, const real *dt, const real *wf, int n, const real *wp, int P, double t0,
                       double t1, double scale, real *dwp) {
    /* prefix sums of wp make each bound O(1); the gradient goes through a
     * difference array (every bin of [lo, hi) gets the same d B) */
    double cw[PROP_MAX_BINS + 1], diff[PROP_MAX_BINS + 1];
    cw[0] = 0;
    for (int i = 0; i < P; i++) {
        cw[i + 1] = cw[i] + wp[i];
        diff[i] = 0;
    }
    diff[P] = 0;
    const double invD = P / (t1 - t0);
    double L = 0;
    for (int k = 0; k < n; k++) {
        const double a = ((double)t[k] - 0.5 * dt[k] - t0) * invD, b = ((double)t[k] + 0.5 * dt[k] - t0) * invD;
        int lo = (int)floor(a), hi = (int)ceil(b);
        lo = lo < 0 ? 0 : lo > P - 1 ? P - 1 : lo;
        hi = hi <= lo ? lo + 1 : hi > P ? P : hi;
        const double B = cw[hi] - cw[lo], e = (double)wf[k] - B;
        if (e <= 0) continue;
        L += e * e / ((double)wf[k] + IL_EPS);
        const double g = -2.0 * e / ((double)wf[k] + IL_EPS);
        diff[lo] += g;
        diff[hi] -= g;
    }
    double run = 0;
    for (int i = 0; i < P; i++) {
        run += diff[i];
        dwp[i] += (real)(scale * run);
    }
    return L;
}

void prop_weights_backward(const real *sigma, int P, real x, const real *dw, real *dsigma) {
    /* d w_j / d alpha_i: T_i for j = i, -w_j / (1 - alpha_i) for j > i; without
     * the division: d/d alpha_i = T_i (g_i - G_i), G_i = sum_{j>i} g_j alpha_j
     * prod_{i<l<j} (1 - alpha_l), built from the back */
    double ex[PROP_MAX_BINS];
    dn_exp_scaled(sigma, P, -(double)x, ex);
    double T = 1;
    for (int i = 0; i < P; i++) {
        dsigma[i] = (real)T; /* T_i, kept here until the reverse sweep */
        T *= ex[i];
    }
    double G = 0;
    for (int i = P - 1; i >= 0; i--) {
        const double e = ex[i], a = 1 - e, Ti = dsigma[i];
        const double da = Ti * ((double)dw[i] - G);
        G = a * dw[i] + e * G;
        dsigma[i] = (real)(da * e * x);
    }
}
