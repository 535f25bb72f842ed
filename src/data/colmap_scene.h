/* A COLMAP model -> an LLFF scene folder (`deblur-nerf colmap --convert`),
 * and the steps of it that the whole pipeline (colmap_pipeline.h) shares. */
#ifndef DN_COLMAP_SCENE_H
#define DN_COLMAP_SCENE_H
#include <stddef.h>
#include "../core/err.h"
#include "../io/colmap_model.h"

/* Reads the model in dir itself or, as in COLMAP's sparse/ (0/, 1/, ...), the
 * subfolder model with the most registered images (ties: the first name).
 * chosen: the folder read; *n_models: how many there were. */
int colmap_read_largest_model(const char *dir, ColmapModel *m, char *chosen, size_t cap, int *n_models, DnErr *err);

/* Prints each line of notes (LlffPoses.notes) as "note       <line>". */
void colmap_print_notes(const char *notes);

typedef struct {
    const char *sparse_dir; /* a model, or a folder of models */
    const char *scene_dir;  /* new; or an existing folder, without images_dir: poses_bounds.npy only */
    const char *images_dir; /* the photos, or NULL */
    int factor;             /* > 1 (needs images_dir): images_<factor>/ too */
} ColmapConvertOptions;

/* Writes the scene (progress on stdout). Exit status: 0; 2 bad input (no such
 * folder, the scene exists, a malformed model, bad photos); 1 I/O failure.
 * err holds the message when not 0. */
int colmap_convert(const ColmapConvertOptions *o, DnErr *err);

#endif
