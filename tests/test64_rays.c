/* Rays: ray_for_pixel by hand, ndc_forward against the published ndc_rays
 * (golden, float64), ndc_backward and normalize3_backward against central
 * finite differences. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "testutil.h"
#include "../src/render/rays.h"

#define NR 16

/* Deterministic upstream gradients, O(1) and of mixed sign. */
static double upstream(int i) { return sin(1.3 * i + 0.7) + 0.25; }

static void test_ray_for_pixel(void) {
    /* R = rotation by +90 deg about z (not symmetric, so a transposed R would fail), T = (1, 2, 3). */
    const real c2w[12] = {0, -1, 0, 1, 1, 0, 0, 2, 0, 0, 1, 3};
    const double K[9] = {100, 0, 50, 0, 200, 40, 0, 0, 1};
    real o[3], d[3];
    ray_for_pixel(c2w, K, (real)60.5, (real)30.5, o, d);
    /* camera dir ((60.5-50)/100, -(30.5-40)/200, -1) = (0.105, 0.0475, -1); R maps (a, b, c) to (-b, a, c) */
    const double want_d[3] = {-0.0475, 0.105, -1}, want_o[3] = {1, 2, 3};
    /* exact up to double round-off of the two divisions */
    tu_close("ray_for_pixel d (hand)", d, want_d, 3, 1e-14, 1e-15);
    tu_close("ray_for_pixel o (hand)", o, want_o, 3, 0, 0);
}

static void test_ndc_golden(const double *HWf, const real *ro, const real *rd) {
    double *want_o = tu_load_f64("ndc_rays", "ndc_o", NULL), *want_d = tu_load_f64("ndc_rays", "ndc_d", NULL);
    real on[NR * 3], dn[NR * 3];
    for (int i = 0; i < NR; i++) ndc_forward(HWf[0], HWf[1], HWf[2], 1.0, ro + 3 * i, rd + 3 * i, on + 3 * i, dn + 3 * i);
    /* float64 golden, same operation order: 1e-9 relative (tiny atol for entries near 0) */
    tu_close("ndc_forward o vs golden", on, want_o, NR * 3, 1e-9, 1e-12);
    tu_close("ndc_forward d vs golden", dn, want_d, NR * 3, 1e-9, 1e-12);
    free(want_o);
    free(want_d);
}

/* L = sum_k go_k o_ndc_k + gd_k d_ndc_k for ray inputs x = (o, d). */
static double ndc_loss(const double *HWf, const real *o, const real *d, const real *go, const real *gd) {
    real on[3], dn[3];
    ndc_forward(HWf[0], HWf[1], HWf[2], 1.0, o, d, on, dn);
    double L = 0;
    for (int k = 0; k < 3; k++) L += go[k] * on[k] + gd[k] * dn[k];
    return L;
}

static void test_ndc_backward_fd(const double *HWf, const real *ro, const real *rd) {
    const double eps = 1e-6;
    real g[NR * 6];
    double fdd[NR * 6];
    double max_ozgrad = 0;
    for (int i = 0; i < NR; i++) {
        real go[3], gd[3], x[6];
        for (int k = 0; k < 3; k++) {
            go[k] = (real)upstream(6 * i + k);
            gd[k] = (real)upstream(6 * i + 3 + k);
            x[k] = ro[3 * i + k];
            x[3 + k] = rd[3 * i + k];
        }
        /* start from a known value to check that backward ADDS */
        real *gi = g + 6 * i;
        for (int k = 0; k < 6; k++) gi[k] = (real)0.5;
        ndc_backward(HWf[0], HWf[1], HWf[2], 1.0, x, x + 3, go, gd, gi, gi + 3);
        for (int k = 0; k < 6; k++) gi[k] -= (real)0.5;
        if (fabs(gi[2]) > max_ozgrad) max_ozgrad = fabs(gi[2]);
        for (int k = 0; k < 6; k++) {
            real xp[6], xm[6];
            for (int m = 0; m < 6; m++) xp[m] = xm[m] = x[m];
            xp[k] += eps;
            xm[k] -= eps;
            fdd[6 * i + k] = (ndc_loss(HWf, xp, xp + 3, go, gd) - ndc_loss(HWf, xm, xm + 3, go, gd)) / (2 * eps);
        }
    }
    /* central differences, eps 1e-6: truncation ~eps^2, round-off ~1e-16/eps = 1e-10 absolute;
     * 1e-6 relative per element, with 1e-8 absolute for the d/do.z entries that are exactly 0 */
    tu_close("ndc_backward vs central FD", g, fdd, NR * 6, 1e-6, 1e-8);
    tu_close_norm("ndc_backward vs central FD (norm)", g, fdd, NR * 6, 1e-6);
    /* the shift makes o_ndc depend on o.z through t: this gradient must not vanish */
    printf("max |dL/do.z| = %.3g\n", max_ozgrad);
    CHECK(max_ozgrad > 1e-3);
}

static void test_normalize3(const real *rd) {
    const double eps = 1e-6;
    double fdd[NR * 3], want_v[NR * 3];
    real g[NR * 3], v[NR * 3];
    for (int i = 0; i < NR; i++) {
        const real *d = rd + 3 * i;
        double n = sqrt((double)d[0] * d[0] + (double)d[1] * d[1] + (double)d[2] * d[2]);
        for (int k = 0; k < 3; k++) want_v[3 * i + k] = d[k] / n;
        normalize3_forward(d, v + 3 * i);
        real dv[3] = {(real)upstream(3 * i), (real)upstream(3 * i + 1), (real)upstream(3 * i + 2)};
        real *gi = g + 3 * i;
        gi[0] = gi[1] = gi[2] = (real)-0.25;
        normalize3_backward(d, dv, gi);
        for (int k = 0; k < 3; k++) gi[k] += (real)0.25;
        for (int k = 0; k < 3; k++) {
            real xp[3] = {d[0], d[1], d[2]}, xm[3] = {d[0], d[1], d[2]}, vp[3], vm[3];
            xp[k] += eps;
            xm[k] -= eps;
            normalize3_forward(xp, vp);
            normalize3_forward(xm, vm);
            double Lp = 0, Lm = 0;
            for (int m = 0; m < 3; m++) { Lp += dv[m] * vp[m]; Lm += dv[m] * vm[m]; }
            fdd[3 * i + k] = (Lp - Lm) / (2 * eps);
        }
    }
    tu_close("normalize3_forward", v, want_v, NR * 3, 1e-14, 1e-15);
    /* same FD budget as above */
    tu_close("normalize3_backward vs central FD", g, fdd, NR * 3, 1e-6, 1e-8);
}

int main(void) {
    size_t nh, no, nd;
    double *HWf = tu_load_f64("ndc_rays", "HWf", &nh);
    real *ro = tu_load("ndc_rays", "rays_o", &no), *rd = tu_load("ndc_rays", "rays_d", &nd);
    CHECK(nh == 3 && no == NR * 3 && nd == NR * 3);
    test_ray_for_pixel();
    test_ndc_golden(HWf, ro, rd);
    test_ndc_backward_fd(HWf, ro, rd);
    test_normalize3(rd);
    free(HWf);
    free(ro);
    free(rd);
    return tu_finish("test64_rays");
}
