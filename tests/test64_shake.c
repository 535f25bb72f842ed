/* Shake patches (src/train/shake_step.c), in double:
 * (a) the warp: no rotation leaves a pixel where it is; a turn about the
 *     camera's up axis moves the principal point by f tan(angle); and for any
 *     pose and rotation the given camera's ray through the warped point is the
 *     turned camera's ray through the pixel (parallel directions).
 * (b) with shake_gn_damping 0 (the plain gradient) the step's gradient of
 *     every parameter tensor against central finite differences of its loss;
 *     the patches, times and offsets are drawn from (seed, step), so repeated
 *     evaluations see the same ones. The lookups are bilinear: a control pose
 *     moved by eps moves them by ~eps x focal px, rarely across a pixel edge
 *     at these sizes (the seeds below do not).
 * (c) with damping > 0 the control poses and the tone curve still get their
 *     plain gradients (the same finite differences), and with a damping of
 *     1e6 the field's direction is the plain gradient / 1e6 (A^T (A A^T + mu)^-1 g
 *     = A^T g / mu + O(|A A^T| / mu^2)).
 * (d) with shake_edge 0.5 (damping 0, and 0.01 where the mask's pass follows
 *     the conjugate gradients in the same buffers) the control poses'
 *     gradient against the finite differences of the edge-predicted loss
 *     (ShakeWork.path_loss: the render through its unsharp mask, plus a path
 *     prior's aux term), every other tensor against those of the step's own
 *     loss (damping 0); the paths' gradient differs from that without edge
 *     and every other gradient is the same, bit for bit.
 * (e) with shake_edge_shape 1, per view and axis, the control poses'
 *     gradient along the weights of the path's time average (a . g) is the
 *     plain render's (shake_edge 0), the rest (g - a (a . g) / |a|^2) the
 *     mask's (shape 0), the anchor logits' the plain render's, every other
 *     tensor the mask's bit for bit (1e-10 of the largest: the sums are
 *     taken in another order, in double); and the mask's and the render's
 *     gradients differ in both parts, so either check can fail. Also with
 *     motion_refine_pose 1 and motion_gauge centroid: the pose corrections'
 *     gradient is the render's, and the common shift's part of the control
 *     poses' (along a) is swapped with the rest of the centroid part.
 * (f) shake_edge_end: the mask's strength falls linearly from shake_start_at.
 * Tolerance: |g - fd| <= 1e-6 * max(|fd|, scale) with eps 1e-6, as test64_step_fd. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/render/rays.h"
#include "../src/train/shake_step.h"
#include "testutil.h"

enum { NIMG = 3, H = 40, W = 60 };
static double g_edge;  /* shake_edge of the next case_build (and with it a path prior: an aux term) */
static int g_path_loss; /* loss_at: 1 the paths' loss (ShakeWork.path_loss), 0 the step's */
static int g_shape;     /* shake_edge_shape of the next case_build */
static int g_refine;    /* motion_refine_pose and motion_gauge centroid in the next case_build */

static void small_config(Config *c, double damping, const char *tm) {
    config_defaults(c);
    snprintf(c->kernel_type, sizeof c->kernel_type, "motion");
    snprintf(c->tone_mapping_type, sizeof c->tone_mapping_type, "%s", tm);
    c->netdepth = c->netdepth_fine = 4;
    c->netwidth = c->netwidth_fine = 16;
    c->multires = 3;
    c->multires_views = 2;
    c->use_viewdirs = 1;
    c->N_samples = 8;
    c->N_importance = 0;
    c->perturb = 1;
    c->raw_noise_std = 0.5;
    c->kernel_start_iter = 0;
    c->motion_ctrl = 4;
    c->motion_samples = 3;
    c->shake_patches = 2;
    c->shake_patch_size = 3;
    c->shake_exposures = 3;
    c->shake_cg_iters = 8;
    c->shake_every = 1;
    c->shake_gn_damping = damping;
    c->shake_edge = g_edge;
    c->shake_edge_shape = g_shape;
    if (g_refine) {
        c->motion_refine_pose = 1;
        snprintf(c->motion_gauge, sizeof c->motion_gauge, "centroid");
    }
    if (g_edge > 0) c->motion_path_prior = 1e-6; /* path_loss includes the aux term (its gradient about the data's) */
    snprintf(c->rgb_activate, sizeof c->rgb_activate, "sigmoid");
    snprintf(c->sigma_activate, sizeof c->sigma_activate, "relu");
}

typedef struct {
    Model m;
    Cameras cam;
    ShakeImages im;
    ShakeWork w;
    real poses[NIMG * 12];
    float *img;
    int train[NIMG];
} Case;

static void case_build(Case *k, double damping, const char *tm) {
    Config c;
    small_config(&c, damping, tm);
    ModelScene sc = {NIMG, H, W, 50, 0, 1, 1};
    DnErr err;
    if (model_build(&k->m, &c, &sc, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        exit(1);
    }
    model_init_params(&k->m, 11);
    for (size_t i = 0; i < k->m.ps.total; i++) k->m.ps.data[i] += (real)(0.05 * rng_normal(5, 9, i));
    /* the paths: rotations of about 0.01-0.05 rad (0.5-2.5 px at focal 50) */
    const MotionBlur *mb = &k->m.blur.motion;
    for (size_t i = 0; i < (size_t)NIMG * mb->ctrl * 6; i++)
        k->m.ps.data[mb->off + i] = (real)(i % 6 < 3 ? 0.03 * rng_normal(6, 1, i) : 0.01 * rng_normal(6, 2, i));
    for (int v = 0; v < NIMG; v++) {
        double a = 0.05 * (v - 1);
        double R[9] = {cos(a), 0, sin(a), 0, 1, 0, -sin(a), 0, cos(a)};
        for (int r = 0; r < 3; r++) {
            for (int q = 0; q < 3; q++) k->poses[v * 12 + r * 4 + q] = (real)R[r * 3 + q];
            k->poses[v * 12 + r * 4 + 3] = (real)(0.1 * (v - 1) * (r == 0) + 0.02 * r);
        }
        k->train[v] = v;
    }
    k->cam = (Cameras){k->poses, H, W, {50, 0, 30, 0, 50, 20, 0, 0, 1}};
    k->img = malloc(sizeof(float) * NIMG * H * W * 3);
    for (int i = 0; i < NIMG * H * W * 3; i++) k->img[i] = (float)(0.2 + 0.6 * rng_uniform(3, 3, (uint64_t)i));
    k->im = (ShakeImages){k->img, H, W, NIMG, k->train};
    /* render works of 7 rays: the patches' sharp rays span several */
    if (shake_work_alloc(&k->w, &k->m, 7) != 0) exit(1);
}

static void case_free(Case *k) {
    shake_work_free(&k->w);
    free(k->img);
    model_free(&k->m);
}

static double loss_at(Case *k) {
    StepStats st;
    if (train_step_shake(&k->m, &k->cam, &k->im, 3, 7, &k->w, &st) != 0) exit(1);
    return g_path_loss ? k->w.path_loss : st.loss;
}

/* FD of the tensors whose names start with one of the prefixes (NULL: all) */
static void fd_check(Case *k, const char *label, const char *const *prefixes) {
    real *g = malloc(sizeof(real) * k->m.ps.total);
    StepStats st;
    CHECK(train_step_shake(&k->m, &k->cam, &k->im, 3, 7, &k->w, &st) == 0);
    CHECK(st.rays > 2 * 9 && isfinite(st.loss) && st.mse > 0);
    memcpy(g, k->m.ps.grad, sizeof(real) * k->m.ps.total);
    int checked = 0;
    for (int t = 0; t < k->m.ps.ntensors; t++) {
        const ParamTensor *T = &k->m.ps.t[t];
        int want = !prefixes;
        for (int q = 0; prefixes && prefixes[q]; q++) want |= strncmp(T->name, prefixes[q], strlen(prefixes[q])) == 0;
        if (!want) continue;
        const int all = strncmp(T->name, "blur.", 5) == 0;
        const int np = all ? (int)T->count : 4;
        size_t picks[4] = {0, T->count / 3, (2 * T->count) / 3, T->count - 1};
        double scale = 0, worst = 0;
        int bad = 0;
        for (int q = 0; q < np; q++) scale = fmax(scale, fabs(g[T->offset + (all ? (size_t)q : picks[q])]));
        for (int q = 0; q < np; q++) {
            const size_t i = T->offset + (all ? (size_t)q : picks[q]);
            const real keep = k->m.ps.data[i];
            const double eps = 1e-6;
            k->m.ps.data[i] = keep + eps;
            const double lp = loss_at(k);
            k->m.ps.data[i] = keep - eps;
            const double lm = loss_at(k);
            k->m.ps.data[i] = keep;
            const double fd = (lp - lm) / (2 * eps), e = fabs(fd - g[i]);
            if (e > 1e-6 * fmax(fabs(fd), scale) + 1e-10) bad = 1;
            worst = fmax(worst, e / (fmax(fabs(fd), scale) + 1e-30));
        }
        printf("  %-22s %-36s %s worst rel %.2e\n", label, T->name, bad ? "FAIL" : "ok  ", worst);
        if (bad) tu_failures++;
        checked++;
    }
    CHECK(checked > 0);
    free(g);
}

static void warp_checks(void) {
    const double K[9] = {50, 0, 30, 0, 50, 20, 0, 0, 1};
    real c2w[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    const real zero[6] = {0, 0, 0, 0.3, 0.2, 0.1}; /* a translation alone is ignored */
    double qx, qy;
    shake_warp_point(c2w, K, (real)12.5, (real)7.5, zero, &qx, &qy);
    CHECK(fabs(qx - 12.5) < 1e-12 && fabs(qy - 7.5) < 1e-12);
    /* the quaternion (1, w / 2) turns by 2 atan(|w| / 2); about +y the view turns left */
    const real turn[6] = {0, (real)0.04, 0, 0, 0, 0};
    shake_warp_point(c2w, K, 30, 20, turn, &qx, &qy);
    const double want = 30 - 50 * tan(2 * atan(0.02));
    CHECK(fabs(qx - want) < 1e-12 && fabs(qy - 20) < 1e-12);
    printf("  warp: turn 0.04 about up: x %.9f (want %.9f)\n", qx, want);
    /* any pose and rotation: the given camera's ray through (qx, qy) is the turned camera's ray */
    Case k;
    case_build(&k, 0, "gamma");
    for (int v = 0; v < NIMG; v++)
        for (int s = 0; s < 4; s++) {
            const real xi[6] = {(real)(0.05 * rng_normal(8, 1, s)), (real)(0.05 * rng_normal(8, 2, s)),
                                (real)(0.05 * rng_normal(8, 3, s)), 0, 0, 0};
            const real x = (real)(5 + 13 * s), y = (real)(3 + 9 * s);
            real o[3], d[3], o2[3], d2[3];
            motion_ray(k.poses + v * 12, K, x, y, xi, o, d);
            shake_warp_point(k.poses + v * 12, K, x, y, xi, &qx, &qy);
            ray_for_pixel(k.poses + v * 12, K, (real)qx, (real)qy, o2, d2);
            const double cx = d[1] * d2[2] - d[2] * d2[1], cy = d[2] * d2[0] - d[0] * d2[2],
                         cz = d[0] * d2[1] - d[1] * d2[0];
            const double n = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) *
                             sqrt(d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]);
            CHECK(sqrt(cx * cx + cy * cy + cz * cz) / n < 1e-12);
            CHECK(d[0] * d2[0] + d[1] * d2[1] + d[2] * d2[2] > 0);
        }
    case_free(&k);
}

static void copy_grad(const Case *k, real *g) { memcpy(g, k->m.ps.grad, sizeof(real) * k->m.ps.total); }

static void shape_checks(int refine) {
    Case k;
    g_edge = 0.5;
    g_shape = 1;
    g_refine = refine;
    case_build(&k, 0.01, "gamma");
    g_edge = 0;
    g_shape = 0;
    g_refine = 0;
    const MotionBlur *mb = &k.m.blur.motion;
    CHECK(k.w.gm != NULL && mb->anchor == MOTION_ANCHOR_LEARN && mb->refine == refine && mb->gauge_centroid == refine);
    if (refine) /* pose corrections of a few pixels */
        for (size_t i = 0; i < (size_t)NIMG * 6; i++)
            k.m.ps.data[mb->off_pose + i] = (real)(i % 6 < 3 ? 0.02 * rng_normal(6, 3, i) : 0);
    const size_t all = k.m.ps.total;
    real *gs = malloc(sizeof(real) * all), *ge = malloc(sizeof(real) * all), *gp = malloc(sizeof(real) * all);
    StepStats st;
    CHECK(train_step_shake(&k.m, &k.cam, &k.im, 3, 7, &k.w, &st) == 0);
    copy_grad(&k, gs);
    real *keep = k.w.gm;
    k.w.gm = NULL; /* the mask for the whole path gradient */
    CHECK(train_step_shake(&k.m, &k.cam, &k.im, 3, 7, &k.w, &st) == 0);
    copy_grad(&k, ge);
    k.w.gm = keep;
    k.w.edge = 0; /* the render's own */
    CHECK(train_step_shake(&k.m, &k.cam, &k.im, 3, 7, &k.w, &st) == 0);
    copy_grad(&k, gp);
    double scale = 0, w_place = 0, w_shape = 0, w_anchor = 0, moved = 0, reshaped = 0;
    for (size_t i = 0; i < (size_t)NIMG * mb->ctrl * 6; i++) scale = fmax(scale, fabs(gp[mb->off + i]));
    for (int v = 0; v < NIMG; v++) {
        double a[MOTION_CTRL_MAX], aa = 0, w[MOTION_CTRL_MAX], ws[MOTION_CTRL_MAX];
        /* a: the mean basis minus the basis at the anchor time */
        const double s = 1 / (1 + exp(-(double)k.m.ps.data[mb->off_anchor + v]));
        motion_basis_mean(mb->ctrl, w);
        motion_basis(mb->ctrl, s, ws);
        for (int q = 0; q < mb->ctrl; q++) {
            a[q] = w[q] - ws[q];
            aa += a[q] * a[q];
        }
        for (int c = 0; c < 6; c++) {
            double ds = 0, de = 0, dp = 0;
            const size_t o = mb->off + (size_t)v * mb->ctrl * 6 + c;
            for (int q = 0; q < mb->ctrl; q++) {
                ds += a[q] * gs[o + 6 * q];
                de += a[q] * ge[o + 6 * q];
                dp += a[q] * gp[o + 6 * q];
            }
            w_place = fmax(w_place, fabs(ds - dp));
            moved = fmax(moved, fabs(de - dp));
            for (int q = 0; q < mb->ctrl; q++) {
                w_shape = fmax(w_shape, fabs((gs[o + 6 * q] - a[q] * ds / aa) - (ge[o + 6 * q] - a[q] * de / aa)));
                reshaped = fmax(reshaped, fabs((ge[o + 6 * q] - a[q] * de / aa) - (gp[o + 6 * q] - a[q] * dp / aa)));
            }
        }
        w_anchor = fmax(w_anchor, fabs(gs[mb->off_anchor + v] - gp[mb->off_anchor + v]) /
                                      fmax(fabs(gp[mb->off_anchor + v]), 1e-30));
        for (int c = 0; refine && c < 3; c++) /* the rotations' corrections (the patches turn only) */
            w_anchor = fmax(w_anchor, fabs(gs[mb->off_pose + 6 * v + c] - gp[mb->off_pose + 6 * v + c]) /
                                          fmax(fabs(gp[mb->off_pose + 6 * v + c]), 1e-30));
    }
    int same = 1;
    for (int t = 0; t < k.m.ps.ntensors; t++) {
        const ParamTensor *T = &k.m.ps.t[t];
        if (strncmp(T->name, "blur.", 5) == 0) continue;
        same &= memcmp(gs + T->offset, ge + T->offset, sizeof(real) * T->count) == 0;
    }
    printf("  edge_shape%s: centroid part against the render's %.2e, shape part against the mask's %.2e, anchor, pose %.2e "
           "(of %.2e; the mask's and the render's differ by %.2e and %.2e), the others the mask's: %d\n",
           refine ? " (refine, gauge centroid)" : "", w_place, w_shape, w_anchor, scale, moved, reshaped, same);
    CHECK(scale > 0 && w_place <= 1e-10 * scale && w_shape <= 1e-10 * scale && w_anchor <= 1e-10 && same);
    CHECK(moved > 1e-3 * scale && reshaped > 1e-3 * scale); /* the two gradients differ: the checks can fail */
    if (refine) { /* the fade once */
        free(gs);
        free(ge);
        free(gp);
        case_free(&k);
        return;
    }
    /* the fade: shake_start_at 0.2 (the default), edge_end 0.6 */
    k.m.shake.edge_end = 0.6;
    const double want[5][2] = {{0, 0.5}, {0.2, 0.5}, {0.4, 0.25}, {0.6, 0}, {0.9, 0}};
    for (int i = 0; i < 5; i++) {
        shake_set_progress(&k.w, &k.m, want[i][0]);
        CHECK(fabs(k.w.edge - want[i][1]) < 1e-12);
    }
    k.m.shake.edge_end = 0;
    shake_set_progress(&k.w, &k.m, 0.9);
    CHECK(k.w.edge == 0.5);
    free(gs);
    free(ge);
    free(gp);
    case_free(&k);
}

int main(void) {
    warp_checks();
    Case k;
    case_build(&k, 0, "gamma");
    fd_check(&k, "damping 0, gamma", NULL);
    case_free(&k);
    case_build(&k, 0, "learn");
    fd_check(&k, "damping 0, learn", NULL);
    case_free(&k);
    /* Gauss-Newton: the paths and the tone curve keep their gradients */
    const char *const plain[] = {"blur.", "tonemapping.", NULL};
    case_build(&k, 0.01, "learn");
    fd_check(&k, "damping 0.01, learn", plain);
    case_free(&k);
    /* paths far beyond the grid's reach and turned behind the image plane: the
     * lookups are cut, the step stays finite */
    case_build(&k, 0.01, "gamma");
    {
        const MotionBlur *mb = &k.m.blur.motion;
        for (size_t i = 0; i < (size_t)NIMG * mb->ctrl * 6; i++) k.m.ps.data[mb->off + i] = (real)(i % 2 ? 3.0 : -2.0);
        StepStats st;
        CHECK(train_step_shake(&k.m, &k.cam, &k.im, 3, 7, &k.w, &st) == 0);
        int finite = isfinite(st.loss);
        for (size_t i = 0; i < k.m.ps.total; i++) finite &= isfinite(k.m.ps.grad[i]) != 0;
        printf("  paths turned away: loss %g, every gradient finite: %d\n", st.loss, finite);
        CHECK(finite);
    }
    case_free(&k);
    /* a large damping: the field's direction is the plain gradient over it */
    Case a, b;
    case_build(&a, 0, "gamma");
    case_build(&b, 1e6, "gamma");
    StepStats sa, sb;
    CHECK(train_step_shake(&a.m, &a.cam, &a.im, 3, 7, &a.w, &sa) == 0);
    CHECK(train_step_shake(&b.m, &b.cam, &b.im, 3, 7, &b.w, &sb) == 0);
    CHECK(sa.loss == sb.loss);
    double worst = 0, scale = 0;
    int n = 0;
    for (int t = 0; t < a.m.ps.ntensors; t++) {
        const ParamTensor *T = &a.m.ps.t[t];
        if (strncmp(T->name, "blur.", 5) == 0 || strncmp(T->name, "tonemapping.", 12) == 0) continue;
        for (size_t i = T->offset; i < T->offset + T->count; i++) scale = fmax(scale, fabs(a.m.ps.grad[i]));
    }
    for (int t = 0; t < a.m.ps.ntensors; t++) {
        const ParamTensor *T = &a.m.ps.t[t];
        if (strncmp(T->name, "blur.", 5) == 0 || strncmp(T->name, "tonemapping.", 12) == 0) continue;
        for (size_t i = T->offset; i < T->offset + T->count; i++, n++)
            worst = fmax(worst, fabs(1e6 * b.m.ps.grad[i] - a.m.ps.grad[i]) / scale);
    }
    printf("  damping 1e6 x 1e6 against the plain gradient (%d entries): worst %.2e of the largest\n", n, worst);
    CHECK(n > 100 && scale > 0 && worst < 1e-5);
    case_free(&a);
    case_free(&b);
    /* edge prediction: the paths through the unsharp-masked render, the rest through the render */
    const char *const paths[] = {"blur.", NULL}, *const rest[] = {"mlp", "tonemapping.", NULL};
    for (int q = 0; q < 4; q++) {
        const char *tm = q & 1 ? "learn" : "gamma";
        const double damping = q & 2 ? 0.01 : 0;
        char label[48];
        g_edge = 0.5;
        case_build(&k, damping, tm);
        int others = 0; /* every tensor not a path's is in rest (mlp backbone) */
        for (int t = 0; t < k.m.ps.ntensors; t++)
            others += strncmp(k.m.ps.t[t].name, "blur.", 5) != 0 && strncmp(k.m.ps.t[t].name, "mlp", 3) != 0 &&
                      strncmp(k.m.ps.t[t].name, "tonemapping.", 12) != 0;
        CHECK(others == 0);
        g_path_loss = 1;
        snprintf(label, sizeof label, "edge 0.5, %s, damping %g, paths", tm, damping);
        fd_check(&k, label, paths);
        g_path_loss = 0;
        snprintf(label, sizeof label, "edge 0.5, %s", tm);
        if (damping == 0) fd_check(&k, label, rest);
        /* the mask changes the paths' gradient (the same step without it) */
        StepStats se, s0;
        CHECK(train_step_shake(&k.m, &k.cam, &k.im, 3, 7, &k.w, &se) == 0);
        const MotionBlur *mb = &k.m.blur.motion;
        const size_t np = (size_t)NIMG * mb->ctrl * 6, all = k.m.ps.total;
        real *ge = malloc(sizeof(real) * all);
        memcpy(ge, k.m.ps.grad, sizeof(real) * all);
        const double le = k.w.path_loss;
        k.w.edge = 0; /* the step's mask strength (shake_set_progress) */
        CHECK(train_step_shake(&k.m, &k.cam, &k.im, 3, 7, &k.w, &s0) == 0);
        double diff = 0, mag = 0;
        for (size_t i = 0; i < np; i++) {
            diff = fmax(diff, fabs(ge[mb->off + i] - k.m.ps.grad[mb->off + i]));
            mag = fmax(mag, fabs(k.m.ps.grad[mb->off + i]));
        }
        int same = 1; /* outside the paths (blur.* tensors) */
        for (int t = 0; t < k.m.ps.ntensors; t++) {
            const ParamTensor *T = &k.m.ps.t[t];
            if (strncmp(T->name, "blur.", 5) == 0) continue;
            same &= memcmp(ge + T->offset, k.m.ps.grad + T->offset, sizeof(real) * T->count) == 0;
        }
        printf("  edge 0.5 against 0, %s, damping %g: paths' loss %.6g against %.6g, their gradient differs by %.2e of "
               "%.2e, the others the same: %d\n",
               tm, damping, le, k.w.path_loss, diff, mag, same);
        CHECK(se.loss == s0.loss && le != k.w.path_loss && diff > 1e-3 * mag && mag > 0 && same);
        free(ge);
        case_free(&k);
    }
    g_edge = 0;
    shape_checks(0);
    shape_checks(1);
    return tu_finish("test64_shake");
}
