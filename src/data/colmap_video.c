#include "colmap_video.h"
#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include "../core/clock.h"
#include "../core/interrupt.h"
#include "../io/video_frames.h"
#include "scene_folder.h"

/* Exit status for a video_frames return code. */
static int status_of(int rc) { return rc == VF_BAD_INPUT ? 2 : rc == VF_STOPPED ? 130 : 1; }

/* The checks that need no ffmpeg run: a non-empty file (first: a mistyped photo
 * folder lands here), the tools on PATH, no scene yet. */
static int preflight(const ColmapVideoOptions *o, DnErr *err) {
    struct stat st;
    if (stat(o->video, &st)) {
        dn_fail(err, "%s: %s (expected a folder of photos or a video file)", o->video, strerror(errno));
        return 2;
    }
    if (!S_ISREG(st.st_mode)) {
        dn_fail(err, "%s: not a regular file (expected a folder of photos or a video file)", o->video);
        return 2;
    }
    if (st.st_size == 0) {
        dn_fail(err, "%s: empty file, not a video", o->video);
        return 2;
    }
    const char *missing;
    if (video_tools_find(&missing)) {
        dn_fail(err, "the %s program is not installed (it reads videos; install it with: sudo apt-get install ffmpeg)",
                missing);
        return 2;
    }
    char colmap[4200];
    if (colmap_pipeline_check(o->colmap.scene_dir, colmap, sizeof colmap, err)) return 2;
    return 0;
}

/* Probes the video and writes its frames into dir; the lines that say what came out. */
static int extract(const ColmapVideoOptions *o, const char *dir, DnErr *err) {
    VideoProbe vp;
    int rc = video_probe(o->video, &vp, &dn_interrupted, err);
    if (rc) return status_of(rc);
    printf("video      %s: %dx%d, %ld frames", o->video, vp.width, vp.height, vp.frames);
    if (vp.duration > 0) printf(", %.2f s", vp.duration);
    printf("\n");
    double t0 = dn_wall_s();
    int n = 0;
    rc = video_extract_frames(o->video, &vp, o->n_frames, o->fps, dir, &n, &dn_interrupted, err);
    if (rc) return status_of(rc);
    printf("frames     %d extracted (", n);
    if (o->n_frames > 0 && o->n_frames >= vp.frames) printf("all: the video has only %ld", vp.frames);
    else if (o->n_frames > 0) printf("1 in %.3g, spread evenly", (double)vp.frames / n);
    else printf("%g per second", o->fps);
    printf("), frame_*.png in time order, %.1f s\n", dn_wall_s() - t0);
    return 0;
}

int colmap_video_run(const ColmapVideoOptions *o, char *kept_log, size_t cap, DnErr *err) {
    err->msg[0] = 0;
    kept_log[0] = 0;
    int rc = preflight(o, err);
    if (rc) return rc;
    /* the frames live beside the scene while COLMAP reads them; the scene
     * keeps copies of the registered ones */
    char frames[4200];
    if (scene_temp_beside(o->colmap.scene_dir, frames, sizeof frames)) {
        const int e = errno; /* a missing or unwritable parent folder is the user's to fix */
        dn_fail(err, "%s: cannot create a temporary folder beside it: %s", o->colmap.scene_dir, strerror(e));
        return e == ENOENT || e == ENOTDIR || e == EACCES || e == EROFS ? 2 : 1;
    }
    InterruptScope intr; /* a read from ffmpeg returns on Ctrl-C and we clean up */
    interrupt_catch(&intr);
    rc = extract(o, frames, err);
    interrupt_release(&intr);
    if (rc == 130) err->msg[0] = 0;
    if (!rc) {
        ColmapPipelineOptions p = o->colmap;
        p.images_dir = frames;
        p.source = o->video;
        p.noun = "frames";
        rc = colmap_pipeline_run(&p, kept_log, cap, err);
    }
    fs_rm_rf(frames);
    return rc;
}
