/* Published raw2outputs (NeRF.py of Deblur-NeRF) for one ray, and its backward.
 * Activations as published: sigmoid, exp, none (identity), relu, and
 * softplus = nn.Softplus()(x - 1) (beta 1, threshold 20: linear once x - 1 > 20).
 * render_rmnearplane: density = mask * density with mask = z[i+1] > rmnear
 * (published: z_vals[:, 1:] > render_rmnearplane / 128, eval mode only). */
#include "volume.h"
#include <math.h>

/* float build: single-precision libm (the hot loop runs ~1e6 times a step) */
#ifdef DN_REAL_IS_DOUBLE
#define R_EXP exp
#define R_LOG1P log1p
#else
#define R_EXP expf
#define R_LOG1P log1pf
#endif

/* Per sample in the cache: c0 c1 c2, alpha, T (transmittance before it),
 * da/dx (x = raw density input) and da/d|d|. */
#define VC 7

int volume_cache_floats(int S) { return VC * S; }

static inline real rgb_act_f(RgbAct a, real x) {
    switch (a) {
    case RGB_ACT_SIGMOID: return (real)1 / ((real)1 + R_EXP(-x));
    case RGB_ACT_EXP: return R_EXP(x);
    default: return x;
    }
}

/* Derivative from the activated value c (all three are expressible in c). */
static inline real rgb_act_grad(RgbAct a, real c) {
    switch (a) {
    case RGB_ACT_SIGMOID: return c * ((real)1 - c);
    case RGB_ACT_EXP: return c;
    default: return 1;
    }
}

/* sigma and d sigma / d x. */
static inline real sigma_act_f(SigmaAct a, real x, real *g) {
    switch (a) {
    case SIGMA_ACT_EXP: {
        real s = R_EXP(x);
        *g = s;
        return s;
    }
    case SIGMA_ACT_SOFTPLUS: {
        real y = x - (real)1;
        if (y > (real)20) { /* torch Softplus threshold */
            *g = 1;
            return y;
        }
        real e = R_EXP(y);
        *g = e / (e + (real)1);
        return R_LOG1P(e);
    }
    default: /* relu; torch's gradient at 0 is 0 */
        *g = x > 0 ? (real)1 : (real)0;
        return x > 0 ? x : (real)0;
    }
}

void volume_forward(const VolumeOpts *o, const real *raw, const real *z, const real *d, int S,
                    const real *noise, real *rgb, real *depth, real *acc, real *weights, real *cache) {
    real dn = (real)sqrt((double)d[0] * d[0] + (double)d[1] * d[1] + (double)d[2] * d[2]);
    /* torch: -alpha + (1. + 1e-10); in float the 1e-10 rounds away, as in torch. */
    const real one_eps = (real)(1.0 + 1e-10);
    real T = 1, r0 = 0, r1 = 0, r2 = 0, dep = 0, ac = 0;
    for (int i = 0; i < S; i++) {
        const real *ri = raw + 4 * i;
        real *ci = cache + VC * i;
        real c0 = rgb_act_f(o->rgb_act, ri[0]);
        real c1 = rgb_act_f(o->rgb_act, ri[1]);
        real c2 = rgb_act_f(o->rgb_act, ri[2]);
        real alpha, da_dx = 0, da_dn = 0;
        if (i < S - 1) {
            real g;
            real x = ri[3] + (noise ? noise[i] : (real)0);
            real s = sigma_act_f(o->sigma_act, x, &g);
            if (o->rmnear > 0) {
                real m = z[i + 1] > o->rmnear ? (real)1 : (real)0;
                s = m * s; /* a product, as published (0 * inf is nan there too) */
                g = m * g;
            }
            real dz = z[i + 1] - z[i];
            real dist = dz * dn;
            real e = R_EXP(-(s * dist));
            alpha = (real)1 - e;
            da_dx = dist * e * g;
            da_dn = s * dz * e;
        } else {
            alpha = 1;
        }
        real w = alpha * T;
        weights[i] = w;
        r0 += w * c0;
        r1 += w * c1;
        r2 += w * c2;
        dep += w * z[i];
        ac += w;
        ci[0] = c0;
        ci[1] = c1;
        ci[2] = c2;
        ci[3] = alpha;
        ci[4] = T;
        ci[5] = da_dx;
        ci[6] = da_dn;
        T = T * (one_eps - alpha);
    }
    if (o->white_bkgd) {
        r0 += (real)1 - ac;
        r1 += (real)1 - ac;
        r2 += (real)1 - ac;
    }
    rgb[0] = r0;
    rgb[1] = r1;
    rgb[2] = r2;
    *depth = dep;
    *acc = ac;
}

/* With g_i = dL/dw_i, w_i = a_i T_i, T_i = prod_{j<i} q_j, q_j = 1 + 1e-10 - a_j:
 * dL/da_k = T_k (g_k - R_k), R_k = sum_{i>k} g_i a_i prod_{k<j<i} q_j,
 * accumulated from the back as R_k = g_{k+1} a_{k+1} + q_{k+1} R_{k+1}
 * (no division by q, which may be ~1e-10). */
void volume_backward(const VolumeOpts *o, const real *raw, const real *z, const real *d, int S,
                     const real *noise, const real *cache, const real *drgb, real ddepth,
                     const real *dweights, real *draw, real *dd) {
    const real one_eps = (real)(1.0 + 1e-10);
    /* rgb_map += 1 - acc makes every weight also feed -sum(drgb). */
    real gbk = o->white_bkgd ? -(drgb[0] + drgb[1] + drgb[2]) : (real)0;
    real R = 0, gdn = 0;
    for (int k = S - 1; k >= 0; k--) {
        const real *ck = cache + VC * k;
        real alpha = ck[3], T = ck[4];
        real w = alpha * T;
        real g = drgb[0] * ck[0] + drgb[1] * ck[1] + drgb[2] * ck[2] + ddepth * z[k] + gbk;
        if (dweights) g += dweights[k];
        real *dr = draw + 4 * k;
        dr[0] = w * drgb[0] * rgb_act_grad(o->rgb_act, ck[0]);
        dr[1] = w * drgb[1] * rgb_act_grad(o->rgb_act, ck[1]);
        dr[2] = w * drgb[2] * rgb_act_grad(o->rgb_act, ck[2]);
        real da = T * (g - R);
        dr[3] = da * ck[5]; /* 0 for the last sample (alpha fixed to 1) */
        gdn += da * ck[6];
        R = g * alpha + (one_eps - alpha) * R;
    }
    double n2 = (double)d[0] * d[0] + (double)d[1] * d[1] + (double)d[2] * d[2];
    if (n2 > 0) {
        real f = gdn / (real)sqrt(n2);
        dd[0] += f * d[0];
        dd[1] += f * d[1];
        dd[2] += f * d[2];
    }
}
