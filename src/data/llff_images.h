/* The photos of an LLFF scene made from a COLMAP model: images/ and the
 * downscaled images_<factor>/ that src/data/llff.c loads. */
#ifndef DN_LLFF_IMAGES_H
#define DN_LLFF_IMAGES_H
#include "../core/err.h"
#include "colmap_to_llff.h"

/* Writes dst/images/ (each registered photo lp->names[i] of src_dir as it is,
 * or as PNG where llff.c would not list its name; '/' in a name becomes '_')
 * and, for factor > 1, dst/images_<factor>/ (factor x factor box averages,
 * remainder rows and columns dropped, as LLFF's minify_v0; PNG). Returns 0;
 * -2 when the photos are bad input (missing, not an image, not the camera's
 * size, or names that would not list in the poses' order); -1 otherwise. */
int llff_write_images(const char *src_dir, const LlffPoses *lp, int factor, const char *dst, DnErr *err);

/* 0 when a w x h image (called `what` in the message) leaves at least one
 * pixel each way after a factor x factor box (factor <= 1: always); else -1,
 * err naming it and --factor. */
int llff_factor_fits(const char *what, int w, int h, int factor, DnErr *err);

#endif
