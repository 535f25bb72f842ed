#include "read_file.h"
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int read_whole_file(const char *path, size_t max_bytes, const char *too_large, unsigned char **buf, size_t *len,
                    DnErr *err) {
    FILE *f = fopen(path, "rb");
    if (!f) return dn_fail(err, "%s: cannot open: %s", path, strerror(errno));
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
