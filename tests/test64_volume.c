/* Volume rendering: golden raw2outputs (float64, forward and d raw), finite
 * differences of the backward for every activation, with noise, white
 * background and the near-plane mask, an opaque ray (alpha ~ 1), and the
 * near-plane mask semantics. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/render/volume.h"
#include "testutil.h"

#define SMAX 64

static double loss_of(const VolumeOpts *o, const real *raw, const real *z, const real *d, int S,
                      const real *noise, const real *Grgb, real Gdepth, const real *Gw) {
    real rgb[3], depth, acc, w[SMAX], cache[7 * SMAX];
    volume_forward(o, raw, z, d, S, noise, rgb, &depth, &acc, w, cache);
    double L = rgb[0] * Grgb[0] + rgb[1] * Grgb[1] + rgb[2] * Grgb[2] + depth * Gdepth;
    for (int i = 0; i < S; i++) L += w[i] * Gw[i];
    return L;
}

static void test_golden(void) {
    const int R = 8, S = 64;
    size_t n;
    real *raw = tu_load("raw2outputs", "raw", &n);
    CHECK(n == (size_t)R * S * 4);
    real *z = tu_load("raw2outputs", "z_vals", NULL);
    real *rd = tu_load("raw2outputs", "rays_d", NULL);
    real *Grgb = tu_load("raw2outputs", "G_rgb", NULL);
    real *Gdep = tu_load("raw2outputs", "G_depth", NULL);
    real *Gw = tu_load("raw2outputs", "G_weights", NULL);
    double *w_rgb = tu_load_f64("raw2outputs", "rgb_map", NULL);
    double *w_acc = tu_load_f64("raw2outputs", "acc_map", NULL);
    double *w_dep = tu_load_f64("raw2outputs", "depth_map", NULL);
    double *w_w = tu_load_f64("raw2outputs", "weights", NULL);
    double *w_draw = tu_load_f64("raw2outputs", "grad.raw", NULL);
    VolumeOpts o = {RGB_ACT_SIGMOID, SIGMA_ACT_RELU, 0, 0};
    real rgb[8 * 3], dep[8], acc[8], w[8 * 64], draw[8 * 64 * 4], cache[7 * 64];
    real dd[3];
    CHECK(volume_cache_floats(S) <= 7 * 64);
    for (int r = 0; r < R; r++) {
        volume_forward(&o, raw + r * S * 4, z + r * S, rd + 3 * r, S, NULL, rgb + 3 * r, dep + r, acc + r,
                       w + r * S, cache);
        volume_backward(&o, raw + r * S * 4, z + r * S, rd + 3 * r, S, NULL, cache, Grgb + 3 * r, Gdep[r],
                        Gw + r * S, draw + r * S * 4, dd);
    }
    /* float64 golden: only summation order differs from torch -> 1e-9 relative;
     * atol for weights that underflow to ~0 behind opaque samples. */
    tu_close("raw2outputs rgb_map", rgb, w_rgb, 24, 1e-9, 1e-15);
    tu_close("raw2outputs acc_map", acc, w_acc, 8, 1e-9, 1e-15);
    tu_close("raw2outputs depth_map", dep, w_dep, 8, 1e-9, 1e-15);
    tu_close("raw2outputs weights", w, w_w, 8 * 64, 1e-9, 1e-15);
    /* gradient entries near 0 are sums with cancellation: whole-tensor relative */
    tu_close_norm("raw2outputs d raw (golden)", draw, w_draw, 8 * 64 * 4, 1e-9);
    tu_close("raw2outputs d raw (golden, elementwise)", draw, w_draw, 8 * 64 * 4, 1e-7, 1e-12);
    int last_zero = 1;
    for (int r = 0; r < R; r++) last_zero &= draw[(r * S + S - 1) * 4 + 3] == 0;
    CHECK(last_zero);
    free(raw); free(z); free(rd); free(Grgb); free(Gdep); free(Gw);
    free(w_rgb); free(w_acc); free(w_dep); free(w_w); free(w_draw);
}

/* Deterministic pseudo-random numbers in [0, 1). */
static double urand(unsigned *s) {
    *s = *s * 1664525u + 1013904223u;
    return ((*s >> 8) & 0xFFFFFF) / 16777216.0;
}

/* Central differences of the golden-style loss against the analytic backward,
 * for raw (all S x 4) and d (3). */
static void fd_case(const char *label, const VolumeOpts *o, int S, double dens_lo, double dens_hi,
                    int use_noise, int opaque, unsigned seed) {
    real raw[SMAX * 4], z[SMAX], d[3], noise[SMAX], Grgb[3], Gw[SMAX], Gdep;
    unsigned s = seed;
    for (int i = 0; i < S; i++) {
        for (int k = 0; k < 3; k++) raw[4 * i + k] = (real)(4 * urand(&s) - 2);
        double x;
        do { x = dens_lo + (dens_hi - dens_lo) * urand(&s); } while (fabs(x) < 0.02); /* away from relu's kink */
        raw[4 * i + 3] = (real)x;
        noise[i] = use_noise ? (real)(0.1 * (urand(&s) - 0.5)) : 0;
        Gw[i] = (real)(2 * urand(&s) - 1);
    }
    /* two opaque samples mid-ray: 1 - alpha + 1e-10 ~ 1e-10 behind them */
    if (opaque) {
        raw[4 * (S / 3) + 3] = 3000;
        raw[4 * (2 * S / 3) + 3] = 6000;
    }
    /* keep raw + noise away from 0 as well */
    for (int i = 0; i < S; i++)
        if (fabs(raw[4 * i + 3] + noise[i]) < 0.02) noise[i] = 0;
    z[0] = 0;
    for (int i = 1; i < S; i++) z[i] = z[i - 1] + (real)(0.5 + urand(&s)) / (real)S;
    d[0] = (real)(urand(&s) - 0.5);
    d[1] = (real)(urand(&s) - 0.5);
    d[2] = (real)(-1.0 - urand(&s));
    for (int k = 0; k < 3; k++) Grgb[k] = (real)(2 * urand(&s) - 1);
    Gdep = (real)(2 * urand(&s) - 1);
    const real *nz = use_noise ? noise : NULL;

    real rgb[3], depth, acc, w[SMAX], cache[7 * SMAX], draw[SMAX * 4], dd[3] = {0, 0, 0};
    volume_forward(o, raw, z, d, S, nz, rgb, &depth, &acc, w, cache);
    volume_backward(o, raw, z, d, S, nz, cache, Grgb, Gdep, Gw, draw, dd);

    const double eps = 1e-6;
    double fd[SMAX * 4], fdd[3];
    for (int j = 0; j < 4 * S; j++) {
        real keep = raw[j];
        raw[j] = keep + (real)eps;
        double Lp = loss_of(o, raw, z, d, S, nz, Grgb, Gdep, Gw);
        raw[j] = keep - (real)eps;
        double Lm = loss_of(o, raw, z, d, S, nz, Grgb, Gdep, Gw);
        raw[j] = keep;
        fd[j] = (Lp - Lm) / (2 * eps);
    }
    for (int k = 0; k < 3; k++) {
        real keep = d[k];
        d[k] = keep + (real)eps;
        double Lp = loss_of(o, raw, z, d, S, nz, Grgb, Gdep, Gw);
        d[k] = keep - (real)eps;
        double Lm = loss_of(o, raw, z, d, S, nz, Grgb, Gdep, Gw);
        d[k] = keep;
        fdd[k] = (Lp - Lm) / (2 * eps);
    }
    /* Central differences in double with eps 1e-6: truncation ~1e-12, round-off
     * ~1e-16 |L| / 1e-6 ~ 1e-10, so 1e-6 relative with a 1e-8 floor. */
    char buf[128];
    snprintf(buf, sizeof buf, "%s d raw vs FD", label);
    tu_close(buf, draw, fd, (size_t)4 * S, 1e-6, 1e-8);
    snprintf(buf, sizeof buf, "%s d |d| vs FD", label);
    tu_close(buf, dd, fdd, 3, 1e-6, 1e-8);
    CHECK(draw[4 * (S - 1) + 3] == 0);
}

static void test_fd(void) {
    static const char *rn[3] = {"sigmoid", "exp", "none"};
    static const char *sn[3] = {"relu", "exp", "softplus"};
    /* density ranges per activation: relu crosses 0, exp stays moderate */
    static const double lo[3] = {-3, -4, -3}, hi[3] = {6, 2, 6};
    char label[96];
    unsigned seed = 12345;
    for (int ra = 0; ra < 3; ra++)
        for (int sa = 0; sa < 3; sa++) {
            VolumeOpts o = {(RgbAct)ra, (SigmaAct)sa, 1, 0};
            snprintf(label, sizeof label, "FD %s/%s white noise", rn[ra], sn[sa]);
            fd_case(label, &o, 32, lo[sa], hi[sa], 1, 0, seed++);
        }
    VolumeOpts o1 = {RGB_ACT_SIGMOID, SIGMA_ACT_RELU, 1, 0.3};
    fd_case("FD sigmoid/relu white noise rmnear", &o1, 48, -3, 6, 1, 0, 777);
    VolumeOpts o2 = {RGB_ACT_SIGMOID, SIGMA_ACT_SOFTPLUS, 0, 0.5};
    fd_case("FD sigmoid/softplus rmnear", &o2, 40, -3, 6, 0, 0, 778);
    /* Opaque samples (sigma * delta ~ 50-100): exp(-sigma delta) < 1e-10, so the
     * factor 1 - alpha + 1e-10 is ~1e-10 and everything behind has T <= 1e-10;
     * the samples in front must still get exact gradients. */
    VolumeOpts o3 = {RGB_ACT_SIGMOID, SIGMA_ACT_RELU, 1, 0};
    fd_case("FD opaque samples mid-ray", &o3, 48, -3, 6, 1, 1, 779);
    /* softplus beyond its linear threshold (x - 1 > 20) */
    VolumeOpts o4 = {RGB_ACT_NONE, SIGMA_ACT_SOFTPLUS, 0, 0};
    fd_case("FD softplus linear branch", &o4, 16, 21.5, 40, 0, 0, 780);
}

static void test_rmnear_semantics(void) {
    /* z = 0, .25, .5, .75, 1 and rmnear = .5: published mask is z[i+1] > rmnear,
     * so samples 0 and 1 (z[i+1] = .25, .5) lose their density; sample 2 keeps it. */
    real raw[5 * 4], z[5] = {0, 0.25, 0.5, 0.75, 1}, d[3] = {0, 0, -1};
    for (int i = 0; i < 5; i++) {
        raw[4 * i] = raw[4 * i + 1] = raw[4 * i + 2] = 0;
        raw[4 * i + 3] = 2;
    }
    VolumeOpts o = {RGB_ACT_SIGMOID, SIGMA_ACT_RELU, 0, 0.5};
    real rgb[3], depth, acc, w[5], cache[7 * 5];
    volume_forward(&o, raw, z, d, 5, NULL, rgb, &depth, &acc, w, cache);
    double a = 1 - exp(-2 * 0.25);
    double T2 = (1 + 1e-10) * (1 + 1e-10);
    double want[5] = {0, 0, a * T2, a * T2 * (1 + 1e-10 - a), T2 * (1 + 1e-10 - a) * (1 + 1e-10 - a)};
    tu_close("rmnear mask z[i+1] > rmnear", w, want, 5, 1e-12, 1e-15);
    o.rmnear = 0;
    volume_forward(&o, raw, z, d, 5, NULL, rgb, &depth, &acc, w, cache);
    CHECK(fabs(w[0] - a) < 1e-12);
    /* rgb = 0.5 (sigmoid 0) times acc, plus 1 - acc with white background */
    o.white_bkgd = 1;
    volume_forward(&o, raw, z, d, 5, NULL, rgb, &depth, &acc, w, cache);
    CHECK(fabs(rgb[0] - (0.5 * acc + 1 - acc)) < 1e-12);
}

/* Activation values on a two-sample ray with dist = 1: w0 = 1 - exp(-sigma),
 * and with equal colours rgb = c (w0 + w1) = c (1 + 1e-10). */
static void test_activation_values(void) {
    real z[2] = {0, 0.5}, d[3] = {0, 0, -2}, rgb[3], depth, acc, w[2], cache[14];
    static const char *rn[3] = {"sigmoid", "exp", "none"};
    double cw[3] = {1 / (1 + exp(-0.3)), exp(0.3), 0.3};
    for (int ra = 0; ra < 3; ra++) {
        real raw[8] = {0.3, 0.3, 0.3, 0.7, 0.3, 0.3, 0.3, 0};
        VolumeOpts o = {(RgbAct)ra, SIGMA_ACT_RELU, 0, 0};
        volume_forward(&o, raw, z, d, 2, NULL, rgb, &depth, &acc, w, cache);
        double want = cw[ra] * (1 + 1e-10);
        char label[64];
        snprintf(label, sizeof label, "rgb activation %s", rn[ra]);
        tu_close(label, rgb, &want, 1, 1e-12, 0);
    }
    /* sigma: relu, exp, softplus = Softplus(x - 1) (threshold 20 -> linear) */
    struct { SigmaAct a; double x, sigma; const char *name; } cs[5] = {
        {SIGMA_ACT_RELU, 0.7, 0.7, "relu(0.7)"},
        {SIGMA_ACT_RELU, -0.7, 0, "relu(-0.7)"},
        {SIGMA_ACT_EXP, 0.7, 0, "exp(0.7)"},
        {SIGMA_ACT_SOFTPLUS, 0.7, 0, "softplus(0.7 - 1)"},
        {SIGMA_ACT_SOFTPLUS, 25, 24, "softplus(25 - 1), linear"},
    };
    cs[2].sigma = exp(0.7);
    cs[3].sigma = log1p(exp(-0.3));
    for (int k = 0; k < 5; k++) {
        real raw[8] = {0, 0, 0, (real)cs[k].x, 0, 0, 0, 0};
        VolumeOpts o = {RGB_ACT_SIGMOID, cs[k].a, 0, 0};
        volume_forward(&o, raw, z, d, 2, NULL, rgb, &depth, &acc, w, cache);
        double want = 1 - exp(-cs[k].sigma);
        char label[64];
        snprintf(label, sizeof label, "sigma activation %s", cs[k].name);
        tu_close(label, w, &want, 1, 1e-12, 1e-300);
    }
}

int main(void) {
    test_activation_values();
    test_golden();
    test_fd();
    test_rmnear_semantics();
    return tu_finish("test64_volume");
}
