#include <stdio.h>
#include <string.h>
#include "../train/checkpoint.h"
#include "../train/experiment.h"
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
    char dir[2700];
    int rc = 0;
    if (set[1]) {
        snprintf(dir, sizeof dir, "%s/renderonly_path_%06lld", e.dir, (long long)st.step);
        printf("Rendering the spiral path (%d views) from %s -> %s\n", e.scene.n_render, ck, dir);
        rc = experiment_render_views(&e, e.scene.render_poses, e.scene.n_render, dir, 1, NULL, 0, &err);
    } else {
        snprintf(dir, sizeof dir, "%s/renderonly_test_%06lld", e.dir, (long long)st.step);
        printf("Rendering the %d held-out views from %s -> %s\n", e.scene.n_test, ck, dir);
        rc = experiment_eval_test(&e, st.step, dir, NULL, NULL, &err);
    }
    if (rc != 0) fprintf(stderr, "deblur-nerf render: %s\n", err.msg);
    experiment_close(&e);
    return rc ? 1 : 0;
}
