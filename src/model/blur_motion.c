/* Camera motion blur (kernel_type motion): a trajectory of camera poses per
 * view during the exposure, as BAD-NeRF / ExBluRF model camera shake. Both
 * ends (all control poses) are learned from the given pose, which need not
 * be the start or the middle of the exposure. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "../core/rng.h"
#include "../render/rays.h"
#include "blur.h"


void motion_register(MotionBlur *mb, ParamSet *ps) {
    int shp[3] = {mb->num_img, mb->ctrl, 6};
    mb->off = params_add(ps, "blur.motion.ctrl", 3, shp);
    if (mb->anchor == MOTION_ANCHOR_LEARN) {
        int n = mb->num_img;
        mb->off_anchor = params_add(ps, "blur.motion.anchor", 1, &n);
    }
    if (mb->refine) {
        int sp[2] = {mb->num_img, 6};
        mb->off_pose = params_add(ps, "blur.motion.pose", 2, sp);
    }
}

/* the exposure time at which view v's path passes through its given pose:
 * sigmoid of a learned logit (anchor learn), or fixed; *ds: d s / d logit */
static double anchor_time(const MotionBlur *mb, const real *P, int v, double *ds) {
    *ds = 0;
    switch (mb->anchor) {
    case MOTION_ANCHOR_START: return 0;
    case MOTION_ANCHOR_MIDDLE: return 0.5;
    case MOTION_ANCHOR_LEARN: {
        double s = 1 / (1 + exp(-(double)P[mb->off_anchor + v]));
        *ds = s * (1 - s);
        return s;
    }
    default: return -1; /* free: no anchor */
    }
}

/* ctrl >= 4: a uniform cubic B-spline of ctrl - 3 segments over the exposure;
 * the segment of time tau in [0, 1] and the time within it (ctrl 4: one
 * segment, t = tau exactly, so 4 gives the same bits as before segments) */
static int spline_segment(int ctrl, double tau, double *t) {
    const int nseg = ctrl - 3;
    const double u = tau * nseg;
    int i = (int)u;
    if (i > nseg - 1) i = nseg - 1;
    if (i < 0) i = 0;
    *t = u - i;
    return i;
}

/* d motion_basis / d tau */
static void motion_basis_d(int ctrl, double tau, double *w) {
    if (ctrl >= 4) {
        double t;
        const int i = spline_segment(ctrl, tau, &t), nseg = ctrl - 3;
        const double s = 1 - t;
        for (int q = 0; q < ctrl; q++) w[q] = 0;
        w[i] = -s * s / 2 * nseg;
        w[i + 1] = (9 * t * t - 12 * t) / 6 * nseg;
        w[i + 2] = (-9 * t * t + 6 * t + 3) / 6 * nseg;
        w[i + 3] = t * t / 2 * nseg;
    } else {
        w[0] = -1;
        w[1] = 1;
    }
}

void motion_basis(int ctrl, double tau, double *w) {
    if (ctrl >= 4) { /* uniform cubic B-spline: four control poses per segment */
        double t;
        const int i = spline_segment(ctrl, tau, &t);
        const double t2 = t * t, t3 = t2 * t, s = 1 - t;
        for (int q = 0; q < ctrl; q++) w[q] = 0;
        w[i] = s * s * s / 6;
        w[i + 1] = (3 * t3 - 6 * t2 + 4) / 6;
        w[i + 2] = (-3 * t3 + 3 * t2 + 3 * t + 1) / 6;
        w[i + 3] = t3 / 6;
    } else {
        w[0] = 1 - tau;
        w[1] = tau;
    }
}

void motion_basis_mean(int ctrl, double *w) {
    for (int q = 0; q < ctrl; q++) w[q] = 0;
    if (ctrl < 4) { /* linear: the middle */
        w[0] = w[1] = 0.5;
        return;
    }
    /* each segment's four cubics integrate to 1/24, 11/24, 11/24, 1/24 over t in [0, 1] */
    const int nseg = ctrl - 3;
    for (int i = 0; i < nseg; i++) {
        w[i] += 1.0 / 24 / nseg;
        w[i + 1] += 11.0 / 24 / nseg;
        w[i + 2] += 11.0 / 24 / nseg;
        w[i + 3] += 1.0 / 24 / nseg;
    }
}

/* exposure time of virtual camera j of n: evenly from start to end; with
 * jitter u in [0, 1) (training, motion_jitter) stratified, (j + u) / n, so
 * that over the steps every time of the exposure is seen */
static double tau_of(int j, int n, double u) {
    if (u >= 0) return (j + u) / n;
    return n > 1 ? (double)j / (n - 1) : 0.5;
}

/* exposure time of virtual camera j of pixel i; paired (act[0] = na > 0), the
 * first na cameras and the other n - na are two independent stratified sets,
 * each spread over the whole exposure with its own jitter */
static double exposure_time(const MotionBlur *mb, const real *act, int i, int j) {
    const int n = mb->samples, na = (int)act[0];
    const real *u = act + 1 + 2 * (size_t)i;
    if (!na) return tau_of(j, n, u[0]);
    return j < na ? tau_of(j, na, u[0]) : tau_of(j - na, n - na, u[1]);
}

/* u' = Rq(w) u for the quaternion (1, a), a = w / 2:
 * u' = ((1 - a.a) u + 2 (a.u) a + 2 a x u) / (1 + a.a). */
static void rotate(const real *w, const real *u, real *out) {
    const double a[3] = {0.5 * w[0], 0.5 * w[1], 0.5 * w[2]};
    const double aa = a[0] * a[0] + a[1] * a[1] + a[2] * a[2], au = a[0] * u[0] + a[1] * u[1] + a[2] * u[2];
    const double cx[3] = {a[1] * u[2] - a[2] * u[1], a[2] * u[0] - a[0] * u[2], a[0] * u[1] - a[1] * u[0]};
    for (int c = 0; c < 3; c++) out[c] = (real)(((1 - aa) * u[c] + 2 * au * a[c] + 2 * cx[c]) / (1 + aa));
}

/* the pixel's own ray (direction u), its origin moved by v and u turned by w */
void motion_ray(const real *c2w, const double *K, real x, real y, const real *xi, real *o, real *d) {
    real u[3];
    ray_for_pixel(c2w, K, x, y, o, u);
    for (int r = 0; r < 3; r++) o[r] += xi[3 + r];
    rotate(xi, u, d);
}

/* d u'/d a applied to g (see rotate): with N = 1 + a.a,
 * dL/da = [-2 (g.u) a + 2 (g.a) u + 2 (a.u) g + 2 u x g - 2 (g.u') a] / N; dL/dw = dL/da / 2. */
void motion_ray_backward(const real *c2w, const double *K, real x, real y, const real *xi, const real *go,
                         const real *gd, real *dxi) {
    real o[3], u[3], up[3];
    ray_for_pixel(c2w, K, x, y, o, u);
    rotate(xi, u, up);
    const double a[3] = {0.5 * xi[0], 0.5 * xi[1], 0.5 * xi[2]};
    const double N = 1 + a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
    double gu = 0, ga = 0, au = 0, gup = 0;
    for (int c = 0; c < 3; c++) {
        gu += (double)gd[c] * u[c];
        ga += (double)gd[c] * a[c];
        au += a[c] * (double)u[c];
        gup += (double)gd[c] * up[c];
    }
    const double uxg[3] = {(double)u[1] * gd[2] - (double)u[2] * gd[1], (double)u[2] * gd[0] - (double)u[0] * gd[2],
                           (double)u[0] * gd[1] - (double)u[1] * gd[0]};
    for (int c = 0; c < 3; c++) {
        double da = (-2 * gu * a[c] + 2 * ga * u[c] + 2 * au * gd[c] + 2 * uxg[c] - 2 * gup * a[c]) / N;
        dxi[c] += (real)(0.5 * da);
        dxi[3 + c] += go[c];
    }
}

/* Every delta of view v is sum_q (b_q - ws_q) c_q with ws the basis where
 * the path meets the given pose. Fills ws: the basis at the anchor time, the
 * mean basis (anchor mean: the path's time average is the given pose), or
 * zeros (free); returns the anchor time (-1 for none). */
static double anchor_weights(const MotionBlur *mb, const real *P, int v, double *ws, double *ds) {
    const double s = anchor_time(mb, P, v, ds);
    if (s >= 0) motion_basis(mb->ctrl, s, ws);
    else if (mb->anchor == MOTION_ANCHOR_MEAN) motion_basis_mean(mb->ctrl, ws);
    else
        for (int q = 0; q < mb->ctrl; q++) ws[q] = 0;
    return s;
}

/* the weights of view v's control poses in the delta of virtual camera j:
 * the basis at its time minus the basis at the anchor (so that the path
 * passes through the given pose there); returns the anchor time */
static double delta_weights(const MotionBlur *mb, const real *P, int v, double tau, double *w, double *ds) {
    double ws[MOTION_CTRL_MAX];
    motion_basis(mb->ctrl, tau, w);
    const double s = anchor_weights(mb, P, v, ws, ds);
    for (int q = 0; q < mb->ctrl; q++) w[q] -= ws[q];
    return s;
}

/* the weights a of view v's control poses in its path's time average: the
 * mean basis minus the basis at the anchor (the anchor mean: zero) */
static double centroid_weights(const MotionBlur *mb, const real *P, int v, double *a, double *ds) {
    double ws[MOTION_CTRL_MAX];
    motion_basis_mean(mb->ctrl, a);
    const double s = anchor_weights(mb, P, v, ws, ds);
    for (int q = 0; q < mb->ctrl; q++) a[q] -= ws[q];
    return s;
}

/* view v's delta for control-pose weights w: the weighted control poses, plus
 * the view's pose correction with refine */
static void weighted_delta(const MotionBlur *mb, const real *P, int v, const double *w, double *out) {
    const real *cp = P + mb->off + (size_t)v * mb->ctrl * 6;
    for (int k = 0; k < 6; k++) {
        double acc = mb->refine ? (double)P[mb->off_pose + (size_t)v * 6 + k] : 0;
        for (int q = 0; q < mb->ctrl; q++) acc += w[q] * cp[q * 6 + k];
        out[k] = acc;
    }
}

/* the views the mean centroid is over: the training views, or all */
static int mean_count(const MotionBlur *mb) { return mb->mean_views ? mb->n_mean : mb->num_img; }
static int mean_view(const MotionBlur *mb, int i) { return mb->mean_views ? mb->mean_views[i] : i; }

/* m, the mean over those views of the paths' time averages (plus the pose
 * corrections) */
static void mean_centroid(const MotionBlur *mb, const real *P, double *m) {
    for (int k = 0; k < 6; k++) m[k] = 0;
    const int nv = mean_count(mb);
    for (int i = 0; i < nv; i++) {
        const int v = mean_view(mb, i);
        double a[MOTION_CTRL_MAX], ds, c[6];
        centroid_weights(mb, P, v, a, &ds);
        weighted_delta(mb, P, v, a, c);
        for (int k = 0; k < 6; k++) m[k] += c[k] / nv;
    }
}

/* motion_gauge centroid: the mean centroid, taken out of every delta; else zeros */
static void common_shift(const MotionBlur *mb, const real *P, double *m) {
    if (mb->gauge_centroid) mean_centroid(mb, P, m);
    else
        for (int k = 0; k < 6; k++) m[k] = 0;
}

/* the delta of view v at virtual camera j, and the weights and anchor time
 * it came from (kept for the backward); with refine, plus the view's pose
 * correction (so the path passes through the corrected pose at the anchor);
 * minus the common shift m */
static double delta_at(const MotionBlur *mb, const real *P, int v, double tau, const double *m, real *xi, double *w,
                       double *ds) {
    const double s = delta_weights(mb, P, v, tau, w, ds);
    double acc[6];
    weighted_delta(mb, P, v, w, acc);
    for (int k = 0; k < 6; k++) xi[k] = (real)(acc[k] - m[k]);
    if (mb->rotation_only) xi[3] = xi[4] = xi[5] = 0;
    return s;
}

/* the backward of the common shift: gm, the sum of d xi over every virtual
 * camera of the batch, goes to every view's control poses (and pose
 * corrections, anchor logits) as d m / d theta . (-gm) */
static void common_shift_backward(const MotionBlur *mb, const real *P, real *G, const double *gm) {
    const int nv = mean_count(mb);
    const double inv = 1.0 / (nv > 0 ? nv : 1);
    for (int i = 0; i < nv; i++) {
        const int v = mean_view(mb, i);
        double a[MOTION_CTRL_MAX], ds;
        const double s = centroid_weights(mb, P, v, a, &ds);
        real *gc = G + mb->off + (size_t)v * mb->ctrl * 6;
        const real *cp = P + mb->off + (size_t)v * mb->ctrl * 6;
        for (int q = 0; q < mb->ctrl; q++)
            for (int k = 0; k < 6; k++) gc[q * 6 + k] -= (real)(a[q] * inv * gm[k]);
        if (mb->refine)
            for (int k = 0; k < 6; k++) G[mb->off_pose + (size_t)v * 6 + k] -= (real)(inv * gm[k]);
        if (ds > 0) { /* a_q = wbar_q - w_q(s): d m / d s = -inv sum_q w_q'(s) c_q */
            double wd[MOTION_CTRL_MAX], g = 0;
            motion_basis_d(mb->ctrl, s, wd);
            for (int q = 0; q < mb->ctrl; q++)
                for (int k = 0; k < 6; k++) g += inv * wd[q] * cp[q * 6 + k] * gm[k];
            G[mb->off_anchor + v] += (real)(g * ds);
        }
    }
}

/* act: the pair split (blur_pair_split), then per pixel the jitter of each of
 * the two sets of exposure times (-1: fixed times) */
void motion_forward(const MotionBlur *mb, const real *P, const BlurBatch *b, const BlurRng *rng, real *act,
                    real *rays, real *weight) {
    const int n = mb->samples;
    const int jit = mb->jitter && rng && rng->on;
    act[0] = (real)(jit && mb->paired && n >= 2 ? n / 2 : 0);
    for (int i = 0; i < b->B; i++) {
        act[1 + 2 * i] = jit ? (real)rng_uniform(rng->seed, RNG_STREAM_EXPOSURE + rng->step, (uint64_t)i) : (real)-1;
        act[2 + 2 * i] = jit ? (real)rng_uniform(rng->seed, RNG_STREAM_EXPOSURE_B + rng->step, (uint64_t)i) : (real)-1;
    }
    double m[6];
    common_shift(mb, P, m);
#pragma omp parallel for schedule(static) if (b->B > 256)
    for (int i = 0; i < b->B; i++) {
        const int v = b->img_idx[i];
        for (int j = 0; j < n; j++) {
            real xi[6], o[3], d[3];
            double w[MOTION_CTRL_MAX], ds;
            delta_at(mb, P, v, exposure_time(mb, act, i, j), m, xi, w, &ds);
            motion_ray(b->poses + (size_t)v * 12, b->K, b->rays_x[i], b->rays_y[i], xi, o, d);
            real *ry = rays + ((size_t)i * n + j) * 6;
            for (int c = 0; c < 3; c++) {
                ry[2 * c] = o[c];
                ry[2 * c + 1] = d[c];
            }
            weight[(size_t)i * n + j] = (real)1 / (real)n;
        }
    }
}

/* The path energy (motion_path_prior): a path of 8 control poses can meet
 * the given pose at its anchor and spend its exposure anywhere near it, so
 * the blurry images leave a shift of every path and the scene together free
 * (README, Results, session 15); steps between control poses cost, so a
 * detour to the pose does. Returns the energy; with G, adds weight x its gradient. */
double motion_path_prior(const MotionBlur *mb, const real *P, real *G, real weight) {
    double e = 0;
    const double inv = 1.0 / (mb->num_img > 0 ? mb->num_img : 1);
    for (int v = 0; v < mb->num_img; v++) {
        const size_t o = mb->off + (size_t)v * mb->ctrl * 6;
        for (int q = 0; q + 1 < mb->ctrl; q++)
            for (int k = 0; k < 6; k++) {
                const double s = k < 3 ? mb->px_rot : mb->px_trans;
                const double d = (double)P[o + (q + 1) * 6 + k] - (double)P[o + q * 6 + k];
                e += s * s * d * d * inv;
                if (G) {
                    const double g = 2 * s * s * d * inv * weight;
                    G[o + (q + 1) * 6 + k] += (real)g;
                    G[o + q * 6 + k] -= (real)g;
                }
            }
    }
    return e;
}

/* motion_gauge_prior: the squared pixel offset of the mean centroid; with G,
 * adds weight x its gradient (through common_shift_backward, which adds
 * d m / d theta . (-gm)) */
static double gauge_prior(const MotionBlur *mb, const real *P, real *G, real weight) {
    double m[6], gm[6], e = 0;
    mean_centroid(mb, P, m);
    for (int k = 0; k < 6; k++) {
        const double s = k < 3 ? mb->px_rot : mb->px_trans;
        e += s * s * m[k] * m[k];
        gm[k] = -2 * weight * s * s * m[k];
    }
    if (G) common_shift_backward(mb, P, G, gm);
    return e;
}

double motion_aux(const MotionBlur *mb, const real *P, real *G, real weight) {
    double e = 0;
    if (mb->prior_w > 0) e += mb->prior_w * motion_path_prior(mb, P, G, (real)(weight * mb->prior_w));
    if (mb->gauge_w > 0) e += mb->gauge_w * gauge_prior(mb, P, G, (real)(weight * mb->gauge_w));
    return e;
}

/* adds into G the gradient of view v's control poses (and pose correction,
 * anchor logit) given d xi of one delta, from delta_at's weights w, anchor
 * time s and its derivative ds; the common shift's part is the caller's */
static void delta_backward(const MotionBlur *mb, const real *P, real *G, int v, double s, const double *w, double ds,
                           const real *dxi) {
    real *gc = G + mb->off + (size_t)v * mb->ctrl * 6;
    const real *cp = P + mb->off + (size_t)v * mb->ctrl * 6;
    for (int q = 0; q < mb->ctrl; q++)
        for (int k = 0; k < 6; k++) gc[q * 6 + k] += (real)(w[q] * dxi[k]);
    if (mb->refine)
        for (int k = 0; k < 6; k++) G[mb->off_pose + (size_t)v * 6 + k] += dxi[k];
    if (ds > 0) { /* xi = sum_q (w_q(tau) - w_q(s)) c_q: d xi / d s = -sum_q w_q'(s) c_q */
        double wd[MOTION_CTRL_MAX], g = 0;
        motion_basis_d(mb->ctrl, s, wd);
        for (int q = 0; q < mb->ctrl; q++)
            for (int k = 0; k < 6; k++) g -= wd[q] * cp[q * 6 + k] * dxi[k];
        G[mb->off_anchor + v] += (real)(g * ds);
    }
}

void motion_backward(const MotionBlur *mb, const real *P, real *G, const BlurBatch *b, const real *act,
                     const real *drays, real aux_weight) {
    if (aux_weight > 0) motion_aux(mb, P, G, aux_weight);
    const int n = mb->samples;
    double m[6], gm[6] = {0, 0, 0, 0, 0, 0};
    common_shift(mb, P, m);
    /* serial over pixels: many pixels share a view's control poses */
    for (int i = 0; i < b->B; i++) {
        const int v = b->img_idx[i];
        for (int j = 0; j < n; j++) {
            real xi[6], dxi[6] = {0, 0, 0, 0, 0, 0}, go[3], gd[3];
            const real *dr = drays + ((size_t)i * n + j) * 6;
            for (int c = 0; c < 3; c++) {
                go[c] = dr[2 * c];
                gd[c] = dr[2 * c + 1];
            }
            double w[MOTION_CTRL_MAX], ds;
            const double s = delta_at(mb, P, v, exposure_time(mb, act, i, j), m, xi, w, &ds);
            motion_ray_backward(b->poses + (size_t)v * 12, b->K, b->rays_x[i], b->rays_y[i], xi, go, gd, dxi);
            if (mb->rotation_only) dxi[3] = dxi[4] = dxi[5] = 0;
            for (int k = 0; k < 6; k++) gm[k] += dxi[k];
            delta_backward(mb, P, G, v, s, w, ds, dxi);
        }
    }
    if (mb->gauge_centroid) common_shift_backward(mb, P, G, gm);
}

void motion_delta(const MotionBlur *mb, const real *P, int v, double tau, real *xi) {
    double m[6], w[MOTION_CTRL_MAX], ds;
    common_shift(mb, P, m);
    delta_at(mb, P, v, tau, m, xi, w, &ds);
}

void motion_delta_backward(const MotionBlur *mb, const real *P, real *G, int v, double tau, const real *dxi) {
    double m[6], w[MOTION_CTRL_MAX], ds;
    real xi[6];
    common_shift(mb, P, m);
    const double s = delta_at(mb, P, v, tau, m, xi, w, &ds);
    delta_backward(mb, P, G, v, s, w, ds, dxi);
    if (mb->gauge_centroid) {
        double gm[6];
        for (int k = 0; k < 6; k++) gm[k] = dxi[k];
        common_shift_backward(mb, P, G, gm);
    }
}

size_t motion_param_count(const MotionBlur *mb) {
    const size_t nv = (size_t)mb->num_img;
    return nv * mb->ctrl * 6 + (mb->anchor == MOTION_ANCHOR_LEARN ? nv : 0) + (mb->refine ? nv * 6 : 0);
}

/* the compact vector's ranges in the parameter buffer: up to three (offset, count) */
static int motion_ranges(const MotionBlur *mb, size_t *off, size_t *n) {
    const size_t nv = (size_t)mb->num_img;
    int k = 0;
    off[k] = mb->off;
    n[k++] = nv * mb->ctrl * 6;
    if (mb->anchor == MOTION_ANCHOR_LEARN) {
        off[k] = mb->off_anchor;
        n[k++] = nv;
    }
    if (mb->refine) {
        off[k] = mb->off_pose;
        n[k++] = nv * 6;
    }
    return k;
}

void motion_grad_get(const MotionBlur *mb, const real *G, real *out) {
    size_t off[3], n[3];
    const int k = motion_ranges(mb, off, n);
    for (int r = 0; r < k; r++) {
        memcpy(out, G + off[r], sizeof(real) * n[r]);
        out += n[r];
    }
}

void motion_grad_put(const MotionBlur *mb, const real *in, real *G) {
    size_t off[3], n[3];
    const int k = motion_ranges(mb, off, n);
    for (int r = 0; r < k; r++) {
        memcpy(G + off[r], in, sizeof(real) * n[r]);
        in += n[r];
    }
}

void motion_shape_mix(const MotionBlur *mb, const real *P, const real *gshape, const real *gplace, real *out) {
    const size_t nc = (size_t)mb->num_img * mb->ctrl * 6, nall = motion_param_count(mb);
    for (size_t i = nc; i < nall; i++) out[i] = gplace[i]; /* anchor logits, pose corrections */
    for (int v = 0; v < mb->num_img; v++) {
        double a[MOTION_CTRL_MAX], ds, aa = 0;
        centroid_weights(mb, P, v, a, &ds);
        for (int q = 0; q < mb->ctrl; q++) aa += a[q] * a[q];
        const size_t o = (size_t)v * mb->ctrl * 6;
        for (int k = 0; k < 6; k++) {
            /* out = gshape + a (a . (gplace - gshape)) / |a|^2: a . out = a . gplace */
            double dp = 0;
            for (int q = 0; q < mb->ctrl; q++) dp += a[q] * ((double)gplace[o + q * 6 + k] - gshape[o + q * 6 + k]);
            const double f = aa > 0 ? dp / aa : 0; /* anchor mean: the centroid does not move */
            for (int q = 0; q < mb->ctrl; q++) out[o + q * 6 + k] = (real)(gshape[o + q * 6 + k] + a[q] * f);
        }
    }
}
