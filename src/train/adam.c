/* torch.optim.Adam (single-tensor form of torch 1.x) element by element.
 * Bias corrections and the step size are Python floats (double) in torch and
 * are rounded to the tensor type when used as scalars, as here. */
#include "adam.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

int adam_init(Adam *a, size_t n) {
    memset(a, 0, sizeof *a);
    a->beta1 = 0.9;
    a->beta2 = 0.999;
    a->eps = 1e-8;
    a->n = n;
    a->m = calloc(n ? n : 1, sizeof(real));
    a->v = calloc(n ? n : 1, sizeof(real));
    if (!a->m || !a->v) {
        adam_free(a);
        return -1;
    }
    return 0;
}

void adam_step(Adam *a, real *params, const real *grads, double lr) {
    adam_tick(a);
    adam_step_range(a, params, grads, 0, a->n, lr, a->eps, 0, a->t);
}

void adam_tick(Adam *a) { a->t++; }

/* One contiguous run of elements. Compiled with -fno-math-errno (CMakeLists:
 * v >= 0, so sqrt never sets errno) and with restrict GCC vectorises it;
 * before, each element went through scalar divides, square roots and sqrt's
 * error check, and the optimizer, which should be bound by memory, was 9% of
 * a hash step. The vector square root and divide are correctly rounded: the
 * same bits. */
static void adam_run(real *restrict params, const real *restrict grads, real *restrict m, real *restrict v, size_t n,
                     real b1, real omb1, real b2, real omb2, real neg_step, real bc2_sqrt, real e, real wd) {
    for (size_t i = 0; i < n; i++) {
        const real g = grads[i] + wd * params[i]; /* L2 weight decay, as torch's Adam weight_decay */
        const real mi = m[i] * b1 + g * omb1;
        const real vi = v[i] * b2 + (g * g) * omb2;
        m[i] = mi;
        v[i] = vi;
        const real denom = (real)sqrt(vi) / bc2_sqrt + e;
        params[i] += neg_step * (mi / denom);
    }
}

void adam_step_range(Adam *a, real *params, const real *grads, size_t begin, size_t end, double lr, double eps,
                     double weight_decay, long long t) {
    const double bc1 = 1.0 - pow(a->beta1, (double)t);
    const double bc2 = 1.0 - pow(a->beta2, (double)t);
    const real b1 = (real)a->beta1, omb1 = (real)(1.0 - a->beta1);
    const real b2 = (real)a->beta2, omb2 = (real)(1.0 - a->beta2);
    const real neg_step = (real)(-(lr / bc1));
    const real bc2_sqrt = (real)sqrt(bc2);
    const real e = (real)eps, wd = (real)weight_decay;
    const size_t CH = 16384, n = end > begin ? end - begin : 0, nch = (n + CH - 1) / CH;
    /* elementwise; dynamic chunks so a preempted thread does not hold the step (busy machines) */
#pragma omp parallel for schedule(dynamic, 1) if (n > 65536)
    for (size_t c = 0; c < nch; c++) {
        const size_t i0 = begin + c * CH, cnt = n - c * CH < CH ? n - c * CH : CH;
        adam_run(params + i0, grads + i0, a->m + i0, a->v + i0, cnt, b1, omb1, b2, omb2, neg_step, bc2_sqrt, e, wd);
    }
}

void adam_free(Adam *a) {
    free(a->m);
    free(a->v);
    a->m = a->v = NULL;
    a->n = 0;
}

double lr_schedule(double lrate, int lrate_decay, long long step) {
    return lrate * pow(0.1, (double)step / ((double)lrate_decay * 1000.0));
}
