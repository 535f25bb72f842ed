/* Array exp (src/core/vexp.c) against the scalar expressions it replaces, in the
 * float program (where the AVX-512 libmvec path is compiled when available):
 * dn_exp_real (contiguous, in place, and strided as a column of 16-wide rows),
 * dn_exp_scaled (double results) and dn_sigmoid_real, for lengths 0, 1, 7, 8, 9,
 * 33 and 4097 (every tail of the 8-wide vectors). Arguments uniform in [-30, 15].
 * Each float result must be within 1 ulp of (float)exp((double)x) and, over the
 * 16.6 k values, at most 0.1% may differ at all (libmvec's 4 ulp in double can move
 * a float rounding only for arguments next to a boundary; measured: none in 16.7 M).
 * The double results within 8 ulp (4 ulp claimed). Elements past n are untouched. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/core/vexp.h"
#include "testutil.h"

#define NMAX 4097
#define LD 16

static int ulps_f(float a, float b) {
    if (a == b) return 0;
    int ia, ib;
    memcpy(&ia, &a, 4);
    memcpy(&ib, &b, 4);
    return ia > ib ? ia - ib : ib - ia;
}

int main(void) {
    static float x[NMAX * LD], y[NMAX + 8], z[NMAX + 8];
    static double e[NMAX + 8];
    const int lens[] = {0, 1, 7, 8, 9, 33, NMAX};
    long total = 0, differ = 0;
    int worst = 0;
    double worst_d = 0;
    for (int t = 0; t < (int)(sizeof lens / sizeof lens[0]); t++) {
        const int n = lens[t];
        for (int i = 0; i < n * LD; i++) x[i] = (float)(-30 + 45 * rng_uniform(7, t, (uint64_t)i));
        for (int mode = 0; mode < 3; mode++) {
            const long ld = mode == 1 ? LD : 1;
            for (int i = 0; i < n + 8; i++) y[i] = -1;
            if (mode == 2) { /* in place */
                for (int i = 0; i < n; i++) y[i] = x[i];
                dn_exp_real(y, n, 1, y);
            } else {
                dn_exp_real(x, n, ld, y);
            }
            for (int i = 0; i < n; i++) {
                const float ref = (float)exp((double)x[i * ld]);
                const int u = ulps_f(y[i], ref);
                worst = u > worst ? u : worst;
                differ += u != 0;
                total++;
            }
            for (int i = n; i < n + 8; i++) CHECK(y[i] == -1);
        }
        for (int i = 0; i < n + 8; i++) z[i] = -1;
        dn_sigmoid_real(x, n, z);
        for (int i = 0; i < n; i++) {
            const float ref = (float)(1.0 / (1.0 + exp(-(double)x[i])));
            const int u = ulps_f(z[i], ref);
            worst = u > worst ? u : worst;
            differ += u != 0;
            total++;
        }
        for (int i = n; i < n + 8; i++) CHECK(z[i] == -1);
        const double s = -0.37;
        for (int i = 0; i < n + 8; i++) e[i] = -1;
        dn_exp_scaled(x, n, s, e);
        for (int i = 0; i < n; i++) {
            const double ref = exp(s * (double)x[i]);
            const double r = fabs(e[i] - ref) / ref / 2.220446049250313e-16;
            worst_d = r > worst_d ? r : worst_d;
        }
        for (int i = n; i < n + 8; i++) CHECK(e[i] == -1);
    }
    printf("float results: %ld of %ld differ from the scalar ones, worst %d ulp; double: worst %.1f ulp\n", differ,
           total, worst, worst_d);
    CHECK(worst <= 1);
    CHECK(differ * 1000 <= total);
    CHECK(worst_d <= 8);
    return tu_finish("test32_vexp");
}
