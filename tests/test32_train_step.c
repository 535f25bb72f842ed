/* One whole Deblur-NeRF training step against the published PyTorch code
 * (golden train_step, float32): DSK rays, coarse + fine renders, blend, gamma,
 * losses, and every parameter gradient; then ten Adam steps (train_10_steps).
 * Tolerances: outputs and losses 1e-4 relative (float32 through 128 samples and
 * an 8-layer MLP; the reference is float32 too). Gradients are compared per
 * tensor as max|err| / max|ref| <= 5e-3: small entries of a float32 gradient
 * are sums of many cancelling terms, so element-wise relative error is not
 * meaningful for them; 5e-3 of the tensor's scale still catches any wrong term
 * (a wrong term moves a gradient by O(1) of its scale). The same code in double
 * (test64_train_step) differs from the float32 reference by up to 9e-3 of a
 * tensor's scale (the reference's own round-off: samples near a surface where
 * weights saturate), so the double build uses 1e-2; exactness of the composed
 * backward is checked separately by finite differences (test64_step_fd). */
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

    ModelScene sc = {num_img, HW[0], HW[1], K[0], 0, 1};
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
        FILE *f = fopen(tu_golden_path(GC, name), "rb");
        if (!f) {
            printf("%-44s (no golden gradient)\n", name);
            continue;
        }
        fclose(f);
        g = tu_load_f64(GC, name, &n);
        CHECK(n == t->count);
        tu_close_norm(name, m.ps.grad + t->offset, g, t->count, GRAD_TOL);
        free(g);
    }

    /* Ten Adam steps on the same batch, as the published loop. */
    double *losses = tu_load_f64("train_10_steps", "losses", NULL);
    Adam opt;
    adam_init(&opt, m.ps.total);
    real got[10];
    for (int s = 0; s < 10; s++) {
        train_step_grad(&m, &cam, &pb, 0, 0, 0, &w, &st);
        got[s] = (real)st.loss;
        /* the published loop sets lr after each update from the step just done */
        double lr = s == 0 ? 5e-4 : lr_schedule(5e-4, 250, s - 1);
        adam_step(&opt, m.ps.data, m.ps.grad, lr);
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
    step_work_free(&w);
    model_free(&m);
    free(HW), free(K), free(idx), free(rx), free(ry), free(target), free(poses), free(img);
    return tu_finish("test32_train_step");
}
