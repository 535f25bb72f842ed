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
} TrainOptions;

/* Returns 0 on success, 2 for bad input (err says why), 1 for other failures. */
int train_run(const Config *c, const TrainOptions *o, DnErr *err);

#endif
