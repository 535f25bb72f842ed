/* Spherical harmonics (double build).
 * 1. Degrees 1..8 on random unit directions against the textbook real SH
 *    sqrt(2) K_l^m P_l^|m|(cos theta) {cos m phi, sin |m| phi} (K_l^0 P_l^0 for m = 0),
 *    P_l^m with the Condon-Shortley phase from its own recurrence in sin(theta), and
 *    theta, phi from acos / atan2: an evaluation independent of the code's polynomial
 *    form. Tolerance 1e-12 of the basis scale (values are O(1), both in double).
 * 2. Degree 4 at points OFF the sphere against tiny-cuda-nn's 16 written-out
 *    polynomials (its kernel_sh): identical polynomials agree everywhere, so this
 *    pins the polynomial form whose partial derivatives tcnn backpropagates.
 * 3. Backward: central differences (eps 1e-6) of sum(g * Y) in x, y, z treated as
 *    independent, degrees 1..8, relative 1e-6 norm-wise (polynomials of degree <= 7:
 *    truncation ~eps^2, round-off ~1e-16/eps = 1e-10). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "../src/core/rng.h"
#include "../src/model/sh.h"
#include "testutil.h"

#define NDIR 200

static double assoc_legendre(int l, int m, double ct) {
    /* P_m^m = (-1)^m (2m-1)!! sin^m, then upward in l */
    double st = sqrt(fmax(0.0, 1 - ct * ct)), pmm = 1;
    for (int k = 1; k <= m; k++) pmm *= -(2.0 * k - 1) * st;
    if (l == m) return pmm;
    double p1 = (2.0 * m + 1) * ct * pmm;
    if (l == m + 1) return p1;
    double p0 = pmm;
    for (int k = m + 2; k <= l; k++) {
        double p2 = ((2.0 * k - 1) * ct * p1 - (k + m - 1.0) * p0) / (k - m);
        p0 = p1, p1 = p2;
    }
    return p1;
}

static double textbook(int l, int m, double x, double y, double z) {
    int am = abs(m);
    double fr = 1;
    for (int k = l - am + 1; k <= l + am; k++) fr /= k;
    double K = sqrt((2.0 * l + 1) / (4 * DN_PI) * fr);
    double th = acos(z), ph = atan2(y, x), P = assoc_legendre(l, am, cos(th));
    if (m == 0) return K * P;
    return sqrt(2.0) * K * P * (m > 0 ? cos(am * ph) : sin(am * ph));
}

/* tiny-cuda-nn kernel_sh, degree 4 (its constants and forms). */
static void tcnn_sh4(double x, double y, double z, double *o) {
    double xy = x * y, xz = x * z, yz = y * z, x2 = x * x, y2 = y * y, z2 = z * z;
    o[0] = 0.28209479177387814;
    o[1] = -0.48860251190291987 * y;
    o[2] = 0.48860251190291987 * z;
    o[3] = -0.48860251190291987 * x;
    o[4] = 1.0925484305920792 * xy;
    o[5] = -1.0925484305920792 * yz;
    o[6] = 0.94617469575755997 * z2 - 0.31539156525251999;
    o[7] = -1.0925484305920792 * xz;
    o[8] = 0.54627421529603959 * x2 - 0.54627421529603959 * y2;
    o[9] = 0.59004358992664352 * y * (-3.0 * x2 + y2);
    o[10] = 2.8906114426405538 * xy * z;
    o[11] = 0.45704579946446572 * y * (1.0 - 5.0 * z2);
    o[12] = 0.3731763325901154 * z * (5.0 * z2 - 3.0);
    o[13] = 0.45704579946446572 * x * (1.0 - 5.0 * z2);
    o[14] = 1.4453057213202769 * z * (x2 - y2);
    o[15] = 0.59004358992664352 * x * (-x2 + 3.0 * y2);
}

/* ... and its degree-5 band (coefficients 16..24), for the generic path off the sphere. */
static void tcnn_sh5_band(double x, double y, double z, double *o) {
    double xy = x * y, xz = x * z, yz = y * z, x2 = x * x, y2 = y * y, z2 = z * z, x4 = x2 * x2, y4 = y2 * y2,
           z4 = z2 * z2;
    o[0] = 2.5033429417967046 * xy * (x2 - y2);
    o[1] = 1.7701307697799304 * yz * (-3.0 * x2 + y2);
    o[2] = 0.94617469575756008 * xy * (7.0 * z2 - 1.0);
    o[3] = 0.66904654355728921 * yz * (3.0 - 7.0 * z2);
    o[4] = -3.1735664074561294 * z2 + 3.7024941420321507 * z4 + 0.31735664074561293;
    o[5] = 0.66904654355728921 * xz * (3.0 - 7.0 * z2);
    o[6] = 0.47308734787878004 * (x2 - y2) * (7.0 * z2 - 1.0);
    o[7] = 1.7701307697799304 * xz * (-x2 + 3.0 * y2);
    o[8] = -3.7550144126950569 * x2 * y2 + 0.62583573544917614 * x4 + 0.62583573544917614 * y4;
}

/* normalise: unit vectors; otherwise random directions with radius in [0.2, 1.5). */
static void random_dirs(real *d, int n, int normalise, uint64_t stream) {
    for (int i = 0; i < n; i++) {
        double v[3], s = 0;
        for (int c = 0; c < 3; c++) v[c] = rng_normal(5, stream, 3 * i + c), s += v[c] * v[c];
        double r = normalise ? 1 : 0.2 + 1.3 * rng_uniform(5, stream + 1, i);
        for (int c = 0; c < 3; c++) d[3 * i + c] = (real)(v[c] * r / sqrt(s));
    }
}

int main(void) {
    real d[3 * NDIR], out[NDIR * 64];
    double want[NDIR * 64];
    random_dirs(d, NDIR, 1, 1);
    /* pole directions: phi undefined, sin(theta) = 0 */
    d[0] = 0, d[1] = 0, d[2] = 1, d[3] = 0, d[4] = 0, d[5] = -1;
    for (int D = 1; D <= 8; D++) {
        CHECK(sh_dim(D) == D * D);
        const int ld = D * D + 3; /* strided output */
        real *o = malloc(sizeof(real) * NDIR * ld);
        sh_forward(d, NDIR, D, o, ld);
        for (int i = 0; i < NDIR; i++)
            for (int l = 0; l < D; l++)
                for (int m = -l; m <= l; m++) {
                    want[i * D * D + l * l + l + m] = textbook(l, m, d[3 * i], d[3 * i + 1], d[3 * i + 2]);
                    out[i * D * D + l * l + l + m] = o[(size_t)i * ld + l * l + l + m];
                }
        char label[64];
        snprintf(label, sizeof label, "degree %d vs textbook real SH", D);
        tu_close(label, out, want, (size_t)NDIR * D * D, 0, 1e-12);
        free(o);
    }

    random_dirs(d, NDIR, 0, 3);
    sh_forward(d, NDIR, 4, out, 16);
    for (int i = 0; i < NDIR; i++) tcnn_sh4(d[3 * i], d[3 * i + 1], d[3 * i + 2], want + 16 * i);
    tu_close("degree 4 off-sphere vs tcnn polynomials", out, want, (size_t)NDIR * 16, 1e-13, 1e-14);
    sh_forward(d, NDIR, 5, out, 25);
    for (int i = 0; i < NDIR; i++) {
        tcnn_sh4(d[3 * i], d[3 * i + 1], d[3 * i + 2], want + 25 * i);
        tcnn_sh5_band(d[3 * i], d[3 * i + 1], d[3 * i + 2], want + 25 * i + 16);
    }
    tu_close("degree 5 off-sphere vs tcnn polynomials", out, want, (size_t)NDIR * 25, 1e-13, 1e-14);

    /* backward by finite differences, also off the sphere */
    const double eps = 1e-6;
    for (int D = 1; D <= 8; D++) {
        const int K = D * D;
        real g[NDIR * 64], dd[3 * NDIR], p[3], o1[64], o2[64];
        double num[3 * NDIR];
        for (int i = 0; i < NDIR * K; i++) g[i] = (real)rng_normal(6, D, i);
        for (int i = 0; i < 3 * NDIR; i++) dd[i] = (real)0.25; /* backward ADDS */
        sh_backward(d, NDIR, D, g, K, dd);
        for (int i = 0; i < 3 * NDIR; i++) dd[i] -= (real)0.25;
        for (int i = 0; i < NDIR; i++)
            for (int c = 0; c < 3; c++) {
                for (int k = 0; k < 3; k++) p[k] = d[3 * i + k];
                p[c] += eps;
                sh_forward(p, 1, D, o1, K);
                p[c] -= 2 * eps;
                sh_forward(p, 1, D, o2, K);
                double s = 0;
                for (int k = 0; k < K; k++) s += (double)g[i * K + k] * (o1[k] - o2[k]);
                num[3 * i + c] = s / (2 * eps);
            }
        char label[64];
        snprintf(label, sizeof label, "degree %d backward vs FD", D);
        if (D == 1) {
            double mx = 0;
            for (int i = 0; i < 3 * NDIR; i++) mx = fmax(mx, fabs(dd[i]));
            printf("%-44s %s  max|dd| = %g\n", label, mx == 0 ? "ok  " : "FAIL", mx);
            CHECK(mx == 0);
        } else {
            tu_close_norm(label, dd, num, 3 * NDIR, 1e-6);
        }
    }
    return tu_finish("test64_sh");
}
