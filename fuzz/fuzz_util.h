/* The loaders take paths only: each input goes to a per-process file in
 * /dev/shm (RAM), overwritten every run and removed at exit. */
#ifndef DN_FUZZ_UTIL_H
#define DN_FUZZ_UTIL_H
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static char fz_path[256];

static void fz_cleanup(void) {
    if (fz_path[0]) unlink(fz_path);
}

/* Writes data to the target's temp file; returns its path (aborts if /dev/shm fails:
 * that is the harness, not the code under test). */
static const char *fz_write(const char *target, const unsigned char *data, size_t n) {
    if (!fz_path[0]) {
        const char *dir = getenv("FUZZ_TMPDIR") ? getenv("FUZZ_TMPDIR") : "/dev/shm";
        snprintf(fz_path, sizeof fz_path, "%s/dnfuzz_%s_%ld", dir, target, (long)getpid());
        atexit(fz_cleanup);
    }
    FILE *f = fopen(fz_path, "wb");
    if (!f || (n && fwrite(data, 1, n, f) != n) || fclose(f) != 0) {
        perror(fz_path);
        abort();
    }
    return fz_path;
}

/* A failed load must leave a one-line message naming the file. */
static void fz_check_msg(const char *msg, const char *path) {
    if (!msg[0] || strchr(msg, '\n') || !strstr(msg, path)) {
        fprintf(stderr, "bad error message: '%s'\n", msg);
        abort();
    }
}
#endif
