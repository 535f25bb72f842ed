#include "video_frames.h"
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>
#include "find_program.h"

extern char **environ;

int video_tools_find(const char **missing) {
    static const char *tools[] = {"ffmpeg", "ffprobe"};
    char exe[4096];
    for (int i = 0; i < 2; i++)
        if (find_program(tools[i], exe, sizeof exe)) {
            *missing = tools[i];
            return -1;
        }
    return 0;
}

/* What a spawned tool printed: the whole of it while it fits, else its end
 * (the end holds ffmpeg's reason for failing). */
typedef struct {
    char buf[65536];
    size_t len;
} Output;

static void out_add(Output *o, const char *b, size_t n) {
    if (n >= sizeof o->buf) b += n - (sizeof o->buf - 1), n = sizeof o->buf - 1;
    if (o->len + n >= sizeof o->buf) {
        size_t drop = o->len + n - (sizeof o->buf - 1);
        memmove(o->buf, o->buf + drop, o->len - drop);
        o->len -= drop;
    }
    memcpy(o->buf + o->len, b, n);
    o->len += n;
    o->buf[o->len] = 0;
}

/* Runs argv[0] (a path) with stdin /dev/null and stdout + stderr into out.
 * Returns its exit status (>= 0), -1 if it could not run or was killed,
 * VF_STOPPED if *stop was set meanwhile (the tool is sent SIGTERM). */
static int run_tool(char *const *argv, Output *out, const volatile sig_atomic_t *stop, DnErr *err) {
    out->len = 0;
    out->buf[0] = 0;
    int fd[2];
    if (pipe(fd)) return dn_fail(err, "cannot create a pipe for %s: %s", argv[0], strerror(errno));
    fcntl(fd[0], F_SETFD, FD_CLOEXEC);
    fcntl(fd[1], F_SETFD, FD_CLOEXEC); /* dup2 onto 1 and 2 clears it for the child */
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
    posix_spawn_file_actions_adddup2(&fa, fd[1], 2);
    pid_t pid;
    int rc = posix_spawn(&pid, argv[0], &fa, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    close(fd[1]);
    if (rc) {
        close(fd[0]);
        return dn_fail(err, "cannot run %s: %s", argv[0], strerror(rc));
    }
    int killed = 0;
    char b[4096];
    for (;;) {
        ssize_t k = read(fd[0], b, sizeof b);
        if (k > 0) out_add(out, b, (size_t)k);
        else if (k == 0) break;
        else if (errno != EINTR) break;
        if (stop && *stop && !killed) kill(pid, SIGTERM), killed = 1;
    }
    close(fd[0]);
    int st;
    while (waitpid(pid, &st, 0) < 0)
        if (errno != EINTR) return dn_fail(err, "waiting for %s: %s", argv[0], strerror(errno));
    if (stop && *stop) return VF_STOPPED;
    if (!WIFEXITED(st)) return dn_fail(err, "%s was killed by signal %d", argv[0], WTERMSIG(st));
    return WEXITSTATUS(st);
}

/* The tool's last non-empty line, without ffmpeg's "file:PATH: " in front
 * (the message names the file already). */
static const char *last_line(Output *o, const char *input) {
    while (o->len && (o->buf[o->len - 1] == '\n' || o->buf[o->len - 1] == '\r' || o->buf[o->len - 1] == ' '))
        o->buf[--o->len] = 0;
    char *s = strrchr(o->buf, '\n');
    s = s ? s + 1 : o->buf;
    size_t n = strlen(input);
    if (!strncmp(s, input, n) && !strncmp(s + n, ": ", 2)) s += n + 2;
    return *s ? s : "no message";
}

/* ffmpeg takes "name:" in front of a path as a protocol (and a leading '-' as
 * an option); "file:" makes any path a plain file. */
static void as_input(const char *path, char *out, size_t cap) { snprintf(out, cap, "file:%s", path); }

int video_probe(const char *path, VideoProbe *vp, const volatile sig_atomic_t *stop, DnErr *err) {
    memset(vp, 0, sizeof *vp);
    char exe[4096], in[4200];
    if (find_program("ffprobe", exe, sizeof exe)) return dn_fail(err, "the ffprobe program is not on PATH");
    as_input(path, in, sizeof in);
    /* -count_packets reads the file without decoding it: the frame count
     * even where the header has none (mkv, webm) or a wrong one */
    char *argv[] = {exe, "-v", "error", "-select_streams", "v:0", "-count_packets", "-show_entries",
                    "stream=width,height,nb_read_packets:format=duration", "-of", "default=noprint_wrappers=1", in,
                    NULL};
    Output *o = malloc(sizeof *o);
    if (!o) return dn_fail(err, "%s: out of memory", path);
    int st = run_tool(argv, o, stop, err), rc = 0;
    if (st == VF_STOPPED || st < 0) {
        rc = st;
    } else if (st != 0) {
        rc = VF_BAD_INPUT;
        dn_fail(err, "%s: not a video ffmpeg can read (%s)", path, last_line(o, in));
    } else {
        int have_w = 0;
        for (char *line = strtok(o->buf, "\n"); line; line = strtok(NULL, "\n")) {
            if (sscanf(line, "width=%d", &vp->width) == 1) have_w = 1;
            sscanf(line, "height=%d", &vp->height);
            sscanf(line, "nb_read_packets=%ld", &vp->frames);
            if (sscanf(line, "duration=%lf", &vp->duration) != 1 && !strncmp(line, "duration=", 9)) vp->duration = 0;
        }
        if (!have_w) rc = VF_BAD_INPUT, dn_fail(err, "%s: has no video stream", path);
        else if (vp->frames <= 0) rc = VF_BAD_INPUT, dn_fail(err, "%s: the video has no frames", path);
        else if (vp->width <= 0 || vp->height <= 0)
            rc = VF_BAD_INPUT, dn_fail(err, "%s: the video's size %dx%d is not valid", path, vp->width, vp->height);
    }
    free(o);
    return rc;
}

static int count_frames(const char *dir) {
    DIR *d = opendir(dir);
    if (!d) return 0;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        if (!strncmp(e->d_name, "frame_", 6)) n++;
    closedir(d);
    return n;
}

/* dir/frame_%0<digits>d.png for image2, '%' in dir doubled (image2 expands it). */
static int frame_pattern(const char *dir, int digits, char *out, size_t cap) {
    size_t k = (size_t)snprintf(out, cap, "file:");
    for (const char *p = dir; *p && k + 2 < cap; p++) {
        if (*p == '%') out[k++] = '%';
        out[k++] = *p;
    }
    int n = snprintf(out + k, cap - k, "/frame_%%0%dd.png", digits);
    return n < 0 || (size_t)n >= cap - k ? -1 : 0;
}

int video_extract_frames(const char *path, const VideoProbe *vp, int n_frames, double fps, const char *dir,
                         int *n_out, const volatile sig_atomic_t *stop, DnErr *err) {
    *n_out = 0;
    char exe[4096], in[4200], pattern[4300], filter[256] = "";
    if (find_program("ffmpeg", exe, sizeof exe)) return dn_fail(err, "the ffmpeg program is not on PATH");
    as_input(path, in, sizeof in);
    long upper = vp->frames; /* the most frames that can come out, for the digits */
    if (n_frames > 0 && n_frames < vp->frames) {
        /* frame n is picked when g(n) = floor((n + 1) N / M + 1/2) steps up:
         * exactly N frames, frame ceil((i - 1/2) M / N) - 1 for i = 1..N */
        snprintf(filter, sizeof filter, "select='gt(floor((n+1)*%d/%ld+0.5),floor(n*%d/%ld+0.5))'", n_frames,
                 vp->frames, n_frames, vp->frames);
        upper = n_frames;
    } else if (n_frames <= 0) {
        /* the first frame in each 1/fps stretch of time (t from the stream's start) */
        snprintf(filter, sizeof filter,
                 "select='isnan(prev_selected_t)+gt(floor(t*%.17g+1e-6),floor(prev_selected_t*%.17g+1e-6))'", fps,
                 fps);
    }
    int digits = 4;
    for (long u = upper; u >= 10000; u /= 10) digits++;
    if (frame_pattern(dir, digits, pattern, sizeof pattern)) return dn_fail(err, "%s: the path is too long", dir);
    /* -vsync vfr: a frame is written once, never repeated to fill a constant rate */
    char *argv[24] = {exe, "-nostdin", "-v", "error", "-i", in, "-map", "0:v:0"};
    int k = 8;
    if (filter[0]) argv[k++] = "-vf", argv[k++] = filter;
    char *tail[] = {"-vsync", "vfr", "-pix_fmt", "rgb24", "-f", "image2", pattern, NULL};
    for (int i = 0; tail[i]; i++) argv[k++] = tail[i];
    argv[k] = NULL;
    Output *o = malloc(sizeof *o);
    if (!o) return dn_fail(err, "%s: out of memory", path);
    int st = run_tool(argv, o, stop, err), rc = 0;
    *n_out = count_frames(dir);
    if (st == VF_STOPPED || st < 0) rc = st;
    else if (st != 0)
        rc = VF_BAD_INPUT, dn_fail(err, "%s: ffmpeg could not extract frames (%s)", path, last_line(o, in));
    else if (*n_out < 2)
        rc = VF_BAD_INPUT,
        dn_fail(err, "%s: ffmpeg extracted %d frame%s of %ld; COLMAP needs at least 2", path, *n_out,
                *n_out == 1 ? "" : "s", vp->frames);
    free(o);
    return rc;
}
