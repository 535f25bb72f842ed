/* poses_bounds.npy as `deblur-nerf colmap` writes and compares it (the
 * training loader, with its own checks, is src/data/llff.c; the comparison
 * is poses_compare.h). */
#ifndef DN_POSES_BOUNDS_FILE_H
#define DN_POSES_BOUNDS_FILE_H
#include "../core/err.h"
#include "colmap_to_llff.h"

/* dir/poses_bounds.npy: float64 (n, 17), as LLFF's np.save. */
int poses_bounds_save(const char *dir, const LlffPoses *lp, DnErr *err);

/* Any float (N >= 1, 17) array, finite, into *rows (malloc'd, N x 17). */
int poses_bounds_read(const char *path, double **rows, int *n, DnErr *err);

#endif
