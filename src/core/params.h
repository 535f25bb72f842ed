/* All trainable parameters of a model live in one contiguous buffer, and
 * their gradients in another of the same layout, so that the optimiser,
 * checkpoints and gradient checks are single loops. Modules register their
 * tensors by name (PyTorch names, e.g. "mlp_fine.pts_linears.0.weight") and
 * keep the returned offsets; kernels take the base pointer. */
#ifndef DN_PARAMS_H
#define DN_PARAMS_H
#include <stddef.h>
#include "real.h"

#define PARAM_MAX_TENSORS 256
#define PARAM_NAME_LEN 96

typedef struct {
    char name[PARAM_NAME_LEN];
    size_t offset, count;
    int ndim;
    int shape[4];
} ParamTensor;

typedef struct {
    ParamTensor t[PARAM_MAX_TENSORS];
    int ntensors;
    size_t total;   /* floats registered so far */
    real *data;     /* params, total floats (after params_alloc) */
    real *grad;     /* gradients, same layout */
} ParamSet;

void params_init(ParamSet *ps);
/* Registers a tensor and returns its offset; shape has ndim (1..4) entries. */
size_t params_add(ParamSet *ps, const char *name, int ndim, const int *shape);
/* Allocates data and grad (zeroed), 64-byte aligned. Returns 0 or -1. */
int params_alloc(ParamSet *ps);
void params_free(ParamSet *ps);
void params_zero_grad(ParamSet *ps);
/* Looks a tensor up by name; NULL if absent. */
const ParamTensor *params_find(const ParamSet *ps, const char *name);

#endif
