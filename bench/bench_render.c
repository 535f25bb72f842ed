/* Time to render one whole view from a trained experiment (the test-time path:
 * one ray per pixel, no DSK), e.g. a room1 run at 420x280 with the hash backbone.
 * Usage: bench_render EXPDIR/config.txt [REPEATS]  (OMP_NUM_THREADS sets threads) */
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include "../src/core/runtime.h"
#include "../src/io/config.h"
#include "../src/render/render_image.h"
#include "../src/train/checkpoint.h"
#include "../src/train/experiment.h"
#include "../src/train/optim.h"

int main(int argc, char **argv) {
    dn_runtime_env(argv); /* what deblur-nerf runs with */
    dn_heap_keep();
    if (argc < 2) {
        fprintf(stderr, "usage: bench_render EXPDIR/config.txt [REPEATS]\n");
        return 2;
    }
    int reps = argc > 2 ? atoi(argv[2]) : 3;
    Config c;
    DnErr err;
    config_defaults(&c);
    if (config_load_file(&c, argv[1], NULL, &err) != 0 || config_validate(&c, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        return 2;
    }
    Experiment e;
    if (experiment_open(&e, &c, 0, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        return 2;
    }
    char ck[2600];
    CkptState st;
    if (checkpoint_latest(e.dir, ck, sizeof ck) != 0 || checkpoint_load(ck, &e.model.ps, NULL, &st, &err) != 0) {
        fprintf(stderr, "%s: no loadable checkpoint\n", e.dir);
        return 2;
    }
    double t0 = omp_get_wtime();
    if (st.step >= c.occ_warmup) model_rebuild_occupancy(&e.model, (uint64_t)c.seed, st.step);
    double t_occ = omp_get_wtime() - t0;
    const int H = e.scene.H, W = e.scene.W;
    RenderSetup rs = model_test_setup(&e.model);
    RenderWork work;
    if (render_work_alloc(&work, &rs, render_chunk_rays(&rs), 0) != 0) {
        fprintf(stderr, "bench_render: out of memory\n");
        return 2;
    }
    float *rgb = malloc(sizeof(float) * 3 * H * W), *depth = malloc(sizeof(float) * H * W);
    if (!rgb || !depth) {
        fprintf(stderr, "bench_render: out of memory\n");
        return 2;
    }
    double best = 1e30;
    for (int r = 0; r < reps; r++) {
        double t = omp_get_wtime();
        if (render_image(&rs, &e.model.tm, e.model.ps.data, &work, e.poses + 12 * (size_t)e.scene.i_test[0], e.K, H,
                         W, rgb, depth) != 0) {
            fprintf(stderr, "bench_render: out of memory\n");
            return 2;
        }
        t = omp_get_wtime() - t;
        if (t < best) best = t;
    }
    printf("%s (iteration %lld, %s backbone): %dx%d view in %.3f s (best of %d, %d threads); "
           "occupancy grid rebuilt from the checkpoint in %.2f s\n",
           ck, (long long)st.step, e.model.has_hash ? "hash" : "mlp", W, H, best, reps, omp_get_max_threads(), t_occ);
    free(rgb);
    free(depth);
    render_work_free(&work);
    experiment_close(&e);
    return 0;
}
