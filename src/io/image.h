/* PNG/JPEG images as float RGB in [0, 1], row-major H x W x 3. */
#ifndef DN_IMAGE_H
#define DN_IMAGE_H
#include "../core/err.h"

/* Loads any stb-readable image, dropping alpha (or compositing on white when
 * white_bkgd); values are byte / 255. Caller frees *rgb. */
int image_load(const char *path, int white_bkgd, float **rgb, int *W, int *H, DnErr *err);
/* Saves 8-bit PNG (clamp to [0,1], round(x * 255)), atomically (temp + rename). */
int image_save_png(const char *path, const float *rgb, int W, int H, DnErr *err);
/* Saves a single-channel map as 8-bit grey PNG (values clamped to [0,1]). */
int image_save_png_gray(const char *path, const float *v, int W, int H, DnErr *err);

#endif
