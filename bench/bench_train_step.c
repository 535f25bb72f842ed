/* One published-size Deblur-NeRF training iteration (tx_blurball_full: N_rand 1024,
 * 64 + 64 samples, D=8 W=256 coarse and fine, DSK with 5 points, gamma tone mapping,
 * perturb, raw_noise_std 1) on synthetic cameras and pixels, timed end to end, then
 * split into coarse/fine MLP forward/backward (timed inside the step through
 * nerf_mlp_set_timing), the DSK (forward+backward timed alone right after) and the
 * rest (rays, embedding, sampling, volume rendering, blend, tone mapping). Next to it,
 * OpenBLAS sgemm on the MLP's shapes (n x 256 x 256, n = rows of a chunk).
 * Usage: bench_train_step [steps (2)] [netchunk (65536)]
 * FLOPs counted: the linears only, 2*in*out per row forward, twice that backward
 * (dW and dX: the step asks for d input, so every layer's dX is computed). */
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include "../src/core/gemm.h"
#include "../src/core/rng.h"
#include "../src/train/step.h"

#define NVIEW 6
#define SEED 7

static void setup_config(Config *c) {
    config_defaults(c);
    snprintf(c->kernel_type, sizeof c->kernel_type, "deformablesparsekernel");
    snprintf(c->tone_mapping_type, sizeof c->tone_mapping_type, "gamma");
    snprintf(c->rgb_activate, sizeof c->rgb_activate, "sigmoid");
    c->N_rand = 1024;
    c->N_samples = 64;
    c->N_importance = 64;
    c->netdepth = c->netdepth_fine = 8;
    c->netwidth = c->netwidth_fine = 256;
    c->use_viewdirs = 1;
    c->perturb = 1;
    c->raw_noise_std = 1;
    c->kernel_start_iter = 1200;
    c->kernel_align_weight = 0.1;
    c->align_start_iter = 0;
    c->align_end_iter = 180000;
    c->kernel_ptnum = 5;
    c->kernel_random_hwindow = 0.15;
    c->kernel_img_embed = 32;
    c->kernel_rand_embed = 2;
    c->kernel_spatial_embed = 2;
    c->kernel_depth_embed = 0;
    c->kernel_num_hidden = 4;
    c->kernel_num_wide = 64;
    c->kernel_shortcut = 1;
    c->kernel_spatialvariant_trans = 1;
    c->render_rmnearplane = 10;
}

static double lin_flops(const Linear *L) { return 2.0 * L->in * L->out; }

/* Forward FLOPs per row of one NeRF MLP. */
static double mlp_fwd_flops(const NerfMlp *m) {
    double f = 0;
    for (int i = 0; i < m->D; i++) f += lin_flops(&m->pts[i]);
    if (m->use_viewdirs)
        f += lin_flops(&m->feature) + lin_flops(&m->alpha) + lin_flops(&m->views) + lin_flops(&m->rgb);
    else
        f += lin_flops(&m->output);
    return f;
}

/* Forward-facing cameras (LLFF convention: looking down -z), a small arc of positions. */
static void make_poses(real *poses) {
    for (int v = 0; v < NVIEW; v++) {
        double a = 0.03 * (v - 2.5), t[3] = {0.1 * (v - 2.5), 0.02 * (v % 2), 0};
        double R[3][3] = {{cos(a), 0, sin(a)}, {0, 1, 0}, {-sin(a), 0, cos(a)}};
        for (int r = 0; r < 3; r++) {
            for (int c = 0; c < 3; c++) poses[v * 12 + r * 4 + c] = (real)R[r][c];
            poses[v * 12 + r * 4 + 3] = (real)t[r];
        }
    }
}

static void make_batch(long long step, int B, double H, double W, int *img, real *px, real *py, real *target) {
    const uint64_t s = 1000 + (uint64_t)step;
    for (int i = 0; i < B; i++) {
        img[i] = (int)(rng_uniform(SEED, s, 4 * i) * NVIEW);
        px[i] = (real)(floor(rng_uniform(SEED, s, 4 * i + 1) * W) + 0.5);
        py[i] = (real)(floor(rng_uniform(SEED, s, 4 * i + 2) * H) + 0.5);
    }
    for (int i = 0; i < 3 * B; i++) target[i] = (real)rng_uniform(SEED, s + 1000000, i);
}

static double dmin(double a, double b) { return a < b ? a : b; }

typedef struct {
    int tA, tB, M, N, K;
    real *A, *B, *C;
} GemmCase;

static int gemm_setup(GemmCase *g, int tA, int tB, int M, int N, int K) {
    g->tA = tA, g->tB = tB, g->M = M, g->N = N, g->K = K;
    g->A = malloc(sizeof(real) * (size_t)M * K), g->B = malloc(sizeof(real) * (size_t)K * N);
    g->C = malloc(sizeof(real) * (size_t)M * N);
    if (!g->A || !g->B || !g->C) return -1;
    for (size_t i = 0; i < (size_t)M * K; i++) g->A[i] = (real)(i % 7) * 0.1f;
    for (size_t i = 0; i < (size_t)K * N; i++) g->B[i] = (real)(i % 5) * 0.1f;
    memset(g->C, 0, sizeof(real) * (size_t)M * N);
    return 0;
}

static void gemm_free(GemmCase *g) { free(g->A), free(g->B), free(g->C); }

/* Best-of-reps sgemm rate of the mix the MLP runs: Y = X W^T, dX = dY W, dW = dY^T X
 * in equal FLOPs, i.e. 3 GEMMs over their summed time. */
static double sgemm_mix(int n, int reps, double out[3]) {
    GemmCase gc[3];
    int shapes[3][5] = {{0, 1, n, 256, 256}, {0, 0, n, 256, 256}, {1, 0, 256, 256, n}};
    double tsum = 0;
    for (int g = 0; g < 3; g++) {
        if (gemm_setup(&gc[g], shapes[g][0], shapes[g][1], shapes[g][2], shapes[g][3], shapes[g][4]) != 0) {
            fprintf(stderr, "bench_train_step: out of memory for sgemm n=%d\n", n);
            exit(1);
        }
        const GemmCase *c = &gc[g];
        double best = 1e30;
        for (int r = 0; r <= reps; r++) { /* r = 0: warm-up */
            double t0 = omp_get_wtime();
            dn_gemm(c->tA, c->tB, c->M, c->N, c->K, 1, c->A, c->tA ? c->M : c->K, c->B, c->tB ? c->K : c->N, 0,
                    c->C, c->N);
            double t = omp_get_wtime() - t0;
            if (r > 0) best = dmin(best, t);
        }
        out[g] = 2.0 * c->M * c->N * c->K / best * 1e-9;
        tsum += best;
        gemm_free(&gc[g]);
    }
    return 3 * 2.0 * n * 256.0 * 256.0 / tsum * 1e-9;
}

int main(int argc, char **argv) {
    const int nsteps = argc > 1 ? atoi(argv[1]) : 2;
    const int netchunk = argc > 2 ? atoi(argv[2]) : 65536;
    if (nsteps <= 0 || netchunk <= 0) {
        fprintf(stderr, "bench_train_step: usage: bench_train_step [steps (2)] [netchunk (65536)]\n");
        return 1;
    }
    const double H = 280, Wd = 420, focal = 0.8 * Wd;
    Config c;
    setup_config(&c);
    ModelScene sc = {NVIEW, H, Wd, focal, 0, 1, 1};
    Model m;
    DnErr err;
    if (model_build(&m, &c, &sc, &err) != 0) {
        fprintf(stderr, "bench_train_step: model_build: %s\n", err.msg);
        return 1;
    }
    model_init_params(&m, SEED);
    const int B = c.N_rand, Pk = m.dsk.num_pt, S = c.N_samples, Nf = c.N_samples + c.N_importance;

    real poses[NVIEW * 12];
    make_poses(poses);
    Cameras cam = {poses, H, Wd, {focal, 0, Wd / 2, 0, focal, H / 2, 0, 0, 1}};
    int *img = malloc(sizeof(int) * B);
    real *px = malloc(sizeof(real) * B), *py = malloc(sizeof(real) * B), *target = malloc(sizeof(real) * 3 * B);
    StepWork w;
    if (!img || !px || !py || !target || step_work_alloc(&w, &m, B, netchunk) != 0) {
        fprintf(stderr, "bench_train_step: out of memory\n");
        return 1;
    }
    PixelBatch pb = {B, img, px, py, target};
    const long long step0 = 2000; /* past kernel_start_iter: the DSK is on, as in most of training */
    StepStats st;

    /* ---- whole steps; the MLP calls inside them timed through nerf_mlp_set_timing ---- */
    const int R = w.px_chunk * Pk;            /* rays of a full chunk */
    const double chunks = (double)B * Pk / R; /* full-chunk equivalents per step */
    DskBatch db = {B, img, px, py, H, Wd, {0}, poses};
    memcpy(db.K, cam.K, sizeof db.K);
    /* the machine may be shared: every figure is kept from the fastest step, and the
     * sgemm reference and the DSK alone are timed right after each step */
    double best_t = 1e30, best_mlp[4] = {0}, best_sg[2] = {0}, best_sg3[2][3] = {{0}}, best_dsk = 0, t_sum = 0;
    for (int s = 0; s <= nsteps; s++) { /* s = 0: warm-up */
        NerfMlpTiming tm[2] = {{&m.coarse, 0, 0, 0, 0}, {&m.fine, 0, 0, 0, 0}};
        make_batch(step0 + s, B, H, Wd, img, px, py, target);
        nerf_mlp_set_timing(tm, 2);
        double t0 = omp_get_wtime();
        train_step_grad(&m, &cam, &pb, step0 + s, SEED, 1, &w, &st);
        double t = omp_get_wtime() - t0;
        nerf_mlp_set_timing(NULL, 0);
        if (!st.used_kernel) {
            fprintf(stderr, "bench_train_step: the DSK was not used\n");
            return 1;
        }
        if (tm[0].fwd_rows != (long long)B * Pk * S || tm[1].fwd_rows != (long long)B * Pk * Nf) {
            fprintf(stderr, "bench_train_step: unexpected MLP rows %lld, %lld\n", tm[0].fwd_rows, tm[1].fwd_rows);
            return 1;
        }
        if (s == 0) {
            printf("warm-up step: %.2f s (loss %.4f, kernel %d, align %d)\n", t, st.loss, st.used_kernel,
                   st.used_align);
            continue;
        }
        real align;
        double d0 = omp_get_wtime();
        const BlurRng brng = {1, (uint64_t)s, 1};
        blur_forward(&m.blur, m.ps.data, &db, &brng, w.blur_act, w.rays, w.kw, &align);
        blur_backward(&m.blur, m.ps.data, m.ps.grad, &db, w.blur_act, w.drays, w.dkw, (real)m.blur.align_weight);
        double t_dsk = omp_get_wtime() - d0;
        double g3c[3], g3f[3];
        double sgc = sgemm_mix(R * S, 2, g3c), sgf = sgemm_mix(R * Nf, 2, g3f);
        double mlp = tm[0].fwd_s + tm[0].bwd_s + tm[1].fwd_s + tm[1].bwd_s;
        printf("step %d: %.2f s (loss %.4f), MLP %.2f s, sgemm mix %.1f / %.1f GFLOP/s\n", s, t, st.loss, mlp, sgc,
               sgf);
        t_sum += t;
        if (t < best_t) {
            best_t = t, best_dsk = t_dsk, best_sg[0] = sgc, best_sg[1] = sgf;
            best_mlp[0] = tm[0].fwd_s, best_mlp[1] = tm[0].bwd_s, best_mlp[2] = tm[1].fwd_s, best_mlp[3] = tm[1].bwd_s;
            memcpy(best_sg3[0], g3c, sizeof g3c), memcpy(best_sg3[1], g3f, sizeof g3f);
        }
    }

    /* ---- report ---- */
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    const double rows = (double)B * Pk * (S + Nf);
    const double fl_c = 3 * mlp_fwd_flops(&m.coarse) * B * Pk * S, fl_f = 3 * mlp_fwd_flops(&m.fine) * B * Pk * Nf;
    const double mlp_c = best_mlp[0] + best_mlp[1], mlp_f = best_mlp[2] + best_mlp[3], mlp = mlp_c + mlp_f;
    const double rest = best_t - mlp - best_dsk;
    /* sgemm rate of the step's mix: coarse and fine GEMM work at their own chunk sizes */
    const double sg = (fl_c + fl_f) / (fl_c / best_sg[0] + fl_f / best_sg[1]);
    const double mlp_rate = (fl_c + fl_f) / mlp * 1e-9;

    printf("\nbench_train_step: N_rand %d, %d+%d samples, D=%d W=%d (coarse, fine), DSK %d points, gamma, perturb, "
           "raw_noise_std %g\n", B, S, c.N_importance, c.netdepth, c.netwidth, Pk, c.raw_noise_std);
    printf("  %d threads, float, netchunk %d (%d pixels = %d rays per chunk, %.2f chunks), fastest of %d steps\n",
           omp_get_max_threads(), netchunk, w.px_chunk, R, chunks, nsteps);
    printf("  seconds per step        %8.2f s (mean %.2f)\n", best_t, t_sum / nsteps);
    printf("  samples per second      %8.0f (MLP rows: %.0f per step)\n", rows / best_t, rows);
    printf("  MLP GFLOP per step      %8.1f (coarse %.1f, fine %.1f)\n", (fl_c + fl_f) * 1e-9, fl_c * 1e-9,
           fl_f * 1e-9);
    printf("  MLP GFLOP/s in MLP time %8.1f   (coarse %.1f, fine %.1f)\n", mlp_rate, fl_c / mlp_c * 1e-9,
           fl_f / mlp_f * 1e-9);
    printf("  MLP GFLOP/s whole step  %8.1f   (MLP FLOPs / step time)\n", (fl_c + fl_f) / best_t * 1e-9);
    printf("  sgemm GFLOP/s, n=%d    fwd %.1f  dX %.1f  dW %.1f  mix %.1f\n", R * S, best_sg3[0][0], best_sg3[0][1],
           best_sg3[0][2], best_sg[0]);
    printf("  sgemm GFLOP/s, n=%d    fwd %.1f  dX %.1f  dW %.1f  mix %.1f\n", R * Nf, best_sg3[1][0], best_sg3[1][1],
           best_sg3[1][2], best_sg[1]);
    printf("  MLP / sgemm             %8.2f   (in MLP time; whole step %.2f)\n", mlp_rate / sg,
           (fl_c + fl_f) / best_t * 1e-9 / sg);
    printf("  peak memory (maxrss)    %8.0f MiB\n", ru.ru_maxrss / 1024.0);
    printf("  200000 iterations       %8.1f h = %.1f days\n", best_t * 200000 / 3600, best_t * 200000 / 86400);
    printf("  breakdown of that step (MLP timed inside it, DSK alone right after):\n");
    printf("    coarse MLP fwd / bwd  %8.2f / %.2f s  %5.1f%%\n", best_mlp[0], best_mlp[1], 100 * mlp_c / best_t);
    printf("    fine MLP fwd / bwd    %8.2f / %.2f s  %5.1f%%\n", best_mlp[2], best_mlp[3], 100 * mlp_f / best_t);
    printf("    DSK fwd+bwd           %8.2f s  %5.1f%%\n", best_dsk, 100 * best_dsk / best_t);
    printf("    rest                  %8.2f s  %5.1f%%  (rays, NDC, embed, sampling, volume, blend, tone)\n", rest,
           100 * rest / best_t);

    step_work_free(&w);
    model_free(&m);
    free(img), free(px), free(py), free(target);
    return 0;
}
