/* Turbo colour map (Google's 256-entry Turbo table, linearly interpolated) for
 * depth maps: near is warm (red), far is cold (blue). */
#ifndef DN_COLORMAP_H
#define DN_COLORMAP_H
#include <stddef.h>

/* t in [0, 1] (clamped; NaN -> 0) -> RGB in [0, 1]: 0 dark blue, 0.5 green, 1 dark red. */
void colormap_turbo(double t, float rgb[3]);

/* The plo and phi quantiles (in [0, 1], e.g. 0.01 and 0.99) of the finite
 * values of v (n values, or up to 65536 evenly spaced ones when n is larger).
 * Returns the number of finite values looked at; 0 leaves *lo = 0, *hi = 1. */
size_t colormap_range(const float *v, size_t n, double plo, double phi, double *lo, double *hi);

/* depth (n values) -> rgb (n x 3): lo (near) maps to turbo(1), hi (far) to
 * turbo(0), clamped outside; non-finite values are black. hi <= lo: all turbo(0.5). */
void colormap_depth(const float *depth, size_t n, double lo, double hi, float *rgb);

/* colormap_range with the 1% and 99% quantiles, then colormap_depth. */
void colormap_depth_auto(const float *depth, size_t n, float *rgb);

#endif
