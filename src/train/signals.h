/* SIGINT / SIGTERM during training and rendering: the handler only records the
 * signal; the training loop polls it after each step, saves a checkpoint and
 * returns cleanly; renders (experiment_render_views) poll it between chunks of
 * rays and stop (train: the step's checkpoint is kept, as for a step; render:
 * exit status 128 + the signal, as a shell reports a process killed by it). */
#ifndef DN_SIGNALS_H
#define DN_SIGNALS_H

/* Installs the handlers (SA_RESTART, so interrupted writes resume). A signal
 * while one is already pending is counted and otherwise ignored, so a second
 * Ctrl-C during the checkpoint save cannot cut it short; a third one exits at
 * once with status 130 (a save in progress leaves only a .tmp file behind:
 * checkpoints are renamed into place when complete). */
void train_signals_install(void);
/* Puts back the handlers that were there before train_signals_install. */
void train_signals_restore(void);
/* The first signal received since install (SIGINT or SIGTERM), 0 if none. */
int train_signals_pending(void);
/* "SIGINT" for SIGINT, else "SIGTERM" (the two signals handled), for messages. */
const char *train_signals_name(int sig);
/* For tests: as if signal sig had arrived. */
void train_signals_raise(int sig);

#endif
