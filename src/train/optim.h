/* The optimiser step of a training iteration (Adam per parameter group with the
 * published exponential decay) and the hash backbone's occupancy-grid upkeep. */
#ifndef DN_OPTIM_H
#define DN_OPTIM_H
#include "adam.h"
#include "model.h"

/* Update after the gradients of 0-based step `it`: the published loop sets the
 * rate after each update, so step it uses decay(it - 1) (and lrate at it = 0).
 * blur_used: the step rendered through the blur model (StepStats.used_kernel);
 * if not, the blur model's tensors are neither moved nor counted, as torch's
 * Adam skips parameters without a gradient. */
void model_optimizer_step(Model *m, const Config *c, Adam *opt, long long it, int blur_used);
/* The same with the share of a time budget spent (0: none): every rate is
 * further multiplied by lrate_final^progress (lr_run_factor), progress the
 * larger of it / N_iters and budget_share, so a run of any length ends at
 * lrate_final x its rates. model_optimizer_step has no budget. */
void model_optimizer_step_at(Model *m, const Config *c, Adam *opt, long long it, int blur_used, double budget_share);
/* The progress of a run at step it: the larger of it / N_iters and the share
 * of a time budget spent (0: none). */
double train_progress(const Config *c, long long it, double budget_share);
/* lrate_final^progress, progress clamped to [0, 1]; exactly 1 for lrate_final 1. */
double lr_run_factor(double lrate_final, double progress);
/* Hash backbone: before occ_warmup steps every cell is occupied; afterwards the
 * grid is refreshed every occ_update_every steps from the current densities.
 * Returns 1 if it updated. No-op for the mlp backbone. */
int model_update_occupancy(Model *m, long long it, uint64_t seed);
/* Rebuilds the grid from the current densities (after loading a checkpoint,
 * which does not store it). No-op for the mlp backbone. */
void model_rebuild_occupancy(Model *m, uint64_t seed, long long it);

#endif
