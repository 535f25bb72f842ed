/* exp over arrays, vectorised where glibc's libmvec has the AVX-512 form (the
 * float program on an AVX-512 build), every element of a call through it (the
 * tails masked), so an element's result does not depend on its neighbours.
 * libmvec's exp is within 4 ulp of exp in double: rounded to float it equals
 * the scalar loop's but for the rare argument within that of a float rounding
 * boundary (none over 16.7 M random arguments in [-30, 15]; test32_vexp).
 * Elsewhere the scalar loops. dn_exp_real and dn_sigmoid_real share arrays of
 * more than 4096 out over the threads in blocks of 4096. */
#ifndef DN_VEXP_H
#define DN_VEXP_H
#include "real.h"

/* out[i] = (real)exp((double)in[i * ldi]) for i < n (out may alias in when ldi = 1) */
void dn_exp_real(const real *in, long n, long ldi, real *out);
/* out[i] = exp(scale * (double)in[i]) in double, for i < n */
void dn_exp_scaled(const real *in, int n, double scale, double *out);
/* out[i] = (real)(1 / (1 + exp(-(double)in[i]))) */
void dn_sigmoid_real(const real *in, long n, real *out);

#endif
