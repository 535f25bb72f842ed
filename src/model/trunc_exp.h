/* instant-ngp's trunc_exp: exp forward; its gradient takes the argument
 * clamped at +-15, so a large density cannot blow up the backward. */
#ifndef DN_TRUNC_EXP_H
#define DN_TRUNC_EXP_H
#include <math.h>

#define TRUNC_EXP_CLAMP 15.0

/* d exp(x) / dx as trunc_exp has it: exp(clamp(x, -15, 15)) */
static inline double trunc_exp_grad(double x) {
    return exp(x > TRUNC_EXP_CLAMP ? TRUNC_EXP_CLAMP : x < -TRUNC_EXP_CLAMP ? -TRUNC_EXP_CLAMP : x);
}

#endif
