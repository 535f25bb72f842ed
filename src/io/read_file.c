#include "read_file.h"
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

FILE *dn_fopen_regular(const char *path, const char *mode) {
    struct stat st; /* the type first: opening some devices does something */
    if (stat(path, &st) == 0 && !S_ISREG(st.st_mode)) {
        errno = S_ISDIR(st.st_mode) ? EISDIR : EINVAL;
        return NULL;
    }
    const int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
    if (fd < 0) return NULL;
    int e = 0;
    if (fstat(fd, &st) != 0) e = errno;
    else if (S_ISDIR(st.st_mode)) e = EISDIR;
    else if (!S_ISREG(st.st_mode)) e = EINVAL;
    else {
        const int fl = fcntl(fd, F_GETFL);
        if (fl == -1 || fcntl(fd, F_SETFL, fl & ~O_NONBLOCK) == -1) e = errno;
    }
    FILE *f = e ? NULL : fdopen(fd, mode);
    if (!f) {
        if (!e) e = errno;
        close(fd);
        errno = e;
    }
    return f;
}

const char *dn_open_reason(int e) {
    return e == EINVAL ? "not a regular file (a FIFO, device or socket)" : strerror(e);
}

int read_whole_file(const char *path, size_t max_bytes, const char *too_large, unsigned char **buf, size_t *len,
                    DnErr *err) {
    FILE *f = dn_fopen_regular(path, "rb");
    if (!f) return dn_fail(err, "%s: cannot open: %s", path, dn_open_reason(errno));
    size_t cap = 1 << 16, n = 0;
    unsigned char *b = malloc(cap);
    for (;;) {
        if (!b) {
            fclose(f);
            return dn_fail(err, "%s: out of memory reading the file", path);
        }
        n += fread(b + n, 1, cap - n, f);
        if (n < cap) break;
        if (max_bytes && cap >= max_bytes) {
            free(b);
            fclose(f);
            return dn_fail(err, "%s: %s", path, too_large);
        }
        unsigned char *nb = realloc(b, cap * 2);
        if (!nb) free(b);
        b = nb;
        cap *= 2;
    }
    int bad = ferror(f);
    fclose(f);
    if (bad) {
        free(b);
        return dn_fail(err, "%s: read error", path);
    }
    *buf = b;
    *len = n;
    return 0;
}
