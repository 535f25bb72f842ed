/* Real spherical-harmonics encoding of a unit direction (tiny-cuda-nn's
 * SphericalHarmonics, degree D gives D^2 coefficients; degree 4: 16). */
#ifndef DN_SH_H
#define DN_SH_H
#include "../core/real.h"

int sh_dim(int degree);
/* d: n unit vectors (stride 3); out: n rows of sh_dim (stride ldo). degree 1..8 (4 needed). */
void sh_forward(const real *d, int n, int degree, real *out, int ldo);
/* ADDS d loss / d d (n x 3) given dout (stride ldo). */
void sh_backward(const real *d, int n, int degree, const real *dout, int ldo, real *dd);

#endif
