/* Training-step throughput of the hash backbone on a real scene (default: the
 * bundled demo, with the default table size 2^19 unless the config says
 * otherwise): trains `warmup` iterations (the occupancy grid takes shape), then
 * times `steps` full DSK steps (march + encode + MLPs + compositing, forward and
 * backward, Adam) and prints samples/s, rays/s and seconds per step.
 * Usage (from the repository root):
 *   bench_hash_step [config] [warmup (300)] [steps (20)] [log2_size (19)] [train_early_stop (the config's)] [ckpt]
 *                   [prop_samples (the config's)]
 * ckpt: start from this checkpoint (and its .occ grid) of the same config, e.g.
 * a finished run's, instead of from scratch ("-": none).
 * prop_samples: the proposal sampler's bins (0: march; the config's prop_fine).
 * The field is still hazy after a few hundred iterations (rays rarely become
 * opaque); a warm-up of 1500 (the demo's length) times the steps of a trained one. */
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/gemm.h"
#include "../src/core/runtime.h"
#include "../src/core/rng.h"
#include "../src/train/experiment.h"
#include "../src/train/optim.h"
#include "../src/train/resume.h"

int main(int argc, char **argv) {
    dn_runtime_env(argv); /* what deblur-nerf runs with */
    dn_heap_keep();
    const char *cfg = argc > 1 ? argv[1] : "configs/demo_room1_motion.txt";
    int warm = argc > 2 ? atoi(argv[2]) : 300, steps = argc > 3 ? atoi(argv[3]) : 20;
    int log2 = argc > 4 ? atoi(argv[4]) : 19;
    Config c;
    DnErr err;
    config_defaults(&c);
    if (config_load_file(&c, cfg, NULL, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        return 2;
    }
    snprintf(c.backbone, sizeof c.backbone, "hash");
    c.hash_log2_size = log2;
    if (argc > 5) c.train_early_stop = atoi(argv[5]) != 0;
    if (argc > 7) c.prop_samples = atoi(argv[7]);
    if (config_validate(&c, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        return 2;
    }
    c.kernel_start_iter = 1; /* every timed step uses the DSK */
    Experiment e;
    if (experiment_open(&e, &c, 1, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        return 2;
    }
    Model *m = &e.model;
    model_init_params(m, 1);
    Adam opt;
    adam_init(&opt, m->ps.total);
    if (argc > 6 && strcmp(argv[6], "-") != 0) {
        CkptState cs;
        int missing = 0;
        if (load_checkpoint_file(argv[6], &m->ps, &opt, &cs, &m->occ, &missing, &err) != 0) {
            fprintf(stderr, "%s\n", err.msg);
            return 2;
        }
    }
    const int B = c.N_rand;
    StepWork w;
    dn_gemm_set_thread_free(render_concurrent_chunks(&m->rs)); /* as train_run */
    if (step_work_alloc(&w, m, B, c.netchunk) != 0) return 1;
    int *img = malloc(sizeof(int) * B);
    real *px = malloc(sizeof(real) * B), *py = malloc(sizeof(real) * B), *tg = malloc(sizeof(real) * 3 * B);
    const Scene *s = &e.scene;
    Cameras cam = experiment_cameras(&e);
    double t_steps = 0, t_occ = 0;
    long long samples = 0, rays = 0, used = 0, probe = 0;
    for (int it = 0; it < warm + steps; it++) {
        for (int q = 0; q < B; q++) {
            uint64_t r = rng_bits(5, (uint64_t)it, (uint64_t)q);
            int v = s->i_train[r % (uint64_t)s->n_train];
            int p = (int)((r >> 20) % (uint64_t)(s->H * s->W));
            img[q] = v;
            px[q] = (real)(p % s->W) + (real)0.5;
            py[q] = (real)(p / s->W) + (real)0.5;
            for (int k = 0; k < 3; k++) tg[3 * q + k] = s->images[((size_t)v * s->H * s->W + p) * 3 + k];
        }
        PixelBatch pb = {B, img, px, py, tg};
        StepStats st;
        double t0 = omp_get_wtime();
        train_step_grad(m, &cam, &pb, it, 1, 1, &w, &st);
        model_optimizer_step(m, &c, &opt, it, st.used_kernel);
        double t1 = omp_get_wtime();
        model_update_occupancy(m, it, 1);
        double t2 = omp_get_wtime();
        if (it >= warm) {
            t_steps += t1 - t0;
            t_occ += t2 - t1;
            samples += st.samples;
            used += st.samples_used;
            probe += st.samples_probe;
            rays += st.rays;
        }
    }
    printf("hash backbone, %s, %dx%d, N_rand %d (x%d kernel rays), 2^%d table, %d threads\n", cfg, s->W, s->H, B,
           blur_rays_per_pixel(&m->blur), log2, omp_get_max_threads());
    printf("  %d steps after %d warm-up: %.3f s/step, %.0f rays/s, %.2f M samples/s (%.0f samples/ray)\n", steps,
           warm, t_steps / steps, rays / t_steps, samples / t_steps * 1e-6, (double)samples / rays);
    printf("  composited before early termination: %.0f samples/ray (%.0f%% of those evaluated)\n",
           (double)used / rays, 100.0 * used / (samples ? samples : 1));
    if (c.prop_samples > 0)
        printf("  proposal sampler: %d density-only samples/ray of the proposal field -> %d of the field"
               " (%.2f M proposal samples/s besides)\n",
               c.prop_samples, c.prop_fine, rays * c.prop_samples / t_steps * 1e-6);
    printf("  density-only probe (train_early_stop %d): %.0f samples/ray\n", c.train_early_stop, (double)probe / rays);
    printf("  occupancy grid upkeep: %.1f ms/step on average (%.1f%% occupied)\n", 1e3 * t_occ / steps,
           100 * occgrid_occupancy(&m->occ));
    return 0;
}
