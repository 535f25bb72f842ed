/* PNG/JPEG images as float RGB in [0, 1], row-major H x W x 3. */
#ifndef DN_IMAGE_H
#define DN_IMAGE_H
#include "../core/err.h"

/* Loads a PNG or JPEG image, dropping alpha (or compositing on white when
 * white_bkgd); values are byte / 255. Caller frees *rgb. */
int image_load(const char *path, int white_bkgd, float **rgb, int *W, int *H, DnErr *err);
/* Image size from the header, with the same checks as image_load (PNG/JPEG,
 * sane JPEG tables, at most DN_IMAGE_MAX_PIXELS). */
int image_info(const char *path, int *W, int *H, DnErr *err);
/* 8-bit RGBA (alpha 255 where the file has none), checked as image_load.
 * Free with image_free_rgba8. */
int image_load_rgba8(const char *path, unsigned char **px, int *W, int *H, DnErr *err);
void image_free_rgba8(unsigned char *px);
/* The most pixels image_save_png writes: stb's writer sizes its buffer in int
 * ((W x 3 + 1) x H), which this keeps far from overflowing. */
#define IMAGE_MAX_PIXELS (1L << 27)
/* Saves 8-bit PNG (clamp to [0,1], round(x * 255)), atomically (temp + rename);
 * fails for more than IMAGE_MAX_PIXELS pixels. */
int image_save_png(const char *path, const float *rgb, int W, int H, DnErr *err);
/* Saves a single-channel map as 8-bit grey PNG (values clamped to [0,1]). */
int image_save_png_gray(const char *path, const float *v, int W, int H, DnErr *err);

#endif
