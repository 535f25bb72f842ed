/* `deblur-nerf colmap IMAGES_DIR SCENE_DIR`: runs the colmap program on the
 * photos (CPU SIFT, one shared camera, the matcher, the mapper) and turns its
 * largest model into an LLFF scene, as LLFF's imgs2poses.py. */
#ifndef DN_COLMAP_PIPELINE_H
#define DN_COLMAP_PIPELINE_H
#include <stddef.h>
#include "../core/err.h"

typedef struct {
    const char *images_dir, *scene_dir;
    int factor;                                /* > 1: images_<factor>/ too */
    const char *camera;                        /* SIMPLE_RADIAL or PINHOLE */
    const char *matcher;                       /* exhaustive or sequential */
    int max_image_size, max_features, threads; /* 0: COLMAP's defaults (threads: all cores) */
    const char *source, *noun;                 /* a video's frames: the video, "frames" (NULL: photos) */
} ColmapPipelineOptions;

/* What the pipeline needs before it starts: colmap on PATH (its path into
 * colmap) and no scene_dir yet. 0, or -1 with the message (bad input). */
int colmap_pipeline_check(const char *scene_dir, char *colmap, size_t cap, DnErr *err);

/* Progress on stdout; colmap's own output goes to SCENE_DIR/colmap.log. The
 * scene is built beside SCENE_DIR and renamed into place, so a failure leaves
 * nothing; SIGINT/SIGTERM stop colmap. Exit status: 0; 2 bad input (colmap
 * not on PATH, no photos, the scene exists); 1 failure; 130 interrupted.
 * err: the message for a non-zero status (empty when interrupted with nothing
 * else to say). kept_log: where colmap's output was saved when the run failed
 * after colmap started, else "". */
int colmap_pipeline_run(const ColmapPipelineOptions *o, char *kept_log, size_t cap, DnErr *err);

#endif
