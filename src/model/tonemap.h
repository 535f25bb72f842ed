/* Tone mapping from linear colour to the image's colour (published ToneMapping):
 * none: y = x; gamma: y = x^(1/2.2); learn: y = sigmoid(x + 0.1 * mlp(x)) with the
 * scalar MLP 1-16-16-16-1 (ReLU), params "tonemapping.linear.{0,2,4,6}.*". */
#ifndef DN_TONEMAP_H
#define DN_TONEMAP_H
#include <stddef.h>
#include "../core/params.h"
#include "linear.h"

typedef enum { TONEMAP_NONE = 0, TONEMAP_GAMMA = 1, TONEMAP_LEARN = 2 } TonemapType;

typedef struct {
    TonemapType type;
    Linear l[4];
} Tonemap;

void tonemap_register(Tonemap *t, ParamSet *ps, TonemapType type);
void tonemap_init(const Tonemap *t, real *P, unsigned long long seed, unsigned long long stream);
size_t tonemap_act_floats(const Tonemap *t, int n);
/* learn: the floats of its parameters (0 for none / gamma); save copies their
 * gradients out of G, restore puts them back (a backward pass whose parameter
 * gradients are not wanted, as the shake patches' edge pass). */
size_t tonemap_param_floats(const Tonemap *t);
void tonemap_param_grads_save(const Tonemap *t, const real *G, real *out);
void tonemap_param_grads_restore(const Tonemap *t, real *G, const real *in);
/* y = T(x) for n scalars; act keeps what backward needs (may be NULL for none/gamma). */
void tonemap_forward(const Tonemap *t, const real *P, const real *x, int n, real *act, real *y);
/* dx = dy * T'(x) (overwrites; dx may alias dy, not x); accumulates parameter gradients into G (learn). */
void tonemap_backward(const Tonemap *t, const real *P, real *G, const real *x, int n,
                      const real *act, const real *dy, real *dx);

#endif
