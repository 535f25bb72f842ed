/* Which clock a --time_budget run counts (--budget_clock cpu or wall), kept in
 * budget_clock.txt beside its checkpoints: the checkpoint keeps the seconds
 * trained, and a resume must go on counting the same kind of seconds. */
#ifndef DN_BUDGET_CLOCK_H
#define DN_BUDGET_CLOCK_H
#include "../core/err.h"

#define BUDGET_CLOCK_FILE "budget_clock.txt"

/* 1: cpu, 0: wall; -1 when dir has no readable budget_clock.txt (runs of
 * older builds, runs without a budget) */
int budget_clock_read(const char *dir);

/* Writes "cpu\n" or "wall\n" to dir/budget_clock.txt (temporary file +
 * rename); 0 on success, else err says why. */
int budget_clock_write(const char *dir, int cpu, DnErr *err);

#endif
