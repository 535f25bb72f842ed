#include "resume.h"
#include "../io/read_file.h"
#include <dirent.h>
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include "occ_file.h"

int ckpt_file_intact(const char *path) {
    FILE *f = dn_fopen_regular(path, "rb");
    if (!f) return 0;
    unsigned char buf[1 << 16];
    uint64_t h = 14695981039346656037ull;
    unsigned char last[8]; /* the 8 bytes not yet hashed: the trailing checksum candidate */
    size_t have = 0, total = 0, got;
    int magic_ok = 0;
    while ((got = fread(buf, 1, sizeof buf, f)) > 0) {
        if (total == 0) magic_ok = got >= 8 && memcmp(buf, CKPT_MAGIC, 8) == 0;
        total += got;
        /* hash everything but the newest 8 bytes seen */
        unsigned char cat[8 + sizeof buf];
        memcpy(cat, last, have);
        memcpy(cat + have, buf, got);
        size_t m = have + got, keep = m < 8 ? m : 8;
        for (size_t i = 0; i < m - keep; i++) {
            h ^= cat[i];
            h *= 1099511628211ull;
        }
        memcpy(last, cat + m - keep, keep);
        have = keep;
    }
    int err = ferror(f);
    fclose(f);
    if (err || !magic_ok || total < 16 || have != 8) return 0;
    uint64_t stored = 0;
    for (int i = 0; i < 8; i++) stored |= (uint64_t)last[i] << (8 * i);
    return stored == h;
}

static long long parse_bin(const char *name) {
    if (strncmp(name, "ckpt_", 5) != 0) return -1;
    const char *p = name + 5, *q = p;
    while (*q >= '0' && *q <= '9') q++;
    if (q == p || q - p > 18 || strcmp(q, ".bin") != 0) return -1;
    return strtoll(p, NULL, 10);
}

long long *ckpt_list_steps(const char *dir, int *count) {
    *count = 0;
    DIR *d = opendir(dir);
    if (!d) return NULL;
    long long *s = NULL;
    int n = 0, cap = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        long long v = parse_bin(e->d_name);
        if (v < 0) continue;
        if (n == cap) {
            cap = cap ? 2 * cap : 16;
            long long *ns = realloc(s, sizeof *s * (size_t)cap);
            if (!ns) break;
            s = ns;
        }
        s[n++] = v;
    }
    closedir(d);
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && s[j] > s[j - 1]; j--) {
            long long t = s[j];
            s[j] = s[j - 1];
            s[j - 1] = t;
        }
    *count = n;
    if (!n) {
        free(s);
        s = NULL;
    }
    return s;
}

/* Renames path to path.corrupt and says so in one line on stderr. */
static void set_aside(const char *path, const char *why, const char *occ_path) {
    char bad[4300];
    snprintf(bad, sizeof bad, "%s.corrupt", path);
    if (rename(path, bad) == 0) {
        if (occ_path) {
            char bo[4300];
            snprintf(bo, sizeof bo, "%s.corrupt", occ_path);
            rename(occ_path, bo);
        }
        fprintf(stderr, "deblur-nerf train: %s: %s; renamed to %s, trying the previous checkpoint\n", path, why, bad);
    } else {
        fprintf(stderr, "deblur-nerf train: %s: %s (cannot rename it: %s); trying the previous checkpoint\n", path,
                why, strerror(errno));
    }
}

/* Read-only users (render) must not rename files: the first bad one is
 * remembered and reported once the outcome is known. */
static void pass_over(const char *path, const char *why, char *first, size_t n) {
    if (!first[0]) snprintf(first, n, "%s: %s", path, why);
}

static int newest_intact(const char *dir, ParamSet *ps, Adam *adam, CkptState *st, OccGrid *occ, int *occ_missing,
                         char *path, size_t n, int rename_bad, DnErr *err) {
    int count;
    long long *steps = ckpt_list_steps(dir, &count);
    int rc = 0;
    char first_bad[5400] = "";
    if (occ_missing) *occ_missing = 0;
    for (int i = 0; i < count; i++) {
        char p[4200], op[4200];
        snprintf(p, sizeof p, "%s/ckpt_%06lld.bin", dir, steps[i]);
        struct stat sb;
        /* ckpt_1.bin: not a name this program writes; a directory is no checkpoint */
        if (stat(p, &sb) != 0 || !S_ISREG(sb.st_mode)) continue;
        if (!ckpt_file_intact(p)) {
            if (rename_bad) set_aside(p, "checksum mismatch (truncated or corrupted)", NULL);
            else pass_over(p, "checksum mismatch (truncated or corrupted)", first_bad, sizeof first_bad);
            continue;
        }
        int has_occ = 0;
        if (occ) {
            occ_file_path(dir, steps[i], op, sizeof op);
            has_occ = access(op, F_OK) == 0;
            DnErr oe;
            const int orc = has_occ ? occ_file_load(op, occ, steps[i], &oe) : 0;
            if (orc == OCC_OTHER_RES) {
                /* the run's settings changed, the files are fine: rename nothing */
                dn_fail(err, "%s", oe.msg);
                rc = -1;
                break;
            }
            if (orc != 0) {
                /* the pair is one state: fall back to the previous pair */
                if (rename_bad) set_aside(p, oe.msg, op);
                else pass_over(p, oe.msg, first_bad, sizeof first_bad);
                continue;
            }
        }
        if (checkpoint_load(p, ps, adam, st, err) != 0) {
            rc = -1;
            break;
        }
        if (occ && !has_occ && occ_missing) *occ_missing = 1;
        snprintf(path, n, "%s", p);
        rc = 1;
        break;
    }
    free(steps);
    if (first_bad[0] && rc == 1) fprintf(stderr, "deblur-nerf: %s; using %s\n", first_bad, path);
    if (first_bad[0] && rc == 0) rc = dn_fail(err, "%s: no intact checkpoint (%s)", dir, first_bad);
    return rc;
}

int resume_newest_intact(const char *dir, ParamSet *ps, Adam *adam, CkptState *st, OccGrid *occ, int *occ_missing,
                         char *path, size_t n, DnErr *err) {
    return newest_intact(dir, ps, adam, st, occ, occ_missing, path, n, 1, err);
}

int load_newest_intact(const char *dir, ParamSet *ps, CkptState *st, OccGrid *occ, int *occ_missing, char *path,
                       size_t n, DnErr *err) {
    return newest_intact(dir, ps, NULL, st, occ, occ_missing, path, n, 0, err);
}

int load_checkpoint_file(const char *path, ParamSet *ps, Adam *adam, CkptState *st, OccGrid *occ, int *occ_missing,
                         DnErr *err) {
    struct stat sb;
    if (occ_missing) *occ_missing = 0;
    if (stat(path, &sb) != 0) return dn_fail(err, "%s: cannot open: %s", path, strerror(errno));
    if (!S_ISREG(sb.st_mode)) return dn_fail(err, "%s: not a checkpoint file", path);
    if (!ckpt_file_intact(path)) return dn_fail(err, "%s: checksum mismatch (truncated or corrupted)", path);
    CkptState s0;
    if (checkpoint_load(path, ps, adam, &s0, err) != 0) return -1;
    *st = s0;
    if (!occ) return 0;
    /* its grid: the same name with .occ for .bin */
    char op[4200];
    size_t n = strlen(path);
    if (n > 4 && strcmp(path + n - 4, ".bin") == 0) snprintf(op, sizeof op, "%.*s.occ", (int)(n - 4), path);
    else snprintf(op, sizeof op, "%s.occ", path);
    if (access(op, F_OK) != 0) {
        if (occ_missing) *occ_missing = 1;
        return 0;
    }
    return occ_file_load(op, occ, s0.step, err);
}
