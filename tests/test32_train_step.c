/* One whole Deblur-NeRF training step against the published PyTorch code
 * (golden train_step, float32): DSK rays, coarse + fine renders, blend, gamma,
 * losses, and every parameter gradient; then ten Adam steps (train_10_steps).
 * Tolerances: outputs and losses 1e-4 relative (float32 through 128 samples and
 * an 8-layer MLP; the reference is float32 too). Gradients are compared per
 * tensor as max|err| / max|ref| <= 5e-3: small entries of a float32 gradient
 * are sums of many cancelling terms, so element-wise relative error is not
 * meaningful for them; 5e-3 of the tensor's scale still catches any wrong term
 * (a wrong term moves a gradient by O(1) of its scale). The same code in double
 * (test64_train_step) differs from the float32 reference by up to 8.7e-3 of a
 * tensor's scale (mlp_coarse.pts_linears.1.weight; the next largest 3.9e-3, all
 * others < 2.5e-3), where our float32 build is within 3.3e-4 of it: the
 * difference is the reference's own float32 round-off (samples near a surface
 * where weights saturate), which a float32 reference cannot resolve further.
 * So the double build uses 1e-2, and exactness of the composed backward in
 * double is checked separately against finite differences (test64_step_fd). */
#ifdef DN_REAL_IS_DOUBLE
#define GRAD_TOL 1e-2
#else
#define GRAD_TOL 5e-3
#endif
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/train/adam.h"
#include "../src/train/optim.h"
#include "../src/render/rays.h"
#include "../src/train/step.h"
#include "testutil.h"

#define GC "train_step"

static void setup_config(Config *c) {
    config_defaults(c);
    snprintf(c->kernel_type, sizeof c->kernel_type, "deformablesparsekernel");
    snprintf(c->tone_mapping_type, sizeof c->tone_mapping_type, "gamma");
    c->netdepth = c->netdepth_fine = 8;
    c->netwidth = c->netwidth_fine = 64;
    c->multires = 10;
    c->multires_views = 4;
    c->use_viewdirs = 1;
    c->N_samples = 64;
    c->N_importance = 64;
    c->perturb = 0;
    c->raw_noise_std = 0;
    c->no_ndc = 0;
    c->kernel_ptnum = 5;
    c->kernel_hwindow = 10;
    c->kernel_random_hwindow = 0;
    c->kernel_rand_embed = 2;
    c->kernel_img_embed = 32;
    c->kernel_spatial_embed = 2;
    c->kernel_depth_embed = 0;
    c->kernel_num_hidden = 4;
    c->kernel_num_wide = 64;
    c->kernel_shortcut = 1;
    c->kernel_spatialvariant_trans = 1;
    c->kernel_global_trans = 0;
    c->kernel_isglobal = 0;
    c->kernel_start_iter = 0;
    c->kernel_align_weight = 0.1;
    c->align_start_iter = 0;
    c->align_end_iter = 10000000000LL;
    snprintf(c->rgb_activate, sizeof c->rgb_activate, "sigmoid");
    snprintf(c->sigma_activate, sizeof c->sigma_activate, "relu");
}

static void load_params(Model *m) {
    for (int i = 0; i < m->ps.ntensors; i++) {
        const ParamTensor *t = &m->ps.t[i];
        char name[160];
        snprintf(name, sizeof name, "param.%s", t->name);
        size_t n;
        real *v = tu_load(GC, name, &n);
        if (n != t->count) {
            fprintf(stderr, "%s: size %zu, golden %zu\n", t->name, t->count, n);
            exit(1);
        }
        memcpy(m->ps.data + t->offset, v, n * sizeof(real));
        free(v);
    }
}

/* train_10_steps_kstart4: the same ten steps with the DSK off for steps 0-3.
 * The golden harness counts its loop variable i from 0 with force_naive =
 * i < 4; our iterations are 1-based as the published loop's (iteration = step
 * + 1), so the same steps are plain with kernel_start_iter 5. The DSK's Adam
 * count must start at 1 on its first step (torch skips a tensor whose .grad is
 * None); a count shared with the NeRF (5 on that step) makes the first DSK
 * steps several times smaller in bias correction and misses these losses by
 * 5-12%. */
static void kstart4(Config *c0, const Cameras *cam, const PixelBatch *pb, int num_img) {
    const char *K4 = "train_10_steps_kstart4";
    Config c = *c0;
    c.kernel_start_iter = 5;
    ModelScene sc = {num_img, cam->H, cam->W, cam->K[0], 0, 1, 1};
    Model m;
    DnErr err;
    if (model_build(&m, &c, &sc, &err) != 0) {
        fprintf(stderr, "model_build: %s\n", err.msg);
        exit(1);
    }
    load_params(&m);
    StepWork w;
    if (step_work_alloc(&w, &m, pb->B, 3 * 128 * 5) != 0) exit(1);
    StepStats st;
    Adam opt;
    adam_init(&opt, m.ps.total);
    size_t n;
    double *want_dsk_t = tu_load_f64(K4, "dsk_adam_steps", &n);
    CHECK(n == 10);
    double *want_nerf_t = tu_load_f64(K4, "nerf_adam_steps", NULL);
    double *naive = tu_load_f64(K4, "naive_rays", &n);
    CHECK(n == (size_t)pb->B * 6);
    const ParamTensor *pat = params_find(&m.ps, "kernelsnet.pattern_pos");
    const int pat_i = (int)(pat - m.ps.t);
    real got[10];
    for (int s = 0; s < 10; s++) {
        if (s == 0) {
            /* the plain rays of steps 0-3: the pixels' own world rays */
            real o[3], d[3], ro[24 * 3], rd[24 * 3], wo[24 * 3], wd[24 * 3];
            CHECK(pb->B <= 24);
            for (int b = 0; b < pb->B; b++) {
                ray_for_pixel(cam->poses + (size_t)pb->img_idx[b] * 12, cam->K, pb->px[b], pb->py[b], o, d);
                for (int k = 0; k < 3; k++) {
                    ro[3 * b + k] = o[k];
                    rd[3 * b + k] = d[k];
                    wo[3 * b + k] = (real)naive[(b * 3 + k) * 2];
                    wd[3 * b + k] = (real)naive[(b * 3 + k) * 2 + 1];
                }
            }
            double wod[24 * 3], wdd[24 * 3];
            for (int i = 0; i < pb->B * 3; i++) wod[i] = wo[i], wdd[i] = wd[i];
            tu_close("kstart4 naive ray origins", ro, wod, pb->B * 3, 1e-5, 1e-6);
            tu_close("kstart4 naive ray directions", rd, wdd, pb->B * 3, 1e-5, 1e-6);
        }
        train_step_grad(&m, cam, pb, s, 0, 0, &w, &st);
        CHECK(st.used_kernel == (s >= 4));
        CHECK(st.used_align == (s >= 4));
        got[s] = (real)st.loss;
        model_optimizer_step(&m, &c, &opt, s, st.used_kernel);
        if (opt.tensor_t[pat_i] != (long long)want_dsk_t[s]) {
            printf("FAIL kstart4 step %d: DSK Adam count %lld, golden %g\n", s, opt.tensor_t[pat_i], want_dsk_t[s]);
            tu_failures++;
        }
        if (s == 3) {
            /* not moved while unused */
            double *p0 = tu_load_f64("train_step", "param.kernelsnet.pattern_pos", &n);
            tu_close("kstart4 pattern_pos untouched before the start", m.ps.data + pat->offset, p0, n, 0, 0);
            free(p0);
        }
    }
    for (int ti = m.blur_t0; ti < m.blur_t1; ti++) CHECK(opt.tensor_t[ti] == 6);
    for (int ti = 0; ti < m.ps.ntensors; ti++)
        if (ti < m.blur_t0 || ti >= m.blur_t1) CHECK(opt.tensor_t[ti] == (long long)want_nerf_t[0]);
    double *losses = tu_load_f64(K4, "losses", NULL);
    tu_close("kstart4 losses", got, losses, 10, 1e-2, 0);
    free(losses);
    /* final parameters: loosely, as train_10_steps (the manifest): 5e-2 of the
     * tensor's scale. The DSK's biases start at 0 and are a few Adam steps (~lr
     * each) after 6 steps; entries whose gradient is near round-off move by
     * about lr per step in a direction set by that round-off (linears1.2.bias[4]
     * shifts every point's weight logit alike, so its true gradient is 0 in the
     * softmax): those two are compared absolutely, to half of 6 lr. */
    static const char *fin[] = {"kernelsnet.pattern_pos", "kernelsnet.img_embed", "kernelsnet.linears.0.weight",
                                "kernelsnet.linears1.0.weight", "kernelsnet.linears1.2.weight",
                                "mlp_coarse.pts_linears.0.weight", "mlp_fine.rgb_linear.weight",
                                "kernelsnet.linears.6.bias", "kernelsnet.linears1.2.bias"};
    const size_t n_norm = 7;
    for (size_t i = 0; i < sizeof fin / sizeof fin[0]; i++) {
        char gname[128], lab[160];
        snprintf(gname, sizeof gname, "final.%s", fin[i]);
        snprintf(lab, sizeof lab, "kstart4 %s (loose)", gname);
        const ParamTensor *t = params_find(&m.ps, fin[i]);
        CHECK(t != NULL);
        double *g = tu_load_f64(K4, gname, &n);
        CHECK(n == t->count);
        if (i < n_norm) tu_close_norm(lab, m.ps.data + t->offset, g, n, 5e-2);
        else tu_close(lab, m.ps.data + t->offset, g, n, 0, 0.5 * 6 * 5e-4);
        free(g);
    }
    free(want_dsk_t), free(want_nerf_t), free(naive);
    adam_free(&opt);
    step_work_free(&w);
    model_free(&m);
}

int main(void) {
    Config c;
    setup_config(&c);
    size_t n;
    double *HW = tu_load_f64(GC, "HW", NULL);
    double *K = tu_load_f64(GC, "K", NULL);
    double *idx = tu_load_f64(GC, "images_idx", &n);
    const int B = (int)n;
    real *rx = tu_load(GC, "rays_x", NULL), *ry = tu_load(GC, "rays_y", NULL);
    real *target = tu_load(GC, "target", NULL);
    real *poses = tu_load(GC, "param.kernelsnet.poses", &n);
    int num_img = (int)(n / 12);
    int *img = malloc(sizeof(int) * B);
    for (int i = 0; i < B; i++) img[i] = (int)idx[i];

    ModelScene sc = {num_img, HW[0], HW[1], K[0], 0, 1, 1};
    Model m;
    DnErr err;
    if (model_build(&m, &c, &sc, &err) != 0) {
        fprintf(stderr, "model_build: %s\n", err.msg);
        return 1;
    }
    load_params(&m);

    Cameras cam = {poses, HW[0], HW[1], {0}};
    for (int i = 0; i < 9; i++) cam.K[i] = K[i];
    PixelBatch pb = {B, img, rx, ry, target};
    StepWork w;
    if (step_work_alloc(&w, &m, B, 3 * 128 * 5) != 0) return 1; /* small chunks: exercises chunking */
    StepStats st;
    train_step_grad(&m, &cam, &pb, 0, 0, 0, &w, &st);

    double *g;
    g = tu_load_f64(GC, "rgb", NULL); tu_close("rgb (fine, gamma)", w.rgb, g, B * 3, 1e-4, 1e-6); free(g);
    g = tu_load_f64(GC, "rgb0", NULL); tu_close("rgb0 (coarse, gamma)", w.rgb0, g, B * 3, 1e-4, 1e-6); free(g);
    real v;
    v = (real)st.align; g = tu_load_f64(GC, "align", NULL); tu_close("align", &v, g, 1, 1e-4, 0); free(g);
    v = (real)st.mse; g = tu_load_f64(GC, "mse_fine", NULL); tu_close("mse_fine", &v, g, 1, 1e-4, 0); free(g);
    v = (real)st.mse0; g = tu_load_f64(GC, "mse_coarse", NULL); tu_close("mse_coarse", &v, g, 1, 1e-4, 0); free(g);
    v = (real)st.loss; g = tu_load_f64(GC, "loss", NULL); tu_close("loss", &v, g, 1, 1e-4, 0); free(g);

    for (int i = 0; i < m.ps.ntensors; i++) {
        const ParamTensor *t = &m.ps.t[i];
        char name[160];
        snprintf(name, sizeof name, "grad.%s", t->name);
        g = tu_load_f64(GC, name, &n); /* every tensor has one: a missing file fails */
        CHECK(n == t->count);
        tu_close_norm(name, m.ps.grad + t->offset, g, t->count, GRAD_TOL);
        free(g);
    }

    /* Ten Adam steps on the same batch, as the published loop, through the
     * production optimizer step (per-tensor counts, lr set after each update). */
    c.lrate = 5e-4;
    c.lrate_decay = 250;
    double *losses = tu_load_f64("train_10_steps", "losses", NULL);
    Adam opt;
    adam_init(&opt, m.ps.total);
    real got[10];
    for (int s = 0; s < 10; s++) {
        train_step_grad(&m, &cam, &pb, 0, 0, 0, &w, &st);
        got[s] = (real)st.loss;
        model_optimizer_step(&m, &c, &opt, s, st.used_kernel);
    }
    /* the manifest: compare losses to about 1e-2 relative (sensitive L1 term) */
    tu_close("train_10_steps losses", got, losses, 10, 1e-2, 0);
    free(losses);
    const ParamTensor *pp = params_find(&m.ps, "kernelsnet.pattern_pos");
    g = tu_load_f64("train_10_steps", "final.kernelsnet.pattern_pos", &n);
    tu_close_norm("final pattern_pos (loose)", m.ps.data + pp->offset, g, n, 5e-2);
    free(g);
    pp = params_find(&m.ps, "mlp_fine.rgb_linear.weight");
    g = tu_load_f64("train_10_steps", "final.mlp_fine.rgb_linear.weight", &n);
    tu_close_norm("final mlp_fine.rgb_linear.weight (loose)", m.ps.data + pp->offset, g, n, 5e-2);
    free(g);
    adam_free(&opt);

    kstart4(&c, &cam, &pb, num_img);

    step_work_free(&w);
    model_free(&m);
    free(HW), free(K), free(idx), free(rx), free(ry), free(target), free(poses), free(img);
    return tu_finish("test32_train_step");
}
