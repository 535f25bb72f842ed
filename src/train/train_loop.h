/* `deblur-nerf train`: the published training loop with checkpoints, resume,
 * periodic test-view evaluation and spiral renders. */
#ifndef DN_TRAIN_LOOP_H
#define DN_TRAIN_LOOP_H
#include "../core/err.h"
#include "../io/config.h"

typedef struct {
    double time_budget_min; /* > 0: stop after this many minutes (then save, render, evaluate) */
    double eval_minutes;    /* > 0: evaluate the test views every this many minutes of training, into quality.csv */
    int quiet;
    /* 1: count training time as this process's CPU time instead of wall time, so a
     * benchmark on a machine shared with other work measures the same thing
     * (meant for --threads 1, where CPU time = compute time) */
    int cpu_clock;
    /* 1: --budget_clock was given; else a resumed --time_budget run counts on
     * the clock its budget_clock.txt names (budget_clock.h) */
    int clock_given;
} TrainOptions;

/* Returns 0 on success (also after SIGINT / SIGTERM: the step in progress is
 * finished and checkpointed, see signals.h), 2 for bad input or a run that
 * would not fit in memory (err says why), 3 when HEALTH_MAX_BAD_STEPS steps in
 * a row had a non-finite loss or gradient (the last checkpoint is left as the
 * newest; err names the iteration and the tensor), 1 for other failures (e.g.
 * a checkpoint that cannot be written: err names the last good one). */
int train_run(const Config *c, const TrainOptions *o, DnErr *err);

#endif
