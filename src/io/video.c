#include "video.h"
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

struct VideoWriter {
    pid_t pid;
    int fd;                 /* our end of the socket that is ffmpeg's stdin */
    int W, H, W2, H2;       /* frame size, even video size */
    unsigned char *buf;     /* one padded frame */
    char path[4096], tmp[4120];
};

/* Finds `ffmpeg` on PATH as execvp would (unset PATH: /usr/bin:/bin; an
 * empty entry is the current directory). Returns 0 and the path, or -1. */
static int find_ffmpeg(char *out, size_t cap) {
    const char *path = getenv("PATH");
    if (!path) path = "/usr/bin:/bin";
    const char *p = path;
    for (;;) {
        const char *e = strchr(p, ':');
        size_t len = e ? (size_t)(e - p) : strlen(p);
        int n = len ? snprintf(out, cap, "%.*s/ffmpeg", (int)len, p) : snprintf(out, cap, "./ffmpeg");
        struct stat st;
        if (n > 0 && (size_t)n < cap && stat(out, &st) == 0 && S_ISREG(st.st_mode) && access(out, X_OK) == 0)
            return 0;
        if (!e) return -1;
        p = e + 1;
    }
}

int video_ffmpeg_available(void) {
    char exe[4096];
    return find_ffmpeg(exe, sizeof exe) == 0;
}

static int send_all(int fd, const unsigned char *b, size_t n) {
    while (n > 0) {
        /* MSG_NOSIGNAL: a dead ffmpeg is an error here, not a SIGPIPE that kills us */
        ssize_t k = send(fd, b, n, MSG_NOSIGNAL);
        if (k < 0) {
            if (errno == EINTR) continue;
            return -1;
        }
        b += k;
        n -= (size_t)k;
    }
    return 0;
}

static void writer_free(VideoWriter *vw) {
    if (vw->fd >= 0) close(vw->fd);
    free(vw->buf);
    free(vw);
}

/* Waits for ffmpeg; returns its exit status, or -1 if it was killed (*sig: the
 * signal, 0 for none) or the wait failed. */
static int wait_child(pid_t pid, int *sig) {
    int status;
    pid_t r;
    *sig = 0;
    do r = waitpid(pid, &status, 0);
    while (r < 0 && errno == EINTR);
    if (r < 0) return -1;
    if (WIFSIGNALED(status)) *sig = WTERMSIG(status);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

int video_open(VideoWriter **out, const char *path, int W, int H, int fps, DnErr *err) {
    *out = NULL;
    if (W <= 0 || H <= 0 || fps <= 0) return dn_fail(err, "%s: bad video size %dx%d at %d fps", path, W, H, fps);
    char exe[4096];
    if (find_ffmpeg(exe, sizeof exe) != 0) return VIDEO_NO_FFMPEG;
    VideoWriter *vw = calloc(1, sizeof *vw);
    if (!vw) return dn_fail(err, "%s: out of memory", path);
    vw->fd = -1;
    vw->W = W;
    vw->H = H;
    vw->W2 = W + (W & 1);
    vw->H2 = H + (H & 1);
    snprintf(vw->path, sizeof vw->path, "%s", path);
    /* ends in .mp4 so that ffmpeg picks the container from the name */
    snprintf(vw->tmp, sizeof vw->tmp, "%s.tmp.mp4", path);
    vw->buf = malloc((size_t)vw->W2 * vw->H2 * 3);
    if (!vw->buf) {
        writer_free(vw);
        return dn_fail(err, "%s: out of memory", path);
    }
    int sv[2];
    if (socketpair(AF_UNIX, SOCK_STREAM, 0, sv) != 0) {
        writer_free(vw);
        return dn_fail(err, "%s: cannot create a pipe for ffmpeg: %s", path, strerror(errno));
    }
    fcntl(sv[0], F_SETFD, FD_CLOEXEC);
    fcntl(sv[1], F_SETFD, FD_CLOEXEC); /* dup2 onto 0 clears it for the child's stdin */
    char size[64], rate[32], outarg[sizeof vw->tmp + 8];
    snprintf(size, sizeof size, "%dx%d", vw->W2, vw->H2);
    snprintf(rate, sizeof rate, "%d", fps);
    /* file: so that a name with a colon or a leading '-' is a file, not a protocol or an option */
    snprintf(outarg, sizeof outarg, "file:%s", vw->tmp);
    char *argv[] = {"ffmpeg", "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", size,
                    "-r", rate, "-i", "-", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-crf", "18", outarg, NULL};
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, sv[1], 0);
    /* its own process group: a Ctrl-C at the terminal reaches us, and we stop
     * ffmpeg (video_abort) or let it finish the file, rather than it dying
     * half-way through the file on its own */
    posix_spawnattr_t at;
    posix_spawnattr_init(&at);
    /* a background group that writes an error to the terminal under `stty tostop`
     * would be stopped by SIGTTOU (and we would wait for ever): blocked, the write goes through */
    sigset_t mask;
    sigprocmask(SIG_BLOCK, NULL, &mask);
    sigaddset(&mask, SIGTTOU);
    posix_spawnattr_setsigmask(&at, &mask);
    posix_spawnattr_setflags(&at, POSIX_SPAWN_SETPGROUP | POSIX_SPAWN_SETSIGMASK);
    posix_spawnattr_setpgroup(&at, 0);
    int rc = posix_spawn(&vw->pid, exe, &fa, &at, argv, environ);
    posix_spawnattr_destroy(&at);
    posix_spawn_file_actions_destroy(&fa);
    close(sv[1]);
    vw->fd = sv[0];
    if (rc != 0) {
        writer_free(vw);
        return dn_fail(err, "%s: cannot run %s: %s", path, exe, strerror(rc));
    }
    *out = vw;
    return 0;
}

int video_write_frame(VideoWriter *vw, const unsigned char *rgb, DnErr *err) {
    const int W = vw->W, H = vw->H, W2 = vw->W2, H2 = vw->H2;
    for (int y = 0; y < H2; y++) {
        const unsigned char *src = rgb + (size_t)(y < H ? y : H - 1) * W * 3;
        unsigned char *dst = vw->buf + (size_t)y * W2 * 3;
        memcpy(dst, src, (size_t)W * 3);
        if (W2 > W) memcpy(dst + (size_t)W * 3, src + (size_t)(W - 1) * 3, 3);
    }
    if (send_all(vw->fd, vw->buf, (size_t)W2 * H2 * 3) != 0)
        return dn_fail(err, "%s: ffmpeg stopped reading frames: %s", vw->path, strerror(errno));
    return 0;
}

int video_write_frame_f(VideoWriter *vw, const float *rgb, DnErr *err) {
    size_t n = (size_t)vw->W * vw->H * 3;
    unsigned char *b = malloc(n);
    if (!b) return dn_fail(err, "%s: out of memory", vw->path);
    for (size_t i = 0; i < n; i++) {
        double x = rgb[i];
        x = x > 1.0 ? 1.0 : x >= 0.0 ? x : 0.0; /* NaN -> 0, as image_save_png */
        b[i] = (unsigned char)lrint(floor(x * 255.0 + 0.5));
    }
    int rc = video_write_frame(vw, b, err);
    free(b);
    return rc;
}

int video_close(VideoWriter *vw, DnErr *err) {
    close(vw->fd); /* end of stream: ffmpeg finishes the file and exits */
    vw->fd = -1;
    int sig, st = wait_child(vw->pid, &sig);
    int rc = 0;
    struct stat sb;
    if (sig)
        rc = dn_fail(err, "%s: ffmpeg was killed (signal %d)", vw->path, sig);
    else if (st != 0)
        rc = dn_fail(err, "%s: ffmpeg failed (exit status %d)", vw->path, st);
    else if (stat(vw->tmp, &sb) != 0 || sb.st_size == 0)
        rc = dn_fail(err, "%s: ffmpeg wrote no file", vw->path);
    else if (rename(vw->tmp, vw->path) != 0)
        rc = dn_fail(err, "%s: cannot rename %s: %s", vw->path, vw->tmp, strerror(errno));
    if (rc != 0) unlink(vw->tmp);
    writer_free(vw);
    return rc;
}

void video_abort(VideoWriter *vw) {
    if (!vw) return;
    kill(vw->pid, SIGTERM);
    close(vw->fd);
    vw->fd = -1;
    int sig;
    wait_child(vw->pid, &sig);
    unlink(vw->tmp);
    writer_free(vw);
}

int video_write_frames_f(const char *path, const float *frames, int n, int W, int H, int fps, DnErr *err) {
    VideoWriter *vw;
    int rc = video_open(&vw, path, W, H, fps, err);
    if (rc != 0) return rc;
    for (int i = 0; i < n; i++)
        if (video_write_frame_f(vw, frames + (size_t)i * W * H * 3, err) != 0) {
            video_abort(vw);
            return -1;
        }
    return video_close(vw, err);
}
