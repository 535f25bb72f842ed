/* Checkpoint files: the format is documented in checkpoint.h. */
#include "checkpoint.h"
#include "../io/read_file.h"
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define FNV_OFFSET 14695981039346656037ull
#define FNV_PRIME 1099511628211ull

static uint64_t fnv1a(uint64_t h, const unsigned char *p, size_t n) {
    for (size_t i = 0; i < n; i++) {
        h ^= p[i];
        h *= FNV_PRIME;
    }
    return h;
}

static int host_is_le(void) {
    const uint16_t one = 1;
    return *(const unsigned char *)&one == 1;
}

/* ---- writing: a buffered stream that hashes what it writes ---- */

typedef struct {
    FILE *f;
    uint64_t h;
    int failed;
} Writer;

static void w_bytes(Writer *w, const void *p, size_t n) {
    if (w->failed || n == 0) return;
    w->h = fnv1a(w->h, p, n);
    if (fwrite(p, 1, n, w->f) != n) w->failed = 1;
}

static void w_uint(Writer *w, uint64_t v, int nbytes) {
    unsigned char b[8];
    for (int i = 0; i < nbytes; i++) b[i] = (unsigned char)(v >> (8 * i));
    w_bytes(w, b, (size_t)nbytes);
}

/* Little-endian `real`s, in blocks so the hash and fwrite see large runs. */
static void w_reals(Writer *w, const real *x, size_t n) {
    if (host_is_le()) {
        w_bytes(w, x, n * sizeof(real));
        return;
    }
    unsigned char blk[4096];
    size_t per = sizeof blk / sizeof(real);
    for (size_t i = 0; i < n; i += per) {
        size_t m = n - i < per ? n - i : per;
        for (size_t k = 0; k < m; k++) {
            const unsigned char *s = (const unsigned char *)&x[i + k];
            for (size_t b = 0; b < sizeof(real); b++) blk[k * sizeof(real) + b] = s[sizeof(real) - 1 - b];
        }
        w_bytes(w, blk, m * sizeof(real));
    }
}

/* Directory part of path ("." if none) for the fsync that makes the rename durable. */
void ckpt_fsync_parent(const char *path) {
    char dir[4096];
    const char *slash = strrchr(path, '/');
    if (!slash) snprintf(dir, sizeof dir, ".");
    else if (slash == path) snprintf(dir, sizeof dir, "/");
    else snprintf(dir, sizeof dir, "%.*s", (int)(slash - path), path);
    int fd = open(dir, O_RDONLY);
    if (fd >= 0) {
        fsync(fd); /* best effort: some filesystems refuse fsync on directories */
        close(fd);
    }
}

int checkpoint_save(const char *path, const ParamSet *ps, const Adam *adam, const CkptState *st, DnErr *err) {
    if (!ps->data) return dn_fail(err, "ckpt %s: parameters are not allocated", path);
    if (!adam || adam->n != ps->total || !adam->m || !adam->v)
        return dn_fail(err, "ckpt %s: optimiser state does not match the %zu parameters", path, ps->total);
    char tmp[4200];
    if ((size_t)snprintf(tmp, sizeof tmp, "%s.tmp", path) >= sizeof tmp)
        return dn_fail(err, "ckpt %s: path too long", path);
    Writer w = {fopen(tmp, "wb"), FNV_OFFSET, 0};
    if (!w.f) return dn_fail(err, "ckpt %s: cannot create (%s)", tmp, strerror(errno));

    w_bytes(&w, CKPT_MAGIC, 8);
    w_uint(&w, CKPT_VERSION, 4);
    w_uint(&w, sizeof(real), 4);
    w_uint(&w, (uint64_t)st->step, 8);
    w_uint(&w, st->seed, 8);
    w_uint(&w, st->epoch, 8);
    w_uint(&w, st->batch_pos, 8);
    w_uint(&w, ps->total, 8);
    w_uint(&w, (uint64_t)ps->ntensors, 4);
    for (int i = 0; i < ps->ntensors; i++) {
        const ParamTensor *t = &ps->t[i];
        size_t L = strlen(t->name);
        w_uint(&w, L, 2);
        w_bytes(&w, t->name, L);
        w_uint(&w, (uint64_t)t->ndim, 4);
        for (int k = 0; k < 4; k++) w_uint(&w, k < t->ndim ? (uint64_t)t->shape[k] : 0, 4);
        w_uint(&w, t->offset, 8);
        w_uint(&w, t->count, 8);
    }
    w_reals(&w, ps->data, ps->total);
    w_reals(&w, adam->m, ps->total);
    w_reals(&w, adam->v, ps->total);
    w_uint(&w, (uint64_t)adam->t, 8);
    for (int i = 0; i < ps->ntensors; i++) w_uint(&w, (uint64_t)adam->tensor_t[i], 8);
    uint64_t ts;
    memcpy(&ts, &st->train_s, 8);
    w_uint(&w, ts, 8);
    const uint64_t h = w.h;
    w_uint(&w, h, 8);

    int ok = !w.failed && fflush(w.f) == 0 && fsync(fileno(w.f)) == 0;
    int saved_errno = errno;
    if (fclose(w.f) != 0) ok = 0;
    if (!ok) {
        remove(tmp);
        return dn_fail(err, "ckpt %s: write failed (%s)", tmp, strerror(saved_errno));
    }
    if (rename(tmp, path) != 0) {
        saved_errno = errno;
        remove(tmp);
        return dn_fail(err, "ckpt %s: cannot rename into place (%s)", path, strerror(saved_errno));
    }
    ckpt_fsync_parent(path);
    return 0;
}

/* ---- reading: the whole file in memory, parsed with bounds checks ---- */

typedef struct {
    const unsigned char *p;
    size_t n, pos;
    int bad;
} Reader;

static uint64_t r_uint(Reader *r, int nbytes) {
    if (r->bad || r->n - r->pos < (size_t)nbytes) {
        r->bad = 1;
        return 0;
    }
    uint64_t v = 0;
    for (int i = 0; i < nbytes; i++) v |= (uint64_t)r->p[r->pos + i] << (8 * i);
    r->pos += (size_t)nbytes;
    return v;
}

/* Element i of a little-endian array of esize-byte floats, as a double (exact). */
static double get_elem_d(const unsigned char *a, size_t i, unsigned esize) {
    unsigned char b[8];
    const unsigned char *s = a + i * esize;
    if (host_is_le()) memcpy(b, s, esize);
    else
        for (unsigned k = 0; k < esize; k++) b[k] = s[esize - 1 - k];
    if (esize == 4) {
        float f;
        memcpy(&f, b, 4);
        return f;
    }
    double d;
    memcpy(&d, b, 8);
    return d;
}

/* Element i of a little-endian array of esize-byte floats, as `real`. */
static real get_elem(const unsigned char *a, size_t i, unsigned esize) { return (real)get_elem_d(a, i, esize); }

static void load_array(real *dst, const unsigned char *src, size_t n, unsigned esize) {
    if (esize == sizeof(real) && host_is_le()) {
        memcpy(dst, src, n * esize);
        return;
    }
    for (size_t i = 0; i < n; i++) dst[i] = get_elem(src, i, esize);
}

static void fmt_shape(char *out, size_t n, int ndim, const uint64_t *shape) {
    size_t len = (size_t)snprintf(out, n, "[");
    for (int k = 0; k < ndim && len < n; k++)
        len += (size_t)snprintf(out + len, n - len, "%s%llu", k ? "," : "", (unsigned long long)shape[k]);
    if (len < n) snprintf(out + len, n - len, "]");
}

static int read_file(const char *path, unsigned char **buf, size_t *size, DnErr *err) {
    FILE *f = dn_fopen_regular(path, "rb");
    if (!f) return dn_fail(err, "ckpt %s: cannot open (%s)", path, dn_open_reason(errno));
    struct stat sb;
    if (fstat(fileno(f), &sb) != 0 || !S_ISREG(sb.st_mode)) {
        fclose(f);
        return dn_fail(err, "ckpt %s: not a regular file", path);
    }
    size_t n = (size_t)sb.st_size;
    unsigned char *b = malloc(n ? n : 1);
    if (!b) {
        fclose(f);
        return dn_fail(err, "ckpt %s: out of memory (%zu bytes)", path, n);
    }
    size_t got = fread(b, 1, n, f);
    fclose(f);
    if (got != n) {
        free(b);
        return dn_fail(err, "ckpt %s: read failed", path);
    }
    *buf = b;
    *size = n;
    return 0;
}

/* what a tensor-name mismatch between file and model most likely means */
static const char *mismatch_hint(const char *in_file, const char *in_model) {
    static const struct {
        const char *file, *model, *hint;
    } known[] = {
        /* motion checkpoints from before the anchor have none */
        {NULL, "blur.motion.anchor", "a motion run from before motion_anchor? add --motion_anchor free"},
        {"blur.defocus.lens", "blur.defocus.coc", "a defocus run with defocus_param lens? add --defocus_param lens"},
        {"blur.defocus.coc", "blur.defocus.lens", "a defocus run with defocus_param linear? add --defocus_param linear"},
    };
    for (size_t k = 0; k < sizeof known / sizeof known[0]; k++)
        if ((!known[k].file || !strcmp(known[k].file, in_file)) && !strcmp(known[k].model, in_model))
            return known[k].hint;
    return "other model settings?";
}

int checkpoint_load(const char *path, ParamSet *ps, Adam *adam, CkptState *st, DnErr *err) {
    unsigned char *buf = NULL;
    size_t size = 0;
    if (read_file(path, &buf, &size, err) != 0) return -1;
    int rc = -1;
    Reader r = {buf, size, 0, 0};
    if (size < 8 || memcmp(buf, CKPT_MAGIC, 8) != 0) {
        dn_fail(err, "ckpt %s: not a deblur-nerf checkpoint (bad magic)", path);
        goto done;
    }
    r.pos = 8;
    uint32_t version = (uint32_t)r_uint(&r, 4);
    if (!r.bad && (version < 1 || version > CKPT_VERSION)) {
        dn_fail(err, "ckpt %s: format version %u, this build reads versions 1 to %u", path, version, CKPT_VERSION);
        goto done;
    }
    uint64_t stored = 0;
    if (size >= 16) {
        Reader t = {buf, size, size - 8, 0};
        stored = r_uint(&t, 8);
    }
    if (r.bad || size < 16 || fnv1a(FNV_OFFSET, buf, size - 8) != stored) {
        dn_fail(err, "ckpt %s: checksum mismatch (file is corrupted or truncated)", path);
        goto done;
    }
    r.n = size - 8; /* the checksum is not part of the body */

    unsigned esize = (unsigned)r_uint(&r, 4);
    CkptState s;
    s.step = (int64_t)r_uint(&r, 8);
    s.seed = r_uint(&r, 8);
    s.epoch = r_uint(&r, 8);
    s.batch_pos = r_uint(&r, 8);
    uint64_t total = r_uint(&r, 8);
    uint32_t nt = (uint32_t)r_uint(&r, 4);
    if (r.bad || (esize != 4 && esize != 8)) {
        dn_fail(err, "ckpt %s: bad header (element size %u)", path, esize);
        goto done;
    }
    for (uint32_t i = 0; i < nt; i++) {
        size_t L = (size_t)r_uint(&r, 2);
        char name[PARAM_NAME_LEN + 1] = {0};
        if (!r.bad && (L >= PARAM_NAME_LEN || r.n - r.pos < L)) r.bad = 1;
        if (!r.bad) {
            memcpy(name, buf + r.pos, L);
            r.pos += L;
        }
        int ndim = (int)r_uint(&r, 4);
        uint64_t shape[4];
        for (int k = 0; k < 4; k++) shape[k] = r_uint(&r, 4);
        uint64_t off = r_uint(&r, 8), cnt = r_uint(&r, 8);
        if (r.bad || ndim < 1 || ndim > 4) {
            dn_fail(err, "ckpt %s: bad tensor table (entry %u)", path, i);
            goto done;
        }
        if ((int)i >= ps->ntensors) {
            dn_fail(err, "ckpt %s: the file has %u tensors, the model %d (first extra in the file: %s)", path, nt,
                    ps->ntensors, name);
            goto done;
        }
        const ParamTensor *t = &ps->t[i];
        uint64_t mshape[4] = {0, 0, 0, 0};
        for (int k = 0; k < t->ndim; k++) mshape[k] = (uint64_t)t->shape[k];
        int same = strcmp(name, t->name) == 0 && ndim == t->ndim && off == t->offset && cnt == t->count;
        for (int k = 0; k < 4 && same; k++) same = shape[k] == mshape[k];
        if (!same) {
            char fs[96], msd[96];
            fmt_shape(fs, sizeof fs, ndim, shape);
            fmt_shape(msd, sizeof msd, t->ndim, mshape);
            const char *hint = mismatch_hint(name, t->name);
            dn_fail(err, "ckpt %s: tensor %u is %s %s in the file but %s %s in the model (%s)", path, i, name, fs,
                    t->name, msd, hint);
            goto done;
        }
    }
    if ((int)nt != ps->ntensors) {
        dn_fail(err, "ckpt %s: the file has %u tensors, the model %d (first missing from the file: %s)", path, nt,
                ps->ntensors, ps->t[nt].name);
        goto done;
    }
    if (total != ps->total) {
        dn_fail(err, "ckpt %s: parameter buffer of %llu elements, the model has %zu", path,
                (unsigned long long)total, ps->total);
        goto done;
    }
    /* Adam counts, then the training seconds */
    const uint64_t tail = 8 + (version >= 2 ? 8 * (uint64_t)nt : 0) + (version >= 3 ? 8 : 0);
    if (r.n - r.pos != 3 * total * esize + tail) {
        dn_fail(err, "ckpt %s: size does not match its header", path);
        goto done;
    }
    if (adam && (adam->n != ps->total || !adam->m || !adam->v)) {
        dn_fail(err, "ckpt %s: optimiser is not set up for the %zu parameters", path, ps->total);
        goto done;
    }
    if (s.step < 0) {
        dn_fail(err, "ckpt %s: bad step %lld (iterations completed cannot be negative)", path, (long long)s.step);
        goto done;
    }
    const unsigned char *arr = buf + r.pos;
    const size_t bytes = (size_t)total * esize;
    /* Values that a run cannot have written: a NaN parameter renders black and
     * scores, a negative count or second moment turns the first update into NaN. */
    {
        Reader cr = {buf, r.n, r.pos + 3 * bytes, 0};
        const int64_t at = (int64_t)r_uint(&cr, 8);
        int bad = at < 0;
        for (uint32_t i = 0; version >= 2 && i < nt; i++) {
            const int64_t ti = (int64_t)r_uint(&cr, 8);
            bad |= ti < 0 || ti > at;
        }
        if (bad || cr.bad) {
            dn_fail(err, "ckpt %s: bad Adam step counts (step %lld; each tensor's count must lie in 0..that)", path,
                    (long long)at);
            goto done;
        }
        /* A second moment may be +inf: a finite gradient over ~1.8e19 squares to inf in
         * float, the update is then m / inf = 0 and training goes on. The moments are
         * checked only for a resume (render does not read them). */
        static const char *const what[3] = {"parameters", "Adam first moments", "Adam second moments"};
        for (int a = 0; a < (adam ? 3 : 1); a++)
            for (int i = 0; i < ps->ntensors; i++) {
                const ParamTensor *t = &ps->t[i];
                for (size_t k = t->offset; k < t->offset + t->count; k++) {
                    const double x = get_elem_d(arr + (size_t)a * bytes, k, esize);
                    const int ok = a == 2 ? x >= 0 : isfinite(x) && isfinite((real)x);
                    if (!ok) {
                        dn_fail(err, "ckpt %s: %s %s in tensor %s (element %zu)", path,
                                a == 2 && x < 0 ? "negative"
                                : isfinite(x) ? "out of this build's range:"
                                              : "non-finite",
                                what[a], t->name, k - t->offset);
                        goto done;
                    }
                }
            }
    }
    /* Everything checked: only now touch the caller's state. */
    load_array(ps->data, arr, total, esize);
    if (adam) {
        load_array(adam->m, arr + bytes, total, esize);
        load_array(adam->v, arr + 2 * bytes, total, esize);
    }
    r.pos += 3 * bytes;
    int64_t adam_t = (int64_t)r_uint(&r, 8);
    s.train_s = 0;
    if (version >= 3) { /* the body's last 8 bytes (the counts before them are read only with adam) */
        Reader tr = {buf, r.n, r.n - 8, 0};
        const uint64_t ts = r_uint(&tr, 8);
        memcpy(&s.train_s, &ts, 8);
        if (!(s.train_s >= 0 && s.train_s < 1e12)) s.train_s = 0; /* NaN or nonsense: start the budget afresh */
    }
    if (adam) {
        adam->t = adam_t;
        for (int i = 0; i < ps->ntensors; i++) {
            if (version >= 2) {
                adam->tensor_t[i] = (long long)r_uint(&r, 8);
                continue;
            }
            /* version 1 kept one shared count: a tensor whose moments are all
             * zero was never moved (the DSK before kernel_start_iter), as
             * torch's count 0; every other tensor had the shared count */
            const ParamTensor *t = &ps->t[i];
            int moved = 0;
            for (size_t k = t->offset; k < t->offset + t->count && !moved; k++)
                moved = adam->m[k] != 0 || adam->v[k] != 0;
            adam->tensor_t[i] = moved ? adam_t : 0;
        }
    }
    if (st) *st = s;
    rc = 0;
done:
    free(buf);
    return rc;
}

/* ---- the checkpoints of a run directory ---- */

void checkpoint_path(const char *dir, long long step, char *out, size_t n) {
    snprintf(out, n, "%s/ckpt_%06lld.bin", dir, step);
}

/* Step of a name "ckpt_<digits>.bin" (tmp: "ckpt_<digits>.bin.tmp"), or -1. */
static long long parse_name(const char *name, int tmp) {
    if (strncmp(name, "ckpt_", 5) != 0) return -1;
    const char *p = name + 5, *q = p;
    while (*q >= '0' && *q <= '9') q++;
    if (q == p || q - p > 18) return -1;
    if (strcmp(q, tmp ? ".bin.tmp" : ".bin") != 0) return -1;
    return strtoll(p, NULL, 10);
}

/* Steps of the checkpoints in dir, sorted descending; NULL and 0 if none. */
static long long *list_steps(const char *dir, int *count) {
    *count = 0;
    DIR *d = opendir(dir);
    if (!d) return NULL;
    long long *steps = NULL;
    int n = 0, cap = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        long long s = parse_name(e->d_name, 0);
        if (s < 0) continue;
        if (n == cap) {
            cap = cap ? 2 * cap : 16;
            long long *ns = realloc(steps, sizeof *steps * (size_t)cap);
            if (!ns) break;
            steps = ns;
        }
        steps[n++] = s;
    }
    closedir(d);
    for (int i = 1; i < n; i++) /* insertion sort, descending: a handful of files */
        for (int j = i; j > 0 && steps[j] > steps[j - 1]; j--) {
            long long t = steps[j];
            steps[j] = steps[j - 1];
            steps[j - 1] = t;
        }
    *count = n;
    return steps;
}

int checkpoint_latest(const char *dir, char *out, size_t n) {
    int count;
    long long *steps = list_steps(dir, &count);
    if (count == 0) {
        free(steps);
        return -1;
    }
    /* ckpt_1.bin and ckpt_000001.bin would both parse to 1: name the one that exists */
    char path[4200];
    checkpoint_path(dir, steps[0], path, sizeof path);
    if (access(path, F_OK) != 0) {
        DIR *d = opendir(dir);
        struct dirent *e;
        while (d && (e = readdir(d)))
            if (parse_name(e->d_name, 0) == steps[0]) {
                snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
                break;
            }
        if (d) closedir(d);
    }
    free(steps);
    if (strlen(path) >= n) return -1;
    snprintf(out, n, "%s", path);
    return 0;
}

int checkpoint_prune(const char *dir, int keep) {
    int count, removed = 0;
    long long *steps = list_steps(dir, &count);
    DIR *d = opendir(dir);
    if (!d) {
        free(steps);
        return 0;
    }
    long long cutoff = (keep > 0 && count >= keep) ? steps[keep - 1] : (keep > 0 ? -1 : 1LL << 62);
    struct dirent *e;
    char path[4200];
    while ((e = readdir(d))) {
        long long s = parse_name(e->d_name, 0);
        int stale_tmp = parse_name(e->d_name, 1) >= 0;
        if ((s >= 0 && s < cutoff) || stale_tmp) {
            snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
            if (remove(path) == 0) removed++;
        }
    }
    closedir(d);
    free(steps);
    return removed;
}
