#include <errno.h>
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "../train/checkpoint.h"
#include "../train/resume.h"
#include "../train/experiment.h"
#include "../io/image.h"
#include "../train/kernel_viz.h"
#include "../train/optim.h"
#include "../train/render_train.h"
#include "../train/signals.h"
#include "args.h"
#include "commands.h"

/* Parses a whole decimal integer in [lo, hi]; 0 or -1. */
static int parse_int(const char *s, int lo, int hi, int *out) {
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || end == s || *end || v < lo || v > hi) return -1;
    *out = (int)v;
    return 0;
}

/* --kernels VIEW / --multipoints VIEW: a training view of the scene. */
static int check_view(const Experiment *e, const char *opt, int v) {
    const Scene *s = &e->scene;
    if (v < 0 || v >= s->n) {
        fprintf(stderr, "deblur-nerf render: --%s %d: the scene has views 0..%d\n", opt, v, s->n - 1);
        return -1;
    }
    for (int i = 0; i < s->n_test; i++)
        if (s->i_test[i] == v) {
            fprintf(stderr, "deblur-nerf render: --%s %d: view %d is a held-out test view (llffhold %d), its kernel "
                    "was never trained; pick a training view\n", opt, v, v, e->cfg.llffhold);
            return -1;
        }
    return 0;
}

/* --kernels / --multipoints for the loaded checkpoint at step. Returns 0, 1 on
 * failure, 2 for a --kernel_scale too large for the view, or KV_STOPPED (SIGINT / SIGTERM during --multipoints: nothing written). */
static int render_kernels(Experiment *e, long long step, int kview, int grid, int scale, int mview, DnErr *err) {
    Cameras cam = experiment_cameras(e);
    const Scene *s = &e->scene;
    char dir[2700], png[2800], csv[2800];
    if (kview >= 0) {
        snprintf(dir, sizeof dir, "%s/kernels_%06lld", e->dir, step);
        snprintf(png, sizeof png, "%s/view_%03d.png", dir, kview);
        snprintf(csv, sizeof csv, "%s/view_%03d.csv", dir, kview);
        if (scale <= 0) scale = kv_default_scale(s->W);
        /* the picture is the view drawn scale x larger: keep it within what a PNG of ours may hold */
        if ((double)s->W * scale * s->H * scale > (double)IMAGE_MAX_PIXELS) {
            const int most = (int)floor(sqrt((double)IMAGE_MAX_PIXELS / ((double)s->W * s->H)));
            char fix[64] = "the view is too large to draw";
            if (most >= 1) snprintf(fix, sizeof fix, "give --kernel_scale %d or less", most);
            dn_fail(err, "the kernel picture of a %dx%d view drawn %dx would have %.0f pixels (at most %ld): %s",
                    s->W, s->H, scale, (double)s->W * scale * s->H * scale, (long)IMAGE_MAX_PIXELS, fix);
            return 2;
        }
        if (make_dirs(dir, err) != 0) return 2; /* as train: an output folder it cannot make is exit 2 */
        if (kernel_picture(&e->model, &cam, s->images + (size_t)kview * 3 * s->H * s->W, kview, grid, scale, png,
                           csv, err) != 0)
            return 1;
        printf("Kernels of view %d (%s) at %dx%d pixels, %d points each, drawn %dx: %s (numbers: %s)\n", kview,
               s->names[kview], grid, grid, blur_rays_per_pixel(&e->model.blur), scale, png, csv);
        if (!e->model.has_dsk)
            printf("  (%s: where each ray meets a surface at depth %.3g, the scene's typical depth)\n",
                   e->cfg.kernel_type, e->model.scene_depth);
    }
    if (mview >= 0) {
        snprintf(dir, sizeof dir, "%s/multipoints_%06lld", e->dir, step);
        printf("Rendering the %d kernel points of view %d (%s) -> %s\n", e->model.dsk.num_pt, mview, s->names[mview],
               dir);
        fflush(stdout);
        double psnr;
        if (make_dirs(dir, err) != 0) return 2;
        int rc = kernel_multipoints(&e->model, &cam, s->images + (size_t)mview * 3 * s->H * s->W, mview, dir,
                                    train_signals_pending, &psnr, err);
        if (rc == KV_STOPPED) {
            rmdir(dir); /* only if empty: an earlier run's pictures stay */
            dn_fail(err, "interrupted by %s: nothing written (%s)", train_signals_name(train_signals_pending()), dir);
            return KV_STOPPED;
        }
        if (rc != 0) return 1;
        printf("  view_%03d_pt<k>.png, _pt<k>_weight.png, _blend.png, _sharp.png, _blurry.png; "
               "blend vs the blurry view: PSNR %.2f dB\n", mview, psnr);
    }
    return 0;
}

/* As train: an output folder that cannot be made is one line and exit 2
 * (1: refused, the signals restored and the experiment closed). */
static int out_dir_refused(Experiment *e, const char *dir) {
    DnErr err;
    if (make_dirs(dir, &err) == 0) return 0;
    fprintf(stderr, "deblur-nerf render: %s\n", err.msg);
    train_signals_restore();
    experiment_close(e);
    return 1;
}

int cmd_render(int argc, char **argv) {
    Config c;
    DnErr err;
    static const char *const flags[] = {"test", "path", "train", NULL};
    static const char *const opts[] = {"kernels", "kernel_grid", "multipoints", "kernel_scale", "gt", NULL};
    int set[3] = {0, 0, 0};
    const char *val[5] = {NULL, NULL, NULL, NULL, NULL};
    if (parse_config_args(argc, argv, 2, &c, flags, set, opts, val, &err) != 0) {
        fprintf(stderr, "deblur-nerf render: %s\n", err.msg);
        return 2;
    }
    if (set[0] + set[1] + set[2] > 1) {
        fprintf(stderr, "deblur-nerf render: --test, --path and --train exclude each other\n");
        return 2;
    }
    const char *gt_dir = val[4];
    if (gt_dir && !set[2]) {
        fprintf(stderr, "deblur-nerf render: --gt DIR goes with --train\n");
        return 2;
    }
    int kview = -1, mview = -1, grid = 8, scale = 0;
    for (int i = 0; i < 3; i += 2)
        if (val[i] && parse_int(val[i], 0, 1 << 30, i == 0 ? &kview : &mview) != 0) {
            fprintf(stderr, "deblur-nerf render: --%s '%s': expected a view number\n", opts[i], val[i]);
            return 2;
        }
    if (val[1] && parse_int(val[1], 1, 64, &grid) != 0) {
        fprintf(stderr, "deblur-nerf render: --kernel_grid '%s': expected an integer from 1 to 64\n", val[1]);
        return 2;
    }
    if (val[3] && parse_int(val[3], 1, 16, &scale) != 0) {
        fprintf(stderr, "deblur-nerf render: --kernel_scale '%s': expected an integer from 1 to 16\n", val[3]);
        return 2;
    }
    const int kernels = kview >= 0 || mview >= 0;
    if ((val[1] || val[3]) && kview < 0) {
        fprintf(stderr, "deblur-nerf render: --%s goes with --kernels VIEW\n", val[1] ? "kernel_grid" : "kernel_scale");
        return 2;
    }
    if (kernels && (set[0] || set[1] || set[2])) {
        fprintf(stderr, "deblur-nerf render: --kernels / --multipoints exclude --test, --path and --train\n");
        return 2;
    }
    if ((mview >= 0 && strcmp(c.kernel_type, "deformablesparsekernel") != 0) ||
        (kview >= 0 && strcmp(c.kernel_type, "none") == 0)) {
        fprintf(stderr, "deblur-nerf render: --%s needs a model with %s (here kernel_type is %s)\n",
                kview >= 0 ? "kernels" : "multipoints",
                kview >= 0 ? "a blur model (kernel_type deformablesparsekernel, motion or defocus)"
                           : "the DSK (kernel_type deformablesparsekernel)",
                c.kernel_type);
        return 2;
    }
    if (c.threads > 0) omp_set_num_threads(c.threads);
    Experiment e;
    if (experiment_open(&e, &c, 1, &err) != 0) {
        fprintf(stderr, "deblur-nerf render: %s\n", err.msg);
        return 2;
    }
    if ((kview >= 0 && check_view(&e, "kernels", kview) != 0) || (mview >= 0 && check_view(&e, "multipoints", mview) != 0)) {
        experiment_close(&e);
        return 2;
    }
    char ck[2600];
    CkptState st;
    int occ_missing = 0;
    OccGrid *occ = model_saved_grid(&e.model);
    int got;
    if (c.ft_path[0]) { /* published: ft_path names the checkpoint to render from */
        got = load_checkpoint_file(c.ft_path, &e.model.ps, NULL, &st, occ, &occ_missing, &err) == 0 ? 1 : -1;
        snprintf(ck, sizeof ck, "%s", c.ft_path);
    } else {
        got = load_newest_intact(e.dir, &e.model.ps, &st, occ, &occ_missing, ck, sizeof ck, &err);
    }
    if (got <= 0) {
        if (got == 0) fprintf(stderr, "deblur-nerf render: %s: no intact checkpoint (train first)\n", e.dir);
        else fprintf(stderr, "deblur-nerf render: %s\n", err.msg);
        experiment_close(&e);
        return 2;
    }
    /* The grid training saved beside the checkpoint; rebuilt from the densities
     * only for checkpoints written before .occ files existed. */
    model_set_iteration(&e.model, st.step); /* as training left it at that step */
    if (occ && occ_missing && st.step >= c.occ_warmup) model_rebuild_occupancy(&e.model, (uint64_t)c.seed, st.step);
    char dir[2700];
    int rc = 0;
    if (kernels) {
        if (st.step < e.model.kernel_start_iter)
            printf("Note: the checkpoint (iteration %lld) is from before kernel_start_iter %d: the DSK is still at "
                   "its initialisation\n", (long long)st.step, e.model.kernel_start_iter);
        if (c.render_factor > 1) printf("Note: render_factor applies to --path only\n");
        train_signals_install();
        rc = render_kernels(&e, st.step, kview, grid, scale, mview, &err);
        const int sig = rc == KV_STOPPED ? train_signals_pending() : 0;
        train_signals_restore();
        if (rc != 0) fprintf(stderr, "deblur-nerf render: %s\n", err.msg);
        experiment_close(&e);
        return sig ? 128 + sig : rc;
    }
    /* SIGINT / SIGTERM: the render stops between chunks of rays (the views done
     * stay, the one in progress is not written) and exits with 128 + signal */
    train_signals_install();
    if (set[2]) {
        if (c.render_factor > 1) printf("Note: render_factor applies to --path only\n");
        printf("Rendering %s from %s -> %s/trainset_%06lld/\n",
               gt_dir ? "every view (training and held-out) without the blur model, scored against --gt"
                      : "the training views without the blur model", ck, e.dir, (long long)st.step);
        fflush(stdout);
        rc = experiment_render_train(&e, st.step, gt_dir, dir, sizeof dir, NULL, &err);
        if (rc == RENDER_TRAIN_BAD_INPUT) {
            fprintf(stderr, "deblur-nerf render: %s\n", err.msg);
            train_signals_restore();
            experiment_close(&e);
            return 2;
        }
    } else if (set[1]) {
        snprintf(dir, sizeof dir, "%s/renderonly_path_%06lld", e.dir, (long long)st.step);
        if (out_dir_refused(&e, dir)) return 2;
        /* render_factor > 0: a downscaled preview (published: H // f, W // f).
         * Unlike the published render_path, which keeps K and so renders the
         * top-left crop, K is scaled too. The NDC mapping stays the training
         * one (it lives in the model's RenderSetup). */
        const int rf = c.render_factor, H0 = e.scene.H, W0 = e.scene.W;
        double K0[9];
        memcpy(K0, e.K, sizeof K0);
        if (rf > 1) {
            e.scene.H = H0 / rf > 0 ? H0 / rf : 1;
            e.scene.W = W0 / rf > 0 ? W0 / rf : 1;
            for (int i = 0; i < 6; i++) e.K[i] /= rf;
        }
        printf("Rendering the spiral path (%d views, %dx%d) from %s -> %s\n", e.scene.n_render, e.scene.W,
               e.scene.H, ck, dir);
        fflush(stdout);
        rc = experiment_render_views(&e, e.scene.render_poses, e.scene.n_render, dir, 1, NULL, 0, &err);
        e.scene.H = H0;
        e.scene.W = W0;
        memcpy(e.K, K0, sizeof K0);
    } else {
        if (c.render_factor > 1)
            printf("Note: render_factor applies to --path only (test views are scored at full size)\n");
        if (e.scene.n_test == 0) { /* bad input, not a failure to render */
            fprintf(stderr, "deblur-nerf render: %s: the scene has no held-out views (--path renders the spiral)\n",
                    c.datadir);
            train_signals_restore();
            experiment_close(&e);
            return 2;
        }
        snprintf(dir, sizeof dir, "%s/renderonly_test_%06lld", e.dir, (long long)st.step);
        if (out_dir_refused(&e, dir)) return 2;
        printf("Rendering the %d held-out views from %s -> %s\n", e.scene.n_test, ck, dir);
        fflush(stdout);
        /* its metrics beside its views: the run's test_metrics are the training's record
         * (a render of an older checkpoint, or with other sampling keys, must not replace them) */
        rc = experiment_eval_test(&e, st.step, dir, dir, NULL, NULL, &err);
    }
    const int sig = rc == EXPERIMENT_INTERRUPTED ? train_signals_pending() : 0;
    train_signals_restore();
    if (rc != 0) fprintf(stderr, "deblur-nerf render: %s\n", err.msg);
    experiment_close(&e);
    return sig ? 128 + sig : rc ? 1 : 0;
}
