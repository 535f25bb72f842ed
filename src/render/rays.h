/* Camera rays and the NDC map for forward-facing scenes. */
#ifndef DN_RAYS_H
#define DN_RAYS_H
#include "../core/real.h"

/* Ray through pixel (x, y) (pixel units, centre = index + 0.5) for camera-to-world
 * c2w (3x4 row-major), intrinsics K (row-major 3x3): d = R [(x-cx)/fx, -(y-cy)/fy, -1],
 * o = c2w[:, 3]. */
void ray_for_pixel(const real *c2w, const double *K, real x, real y, real *o, real *d);

/* Published ndc_rays with near plane `near`, for image H x W and focal. */
void ndc_forward(double H, double W, double focal, double near, const real *o, const real *d,
                 real *o_ndc, real *d_ndc);
/* ADDS into do_, dd the gradients given d o_ndc, d d_ndc. */
void ndc_backward(double H, double W, double focal, double near, const real *o, const real *d,
                  const real *do_ndc, const real *dd_ndc, real *do_, real *dd);

/* v = d / |d| and its backward (ADDS into dd). */
void normalize3_forward(const real *d, real *v);
void normalize3_backward(const real *d, const real *dv, real *dd);

#endif
