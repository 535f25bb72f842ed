/* MP4 (H.264) videos written by piping raw RGB frames into the `ffmpeg`
 * program (libx264, yuv420p, crf 18), spawned with an argv array. ffmpeg
 * writes a temporary name that is renamed over the target once it exits
 * cleanly, so a failed or interrupted video never leaves a half-written file.
 * yuv420p needs even sizes: an odd width or height is padded by one pixel
 * (the last column / row repeated), so a 21x15 sequence gives a 22x16 video. */
#ifndef DN_VIDEO_H
#define DN_VIDEO_H
#include "../core/err.h"

/* Return code of video_open / video_write_frames when no `ffmpeg` is on PATH
 * (err untouched): callers keep their PNG frames and print one note. */
#define VIDEO_NO_FFMPEG 1

typedef struct VideoWriter VideoWriter;

/* 1 if an executable `ffmpeg` is on PATH (the one video_open would run). */
int video_ffmpeg_available(void);

/* Starts ffmpeg for W x H frames at fps into path (.mp4). Returns 0 (writer in
 * *vw), VIDEO_NO_FFMPEG, or -1 (err set). */
int video_open(VideoWriter **vw, const char *path, int W, int H, int fps, DnErr *err);
/* One frame, W x H x 3 bytes row-major. Returns 0 or -1 (then call video_abort). */
int video_write_frame(VideoWriter *vw, const unsigned char *rgb, DnErr *err);
/* One frame of floats in [0, 1] (clamped, rounded like image_save_png). */
int video_write_frame_f(VideoWriter *vw, const float *rgb, DnErr *err);
/* Ends the stream, waits for ffmpeg and renames the temporary file over the
 * target. Frees vw. Returns 0 or -1 (temporary file removed). */
int video_close(VideoWriter *vw, DnErr *err);
/* Stops ffmpeg and removes the temporary file. Frees vw; NULL is a no-op. */
void video_abort(VideoWriter *vw);

/* All at once: n frames of W x H x 3 floats in [0, 1], contiguous.
 * Returns 0, VIDEO_NO_FFMPEG, or -1. */
int video_write_frames_f(const char *path, const float *frames, int n, int W, int H, int fps, DnErr *err);

#endif
