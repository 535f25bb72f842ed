#include "occ_file.h"
#include "../io/read_file.h"
#include "checkpoint.h"
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define OCC_MAGIC "DBNRFOCC"
#define OCC_VERSION 1u
#define HDR 28 /* magic, version, step, n */

static uint64_t fnv1a(const unsigned char *p, size_t n) {
    uint64_t h = 14695981039346656037ull;
    for (size_t i = 0; i < n; i++) {
        h ^= p[i];
        h *= 1099511628211ull;
    }
    return h;
}

static void put_u(unsigned char *p, uint64_t v, int nb) {
    for (int i = 0; i < nb; i++) p[i] = (unsigned char)(v >> (8 * i));
}

static uint64_t get_u(const unsigned char *p, int nb) {
    uint64_t v = 0;
    for (int i = 0; i < nb; i++) v |= (uint64_t)p[i] << (8 * i);
    return v;
}

void occ_file_path(const char *dir, long long step, char *out, size_t n) {
    snprintf(out, n, "%s/ckpt_%06lld.occ", dir, step);
}

int occ_file_save(const char *path, const OccGrid *g, long long step, DnErr *err) {
    const size_t n = occgrid_state_size(g), bytes = HDR + 4 * n + 8;
    float *st = malloc(n * sizeof(float));
    unsigned char *buf = malloc(bytes);
    if (!st || !buf) {
        free(st);
        free(buf);
        return dn_fail(err, "%s: out of memory for the occupancy grid", path);
    }
    occgrid_save(g, st);
    memcpy(buf, OCC_MAGIC, 8);
    put_u(buf + 8, OCC_VERSION, 4);
    put_u(buf + 12, (uint64_t)step, 8);
    put_u(buf + 20, n, 8);
    for (size_t i = 0; i < n; i++) {
        uint32_t u;
        memcpy(&u, &st[i], 4);
        put_u(buf + HDR + 4 * i, u, 4);
    }
    put_u(buf + HDR + 4 * n, fnv1a(buf, HDR + 4 * n), 8);
    free(st);

    char tmp[4200];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "wb");
    if (!f) {
        int e = errno;
        free(buf);
        return dn_fail(err, "%s: cannot create (%s)", tmp, strerror(e));
    }
    int ok = fwrite(buf, 1, bytes, f) == bytes && fflush(f) == 0 && fsync(fileno(f)) == 0;
    int e = errno;
    if (fclose(f) != 0 && ok) {
        ok = 0;
        e = errno;
    }
    free(buf);
    if (!ok) {
        remove(tmp);
        return dn_fail(err, "%s: write failed (%s)", tmp, strerror(e));
    }
    if (rename(tmp, path) != 0) {
        e = errno;
        remove(tmp);
        return dn_fail(err, "%s: cannot rename into place (%s)", path, strerror(e));
    }
    ckpt_fsync_parent(path);
    return 0;
}

int occ_file_load(const char *path, OccGrid *g, long long step, DnErr *err) {
    FILE *f = dn_fopen_regular(path, "rb");
    if (!f) return dn_fail(err, "%s: cannot open (%s)", path, dn_open_reason(errno));
    const size_t n = occgrid_state_size(g);
    unsigned char *buf = NULL;
    float *st = NULL;
    int rc = -1;
    long fsize = fseek(f, 0, SEEK_END) == 0 ? ftell(f) : -1;
    if (fsize < 0 || fseek(f, 0, SEEK_SET) != 0) {
        dn_fail(err, "%s: cannot read (%s)", path, strerror(errno));
        goto done;
    }
    /* 4 bytes a value: 2 + 512^3 values for the largest occ_res */
    if (fsize < HDR + 8 || fsize > HDR + 8 + 4 * (2 + (1l << 27))) {
        dn_fail(err, "%s: not an occupancy grid file (%ld bytes)", path, fsize);
        goto done;
    }
    const size_t bytes = (size_t)fsize;
    buf = malloc(bytes);
    if (!buf) {
        dn_fail(err, "%s: out of memory", path);
        goto done;
    }
    if (fread(buf, 1, bytes, f) != bytes || memcmp(buf, OCC_MAGIC, 8) != 0) {
        dn_fail(err, "%s: not an occupancy grid file (bad magic)", path);
        goto done;
    }
    const uint64_t n_file = get_u(buf + 20, 8);
    if (n_file > (bytes - HDR - 8) / 4 || HDR + 4 * n_file + 8 != bytes ||
        fnv1a(buf, bytes - 8) != get_u(buf + bytes - 8, 8)) {
        dn_fail(err, "%s: checksum or size mismatch (file is corrupted or truncated)", path);
        goto done;
    }
    if (n_file != n) {
        /* an intact grid of another occ_res: the run's settings changed, nothing is corrupt */
        long long r = n_file >= 2 ? llround(cbrt((double)(n_file - 2))) : 0;
        if (r * r * r != (long long)n_file - 2) r = 0;
        char was[48] = "another occ_res";
        if (r > 0) snprintf(was, sizeof was, "occ_res %lld", r);
        dn_fail(err, "%s: the occupancy grid was saved with %s, this run has occ_res %d (keep the run's setting)",
                path, was, g->res);
        rc = OCC_OTHER_RES;
        goto done;
    }
    if (get_u(buf + 8, 4) != OCC_VERSION || (long long)get_u(buf + 12, 8) != step) {
        dn_fail(err, "%s: version %u / step %lld, expected version %u / step %lld", path, (unsigned)get_u(buf + 8, 4),
                (long long)get_u(buf + 12, 8), OCC_VERSION, step);
        goto done;
    }
    st = malloc(n * sizeof(float) + 1);
    if (!st) {
        dn_fail(err, "%s: out of memory", path);
        goto done;
    }
    for (size_t i = 0; i < n; i++) {
        uint32_t u = (uint32_t)get_u(buf + HDR + 4 * i, 4);
        memcpy(&st[i], &u, 4);
    }
    DnErr e2;
    if (occgrid_load(g, st, n, &e2) != 0) {
        dn_fail(err, "%s: %s", path, e2.msg);
        goto done;
    }
    rc = 0;
done:
    fclose(f);
    free(buf);
    free(st);
    return rc;
}

/* "ckpt_<digits><suffix>" -> 1 and the digits in num; else 0. */
static int match(const char *name, const char *suffix, char *num, size_t n) {
    if (strncmp(name, "ckpt_", 5) != 0) return 0;
    const char *p = name + 5, *q = p;
    while (*q >= '0' && *q <= '9') q++;
    if (q == p || (size_t)(q - p) >= n || strcmp(q, suffix) != 0) return 0;
    snprintf(num, n, "%.*s", (int)(q - p), p);
    return 1;
}

void occ_file_prune(const char *dir) {
    DIR *d = opendir(dir);
    if (!d) return;
    struct dirent *e;
    char num[32], path[4200], bin[4200];
    while ((e = readdir(d))) {
        int tmp = match(e->d_name, ".occ.tmp", num, sizeof num);
        if (!tmp && !match(e->d_name, ".occ", num, sizeof num)) continue;
        snprintf(bin, sizeof bin, "%s/ckpt_%s.bin", dir, num);
        if (!tmp && access(bin, F_OK) == 0) continue;
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        remove(path);
    }
    closedir(d);
}
