/* Fully connected layer in PyTorch layout: W is (out, in) row-major, Y = X W^T + b. */
#ifndef DN_LINEAR_H
#define DN_LINEAR_H
#include <stddef.h>
#include "../core/params.h"
#include "../core/real.h"

typedef struct {
    int in, out;
    size_t w, b; /* offsets into the parameter buffer */
} Linear;

/* Registers "<prefix>.weight" (out, in) and "<prefix>.bias" (out). */
void linear_register(Linear *L, ParamSet *ps, const char *prefix, int in, int out);
/* PyTorch nn.Linear default: W, b ~ U(-1/sqrt(in), 1/sqrt(in)). */
void linear_init_default(const Linear *L, real *P, unsigned long long seed, unsigned long long stream);
/* Xavier-normal with the given gain, bias 0 (the DSK's init_linear_weights). */
void linear_init_xavier_normal(const Linear *L, real *P, double gain, unsigned long long seed,
                               unsigned long long stream);

/* Y (n, out) = X (n, in; row stride ldx) W^T + b. */
void linear_forward(const Linear *L, const real *P, const real *X, int ldx, int n, real *Y);
/* Accumulates dW, db into G; writes dX (n, in; row stride lddx) = dY W when dX
 * is non-NULL, adding to it if accumulate_dx is set. */
void linear_backward(const Linear *L, const real *P, real *G, const real *X, int ldx, int n,
                     const real *dY, real *dX, int lddx, int accumulate_dx);

/* In-place ReLU and its backward: dY *= (Y > 0), with Y the ReLU output. */
void relu_forward(real *Y, size_t n);
void relu_backward(const real *Y, real *dY, size_t n);

#endif
