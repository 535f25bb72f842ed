#include <omp.h>
#include <stdio.h>
#include <string.h>
#include "../train/checkpoint.h"
#include "../train/experiment.h"
#include "../train/optim.h"
#include "args.h"
#include "commands.h"

int cmd_render(int argc, char **argv) {
    Config c;
    DnErr err;
    static const char *const flags[] = {"test", "path", NULL};
    int set[2] = {0, 0};
    if (parse_config_args(argc, argv, 2, &c, flags, set, NULL, NULL, &err) != 0) {
        fprintf(stderr, "deblur-nerf render: %s\n", err.msg);
        return 2;
    }
    if (set[0] && set[1]) {
        fprintf(stderr, "deblur-nerf render: --test and --path exclude each other\n");
        return 2;
    }
    if (c.threads > 0) omp_set_num_threads(c.threads);
    Experiment e;
    if (experiment_open(&e, &c, 1, &err) != 0) {
        fprintf(stderr, "deblur-nerf render: %s\n", err.msg);
        return 2;
    }
    char ck[2600];
    if (checkpoint_latest(e.dir, ck, sizeof ck) != 0) {
        fprintf(stderr, "deblur-nerf render: %s: no checkpoint (train first)\n", e.dir);
        experiment_close(&e);
        return 2;
    }
    CkptState st;
    if (checkpoint_load(ck, &e.model.ps, NULL, &st, &err) != 0) {
        fprintf(stderr, "deblur-nerf render: %s\n", err.msg);
        experiment_close(&e);
        return 2;
    }
    if (st.step >= c.occ_warmup) model_rebuild_occupancy(&e.model, (uint64_t)c.seed, st.step);
    char dir[2700];
    int rc = 0;
    if (set[1]) {
        snprintf(dir, sizeof dir, "%s/renderonly_path_%06lld", e.dir, (long long)st.step);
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
        snprintf(dir, sizeof dir, "%s/renderonly_test_%06lld", e.dir, (long long)st.step);
        printf("Rendering the %d held-out views from %s -> %s\n", e.scene.n_test, ck, dir);
        rc = experiment_eval_test(&e, st.step, dir, NULL, NULL, &err);
    }
    if (rc != 0) fprintf(stderr, "deblur-nerf render: %s\n", err.msg);
    experiment_close(&e);
    return rc ? 1 : 0;
}
