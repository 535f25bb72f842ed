/* Adam over a whole ParamSet buffer, as torch.optim.Adam (no weight decay,
 * no amsgrad), and the published learning-rate schedule. */
#ifndef DN_ADAM_H
#define DN_ADAM_H
#include <stddef.h>
#include "../core/params.h"

typedef struct {
    real *m, *v;        /* first and second moments, n each (zeroed by adam_init) */
    size_t n;
    long long t;        /* optimizer steps taken (updates of any parameter) */
    /* torch.optim.Adam keeps a step count per parameter tensor and skips a
     * tensor whose .grad is None: the published DSK, unused before
     * kernel_start_iter, starts its bias correction at 1 there. One count per
     * ParamSet tensor, in registration order. */
    long long tensor_t[PARAM_MAX_TENSORS];
    double beta1, beta2, eps;
} Adam;

/* Moments for n parameters, betas (0.9, 0.999), eps 1e-8 (the published
 * Adam(lr, betas=(0.9, 0.999))). Returns 0 or -1 (out of memory). */
int adam_init(Adam *a, size_t n);
/* One update of params[0..n) from grads with learning rate lr:
 *   t += 1; m = b1 m + (1 - b1) g; v = b2 v + (1 - b2) g^2;
 *   p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps). */
void adam_step(Adam *a, real *params, const real *grads, double lr);
void adam_free(Adam *a);
/* Parameter groups (the hash backbone's tables and MLPs have their own rates):
 * adam_tick once per step, then adam_step_range for each range [begin, end)
 * with its learning rate, epsilon, L2 weight decay and the step count t (>= 1)
 * of the bias corrections (the tensor's own count, see tensor_t). */
void adam_tick(Adam *a);
void adam_step_range(Adam *a, real *params, const real *grads, size_t begin, size_t end, double lr, double eps,
                     double weight_decay, long long t);

/* run_nerf.py: lrate * 0.1^(step / (lrate_decay * 1000)), a float (true)
 * division, so the rate decays smoothly. The published loop sets it after the
 * optimizer update of global_step `step`, so the update of global step g uses
 * lr_schedule(g - 1) (and lrate itself at g = 0). */
double lr_schedule(double lrate, int lrate_decay, long long step);

#endif
