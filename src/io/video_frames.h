/* Frames out of a video file with the `ffmpeg` and `ffprobe` programs
 * (spawned with argv arrays): what the video holds, and a set of frames
 * spread evenly over it, as PNGs named in time order. */
#ifndef DN_VIDEO_FRAMES_H
#define DN_VIDEO_FRAMES_H
#include <signal.h>
#include <stddef.h>
#include "../core/err.h"

/* Return codes besides 0 and -1 (an I/O or system failure): */
#define VF_BAD_INPUT (-2) /* the file is not a video ffmpeg can read, has no frames, ... */
#define VF_STOPPED (-3)   /* *stop became non-zero (the program was stopped) */

/* 0 when ffmpeg and ffprobe are both on PATH; else -1 and the missing name. */
int video_tools_find(const char **missing);

typedef struct {
    int width, height; /* of the first video stream */
    long frames;       /* its packets, one per frame (counted, not the header's guess) */
    double duration;   /* seconds; 0 when the container does not say */
} VideoProbe;

/* Reads what path holds (ffprobe). 0; VF_BAD_INPUT with "PATH: why" in err
 * (not a video, no video stream, no frames); -1. stop: as below. */
int video_probe(const char *path, VideoProbe *vp, const volatile sig_atomic_t *stop, DnErr *err);

/* Writes dir/frame_0001.png, ... (8-bit RGB, numbered in time order, at least
 * 4 digits) from path: with n_frames > 0, that many frames spread evenly over
 * the video's frames (the one nearest the middle of each of n_frames equal
 * stretches; every frame when the video has fewer); else the first frame of
 * each 1/fps seconds (never a frame twice). *n_out: the frames written.
 * dir must exist and be empty. While it runs, a signal whose handler sets
 * *stop (installed without SA_RESTART; stop may be NULL) stops ffmpeg and
 * returns VF_STOPPED. Returns 0; VF_BAD_INPUT (err: "PATH: why", e.g. fewer
 * than 2 frames came out); -1. A failure may leave frames in dir. */
int video_extract_frames(const char *path, const VideoProbe *vp, int n_frames, double fps, const char *dir,
                         int *n_out, const volatile sig_atomic_t *stop, DnErr *err);

#endif
