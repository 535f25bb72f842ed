/* Picking the checkpoint to resume from: the newest one that is intact. A
 * truncated or corrupted newest checkpoint (bad magic or checksum) is
 * reported in one line, renamed to *.corrupt (kept for inspection, and out of
 * the way of checkpoint_latest / checkpoint_prune) and the previous one is
 * tried. An intact checkpoint that does not fit the model (other settings) is
 * an error: nothing is renamed. */
#ifndef DN_RESUME_H
#define DN_RESUME_H
#include <stddef.h>
#include "../core/err.h"
#include "../render/occgrid.h"
#include "adam.h"
#include "checkpoint.h"

/* 1 if path starts with the checkpoint magic and its FNV-1a checksum (the last
 * 8 bytes, over all bytes before them) matches; 0 otherwise. */
int ckpt_file_intact(const char *path);

/* Steps of the ckpt_<N>.bin files of dir, newest first (malloc'ed; *count 0
 * and NULL when there are none or dir cannot be read). */
long long *ckpt_list_steps(const char *dir, int *count);

/* Loads the newest intact checkpoint of dir into ps / adam / st, its path into
 * path. occ (model_saved_grid: the marcher's grid; NULL otherwise): also loads
 * dir/ckpt_<N>.occ; a corrupt .occ makes the pair corrupt; an intact one of
 * another occ_res stops with -1 (a changed setting: nothing renamed); a missing
 * one sets *occ_missing (the caller rebuilds the grid). Returns 1 if one was
 * loaded, 0 if there is none (err untouched), -1 with err set (an intact
 * checkpoint that does not load: other settings, or values no run writes). */
int resume_newest_intact(const char *dir, ParamSet *ps, Adam *adam, CkptState *st, OccGrid *occ, int *occ_missing,
                         char *path, size_t n, DnErr *err);

/* The same choice without touching the files (render): no Adam state is read;
 * a corrupt checkpoint is passed over, and the first one is reported in one
 * line on stderr when an older one loads, or in err (-1) when none does. */
int load_newest_intact(const char *dir, ParamSet *ps, CkptState *st, OccGrid *occ, int *occ_missing, char *path,
                       size_t n, DnErr *err);

/* One named checkpoint (ft_path): intact, fits the model, and its grid beside
 * it (PATH with .occ for .bin; *occ_missing set when there is none). 0 or -1
 * with err set. */
int load_checkpoint_file(const char *path, ParamSet *ps, Adam *adam, CkptState *st, OccGrid *occ, int *occ_missing,
                         DnErr *err);

#endif
