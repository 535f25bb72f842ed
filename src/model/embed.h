/* NeRF positional encoding, per row:
 * [x, sin(2^0 x), cos(2^0 x), ..., sin(2^(L-1) x), cos(2^(L-1) x)],
 * each term applied to the whole in_dim-vector: in_dim * (1 + 2L) outputs. */
#ifndef DN_EMBED_H
#define DN_EMBED_H
#include "../core/real.h"

int embed_dim(int in_dim, int L);
/* x: n rows of in_dim (row stride ldx); out: n rows of embed_dim (row stride ldo). */
void embed_forward(const real *x, int ldx, int n, int in_dim, int L, real *out, int ldo);
/* dx (n, in_dim; stride lddx) = d out/d x applied to dout (stride ldo); ADDS into dx. */
void embed_backward(const real *x, int ldx, int n, int in_dim, int L, const real *dout, int ldo,
                    real *dx, int lddx);

#endif
