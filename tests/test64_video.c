/* MP4 writer: 3 frames of an odd size through ffmpeg give a valid video of the
 * padded even size with 3 frames and the frames' colours, no temporary file
 * left; a failing ffmpeg leaves nothing; no ffmpeg on PATH is reported as such. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include "../src/io/video.h"
#include "testutil.h"

static int exists(const char *p) {
    struct stat st;
    return stat(p, &st) == 0;
}

int main(void) {
    char dir[] = "/tmp/test64_video.XXXXXX";
    if (!mkdtemp(dir)) return 1;
    char path[256], tmp[300], cmd[1024];
    snprintf(path, sizeof path, "%s/v.mp4", dir);
    snprintf(tmp, sizeof tmp, "%s.tmp.mp4", path);
    enum { W = 21, H = 15, N = 3 };
    static const float col[N][3] = {{0.8f, 0.1f, 0.1f}, {0.1f, 0.8f, 0.1f}, {0.1f, 0.1f, 0.8f}};
    static float frames[N * W * H * 3];
    for (int f = 0; f < N; f++)
        for (int i = 0; i < W * H; i++)
            for (int c = 0; c < 3; c++) frames[(f * W * H + i) * 3 + c] = col[f][c];
    DnErr err;

    if (!video_ffmpeg_available()) {
        printf("no ffmpeg on PATH: only the missing-ffmpeg path is checked\n");
    } else {
        int rc = video_write_frames_f(path, frames, N, W, H, 30, &err);
        if (rc != 0) printf("video: %s\n", rc < 0 ? err.msg : "no ffmpeg");
        CHECK(rc == 0);
        CHECK(exists(path));
        CHECK(!exists(tmp));
        snprintf(cmd, sizeof cmd,
                 "ffprobe -v error -count_frames -select_streams v:0 -show_entries "
                 "stream=width,height,nb_read_frames -of csv=p=0 '%s' 2>/dev/null",
                 path);
        FILE *p = popen(cmd, "r");
        int w = 0, h = 0, n = 0;
        if (p && fscanf(p, "%d,%d,%d", &w, &h, &n) == 3) {
            printf("ffprobe: %dx%d, %d frames\n", w, h, n);
            CHECK(w == 22 && h == 16 && n == N); /* odd sizes padded by one pixel */
        } else {
            printf("no ffprobe: size and frame count not checked\n");
        }
        if (p) pclose(p);
        /* decode back: flat frames keep their colour through yuv420p and crf 18 to a few
         * levels (BT.601 limited-range rounding, x264 on a flat picture); 6 of 255 */
        snprintf(cmd, sizeof cmd, "ffmpeg -v error -i '%s' -f rawvideo -pix_fmt rgb24 - 2>/dev/null", path);
        p = popen(cmd, "r");
        static unsigned char dec[N * 22 * 16 * 3];
        size_t got = p ? fread(dec, 1, sizeof dec, p) : 0;
        if (p) pclose(p);
        CHECK(got == sizeof dec);
        int worst = 0;
        for (int f = 0; f < N && got == sizeof dec; f++)
            for (int i = 0; i < 22 * 16; i++)
                for (int c = 0; c < 3; c++) {
                    int e = abs((int)dec[(f * 22 * 16 + i) * 3 + c] - (int)(col[f][c] * 255 + 0.5f));
                    if (e > worst) worst = e;
                }
        printf("decoded frames: worst channel error %d / 255\n", worst);
        CHECK(worst <= 6);

        /* ffmpeg fails (no such directory): an error, and no file or temporary left */
        char bad[300], badtmp[320];
        snprintf(bad, sizeof bad, "%s/missing/v.mp4", dir);
        snprintf(badtmp, sizeof badtmp, "%s.tmp.mp4", bad);
        rc = video_write_frames_f(bad, frames, N, W, H, 30, &err);
        CHECK(rc == -1);
        CHECK(!exists(bad) && !exists(badtmp));
        if (rc == -1) printf("failing ffmpeg: %s\n", err.msg);
    }

    /* no ffmpeg on PATH: VIDEO_NO_FFMPEG and no file */
    char *old = getenv("PATH") ? strdup(getenv("PATH")) : NULL;
    setenv("PATH", "", 1);
    char p2[300];
    snprintf(p2, sizeof p2, "%s/none.mp4", dir);
    CHECK(!video_ffmpeg_available());
    CHECK(video_write_frames_f(p2, frames, N, W, H, 30, &err) == VIDEO_NO_FFMPEG);
    CHECK(!exists(p2));
    if (old) setenv("PATH", old, 1);
    free(old);

    unlink(path);
    snprintf(cmd, sizeof cmd, "%s/missing", dir);
    rmdir(cmd);
    rmdir(dir);
    return tu_finish("test64_video");
}
