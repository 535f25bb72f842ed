/* Training checkpoints: parameters, Adam state and the data-order state, in
 * one self-checking binary file written atomically.
 *
 * Format, version 3 (version 2, without the training seconds, and version 1,
 * without the per-tensor counts either, still load). All integers
 * little-endian; offsets are from the start of the file.
 *
 *   bytes  type         field
 *   8      char[8]      magic "DBNRFCKP"
 *   4      u32          format version (3)
 *   4      u32          element size of the arrays: 4 (float32) or 8 (float64),
 *                       the `real` of the build that wrote it (the program: 4)
 *   8      i64          step: training iterations completed
 *   8      u64          seed of the run
 *   8      u64          epoch: reshuffles of the pixel pool so far
 *   8      u64          batch position: index of the next pixel in the pool
 *   8      u64          total: elements of the parameter buffer (ParamSet.total,
 *                       alignment gaps between tensors included)
 *   4      u32          ntensors
 *   then ntensors records, in ParamSet order:
 *     2    u16          name length L (< PARAM_NAME_LEN)
 *     L    char[L]      name (no terminator), e.g. "mlp_fine.pts_linears.0.weight"
 *     4    u32          ndim (1..4)
 *     16   u32[4]       shape (unused entries 0)
 *     8    u64          offset of the tensor in the buffer (elements)
 *     8    u64          count (elements)
 *   total * esize       parameters (the whole buffer, gaps as stored)
 *   total * esize       Adam first moments m
 *   total * esize       Adam second moments v
 *   8      i64          Adam step count t (optimizer steps taken)
 *   ntensors * 8  i64    Adam step count of each tensor, in table order (torch
 *                       keeps one per parameter; versions 2 and 3)
 *   8      f64          training seconds: time spent in steps so far, on the
 *                       run's budget clock (--budget_clock), so that a resumed
 *                       --time_budget run goes on where it stopped; 0 for a run
 *                       without a budget, whose checkpoint bytes stay a function
 *                       of the seed and the steps (version 3)
 *   8      u64          checksum: 64-bit FNV-1a of every byte before it
 *
 * A file with another element size loads with conversion (float32 <-> float64).
 * Saving writes path.tmp, fflush + fsync, renames it over path and fsyncs the
 * directory: a crash leaves either the old file or the new one at path. */
#ifndef DN_CHECKPOINT_H
#define DN_CHECKPOINT_H
#include <stddef.h>
#include <stdint.h>
#include "../core/err.h"
#include "../core/params.h"
#include "adam.h"

#define CKPT_MAGIC "DBNRFCKP"
#define CKPT_VERSION 3u

typedef struct {
    int64_t step;        /* iterations completed */
    uint64_t seed;
    uint64_t epoch;      /* pixel-pool reshuffles so far */
    uint64_t batch_pos;  /* next pixel in the pool */
    double train_s;      /* seconds spent in steps so far (0 in files before version 3) */
} CkptState;

/* Writes ps->data and the Adam state (adam->n must equal ps->total). */
int checkpoint_save(const char *path, const ParamSet *ps, const Adam *adam, const CkptState *st, DnErr *err);
/* fsync of path's directory, after a rename into it (best effort; also used
 * for the occupancy files beside checkpoints). */
void ckpt_fsync_parent(const char *path);
/* Loads into a ParamSet already registered (and allocated) with the same
 * layout; names, shapes and offsets must match (the error names the first
 * tensor that differs). adam may be NULL (parameters only: render, eval);
 * otherwise it must be adam_init'ed with n == ps->total and gets m, v, t. */
int checkpoint_load(const char *path, ParamSet *ps, Adam *adam, CkptState *st, DnErr *err);

/* Checkpoint file name for a step: dir/ckpt_<step, at least 6 digits>.bin. */
void checkpoint_path(const char *dir, long long step, char *out, size_t n);
/* The checkpoint of the highest step in dir (by the number in its name, not
 * its modification time) into out. Returns 0 if one was found, -1 if none
 * (or dir is unreadable). */
int checkpoint_latest(const char *dir, char *out, size_t n);
/* Deletes all but the `keep` highest-step checkpoints in dir (and leftover
 * ckpt_*.bin.tmp files of interrupted saves). Returns the number deleted. */
int checkpoint_prune(const char *dir, int keep);

#endif
