/* The occupancy grid beside each checkpoint: dir/ckpt_<step>.occ. The grid is
 * not a parameter (checkpoint.h does not store it), but the steps after a
 * resume march through it, so an exact resume needs the grid the run had, not
 * one rebuilt from the densities.
 *
 * Format, version 1, little-endian:
 *   8  char[8]  magic "DBNRFOCC"
 *   4  u32      version (1)
 *   8  i64      step (the checkpoint's)
 *   8  u64      n: floats that follow (occgrid_state_size: res, updates, EMA res^3)
 *   4n f32      occgrid_save's state
 *   8  u64      FNV-1a of every byte before it
 * Written as path.tmp, fsync, rename, fsync of the directory (as checkpoints). */
#ifndef DN_OCC_FILE_H
#define DN_OCC_FILE_H
#include <stddef.h>
#include "../core/err.h"
#include "../render/occgrid.h"

void occ_file_path(const char *dir, long long step, char *out, size_t n);
int occ_file_save(const char *path, const OccGrid *g, long long step, DnErr *err);
/* Loads into g (same resolution) only if the whole file checks out (checksum,
 * step, size); g is untouched on failure. Returns 0, -1 (damaged, or another
 * step), or OCC_OTHER_RES: an intact file of another occ_res (a changed
 * setting, not damage: the caller stops instead of setting the pair aside). */
#define OCC_OTHER_RES (-2)
int occ_file_load(const char *path, OccGrid *g, long long step, DnErr *err);
/* Removes ckpt_<N>.occ files that have no ckpt_<N>.bin beside them (pruned
 * checkpoints, a save that failed between the two files) and stale .occ.tmp. */
void occ_file_prune(const char *dir);

#endif
