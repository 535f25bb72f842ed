/* Numerical health of a training step: are the gradients finite, and if not,
 * which tensor went bad first. Plus the DN_INJECT_NAN test hook. */
#ifndef DN_HEALTH_H
#define DN_HEALTH_H
#include "../core/err.h"
#include "../core/params.h"

/* Consecutive non-finite steps after which training restores the last
 * checkpoint and stops (exit status 3). */
#define HEALTH_MAX_BAD_STEPS 5

/* Index of the first tensor (in ParamSet order) whose gradient holds a NaN or
 * an Inf, -1 if all are finite. Cheap path first: one sum over the whole
 * buffer (any NaN or Inf makes it non-finite); the per-tensor scan runs only
 * when the sum is not finite. */
int health_bad_grad_tensor(const ParamSet *ps);
/* The same over an arbitrary buffer of ps->total values (e.g. the parameters). */
int health_bad_tensor(const ParamSet *ps, const real *buf);

/* Test hook: DN_INJECT_NAN=<iteration>[:<count>[:<tensor>]] poisons one
 * gradient value of <tensor> (default: the first tensor) at iterations
 * iteration .. iteration + count - 1 (1-based, as printed; count 1 if absent). */
typedef struct {
    long long iter, count; /* count 0: off */
    char tensor[PARAM_NAME_LEN];
} NanInject;
/* Reads DN_INJECT_NAN (off when unset or empty). Returns 0, or -1 with a
 * one-line message when it is malformed or names no tensor of ps. */
int health_inject_from_env(NanInject *inj, const ParamSet *ps, DnErr *err);
/* Poisons ps->grad if iteration iter is in the injected range. Returns 1 if it did. */
int health_inject_apply(const NanInject *inj, ParamSet *ps, long long iter);

#endif
