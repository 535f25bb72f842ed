#include "train_loop.h"
#include "../io/read_file.h"
#include "thread_adapt.h"
#include "shake_step.h"
#include "../core/gemm.h"
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <unistd.h>
#include "../core/rng.h"
#include "adam.h"
#include "budget_clock.h"
#include "checkpoint.h"
#include "experiment.h"
#include "../data/llff.h"
#include "../data/scene_folder.h"
#include "health.h"
#include "mem_estimate.h"
#include "occ_file.h"
#include "optim.h"
#include "../core/clock.h"
#include "resume.h"
#include "../model/tiny_mlp.h"
#include "signals.h"

#define GIB (1024.0 * 1024.0 * 1024.0)


/* The pool of training pixels, as (view, row, col) packed in one index. */
typedef struct {
    long long n;
    long long *idx;   /* shuffled pool */
    long long *base;  /* unshuffled */
} PixelPool;

/* diff_loss: pool pixel g's partner, one of its four neighbours in the same
 * view (drawn per step and pair; at an edge the opposite one). */
static long long neighbour_pixel(long long g, int W, int H, uint64_t seed, long long step, int pair) {
    const long long HW = (long long)W * H, v = g / HW, p = g % HW;
    const int x = (int)(p % W), y = (int)(p / W);
    const int dir = (int)(rng_bits(seed, RNG_STREAM_NEIGHBOUR + (uint64_t)step, (uint64_t)pair) & 3);
    int dx = dir == 0 ? 1 : dir == 1 ? -1 : 0, dy = dir == 2 ? 1 : dir == 3 ? -1 : 0;
    if (x + dx < 0 || x + dx >= W) dx = -dx;
    if (y + dy < 0 || y + dy >= H) dy = -dy;
    if (x + dx < 0 || x + dx >= W) dx = 0; /* a one-pixel-wide image: itself */
    if (y + dy < 0 || y + dy >= H) dy = 0;
    return v * HW + (long long)(y + dy) * W + (x + dx);
}

static void pool_shuffle(PixelPool *p, uint64_t seed, uint64_t epoch) {
    memcpy(p->idx, p->base, sizeof(long long) * p->n);
    for (long long i = p->n - 1; i > 0; i--) {
        long long j = (long long)(rng_bits(seed, RNG_STREAM_SHUFFLE, (epoch << 40) ^ (uint64_t)i) % (uint64_t)(i + 1));
        long long t = p->idx[i];
        p->idx[i] = p->idx[j];
        p->idx[j] = t;
    }
}

static void format_eta(double s, char *out, size_t n) {
    if (!isfinite(s) || s < 0) s = 0;
    long t = (long)s;
    if (t >= 86400) snprintf(out, n, "%ldd%02ldh", t / 86400, (t % 86400) / 3600);
    else if (t >= 3600) snprintf(out, n, "%ldh%02ldm", t / 3600, (t % 3600) / 60);
    else snprintf(out, n, "%ldm%02lds", t / 60, t % 60);
}

/* The seconds a checkpoint keeps: those of a --time_budget run (the budget is
 * the run's total, and its schedules follow the time), or of a run resumed
 * from such a checkpoint; 0 otherwise, so that a run of N_iters gives the same
 * checkpoint bytes for the same seed and steps. */
static double ckpt_seconds(const TrainOptions *o, double resumed_s, double train_time) {
    return o->time_budget_min > 0 || resumed_s > 0 ? train_time : 0;
}

/* The grid first, then the checkpoint: a crash between the two leaves a
 * ckpt_N.occ without its ckpt_N.bin, which resume ignores (and the next prune
 * removes). Pruning runs only once the new checkpoint is complete on disk, and
 * only if it is the newest one there (a --no_reload run beside checkpoints of
 * later iterations of another run must not prune its own). On success `out`
 * gets the checkpoint's path. */
static int save_ckpt(const Experiment *e, const Adam *opt, long long step, uint64_t epoch, long long ibatch,
                     double train_s, int cpu_clock, char *out, size_t n, DnErr *err) {
    char path[2600], occ[2600];
    checkpoint_path(e->dir, step, path, sizeof path);
    occ_file_path(e->dir, step, occ, sizeof occ);
    if (e->model.has_hash && occ_file_save(occ, &e->model.occ, step, err) != 0) return -1;
    CkptState st = {0};
    st.step = step;
    st.seed = (uint64_t)e->cfg.seed;
    st.epoch = epoch;
    st.batch_pos = (uint64_t)ibatch;
    st.train_s = train_s;
    if (checkpoint_save(path, &e->model.ps, opt, &st, err) != 0) {
        if (e->model.has_hash) remove(occ);
        return -1;
    }
    /* the clock of train_s, for a resume (budget_clock.h); the checkpoint stands without it */
    DnErr cerr;
    if (train_s > 0 && budget_clock_read(e->dir) != cpu_clock && budget_clock_write(e->dir, cpu_clock, &cerr) != 0)
        printf("Note: %s (a resume counts its training time on --budget_clock's clock)\n", cerr.msg);
    int count;
    long long *steps = ckpt_list_steps(e->dir, &count);
    if (count > 0 && steps[0] == step) {
        checkpoint_prune(e->dir, 2);
        occ_file_prune(e->dir);
    }
    free(steps);
    snprintf(out, n, "%s", path);
    return 0;
}

/* A failed save: its error, then where the last good checkpoint is. */
static void save_failed(DnErr *err, const char *last_ckpt) {
    char msg[sizeof err->msg];
    snprintf(msg, sizeof msg, "%s", err->msg);
    if (last_ckpt[0]) dn_fail(err, "%s; the last good checkpoint is %s", msg, last_ckpt);
    else dn_fail(err, "%s; no checkpoint was written", msg);
}

/* SIGINT / SIGTERM: save step iter (unless its checkpoint is the last one
 * written) and say how to go on. 0, or 1 if the save failed (err says why). */
static int save_interrupted(const Experiment *e, const Adam *opt, long long iter, uint64_t epoch, long long ibatch,
                            double train_s, int cpu_clock, char *last_ckpt, size_t n, DnErr *err) {
    char path[2600];
    checkpoint_path(e->dir, iter, path, sizeof path);
    if (strcmp(path, last_ckpt) != 0 &&
        save_ckpt(e, opt, iter, epoch, ibatch, train_s, cpu_clock, last_ckpt, n, err) != 0) {
        save_failed(err, last_ckpt);
        return 1;
    }
    printf("Interrupted at iteration %lld; checkpoint %s; run the same command again to resume.\n", iter, last_ckpt);
    fflush(stdout);
    return 0;
}

/* One `train` per run folder: a second one would interleave checkpoints. The
 * lock goes with the process (flock), so a killed run leaves nothing to clean. */
static int lock_dir(const char *dir, int *fd, DnErr *err) {
    char path[2600];
    snprintf(path, sizeof path, "%s/train.lock", dir);
    *fd = open(path, O_RDWR | O_CREAT, 0644);
    if (*fd < 0) return dn_fail(err, "%s: cannot write in the output folder (%s)", path, strerror(errno));
    if (flock(*fd, LOCK_EX | LOCK_NB) != 0) {
        close(*fd);
        *fd = -1;
        return dn_fail(err, "%s: another deblur-nerf train is running in %s", path, dir);
    }
    return 0;
}

/* basedir/expname/config.txt: the effective settings, loadable with --config. */
static int write_config(const Experiment *e, const Config *c, DnErr *err) {
    char path[2600], tmp[2700];
    snprintf(path, sizeof path, "%s/config.txt", e->dir);
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "w");
    if (!f) return dn_fail(err, "%s: cannot write: %s", tmp, strerror(errno));
    config_write(c, f);
    int bad = ferror(f);
    if (fclose(f) != 0 || bad) {
        remove(tmp);
        return dn_fail(err, "%s: cannot write: %s", tmp, strerror(errno));
    }
    if (rename(tmp, path) != 0) return dn_fail(err, "%s: cannot write: %s", path, strerror(errno));
    return 0;
}

/* A run killed after its last checkpoint logged iterations it will redo: drop
 * the rows whose iteration (column col, 0 the first) is past the resume point,
 * so the curves have no duplicates. Best effort, through a temporary file.
 * Returns the first column of the last row kept (quality.csv: its training
 * minutes), -1 when no row after the header is kept, NAN when the file could
 * not be read through or rewritten; *last_iter (if given): that row's column
 * col, -1 when none. */
static double drop_log_rows_after(const char *path, long long start, int col, long long *last_iter) {
    if (last_iter) *last_iter = -1;
    FILE *in = dn_fopen_regular(path, "r");
    if (!in) return NAN;
    char tmp[2700], line[512];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *out = fopen(tmp, "w");
    if (!out) {
        fclose(in);
        return NAN;
    }
    int first = 1, dropped = 0;
    double last = -1;
    while (fgets(line, sizeof line, in)) {
        const char *f = line;
        for (int k = 0; k < col && f; k++) f = (f = strchr(f, ',')) ? f + 1 : NULL;
        if (!first && f && strtoll(f, NULL, 10) > start) {
            dropped = 1;
            continue;
        }
        if (!first) {
            char *end;
            const double v = strtod(line, &end);
            if (end != line && isfinite(v) && v >= 0) last = v;
            if (last_iter && f) *last_iter = strtoll(f, NULL, 10);
        }
        first = 0;
        fputs(line, out);
    }
    const int bad_in = ferror(in);
    fclose(in);
    int bad = ferror(out) != 0;
    if (fclose(out) != 0) bad = 1;
    const int kept = !bad && dropped && rename(tmp, path) == 0;
    if (!kept) remove(tmp);
    return bad_in || (dropped && !kept) ? NAN : last; /* not rewritten: the dropped rows are still there */
}

/* One quality.csv row; its minutes have 3 decimals (the resume's make-up
 * evaluation reads them back, see drop_log_rows_after). */
static void quality_row(FILE *q, double train_s, long long iter, double psnr, double ssim) {
    fprintf(q, "%.3f,%lld,%.4f,%.5f\n", train_s / 60.0, iter, psnr, ssim);
}

/* HEALTH_MAX_BAD_STEPS non-finite steps in a row: put the last good checkpoint
 * (parameters, Adam, grid) back in memory, write nothing more, and say where
 * it went wrong. The run's files on disk are those of that checkpoint. */
static void stop_numerical(Experiment *e, Adam *opt, const char *last_ckpt, long long iter, int n_bad,
                           const char *what, DnErr *err) {
    char restored[2800];
    if (last_ckpt[0]) {
        CkptState st;
        DnErr le;
        int ok = checkpoint_load(last_ckpt, &e->model.ps, opt, &st, &le) == 0;
        if (ok && e->model.has_hash) {
            char occ[2600];
            occ_file_path(e->dir, st.step, occ, sizeof occ);
            if (access(occ, F_OK) == 0) ok = occ_file_load(occ, &e->model.occ, st.step, &le) == 0;
        }
        if (ok)
            snprintf(restored, sizeof restored, "restored %s (iteration %lld)", last_ckpt, (long long)st.step);
        else
            snprintf(restored, sizeof restored, "could not restore %s: %s", last_ckpt, le.msg);
    } else {
        snprintf(restored, sizeof restored, "no checkpoint to restore yet");
    }
    dn_fail(err,
            "%s: iteration %lld: %d consecutive steps with non-finite values (last: %s); %s; stopped (lower lrate, "
            "or change the seed, before resuming)",
            e->dir, iter, n_bad, what, restored);
}

/* The progress bar is the current line: end it before other output. */
static void end_bar(int *bar_shown) {
    if (*bar_shown) {
        printf("\n");
        *bar_shown = 0;
    }
}

int train_run(const Config *c, const TrainOptions *o, DnErr *err) {
    if (c->threads > 0) omp_set_num_threads(c->threads); /* config key threads; 0 = OpenMP's default */
    Experiment e;
    if (experiment_open(&e, c, 1, err) != 0) return 2;
    const Scene *s = &e.scene;
    Model *m = &e.model;
    if (experiment_need_train_views(&e, err) != 0) { /* every batch would be empty: nothing to train on */
        experiment_close(&e);
        return 2;
    }
    if (m->shake.patches > 0 && (m->shake.size > s->W || m->shake.size > s->H)) {
        dn_fail(err, "%s: shake_patch_size %d is larger than the images (%dx%d)", c->config[0] ? c->config : "config",
                m->shake.size, s->W, s->H);
        experiment_close(&e);
        return 2;
    }
    const uint64_t seed = (uint64_t)c->seed;
    /* everything freed at `done` starts empty, so any failure can go there */
    int rc = 0, lockfd = -1, signals_on = 0;
    Adam opt;
    memset(&opt, 0, sizeof opt);
    StepWork w;
    ShakeWork shw;
    memset(&shw, 0, sizeof shw);
    ThreadAdapt tadapt = {0}; /* nothing pinned until thread_adapt_init */
    memset(&w, 0, sizeof w);
    PixelPool pool = {0, NULL, NULL};
    int *img = NULL;
    real *px = NULL, *py = NULL, *tg = NULL;
    FILE *quality = NULL, *tlog = NULL;
    long long q_last_iter = -1; /* the iteration of quality.csv's last row a resume keeps */
    char last_ckpt[2600] = ""; /* the newest checkpoint known good: loaded or written by this run */
    /* a run refused before it trains (memory, bad resume) takes away the folders it made */
    const int dir_existed = fs_is_dir(e.dir), base_existed = fs_is_dir(c->basedir);
    if (make_dirs(e.dir, err) != 0 || lock_dir(e.dir, &lockfd, err) != 0) {
        rc = 2;
        goto done;
    }

    /* Memory: refuse a run that cannot fit before its large buffers exist. */
    const int B = c->N_rand;
    const int netchunk = c->netchunk > 0 ? c->netchunk : 65536;
    MemEstimate me;
    mem_estimate_train(m, s, B, netchunk, omp_get_max_threads(), &me);
    const double avail = mem_available_bytes();
    if (avail >= 0 && me.total > avail) {
        dn_fail(err,
                "%s: training needs about %.1f GiB (step work %.1f, images %.1f, parameters + Adam %.1f), the machine "
                "has %.1f GiB available; lower N_rand (%d) or netchunk (%d)",
                c->config[0] ? c->config : "config", me.total / GIB, me.step / GIB, me.images / GIB, me.params / GIB,
                avail / GIB, B, netchunk);
        rc = 2;
        goto done;
    }
    NanInject inj;
    if (health_inject_from_env(&inj, &m->ps, err) != 0) {
        rc = 2;
        goto done;
    }

    /* Where the renderer's numbers do not depend on the thread count (chunks in
     * works of their own, added in a fixed order; the DSK's rows in fixed blocks
     * with OpenBLAS on one thread per call), the count may follow the machine's load. */
    const int thread_free = render_concurrent_chunks(&m->rs);
    dn_gemm_set_thread_free(thread_free);
    thread_adapt_init(&tadapt, omp_get_max_threads(), thread_free && c->adapt_threads);
    double step_wall = -1; /* the last step's wall seconds (none yet) */

    if (adam_init(&opt, m->ps.total) != 0) {
        dn_fail(err, "out of memory for the optimiser");
        rc = 1;
        goto done;
    }
    long long start = 0;
    uint64_t epoch = 0;
    long long ibatch = 0;
    int resumed = 0;
    double resumed_s = 0; /* the run's own checkpoint: its seconds of training (not ft_path's: a new run) */
    if (!c->no_reload) {
        CkptState st;
        int occ_missing = 0;
        int r = resume_newest_intact(e.dir, &m->ps, &opt, &st, model_saved_grid(m), &occ_missing, last_ckpt,
                                     sizeof last_ckpt, err);
        if (r < 0) {
            rc = 2;
            goto done;
        }
        if (r == 1) resumed_s = st.train_s;
        /* ft_path (published: the checkpoint to start from): used when this
         * experiment has none yet, so that rerunning the command still resumes
         * the run's own newest checkpoint. */
        if (r == 0 && c->ft_path[0]) {
            if (load_checkpoint_file(c->ft_path, &m->ps, &opt, &st, model_saved_grid(m), &occ_missing,
                                     err) != 0) {
                rc = 2;
                goto done;
            }
            snprintf(last_ckpt, sizeof last_ckpt, "%s", c->ft_path);
            r = 1;
        } else if (r == 1 && c->ft_path[0]) {
            printf("Note: %s already has checkpoints; ft_path %s is used only to start a new experiment\n", e.dir,
                   c->ft_path);
        }
        if (r == 1) {
            start = st.step;
            epoch = st.epoch;
            ibatch = (long long)st.batch_pos;
            resumed = 1;
            if (resumed_s > 0 && o->time_budget_min > 0)
                printf("Resuming from %s (iteration %lld, %.2f of the %g minutes of --time_budget spent)\n", last_ckpt,
                       start, resumed_s / 60.0, o->time_budget_min);
            else
                printf("Resuming from %s (iteration %lld)\n", last_ckpt, start);
            model_set_iteration(m, start);
            if (occ_missing && start >= c->occ_warmup) {
                /* checkpoints of older builds: a grid from the densities, close but not the run's own */
                printf("Note: no occupancy grid beside %s: rebuilt from the densities (the resumed run will not be "
                       "bit-identical to an uninterrupted one)\n",
                       last_ckpt);
                model_rebuild_occupancy(m, seed, start);
            }
        }
    }
    if (!resumed) {
        model_init_params(m, seed);
        model_set_iteration(m, 0);
        if (model_load_motion_init(m, c, err) != 0) {
            rc = 2;
            goto done;
        }
    }
    /* Written only once the checkpoint (if any) matched: a resume that fails
     * on other model settings must not leave a config.txt that no longer
     * describes the checkpoints beside it. */
    if (write_config(&e, c, err) != 0) {
        rc = 2;
        goto done;
    }

    const long long HW = (long long)s->H * s->W;
    pool.n = HW * s->n_train;
    pool.idx = malloc(sizeof(long long) * (pool.n ? pool.n : 1));
    pool.base = malloc(sizeof(long long) * (pool.n ? pool.n : 1));
    img = malloc(sizeof(int) * B);
    px = malloc(sizeof(real) * B);
    py = malloc(sizeof(real) * B);
    tg = malloc(sizeof(real) * 3 * (size_t)B);
    if (!pool.idx || !pool.base || !img || !px || !py || !tg) {
        dn_fail(err, "out of memory for the pixel pool (%lld pixels) and a batch of %d rays", pool.n, B);
        rc = 1;
        goto done;
    }
    for (int t = 0; t < s->n_train; t++)
        for (long long p = 0; p < HW; p++) pool.base[t * HW + p] = (long long)s->i_train[t] * HW + p;
    pool_shuffle(&pool, seed, epoch);
    if (ibatch < 0 || ibatch >= pool.n) {
        /* a checkpoint of a larger pool (another factor, llffhold or scene, e.g. by ft_path): its place in the
         * data order does not exist here, so a new epoch starts (a batch would otherwise run past the pool) */
        printf("Note: %s's place in the data order (pixel %lld) is past this scene's pool of %lld pixels (other "
               "images, factor or llffhold?): a new epoch starts\n",
               last_ckpt, ibatch, pool.n);
        epoch++;
        pool_shuffle(&pool, seed, epoch);
        ibatch = 0;
    }

    if (step_work_alloc(&w, m, B, netchunk) != 0) {
        dn_fail(err, "out of memory for a batch of %d rays (netchunk %d)", B, netchunk);
        rc = 1;
        goto done;
    }
    Cameras cam = experiment_cameras(&e);
    if (shake_work_alloc(&shw, m, w.Rc) != 0) {
        dn_fail(err, "out of memory for %d shake patches of %d pixels", m->shake.patches, m->shake.size);
        rc = 1;
        goto done;
    }
    const ShakeImages shim = {s->images, s->H, s->W, s->n_train, s->i_train};
    const int tty = isatty(STDOUT_FILENO) && !o->quiet;
    int bar_shown = 0; /* the progress bar is the current line: end it before other output */

    char net[224];
    if (m->has_hash && m->has_prop)
        snprintf(net, sizeof net, "hash backbone (%d levels x %d, 2^%d, proposal %d -> %d samples)", c->hash_levels,
                 c->hash_features, c->hash_log2_size, c->prop_samples, c->prop_fine);
    else if (m->has_hash)
        snprintf(net, sizeof net, "hash backbone (%d levels x %d, 2^%d, step %g)", c->hash_levels, c->hash_features,
                 c->hash_log2_size, c->march_step);
    else
        snprintf(net, sizeof net, "mlp backbone (%d+%d samples, W %d)", c->N_samples, c->N_importance, c->netwidth);
    if (m->has_hash && c->hash_mlp_bf16) {
        const size_t len = strlen(net);
        snprintf(net + len, sizeof net - len, "%s", tiny_mlp_bf16_available() ? ", bf16 MLP products"
                                                                                : ", float MLP products (no AVX512-BF16 in this build)");
    }
    char memtxt[96];
    if (avail >= 0)
        snprintf(memtxt, sizeof memtxt, "memory about %.2f GiB (%.1f GiB available)", me.total / GIB, avail / GIB);
    else
        snprintf(memtxt, sizeof memtxt, "memory about %.2f GiB", me.total / GIB);
    const char *kname = m->has_dsk ? "DSK" : m->has_blur ? c->kernel_type : "no kernel";
    char ktag[CFG_STR + 4], ktag_paren[CFG_STR + 4]; /* the progress lines' tag once the blur model is in use */
    snprintf(ktag, sizeof ktag, " %s", kname);
    snprintf(ktag_paren, sizeof ktag_paren, " (%s)", kname);
    printf("Training %s: %d views (%d train, %d test), %dx%d, focal %.2f; %s, %s, N_rand %d; %lld iterations%s; %s\n",
           c->expname, s->n, s->n_train, s->n_test, s->W, s->H, s->focal, kname, net, B,
           (long long)c->N_iters, resumed ? " (resumed)" : "", memtxt);
    model_note_unused_keys(c, stdout);
    int nv;
    double nratio;
    if (!e.cfg.no_ndc && llff_near_outlier(s, &nv, &nratio))
        printf("Note: view %d's near bound is %.2f x the median view's; it sets the NDC scale, so the scene fills "
               "only the far end of the depth range (`deblur-nerf info %s` says more)\n",
               nv, nratio, c->datadir);
    fflush(stdout);

    /* the clock of the checkpoints' training seconds (kept whenever a budget
     * was ever given, ckpt_seconds): a resume goes on with the one they were
     * counted on, unless --budget_clock says otherwise (a note says so);
     * save_ckpt writes it to budget_clock.txt beside each checkpoint */
    int cpu_clock = o->cpu_clock;
    if (resumed_s > 0) {
        const int was = budget_clock_read(e.dir);
        if (was >= 0 && was != cpu_clock && !o->clock_given) {
            cpu_clock = was;
            printf("Note: training time goes on being counted as %s time, as the run's first %.2f minutes were (%s); "
                   "--budget_clock %s counts the rest otherwise\n",
                   cpu_clock ? "CPU" : "wall", resumed_s / 60.0, BUDGET_CLOCK_FILE, cpu_clock ? "wall" : "cpu");
        } else if (was >= 0 && was != cpu_clock) {
            printf("Note: the run's first %.2f minutes were counted as %s time (%s), the rest as %s time "
                   "(--budget_clock %s)\n",
                   resumed_s / 60.0, was ? "CPU" : "wall", BUDGET_CLOCK_FILE, cpu_clock ? "CPU" : "wall",
                   cpu_clock ? "cpu" : "wall");
        } else if (was < 0) {
            printf("Note: no %s beside the checkpoints (an older build's run): its %.2f minutes of training are "
                   "taken to be %s time, as the rest\n",
                   BUDGET_CLOCK_FILE, resumed_s / 60.0, cpu_clock ? "CPU" : "wall");
        }
    }
    const double t_start = dn_wall_s();
    /* seconds spent in steps only (not in evaluation or saving), on the budget
     * clock; a resume goes on from the checkpoint's, so that --time_budget is
     * the run's total and the schedules that follow it (lrate_final,
     * blur_samples_late_at, shake_start_at) pick up where they were */
    double ema_dt = 0, ema_sps = 0, train_time = resumed_s;
    const double eval_s = 60.0 * o->eval_minutes;
    double next_eval = o->eval_minutes > 0 ? eval_s * (floor(train_time / eval_s) + 1) : INFINITY;
    const int budget_spent = resumed && o->time_budget_min > 0 && train_time > 60.0 * o->time_budget_min;
    if (budget_spent)
        printf("Time budget of %g minutes already spent (%.2f minutes of training, iteration %lld): nothing to "
               "train; give a larger --time_budget to train on\n",
               o->time_budget_min, train_time / 60.0, start);
    if (o->eval_minutes > 0) {
        char qpath[2600];
        snprintf(qpath, sizeof qpath, "%s/quality.csv", e.dir);
        /* a resume drops the rows past its checkpoint (a run killed after them) */
        const int fresh = !resumed || access(qpath, F_OK) != 0;
        if (!fresh) {
            /* An interrupt on the step that crossed an evaluation time saved before
             * that evaluation: the kept rows say which was the last done, and the
             * first step of the resume makes up a missed one (one row, not more).
             * The file's minutes have 3 decimals, rounded: + 0.0005 so that a row
             * never counts for an earlier evaluation time than its own. */
            const double last_min = drop_log_rows_after(qpath, start, 1, &q_last_iter);
            if (isfinite(last_min)) {
                const double k = last_min >= 0 ? floor((last_min + 0.0005) * 60.0 / eval_s + 1e-9) : 0;
                if (eval_s * (k + 1) < next_eval) next_eval = eval_s * (k + 1);
            }
        }
        quality = fopen(qpath, fresh ? "w" : "a");
        if (!quality) {
            dn_fail(err, "%s: cannot write", qpath);
            rc = 1;
            goto done; /* free what is allocated */
        }
        if (fresh) fprintf(quality, "train_minutes,iteration,test_psnr,test_ssim\n");
    }
    /* train_log.csv: the curves of the report; every i_print iterations (10 when unset) */
    {
        char lpath[2600];
        snprintf(lpath, sizeof lpath, "%s/train_log.csv", e.dir);
        int fresh = !resumed || access(lpath, F_OK) != 0;
        if (!fresh) drop_log_rows_after(lpath, start, 0, NULL);
        tlog = fopen(lpath, fresh ? "w" : "a");
        if (!tlog) {
            dn_fail(err, "%s: cannot write", lpath);
            rc = 1;
            goto done;
        }
        if (fresh) fprintf(tlog, "iteration,train_seconds,loss,psnr,align,dsk\n");
    }
    const int log_every = c->i_print > 0 ? c->i_print : 10;
    long long it;
    StepStats st = {0};
    int n_bad = 0, interrupted = 0; /* n_bad: consecutive skipped steps */
    int shake_seen = 0; /* a shake-patch step has run (since the start or the resume) */
    char bad_what[160] = "";
    train_signals_install();
    signals_on = 1;
    /* a render stopped by SIGINT / SIGTERM (it polls them between chunks of rays)
     * ends the run as an interrupted step does; any other failure: status 1 */
#define RENDER_FAILED(r, step)                                                                          \
    do {                                                                                                \
        if ((r) == EXPERIMENT_INTERRUPTED) {                                                            \
            r = save_interrupted(&e, &opt, step, epoch, ibatch, ckpt_seconds(o, resumed_s, train_time), \
                                 cpu_clock, last_ckpt, sizeof last_ckpt, err);                          \
            interrupted = r == 0;                                                                       \
        } else {                                                                                        \
            r = 1;                                                                                      \
        }                                                                                               \
    } while (0)
    for (it = start; it < c->N_iters && !budget_spent; it++) {
        /* published: iter_data = pool[i_batch : i_batch + N_rand]; reshuffle after an epoch */
        /* with diff_loss, B / 2 pixels of the pool, each followed by a neighbour */
        /* a shake-patch step cuts its own patches: it takes nothing from the pool */
        /* the share of the time budget spent: lrate_final's, blur_samples_late's and shake_start_at's progress */
        const double share = o->time_budget_min > 0 ? train_time / (60.0 * o->time_budget_min) : 0;
        const double progress = train_progress(c, it, share);
        const int shake = shake_step_uses(m, it, progress);
        const int pairs = c->diff_loss > 0;
        const int take = pairs ? B / 2 : B;
        const int ntake = shake ? 0 : (int)((pool.n - ibatch) < take ? (pool.n - ibatch) : take);
        const int nb = pairs ? 2 * ntake : ntake;
        for (int q = 0; q < nb; q++) {
            long long g = pool.idx[ibatch + (pairs ? q / 2 : q)];
            if (pairs && (q & 1)) g = neighbour_pixel(g, s->W, s->H, seed, it, q / 2);
            int v = (int)(g / HW);
            long long p = g % HW;
            img[q] = v;
            px[q] = (real)(p % s->W) + (real)0.5;
            py[q] = (real)(p / s->W) + (real)0.5;
            const float *src = s->images + (size_t)g * 3;
            for (int ch = 0; ch < 3; ch++) tg[3 * q + ch] = (real)src[ch];
        }
        if (!shake) ibatch += take;
        if (ibatch >= pool.n) {
            epoch++;
            pool_shuffle(&pool, seed, epoch);
            ibatch = 0;
        }
        PixelBatch pb = {nb, img, px, py, tg};
        if (shake && !shake_seen && m->shake.start_at > 0) {
            end_bar(&bar_shown);
            printf("Iteration %lld: shake-patch steps from here on (shake_start_at %g)\n", it + 1, m->shake.start_at);
        }
        shake_seen |= shake;
        if (shake) shake_set_progress(&shw, m, progress);
        const int was = blur_rays_per_pixel(&m->blur);
        if (blur_set_progress(&m->blur, progress)) {
            end_bar(&bar_shown);
            printf("Iteration %lld: %d rays per pixel (was %d; blur_samples_late)\n", it + 1,
                   blur_rays_per_pixel(&m->blur), was);
        }
        const int threads_was = tadapt.cur, pack_was = tadapt.pack, trial_was = tadapt.trial_step >= 0;
        thread_adapt_step(&tadapt, dn_wall_s(), step_wall);
        if (c->i_print > 0 && (tadapt.decided || ((tadapt.cur != threads_was || tadapt.pack != pack_was) &&
                                                  !trial_was && tadapt.trial_step < 0))) {
            end_bar(&bar_shown);
            char what[200];
            if (tadapt.decided)
                for (int q = 0, at = 0; q < tadapt.ncand && at < (int)sizeof what; q++)
                    at += snprintf(what + at, sizeof what - at, "%s%d%s %.3f s", q ? ", " : "timed per step: ",
                                   tadapt.cand[q], tadapt.cpack[q] ? " packed" : "", tadapt.med[q]);
            else
                snprintf(what, sizeof what, "was %d%s", threads_was, pack_was ? " packed" : "");
            printf("Iteration %lld: %d threads%s (%s; other processes keep %d of %d cores busy)\n", it + 1, tadapt.cur,
                   tadapt.pack ? " packed onto fewer CPUs" : "", what, (int)(tadapt.ema + 0.5), tadapt.cores);
        }
        double (*clk)(void) = cpu_clock ? dn_cpu_s : dn_wall_s;
        const double wall0 = dn_wall_s(), t_step = clk(); /* the step's own time, not the controller's */
        if (!shake) {
            train_step_grad(m, &cam, &pb, it, seed, 1, &w, &st);
        } else if (train_step_shake(m, &cam, &shim, it, seed, &shw, &st) != 0) {
            end_bar(&bar_shown);
            dn_fail(err, "%s: iteration %lld: out of memory for the shake patches' sharp rays", e.dir, it + 1);
            rc = 1;
            goto done;
        }
        const long long iter = it + 1;
        health_inject_apply(&inj, &m->ps, iter);
        /* a step with a NaN/Inf loss or gradient is skipped (no Adam update, no
         * tick); HEALTH_MAX_BAD_STEPS of them in a row stop the run */
        int bad_t = isfinite(st.loss) ? health_bad_grad_tensor(&m->ps) : -1;
        if (!isfinite(st.loss) || bad_t >= 0) {
            end_bar(&bar_shown);
            if (!isfinite(st.loss)) {
                snprintf(bad_what, sizeof bad_what, "the loss");
                fprintf(stderr, "%s: iteration %lld: loss is not finite; step skipped\n", e.dir, iter);
            } else {
                snprintf(bad_what, sizeof bad_what, "the gradient of %s", m->ps.t[bad_t].name);
                fprintf(stderr, "%s: iteration %lld: non-finite gradient in %s; step skipped\n", e.dir, iter,
                        m->ps.t[bad_t].name);
            }
            if (++n_bad >= HEALTH_MAX_BAD_STEPS) {
                rc = 3;
                stop_numerical(&e, &opt, last_ckpt, iter, n_bad, bad_what, err);
                break;
            }
        } else {
            n_bad = 0;
            model_optimizer_step_at(m, c, &opt, it, st.used_kernel, share);
        }
        model_update_occupancy(m, it, seed);
        model_set_iteration(m, iter); /* renders between steps see what render shows for this checkpoint */
        step_wall = dn_wall_s() - wall0; /* the thread controller's trials time the step itself */
        double dt = clk() - t_step;
        train_time += dt;
        ema_dt = ema_dt == 0 ? dt : 0.9 * ema_dt + 0.1 * dt;
        ema_sps = ema_sps == 0 ? st.samples / dt : 0.9 * ema_sps + 0.1 * (st.samples / dt);
        if (iter == start + 1 && c->N_iters - start > 1) {
            /* rays per step grow by the blur model's rays per pixel once it starts */
            long long left = c->N_iters - iter, pre = 0;
            double per_post = dt;
            if (m->has_blur && !st.used_kernel) {
                pre = m->kernel_start_iter - 1 - iter;
                pre = pre < 0 ? 0 : pre > left ? left : pre;
                per_post = dt * blur_rays_per_pixel(&m->blur);
            }
            double est = pre * dt + (left - pre) * per_post;
            if (est > 3600) {
                char eta[32], eh[32];
                format_eta(est, eta, sizeof eta);
                printf("Note: %lld iterations at %.3f it/s%s: about %s on this machine.\n", left + 1, 1.0 / dt,
                       pre < left ? " (fewer once the blur model starts)" : "", eta);
                if (!m->has_hash) {
                    /* field FLOPs per ray, mlp vs hash (same step otherwise) */
                    double ratio = model_flops_per_ray(c, 0) / model_flops_per_ray(c, 1);
                    format_eta(est / ratio, eh, sizeof eh);
                    printf("      backbone = hash needs about %.0fx fewer operations per ray: roughly %s.\n", ratio,
                           eh);
                }
            }
        }
        if (iter % log_every == 0 && isfinite(st.loss)) {
            fprintf(tlog, "%lld,%.2f,%.6g,%.4f,%.6g,%d\n", iter, train_time, st.loss, st.psnr, st.align,
                    st.used_kernel);
            fflush(tlog);
        }
        if (tty) {
            char eta[32];
            format_eta(ema_dt * (c->N_iters - iter), eta, sizeof eta);
            int bar = (int)(30.0 * iter / c->N_iters);
            char b[31];
            for (int k = 0; k < 30; k++) b[k] = k < bar ? '#' : '.';
            b[30] = 0;
            printf("\r[%s] %lld/%lld %.2f it/s ETA %s loss %.4f PSNR %.2f%s", b, iter, (long long)c->N_iters,
                   1.0 / ema_dt, eta, st.loss, st.psnr, st.used_kernel ? ktag_paren : "      ");
            fflush(stdout);
            bar_shown = 1;
        } else if (c->i_print > 0 && iter % c->i_print == 0) {
            /* samples: full field evaluations; probed: train_early_stop's density-only ones */
            char probed[48] = "";
            if (st.samples_probe > 0)
                snprintf(probed, sizeof probed, ", %.0f probed", (double)st.samples_probe / (st.rays ? st.rays : 1));
            if (m->has_prop) {
                const size_t k = strlen(probed);
                snprintf(probed + k, sizeof probed - k, ", %d proposal", c->prop_samples);
            }
            printf("[TRAIN] Iter: %lld Loss: %.4f PSNR: %.5f align: %.4f %.2f it/s %.2fM samples/s (%.0f/ray%s)%s\n",
                   iter, st.loss, st.psnr, st.align, 1.0 / ema_dt, ema_sps * 1e-6,
                   (double)st.samples / (st.rays ? st.rays : 1), probed, st.used_kernel ? ktag : "");
            fflush(stdout);
        }
        if (train_signals_pending()) {
            /* the step is complete: save it, skip evaluation and renders */
            end_bar(&bar_shown);
            rc = save_interrupted(&e, &opt, iter, epoch, ibatch, ckpt_seconds(o, resumed_s, train_time), cpu_clock,
                                  last_ckpt, sizeof last_ckpt, err);
            interrupted = rc == 0;
            break;
        }
        int out_of_time = o->time_budget_min > 0 && train_time > 60.0 * o->time_budget_min;
        if (train_time >= next_eval && !out_of_time && iter != c->N_iters) {
            end_bar(&bar_shown);
            double ps, ss;
            printf("Test views after %.1f minutes of training (iteration %lld)\n", train_time / 60.0, iter);
            if ((rc = experiment_eval_test(&e, iter, NULL, NULL, &ps, &ss, err)) != 0) {
                RENDER_FAILED(rc, iter);
                break;
            }
            quality_row(quality, train_time, iter, ps, ss);
            fflush(quality);
            next_eval = eval_s * (floor(train_time / eval_s) + 1);
            if (next_eval <= train_time) next_eval += eval_s;
        }
        int last = iter == c->N_iters || out_of_time;
        if ((c->i_weights > 0 && iter % c->i_weights == 0) || last) {
            if (save_ckpt(&e, &opt, iter, epoch, ibatch, ckpt_seconds(o, resumed_s, train_time), cpu_clock,
                          last_ckpt, sizeof last_ckpt, err) != 0) {
                save_failed(err, last_ckpt);
                rc = 1;
                break;
            }
        }
        if ((c->i_testset > 0 && iter % c->i_testset == 0) || last) {
            end_bar(&bar_shown);
            char dir[2600];
            snprintf(dir, sizeof dir, "%s/testset_%06lld", e.dir, iter);
            printf("Test views at iteration %lld -> %s\n", iter, dir);
            double ps, ss;
            if ((rc = experiment_eval_test(&e, iter, dir, NULL, &ps, &ss, err)) != 0) {
                RENDER_FAILED(rc, iter);
                break;
            }
            if (quality && last) quality_row(quality, train_time, iter, ps, ss);
            fflush(stdout);
        }
        if (c->i_video > 0 && iter % c->i_video == 0) {
            end_bar(&bar_shown);
            char dir[2600];
            snprintf(dir, sizeof dir, "%s/spiral_%06lld", e.dir, iter);
            printf("Spiral path (%d frames) -> %s\n", s->n_render, dir);
            if ((rc = experiment_render_views(&e, s->render_poses, s->n_render, dir, 1, NULL, 1, err)) != 0) {
                RENDER_FAILED(rc, iter);
                break;
            }
        }
        if (out_of_time) {
            printf("Time budget of %g minutes reached at iteration %lld.\n", o->time_budget_min, iter);
            break;
        }
    }
    end_bar(&bar_shown);
    /* Already at N_iters or past the time budget: a run interrupted on its last
     * step saved it and left without the final test views; render them now. */
    if (rc == 0 && !interrupted && start > 0 && (start >= c->N_iters || budget_spent) && s->n_test > 0) {
        char dir[2600], last_png[2700];
        snprintf(dir, sizeof dir, "%s/testset_%06lld", e.dir, start);
        snprintf(last_png, sizeof last_png, "%s/%03d.png", dir, s->n_test - 1);
        if (access(last_png, F_OK) != 0) {
            printf("Test views at iteration %lld (not rendered by the run that reached it) -> %s\n", start, dir);
            double ps = 0, ss = 0;
            if ((rc = experiment_eval_test(&e, start, dir, NULL, &ps, &ss, err)) != 0) RENDER_FAILED(rc, start);
#undef RENDER_FAILED
            /* the run's last row, which the interrupted run did not write (only with
             * the training time from the checkpoint, and not twice) */
            if (rc == 0 && !interrupted && quality && resumed_s > 0 && q_last_iter != start)
                quality_row(quality, train_time, start, ps, ss);
            fflush(stdout);
        }
    }
    if (rc == 0 && !interrupted) {
        if (resumed_s > 0)
            printf("Done: %.1f s of training since the start of the run, %.1f s of it in this one (%.1f s in all).\n",
                   train_time, train_time - resumed_s, dn_wall_s() - t_start);
        else
            printf("Done: %.1f s of training (%.1f s in all).\n", train_time, dn_wall_s() - t_start);
    }
done:
    if (signals_on) train_signals_restore();
    if (rc == 2 && lockfd >= 0 && !dir_existed) {
        char lp[2600];
        snprintf(lp, sizeof lp, "%s/train.lock", e.dir);
        unlink(lp);
        rmdir(e.dir); /* only if empty: nothing else was written */
        if (!base_existed) rmdir(c->basedir);
    }
    if (lockfd >= 0) close(lockfd);
    if (quality) fclose(quality);
    if (tlog) fclose(tlog);
    free(img);
    free(px);
    free(py);
    free(tg);
    free(pool.idx);
    free(pool.base);
    step_work_free(&w);
    shake_work_free(&shw);
    thread_adapt_end(&tadapt);
    adam_free(&opt);
    experiment_close(&e);
    return rc;
}
