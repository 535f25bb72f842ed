#include "embed.h"
#include <math.h>
#include <stddef.h>

/* Frequencies are 2^linspace(0, L-1, L) = 2^k exactly, so freq * x is exact in
 * both precisions and the only rounding is in sin/cos (computed in double). */

int embed_dim(int in_dim, int L) { return in_dim * (1 + 2 * L); }

void embed_forward(const real *x, int ldx, int n, int in_dim, int L, real *out, int ldo) {
#pragma omp parallel for schedule(static) if (n > 4096)
    for (int r = 0; r < n; r++) {
        const real *xr = x + (size_t)r * ldx;
        real *o = out + (size_t)r * ldo;
        for (int j = 0; j < in_dim; j++) o[j] = xr[j];
        double freq = 1.0;
        for (int k = 0; k < L; k++, freq *= 2.0) {
            real *os = o + in_dim * (1 + 2 * k), *oc = os + in_dim;
            for (int j = 0; j < in_dim; j++) {
                double a = freq * (double)xr[j];
                os[j] = (real)sin(a);
                oc[j] = (real)cos(a);
            }
        }
    }
}

void embed_backward(const real *x, int ldx, int n, int in_dim, int L, const real *dout, int ldo,
                    real *dx, int lddx) {
#pragma omp parallel for schedule(static) if (n > 4096)
    for (int r = 0; r < n; r++) {
        const real *xr = x + (size_t)r * ldx;
        const real *g = dout + (size_t)r * ldo;
        real *d = dx + (size_t)r * lddx;
        for (int j = 0; j < in_dim; j++) {
            double acc = (double)g[j], freq = 1.0;
            for (int k = 0; k < L; k++, freq *= 2.0) {
                double a = freq * (double)xr[j];
                const real *gs = g + in_dim * (1 + 2 * k), *gc = gs + in_dim;
                acc += freq * (cos(a) * (double)gs[j] - sin(a) * (double)gc[j]);
            }
            d[j] += (real)acc;
        }
    }
}
