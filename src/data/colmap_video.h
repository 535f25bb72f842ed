/* `deblur-nerf colmap VIDEO SCENE_DIR`: frames spread over a video (ffmpeg),
 * then the photo pipeline (colmap_pipeline.h) on them. */
#ifndef DN_COLMAP_VIDEO_H
#define DN_COLMAP_VIDEO_H
#include <stddef.h>
#include "../core/err.h"
#include "colmap_pipeline.h"

typedef struct {
    const char *video;
    int n_frames;                 /* > 0: that many frames spread evenly over the video */
    double fps;                   /* with n_frames 0: one frame per 1/fps seconds */
    ColmapPipelineOptions colmap; /* scene_dir and COLMAP's settings; images_dir is set here */
} ColmapVideoOptions;

/* Extracts the frames into a temporary folder beside the scene (removed at
 * the end, whatever happens), then runs colmap_pipeline_run on them: the
 * scene's images/ holds the registered frames. Same exit statuses and err /
 * kept_log as colmap_pipeline_run; 2 also for ffmpeg missing and for a video
 * that is missing, empty, unreadable or has fewer than 2 frames. */
int colmap_video_run(const ColmapVideoOptions *o, char *kept_log, size_t cap, DnErr *err);

#endif
