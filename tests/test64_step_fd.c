/* The composed backward of a whole training step (DSK -> rays -> NDC -> samples
 * -> encoding -> MLP -> volume rendering -> blend -> tone map -> loss) against
 * central finite differences of the loss, in double. With jitter, stratified
 * perturbation and density noise on (all keyed by (seed, step), so repeated
 * evaluations see the same random numbers).
 * (a) N_importance = 0: every parameter tensor, DSK included; also with the
 *     physical blur models (kernel_type motion with 2 control poses, and 4
 *     with jittered exposure times; defocus): every entry of their tensors.
 * (b) N_importance > 0: the importance depths come from the coarse weights and
 *     are detached as published, so finite differences of the DSK or coarse
 *     parameters would include a path the gradient omits by design; we check the
 *     fine MLP and the learned tone curve there.
 * Tolerance: |g - fd| <= 1e-6 * max(|fd|, scale) with eps 1e-6 (central
 * differences on smooth functions: truncation ~eps^2, round-off ~1e-16/eps). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/train/step.h"
#include "testutil.h"

static void small_config(Config *c, int NI, const char *tm) {
    config_defaults(c);
    snprintf(c->kernel_type, sizeof c->kernel_type, "deformablesparsekernel");
    snprintf(c->tone_mapping_type, sizeof c->tone_mapping_type, "%s", tm);
    c->netdepth = c->netdepth_fine = 6;
    c->netwidth = c->netwidth_fine = 16;
    c->multires = 3;
    c->multires_views = 2;
    c->use_viewdirs = 1;
    c->N_samples = 12;
    c->N_importance = NI;
    c->perturb = 1;
    c->raw_noise_std = 0.5;
    c->kernel_ptnum = 3;
    c->kernel_hwindow = 10;
    c->kernel_random_hwindow = 0.15;
    c->kernel_rand_embed = 2;
    c->kernel_img_embed = 4;
    c->kernel_spatial_embed = 2;
    c->kernel_num_hidden = 2;
    c->kernel_num_wide = 16;
    c->kernel_shortcut = 1;
    c->kernel_spatialvariant_trans = 1;
    c->kernel_start_iter = 0;
    c->kernel_align_weight = 0.1;
    c->align_start_iter = 0;
    c->align_end_iter = 1000;
    snprintf(c->rgb_activate, sizeof c->rgb_activate, "sigmoid");
    snprintf(c->sigma_activate, sizeof c->sigma_activate, "relu");
}

static double loss_at(Model *m, const Cameras *cam, const PixelBatch *pb, StepWork *w) {
    StepStats st;
    train_step_grad(m, cam, pb, 3, 7, 1, w, &st);
    return st.loss;
}

static int g_refine; /* motion_refine_pose for the next case */
static const char *g_dparam = "lens"; /* defocus_param for the next case */
static const char *g_anchor = "learn"; /* motion_anchor for the next case */
static const char *g_gauge = "anchor"; /* motion_gauge for the next case */
static double g_gprior; /* motion_gauge_prior for the next case */
static double g_diff; /* diff_loss for the next case (pixels 2j, 2j + 1 are the pairs) */
static int g_rot; /* motion_rotation_only for the next case */

static void run_case(int NI, const char *tm, int check_all, const char *kernel, int ctrl, const char *jloss);

/* the two pinned-shift cases under gauge (motion_gauge) and gauge prior
 * (motion_gauge_prior): anchor learn with 6 control poses, then pose
 * corrections with the anchor at the start and 4 */
static void gauge_cases(const char *gauge, double prior) {
    g_gauge = gauge;
    g_gprior = prior;
    run_case(0, "gamma", 1, "motion", 6, "single");
    g_refine = 1;
    g_anchor = "start";
    run_case(0, "gamma", 1, "motion", 4, "single");
    g_refine = 0;
    g_anchor = "learn";
    g_gauge = "anchor";
    g_gprior = 0;
}

static void run_case(int NI, const char *tm, int check_all, const char *kernel, int ctrl, const char *jloss) {
    Config c;
    small_config(&c, NI, tm);
    c.motion_refine_pose = g_refine;
    snprintf(c.defocus_param, sizeof c.defocus_param, "%s", g_dparam);
    snprintf(c.motion_anchor, sizeof c.motion_anchor, "%s", g_anchor);
    snprintf(c.motion_gauge, sizeof c.motion_gauge, "%s", g_gauge);
    c.motion_gauge_prior = g_gprior;
    c.diff_loss = g_diff;
    c.motion_rotation_only = g_rot;
    snprintf(c.kernel_type, sizeof c.kernel_type, "%s", kernel);
    c.motion_ctrl = ctrl;
    c.motion_jitter = ctrl >= 4; /* random exposure times (fixed by seed and step) */
    c.motion_samples = 3;
    snprintf(c.jitter_loss, sizeof c.jitter_loss, "%s", jloss);
    c.defocus_samples = 3;
    const int nimg = 3, B = 6;
    ModelScene sc = {nimg, 40, 60, 50, 0, 1, 1};
    Model m;
    DnErr err;
    if (model_build(&m, &c, &sc, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        exit(1);
    }
    model_init_params(&m, 11);
    /* the zero-initialised tensors (img_embed, biases) get values so every path is exercised */
    for (size_t i = 0; i < m.ps.total; i++) m.ps.data[i] += (real)(0.05 * rng_normal(5, 9, i));
    /* densities positive enough that ReLU kinks are rare and the rays see something */
    real poses[3 * 12];
    for (int v = 0; v < nimg; v++) {
        double a = 0.05 * (v - 1);
        double R[9] = {cos(a), 0, sin(a), 0, 1, 0, -sin(a), 0, cos(a)};
        for (int r = 0; r < 3; r++) {
            for (int k = 0; k < 3; k++) poses[v * 12 + r * 4 + k] = (real)R[r * 3 + k];
            poses[v * 12 + r * 4 + 3] = (real)(0.1 * (v - 1) * (r == 0) + 0.02 * r);
        }
    }
    Cameras cam = {poses, 40, 60, {50, 0, 30, 0, 50, 20, 0, 0, 1}};
    int img[6] = {0, 1, 2, 0, 1, 2};
    real px[6] = {10.5, 30.5, 55.5, 2.5, 44.5, 29.5}, py[6] = {5.5, 20.5, 35.5, 12.5, 30.5, 1.5};
    real tg[18];
    for (int i = 0; i < 18; i++) tg[i] = (real)(0.2 + 0.6 * rng_uniform(3, 3, i));
    PixelBatch pb = {B, img, px, py, tg};
    StepWork w;
    if (step_work_alloc(&w, &m, B, 2 * 3 * (c.N_samples + NI)) != 0) exit(1); /* chunks of 2 pixels */
    StepStats st0;
    train_step_grad(&m, &cam, &pb, 3, 7, 1, &w, &st0);
    /* the paired cases use the error product (the loss is not the mse then), the others the mse */
    if (!strcmp(jloss, "paired")) CHECK(fabs(st0.loss - (st0.mse + st0.mse0)) > 1e-9);
    else if (g_diff > 0)
        CHECK(st0.diff > 0 && (strcmp(kernel, "deformablesparsekernel") == 0 ||
                               fabs(st0.loss - (st0.mse + st0.mse0 + g_diff * st0.diff)) < 1e-12));
    else if (g_gprior > 0) CHECK(st0.align > 0 && fabs(st0.loss - (st0.mse + st0.mse0 + st0.align)) < 1e-12);
    else if (strcmp(kernel, "deformablesparsekernel")) CHECK(st0.loss == st0.mse + st0.mse0);
    real *g = malloc(sizeof(real) * m.ps.total);
    memcpy(g, m.ps.grad, sizeof(real) * m.ps.total);

    int checked = 0;
    for (int t = 0; t < m.ps.ntensors; t++) {
        const ParamTensor *T = &m.ps.t[t];
        int fine = strncmp(T->name, "mlp_fine.", 9) == 0 || strncmp(T->name, "tonemapping.", 12) == 0;
        if (!check_all && !fine) continue;
        double worst = 0, scale = 0;
        int bad = 0;
        const int all = strncmp(T->name, "blur.", 5) == 0; /* small: every entry */
        const int np = all ? (int)T->count : 4;
        size_t picks[4] = {0, T->count / 3, (2 * T->count) / 3, T->count - 1};
        for (int k = 0; k < np; k++) {
            size_t i = T->offset + (all ? (size_t)k : picks[k]);
            if (fabs(g[i]) > scale) scale = fabs(g[i]);
        }
        for (int k = 0; k < np; k++) {
            size_t i = T->offset + (all ? (size_t)k : picks[k]);
            real keep = m.ps.data[i];
            const double eps = 1e-6;
            m.ps.data[i] = keep + eps;
            double lp = loss_at(&m, &cam, &pb, &w);
            m.ps.data[i] = keep - eps;
            double lm = loss_at(&m, &cam, &pb, &w);
            m.ps.data[i] = keep;
            double fd = (lp - lm) / (2 * eps);
            double e = fabs(fd - g[i]);
            double lim = 1e-6 * fmax(fabs(fd), scale) + 1e-10;
            if (e > lim) bad = 1;
            if (e / (fmax(fabs(fd), scale) + 1e-30) > worst) worst = e / (fmax(fabs(fd), scale) + 1e-30);
        }
        printf("  NI=%d %-6s %-8s %-6s %-40s %s worst rel %.2e\n", NI, tm, kernel, jloss, T->name, bad ? "FAIL" : "ok  ", worst);
        if (bad) tu_failures++;
        checked++;
    }
    CHECK(checked > 0);
    free(g);
    step_work_free(&w);
    model_free(&m);
}

int main(void) {
    run_case(0, "gamma", 1, "deformablesparsekernel", 2, "single");
    run_case(0, "learn", 1, "deformablesparsekernel", 2, "single");
    run_case(8, "gamma", 0, "deformablesparsekernel", 2, "single");
    run_case(8, "learn", 0, "deformablesparsekernel", 2, "single");
    run_case(0, "gamma", 1, "motion", 2, "single");
    run_case(0, "gamma", 1, "motion", 4, "single");
    run_case(0, "gamma", 1, "motion", 6, "single"); /* three spline segments */
    g_refine = 1; /* motion_refine_pose: the pose corrections too (blur.motion.pose) */
    run_case(0, "gamma", 1, "motion", 4, "single");
    g_refine = 0;
    g_rot = 1; /* motion_rotation_only: the translations out of the deltas (their gradient 0, as their FD) */
    run_case(0, "gamma", 1, "motion", 4, "single");
    g_rot = 0;
    g_anchor = "mean"; /* the path's time average at the given pose */
    run_case(0, "gamma", 1, "motion", 6, "single");
    g_anchor = "learn";
    /* motion_gauge centroid: the views' common shift taken out of every delta
     * (its gradient reaches every view's poses, anchor logits and corrections) */
    gauge_cases("centroid", 0);
    /* motion_gauge_prior: the squared pixel offset of the mean centroid as a loss term
     * (1e-3 x (50 px x 0.05)^2: the size of the data term here) */
    gauge_cases("anchor", 1e-3);
    run_case(0, "learn", 1, "defocus", 2, "single");
    g_dparam = "linear"; /* the lens as (a, b), blur.defocus.coc */
    run_case(0, "gamma", 1, "defocus", 2, "single");
    g_dparam = "lens";
    /* paired estimates (jitter_loss paired): the error-product loss, with the
     * coarse network too (fine tensors only, as above: importance samples move
     * with the coarse weights) and the learned tone curve */
    run_case(0, "gamma", 1, "motion", 4, "paired");
    run_case(8, "learn", 0, "motion", 4, "paired");
    run_case(0, "learn", 1, "defocus", 2, "paired");
    /* diff_loss: the squared error of the neighbours' colour differences, with the
     * DSK (and the coarse network), the motion model and the learned tone curve */
    g_diff = 0.7;
    run_case(0, "gamma", 1, "deformablesparsekernel", 2, "single");
    run_case(8, "learn", 0, "deformablesparsekernel", 2, "single");
    run_case(0, "learn", 1, "motion", 4, "single");
    g_diff = 0;
    return tu_finish("test64_step_fd");
}
