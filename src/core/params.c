#include "params.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void params_init(ParamSet *ps) { memset(ps, 0, sizeof *ps); }

size_t params_add(ParamSet *ps, const char *name, int ndim, const int *shape) {
    if (ps->ntensors >= PARAM_MAX_TENSORS || ndim < 1 || ndim > 4) {
        fprintf(stderr, "params_add: too many tensors or bad ndim for %s\n", name);
        abort(); /* a programming error, not bad input */
    }
    ParamTensor *t = &ps->t[ps->ntensors++];
    snprintf(t->name, sizeof t->name, "%s", name);
    t->ndim = ndim;
    t->count = 1;
    for (int i = 0; i < ndim; i++) {
        t->shape[i] = shape[i];
        t->count *= (size_t)shape[i];
    }
    /* keep every tensor 16-float aligned for vector loads */
    t->offset = (ps->total + 15) & ~(size_t)15;
    ps->total = t->offset + t->count;
    return t->offset;
}

int params_alloc(ParamSet *ps) {
    size_t bytes = ((ps->total * sizeof(real)) + 63) & ~(size_t)63;
    if (bytes == 0) bytes = 64;
    ps->data = aligned_alloc(64, bytes);
    ps->grad = aligned_alloc(64, bytes);
    if (!ps->data || !ps->grad) return -1;
    memset(ps->data, 0, bytes);
    memset(ps->grad, 0, bytes);
    return 0;
}

void params_free(ParamSet *ps) {
    free(ps->data);
    free(ps->grad);
    ps->data = ps->grad = NULL;
}

void params_zero_grad(ParamSet *ps) { memset(ps->grad, 0, ps->total * sizeof(real)); }

const ParamTensor *params_find(const ParamSet *ps, const char *name) {
    for (int i = 0; i < ps->ntensors; i++)
        if (strcmp(ps->t[i].name, name) == 0) return &ps->t[i];
    return NULL;
}
