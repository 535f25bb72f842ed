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
/* y = T(x) for n scalars; act keeps what backward needs (may be NULL for none/gamma). */
void tonemap_forward(const Tonemap *t, const real *P, const real *x, int n, real *act, real *y);
/* dx = dy * T'(x) (overwrites; dx may alias dy, not x); accumulates parameter gradients into G (learn). */
void tonemap_backward(const Tonemap *t, const real *P, real *G, const real *x, int n,
                      const real *act, const real *dy, real *dx);

#endif
