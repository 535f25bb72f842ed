/* COLMAP model readers. Layouts as COLMAP 3.x writes them (src/base/
 * reconstruction.cc): little-endian, counts as uint64, ids as int32 (points
 * as uint64), image names NUL-terminated. */
#include "colmap_model.h"
#include "read_file.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

static const struct {
    const char *name;
    int nparams;
} MODELS[COLMAP_N_MODELS] = {
    {"SIMPLE_PINHOLE", 3}, {"PINHOLE", 4}, {"SIMPLE_RADIAL", 4}, {"RADIAL", 5},
    {"OPENCV", 8}, {"OPENCV_FISHEYE", 8}, {"FULL_OPENCV", 12}, {"FOV", 5},
    {"SIMPLE_RADIAL_FISHEYE", 4}, {"RADIAL_FISHEYE", 5}, {"THIN_PRISM_FISHEYE", 12},
};

const char *colmap_camera_model_name(int model) {
    return model >= 0 && model < COLMAP_N_MODELS ? MODELS[model].name : NULL;
}
int colmap_camera_model_id(const char *name) {
    for (int i = 0; i < COLMAP_N_MODELS; i++)
        if (!strcmp(name, MODELS[i].name)) return i;
    return -1;
}
int colmap_camera_model_num_params(int model) {
    return model >= 0 && model < COLMAP_N_MODELS ? MODELS[model].nparams : -1;
}

int colmap_find_camera(const ColmapModel *m, int id) {
    for (int i = 0; i < m->n_cameras; i++)
        if (m->cameras[i].id == id) return i;
    return -1;
}
int colmap_find_image(const ColmapModel *m, int id) {
    for (int i = 0; i < m->n_images; i++)
        if (m->images[i].id == id) return i;
    return -1;
}

void colmap_model_free(ColmapModel *m) {
    if (!m) return;
    for (int i = 0; i < m->n_images && m->images; i++) {
        free(m->images[i].name);
        free(m->images[i].xy);
        free(m->images[i].point3d_ids);
    }
    for (long i = 0; i < m->n_points && m->points; i++) free(m->points[i].track);
    free(m->cameras);
    free(m->images);
    free(m->points);
    memset(m, 0, sizeof *m);
}

static int file_exists(const char *p) {
    struct stat st;
    return stat(p, &st) == 0 && S_ISREG(st.st_mode);
}

/* ---- id lookup tables (sorted (id, index) pairs) ---------------------------- */

typedef struct {
    int64_t id;
    long idx;
} IdIdx;

static int cmp_ididx(const void *a, const void *b) {
    int64_t x = ((const IdIdx *)a)->id, y = ((const IdIdx *)b)->id;
    return (x > y) - (x < y);
}
static long lookup(const IdIdx *t, long n, int64_t id) {
    long lo = 0, hi = n - 1;
    while (lo <= hi) {
        long mid = lo + (hi - lo) / 2;
        if (t[mid].id == id) return t[mid].idx;
        if (t[mid].id < id) lo = mid + 1;
        else hi = mid - 1;
    }
    return -1;
}
/* Sorted table; the index of a repeated id in *dup (else -1). */
static IdIdx *make_table(long n, int64_t (*get)(const void *, long), const void *arr, long *dup) {
    IdIdx *t = malloc((size_t)(n > 0 ? n : 1) * sizeof *t);
    if (!t) return NULL;
    for (long i = 0; i < n; i++) t[i].id = get(arr, i), t[i].idx = i;
    qsort(t, (size_t)n, sizeof *t, cmp_ididx);
    *dup = -1;
    for (long i = 1; i < n; i++)
        if (t[i].id == t[i - 1].id) {
            *dup = t[i].idx > t[i - 1].idx ? t[i].idx : t[i - 1].idx;
            break;
        }
    return t;
}
static int64_t cam_id(const void *a, long i) { return ((const ColmapCamera *)a)[i].id; }
static int64_t img_id(const void *a, long i) { return ((const ColmapImage *)a)[i].id; }
static int64_t pt_id(const void *a, long i) { return ((const ColmapPoint *)a)[i].id; }

/* ---- checks shared by both formats -------------------------------------------- */

static int check_camera(const ColmapCamera *c, const char *file, const char *where, DnErr *err) {
    if (c->width <= 0 || c->height <= 0)
        return dn_fail(err, "%s: %s: camera %d has size %ldx%ld", file, where, c->id, c->width, c->height);
    for (int k = 0; k < c->num_params; k++)
        if (!isfinite(c->params[k]))
            return dn_fail(err, "%s: %s: camera %d parameter %d is not finite", file, where, c->id, k);
    return 0;
}

static int check_image(const ColmapImage *im, const ColmapModel *m, const char *file, const char *where,
                       DnErr *err) {
    for (int k = 0; k < 4; k++)
        if (!isfinite(im->qvec[k]))
            return dn_fail(err, "%s: %s: image %d qvec is not finite", file, where, im->id);
    for (int k = 0; k < 3; k++)
        if (!isfinite(im->tvec[k]))
            return dn_fail(err, "%s: %s: image %d tvec is not finite", file, where, im->id);
    double qn = im->qvec[0] * im->qvec[0] + im->qvec[1] * im->qvec[1] + im->qvec[2] * im->qvec[2] +
                im->qvec[3] * im->qvec[3];
    if (!(qn > 1e-12)) return dn_fail(err, "%s: %s: image %d has a zero quaternion", file, where, im->id);
    if (colmap_find_camera(m, im->camera_id) < 0)
        return dn_fail(err, "%s: %s: image %d (%s) references camera %d, which the cameras file does not have",
                       file, where, im->id, im->name, im->camera_id);
    for (long k = 0; k < im->num_points2d; k++)
        if (!isfinite(im->xy[2 * k]) || !isfinite(im->xy[2 * k + 1]))
            return dn_fail(err, "%s: %s: image %d point2D %ld is not finite", file, where, im->id, k);
    return 0;
}

static int check_point(const ColmapPoint *p, const char *file, const char *where, DnErr *err) {
    for (int k = 0; k < 3; k++)
        if (!isfinite(p->xyz[k]))
            return dn_fail(err, "%s: %s: point %lld xyz is not finite", file, where, (long long)p->id);
    if (isnan(p->error))
        return dn_fail(err, "%s: %s: point %lld error is NaN", file, where, (long long)p->id);
    return 0;
}

/* Cross references once everything is read: unique ids, tracks that point at
 * existing images and observations, and observations that agree with them. */
static int check_model(const ColmapModel *m, const char *cam_file, const char *img_file, const char *pts_file,
                       DnErr *err) {
    int rc = -1;
    long dup;
    IdIdx *ti = NULL, *tp = NULL, *tc = make_table(m->n_cameras, cam_id, m->cameras, &dup);
    if (!tc) return dn_fail(err, "%s: out of memory", cam_file);
    if (dup >= 0) {
        dn_fail(err, "%s: camera id %d appears twice", cam_file, m->cameras[dup].id);
        goto done;
    }
    ti = make_table(m->n_images, img_id, m->images, &dup);
    if (!ti) { dn_fail(err, "%s: out of memory", img_file); goto done; }
    if (dup >= 0) {
        dn_fail(err, "%s: image id %d appears twice", img_file, m->images[dup].id);
        goto done;
    }
    tp = make_table(m->n_points, pt_id, m->points, &dup);
    if (!tp) { dn_fail(err, "%s: out of memory", pts_file); goto done; }
    if (dup >= 0) {
        dn_fail(err, "%s: point id %lld appears twice", pts_file, (long long)m->points[dup].id);
        goto done;
    }
    for (long i = 0; i < m->n_points; i++) {
        const ColmapPoint *p = &m->points[i];
        for (long k = 0; k < p->track_len; k++) {
            int iid = p->track[2 * k], idx = p->track[2 * k + 1];
            long ii = lookup(ti, m->n_images, iid);
            if (ii < 0) {
                dn_fail(err, "%s: point %lld (record %ld) is seen by image %d, which the images file does not have",
                        pts_file, (long long)p->id, i + 1, iid);
                goto done;
            }
            const ColmapImage *im = &m->images[ii];
            if (idx < 0 || idx >= im->num_points2d) {
                dn_fail(err, "%s: point %lld (record %ld): observation %d of image %d is out of range (%s has %ld)",
                        pts_file, (long long)p->id, i + 1, idx, iid, im->name, im->num_points2d);
                goto done;
            }
            if (im->point3d_ids[idx] != p->id) {
                dn_fail(err, "%s: point %lld (record %ld): image %d observation %d belongs to point %lld in %s",
                        pts_file, (long long)p->id, i + 1, iid, idx, (long long)im->point3d_ids[idx], img_file);
                goto done;
            }
        }
    }
    for (int i = 0; i < m->n_images; i++) {
        const ColmapImage *im = &m->images[i];
        for (long k = 0; k < im->num_points2d; k++)
            if (im->point3d_ids[k] != -1 && lookup(tp, m->n_points, im->point3d_ids[k]) < 0) {
                dn_fail(err, "%s: image %d (%s) point2D %ld references point %lld, which %s does not have", img_file,
                        im->id, im->name, k, (long long)im->point3d_ids[k], pts_file);
                goto done;
            }
    }
    rc = 0;
done:
    free(tc);
    free(ti);
    free(tp);
    return rc;
}

/* ---- binary ---------------------------------------------------------------- */

typedef struct {
    const unsigned char *p, *end;
} Cur;

static int rd(Cur *c, void *dst, size_t n) {
    if ((size_t)(c->end - c->p) < n) return -1;
    memcpy(dst, c->p, n);
    c->p += n;
    return 0;
}

/* A count read from a file, bounded by what the remaining bytes can hold. */
static int rd_count(Cur *c, size_t min_rec, uint64_t *out) {
    if (rd(c, out, 8)) return -1;
    if (min_rec && *out > (uint64_t)(c->end - c->p) / min_rec) return -2;
    return 0;
}

static int read_cameras_bin(const char *path, ColmapModel *m, DnErr *err) {
    unsigned char *buf;
    size_t len;
    if (read_whole_file(path, 0, NULL, &buf, &len, err)) return -1;
    Cur c = {buf, buf + len};
    uint64_t n;
    int r = rd_count(&c, 24, &n);
    if (r) {
        free(buf);
        return r == -1 ? dn_fail(err, "%s: truncated (no camera count)", path)
                       : dn_fail(err, "%s: says %llu cameras but is only %zu bytes", path, (unsigned long long)n, len);
    }
    m->cameras = calloc(n ? n : 1, sizeof *m->cameras);
    if (!m->cameras) { free(buf); return dn_fail(err, "%s: out of memory", path); }
    for (uint64_t i = 0; i < n; i++) {
        ColmapCamera *cam = &m->cameras[i];
        int32_t id, model;
        uint64_t w, h;
        char where[48];
        snprintf(where, sizeof where, "record %llu", (unsigned long long)i + 1);
        if (rd(&c, &id, 4) || rd(&c, &model, 4) || rd(&c, &w, 8) || rd(&c, &h, 8)) {
            free(buf);
            return dn_fail(err, "%s: truncated in camera %s of %llu", path, where, (unsigned long long)n);
        }
        int np = colmap_camera_model_num_params(model);
        if (np < 0) {
            free(buf);
            return dn_fail(err, "%s: %s: camera %d has unknown model id %d", path, where, id, model);
        }
        cam->id = id;
        cam->model = model;
        cam->width = w > (uint64_t)1 << 40 ? -1 : (long)w;
        cam->height = h > (uint64_t)1 << 40 ? -1 : (long)h;
        cam->num_params = np;
        if (rd(&c, cam->params, 8 * (size_t)np)) {
            free(buf);
            return dn_fail(err, "%s: truncated in camera %s of %llu", path, where, (unsigned long long)n);
        }
        m->n_cameras = (int)i + 1;
        if (check_camera(cam, path, where, err)) { free(buf); return -1; }
    }
    size_t left = (size_t)(c.end - c.p);
    free(buf);
    if (left) return dn_fail(err, "%s: %zu bytes after the %llu cameras it declares", path, left, (unsigned long long)n);
    if (n == 0) return dn_fail(err, "%s: no cameras", path);
    return 0;
}

static int read_images_bin(const char *path, ColmapModel *m, DnErr *err) {
    unsigned char *buf;
    size_t len;
    if (read_whole_file(path, 0, NULL, &buf, &len, err)) return -1;
    Cur c = {buf, buf + len};
    uint64_t n;
    int r = rd_count(&c, 73, &n);
    if (r) {
        free(buf);
        return r == -1 ? dn_fail(err, "%s: truncated (no image count)", path)
                       : dn_fail(err, "%s: says %llu images but is only %zu bytes", path, (unsigned long long)n, len);
    }
    m->images = calloc(n ? n : 1, sizeof *m->images);
    if (!m->images) { free(buf); return dn_fail(err, "%s: out of memory", path); }
    for (uint64_t i = 0; i < n; i++) {
        ColmapImage *im = &m->images[i];
        m->n_images = (int)i + 1;
        char where[48];
        snprintf(where, sizeof where, "record %llu", (unsigned long long)i + 1);
        int32_t id, cid;
        if (rd(&c, &id, 4) || rd(&c, im->qvec, 32) || rd(&c, im->tvec, 24) || rd(&c, &cid, 4)) goto trunc;
        im->id = id;
        im->camera_id = cid;
        const unsigned char *z = memchr(c.p, 0, (size_t)(c.end - c.p));
        if (!z) goto trunc;
        im->name = strdup((const char *)c.p);
        if (!im->name) { free(buf); return dn_fail(err, "%s: out of memory", path); }
        c.p = z + 1;
        if (!im->name[0]) {
            free(buf);
            return dn_fail(err, "%s: %s: image %d has an empty name", path, where, id);
        }
        uint64_t np;
        r = rd_count(&c, 24, &np);
        if (r == -1) goto trunc;
        if (r == -2) {
            free(buf);
            return dn_fail(err, "%s: truncated in image %s of %llu (image %d says %llu points2D, more than the file "
                                "holds)",
                           path, where, (unsigned long long)n, id, (unsigned long long)np);
        }
        im->num_points2d = (long)np;
        im->xy = malloc((np ? np : 1) * 2 * sizeof *im->xy);
        im->point3d_ids = malloc((np ? np : 1) * sizeof *im->point3d_ids);
        if (!im->xy || !im->point3d_ids) { free(buf); return dn_fail(err, "%s: out of memory", path); }
        for (uint64_t k = 0; k < np; k++) {
            int64_t pid;
            if (rd(&c, im->xy + 2 * k, 16) || rd(&c, &pid, 8)) goto trunc;
            im->point3d_ids[k] = pid;
        }
        if (check_image(im, m, path, where, err)) { free(buf); return -1; }
        continue;
    trunc:
        free(buf);
        return dn_fail(err, "%s: truncated in image %s of %llu", path, where, (unsigned long long)n);
    }
    size_t left = (size_t)(c.end - c.p);
    free(buf);
    if (left) return dn_fail(err, "%s: %zu bytes after the %llu images it declares", path, left, (unsigned long long)n);
    if (n == 0) return dn_fail(err, "%s: no registered images", path);
    return 0;
}

static int read_points_bin(const char *path, ColmapModel *m, DnErr *err) {
    unsigned char *buf;
    size_t len;
    if (read_whole_file(path, 0, NULL, &buf, &len, err)) return -1;
    Cur c = {buf, buf + len};
    uint64_t n;
    int r = rd_count(&c, 51, &n);
    if (r) {
        free(buf);
        return r == -1 ? dn_fail(err, "%s: truncated (no point count)", path)
                       : dn_fail(err, "%s: says %llu points but is only %zu bytes", path, (unsigned long long)n, len);
    }
    m->points = calloc(n ? n : 1, sizeof *m->points);
    if (!m->points) { free(buf); return dn_fail(err, "%s: out of memory", path); }
    for (uint64_t i = 0; i < n; i++) {
        ColmapPoint *p = &m->points[i];
        m->n_points = (long)i + 1;
        char where[48];
        snprintf(where, sizeof where, "record %llu", (unsigned long long)i + 1);
        uint64_t id, tl;
        if (rd(&c, &id, 8) || rd(&c, p->xyz, 24) || rd(&c, p->rgb, 3) || rd(&c, &p->error, 8)) goto trunc;
        p->id = (int64_t)id;
        r = rd_count(&c, 8, &tl);
        if (r == -1) goto trunc;
        if (r == -2) {
            free(buf);
            return dn_fail(err, "%s: truncated in point %s of %llu (point %llu says track length %llu, more than "
                                "the file holds)",
                           path, where, (unsigned long long)n, (unsigned long long)id, (unsigned long long)tl);
        }
        p->track_len = (long)tl;
        p->track = malloc((tl ? tl : 1) * 2 * sizeof *p->track);
        if (!p->track) { free(buf); return dn_fail(err, "%s: out of memory", path); }
        if (rd(&c, p->track, 8 * (size_t)tl)) goto trunc;
        if (check_point(p, path, where, err)) { free(buf); return -1; }
        continue;
    trunc:
        free(buf);
        return dn_fail(err, "%s: truncated in point %s of %llu", path, where, (unsigned long long)n);
    }
    size_t left = (size_t)(c.end - c.p);
    free(buf);
    if (left) return dn_fail(err, "%s: %zu bytes after the %llu points it declares", path, left, (unsigned long long)n);
    return 0;
}

int colmap_model_read_bin(const char *dir, ColmapModel *m, DnErr *err) {
    memset(m, 0, sizeof *m);
    m->is_binary = 1;
    char pc[4200], pi[4200], pp[4200];
    snprintf(pc, sizeof pc, "%s/cameras.bin", dir);
    snprintf(pi, sizeof pi, "%s/images.bin", dir);
    snprintf(pp, sizeof pp, "%s/points3D.bin", dir);
    if (read_cameras_bin(pc, m, err) || read_images_bin(pi, m, err) || read_points_bin(pp, m, err) ||
        check_model(m, pc, pi, pp, err)) {
        colmap_model_free(m);
        return -1;
    }
    return 0;
}

/* ---- text ------------------------------------------------------------------ */

typedef struct {
    FILE *f;
    const char *path;
    char *line;
    size_t cap;
    long lineno;
    long declared;      /* "# Number of ...: N" from the header, -1 if none */
} Txt;

/* Next raw line (newline stripped); 0 at end of file. */
static int txt_raw(Txt *t) {
    ssize_t n = getline(&t->line, &t->cap, t->f);
    if (n < 0) return 0;
    t->lineno++;
    while (n > 0 && (t->line[n - 1] == '\n' || t->line[n - 1] == '\r')) t->line[--n] = 0;
    return 1;
}

/* Next data line, skipping comments and blank lines; reads the declared count. */
static int txt_next(Txt *t) {
    while (txt_raw(t)) {
        const char *s = t->line;
        while (*s == ' ' || *s == '\t') s++;
        if (*s == '#') {
            const char *k = strstr(s, "Number of ");
            const char *colon = k ? strchr(k, ':') : NULL;
            if (colon) {
                char *e;
                long v = strtol(colon + 1, &e, 10);
                if (e != colon + 1) t->declared = v;
            }
            continue;
        }
        if (*s) return 1;
    }
    return 0;
}

static int tok_double(char **s, double *v) {
    char *e;
    while (**s == ' ' || **s == '\t') (*s)++;
    if (!**s) return -1;
    *v = strtod(*s, &e);
    if (e == *s || (*e && *e != ' ' && *e != '\t')) return -2;
    *s = e;
    return 0;
}
static int tok_long(char **s, long long *v) {
    char *e;
    while (**s == ' ' || **s == '\t') (*s)++;
    if (!**s) return -1;
    errno = 0;
    *v = strtoll(*s, &e, 10);
    if (e == *s || errno || (*e && *e != ' ' && *e != '\t')) return -2;
    *s = e;
    return 0;
}
static int at_end(char *s) {
    while (*s == ' ' || *s == '\t') s++;
    return !*s;
}

#define TXT_BAD(what) dn_fail(err, "%s: line %ld: %s", t->path, t->lineno, what)

static int txt_open(Txt *t, const char *path, DnErr *err) {
    memset(t, 0, sizeof *t);
    t->path = path;
    t->declared = -1;
    t->f = dn_fopen_regular(path, "r");
    if (!t->f) return dn_fail(err, "%s: cannot open: %s", path, dn_open_reason(errno));
    return 0;
}
static void txt_close(Txt *t) {
    if (t->f) fclose(t->f);
    free(t->line);
}
static int txt_count(Txt *t, long n, const char *what, DnErr *err) {
    if (t->declared >= 0 && t->declared != n)
        return dn_fail(err, "%s: header says %ld %s but the file has %ld", t->path, t->declared, what, n);
    return 0;
}

static int read_cameras_txt(Txt *t, ColmapModel *m, DnErr *err) {
    int cap = 4;
    m->cameras = malloc(cap * sizeof *m->cameras);
    if (!m->cameras) return dn_fail(err, "%s: out of memory", t->path);
    while (txt_next(t)) {
        if (m->n_cameras == cap) {
            ColmapCamera *nc = realloc(m->cameras, 2 * cap * sizeof *nc);
            if (!nc) return dn_fail(err, "%s: out of memory", t->path);
            m->cameras = nc;
            cap *= 2;
        }
        ColmapCamera *c = &m->cameras[m->n_cameras];
        memset(c, 0, sizeof *c);
        char *s = t->line, model[64];
        long long id, w, h;
        if (tok_long(&s, &id)) return TXT_BAD("expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]");
        while (*s == ' ' || *s == '\t') s++;
        size_t k = strcspn(s, " \t");
        if (!k || k >= sizeof model) return TXT_BAD("expected a camera model name after the camera id");
        memcpy(model, s, k);
        model[k] = 0;
        s += k;
        c->id = (int)id;
        c->model = colmap_camera_model_id(model);
        if (c->model < 0) return dn_fail(err, "%s: line %ld: unknown camera model '%s'", t->path, t->lineno, model);
        if (tok_long(&s, &w) || tok_long(&s, &h)) return TXT_BAD("expected WIDTH HEIGHT after the model");
        c->width = (long)w;
        c->height = (long)h;
        c->num_params = colmap_camera_model_num_params(c->model);
        for (int p = 0; p < c->num_params; p++) {
            int r = tok_double(&s, &c->params[p]);
            if (r) {
                return dn_fail(err, "%s: line %ld: %s needs %d parameters, %s", t->path, t->lineno, model,
                               c->num_params, r == -1 ? "got fewer" : "one is not a number");
            }
        }
        if (!at_end(s))
            return dn_fail(err, "%s: line %ld: %s takes %d parameters, got more", t->path, t->lineno, model,
                           c->num_params);
        m->n_cameras++;
        char where[32];
        snprintf(where, sizeof where, "line %ld", t->lineno);
        if (check_camera(c, t->path, where, err)) return -1;
    }
    if (ferror(t->f)) return dn_fail(err, "%s: read error", t->path);
    if (txt_count(t, m->n_cameras, "cameras", err)) return -1;
    if (!m->n_cameras) return dn_fail(err, "%s: no cameras", t->path);
    return 0;
}

static int read_images_txt(Txt *t, ColmapModel *m, DnErr *err) {
    int cap = 16;
    m->images = malloc(cap * sizeof *m->images);
    if (!m->images) return dn_fail(err, "%s: out of memory", t->path);
    while (txt_next(t)) {
        if (m->n_images == cap) {
            ColmapImage *ni = realloc(m->images, 2 * cap * sizeof *ni);
            if (!ni) return dn_fail(err, "%s: out of memory", t->path);
            m->images = ni;
            cap *= 2;
        }
        ColmapImage *im = &m->images[m->n_images];
        memset(im, 0, sizeof *im);
        m->n_images++;
        char *s = t->line;
        long long id, cid;
        if (tok_long(&s, &id)) return TXT_BAD("expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME");
        for (int k = 0; k < 4; k++)
            if (tok_double(&s, &im->qvec[k])) return TXT_BAD("expected QW QX QY QZ after the image id");
        for (int k = 0; k < 3; k++)
            if (tok_double(&s, &im->tvec[k])) return TXT_BAD("expected TX TY TZ after the quaternion");
        if (tok_long(&s, &cid)) return TXT_BAD("expected CAMERA_ID after TX TY TZ");
        im->id = (int)id;
        im->camera_id = (int)cid;
        while (*s == ' ' || *s == '\t') s++;
        size_t k = strcspn(s, " \t");
        if (!k) return TXT_BAD("expected an image NAME after the camera id");
        im->name = strndup(s, k);
        if (!im->name) return dn_fail(err, "%s: out of memory", t->path);
        if (!at_end(s + k)) return TXT_BAD("unexpected text after the image name");
        long hdr = t->lineno;
        /* The observations are on the next line, empty when there are none. */
        if (!txt_raw(t))
            return dn_fail(err, "%s: line %ld: image %d has no POINTS2D line after it (truncated?)", t->path, hdr,
                           im->id);
        long pcap = 64;
        im->xy = malloc(pcap * 2 * sizeof *im->xy);
        im->point3d_ids = malloc(pcap * sizeof *im->point3d_ids);
        if (!im->xy || !im->point3d_ids) return dn_fail(err, "%s: out of memory", t->path);
        s = t->line;
        for (;;) {
            double x, y;
            long long pid;
            int r = tok_double(&s, &x);
            if (r == -1) break;
            if (r || tok_double(&s, &y) || tok_long(&s, &pid))
                return dn_fail(err, "%s: line %ld: observation %ld of image %d is not X Y POINT3D_ID", t->path,
                               t->lineno, im->num_points2d, im->id);
            if (im->num_points2d == pcap) {
                pcap *= 2;
                double *nx = realloc(im->xy, pcap * 2 * sizeof *nx);
                if (nx) im->xy = nx;
                int64_t *np = realloc(im->point3d_ids, pcap * sizeof *np);
                if (np) im->point3d_ids = np;
                if (!nx || !np) return dn_fail(err, "%s: out of memory", t->path);
            }
            im->xy[2 * im->num_points2d] = x;
            im->xy[2 * im->num_points2d + 1] = y;
            im->point3d_ids[im->num_points2d++] = pid;
        }
        char where[32];
        snprintf(where, sizeof where, "line %ld", hdr);
        if (check_image(im, m, t->path, where, err)) return -1;
    }
    if (ferror(t->f)) return dn_fail(err, "%s: read error", t->path);
    if (txt_count(t, m->n_images, "images", err)) return -1;
    if (!m->n_images) return dn_fail(err, "%s: no registered images", t->path);
    return 0;
}

static int read_points_txt(Txt *t, ColmapModel *m, DnErr *err) {
    long cap = 256;
    m->points = malloc(cap * sizeof *m->points);
    if (!m->points) return dn_fail(err, "%s: out of memory", t->path);
    while (txt_next(t)) {
        if (m->n_points == cap) {
            ColmapPoint *np = realloc(m->points, 2 * cap * sizeof *np);
            if (!np) return dn_fail(err, "%s: out of memory", t->path);
            m->points = np;
            cap *= 2;
        }
        ColmapPoint *p = &m->points[m->n_points];
        memset(p, 0, sizeof *p);
        m->n_points++;
        char *s = t->line;
        long long id, rgb[3];
        if (tok_long(&s, &id)) return TXT_BAD("expected POINT3D_ID X Y Z R G B ERROR TRACK[]");
        p->id = id;
        for (int k = 0; k < 3; k++)
            if (tok_double(&s, &p->xyz[k])) return TXT_BAD("expected X Y Z after the point id");
        for (int k = 0; k < 3; k++) {
            if (tok_long(&s, &rgb[k]) || rgb[k] < 0 || rgb[k] > 255) return TXT_BAD("expected R G B in 0..255");
            p->rgb[k] = (unsigned char)rgb[k];
        }
        if (tok_double(&s, &p->error)) return TXT_BAD("expected ERROR after R G B");
        long tcap = 8;
        p->track = malloc(tcap * 2 * sizeof *p->track);
        if (!p->track) return dn_fail(err, "%s: out of memory", t->path);
        for (;;) {
            long long iid, idx;
            int r = tok_long(&s, &iid);
            if (r == -1) break;
            if (r || tok_long(&s, &idx) || iid < INT32_MIN || iid > INT32_MAX || idx < 0 || idx > INT32_MAX)
                return dn_fail(err, "%s: line %ld: track element %ld of point %lld is not IMAGE_ID POINT2D_IDX",
                               t->path, t->lineno, p->track_len, (long long)p->id);
            if (p->track_len == tcap) {
                tcap *= 2;
                int32_t *nt = realloc(p->track, tcap * 2 * sizeof *nt);
                if (!nt) return dn_fail(err, "%s: out of memory", t->path);
                p->track = nt;
            }
            p->track[2 * p->track_len] = (int32_t)iid;
            p->track[2 * p->track_len + 1] = (int32_t)idx;
            p->track_len++;
        }
        char where[32];
        snprintf(where, sizeof where, "line %ld", t->lineno);
        if (check_point(p, t->path, where, err)) return -1;
    }
    if (ferror(t->f)) return dn_fail(err, "%s: read error", t->path);
    return txt_count(t, m->n_points, "points", err);
}

int colmap_model_read_txt(const char *dir, ColmapModel *m, DnErr *err) {
    memset(m, 0, sizeof *m);
    char pc[4200], pi[4200], pp[4200];
    snprintf(pc, sizeof pc, "%s/cameras.txt", dir);
    snprintf(pi, sizeof pi, "%s/images.txt", dir);
    snprintf(pp, sizeof pp, "%s/points3D.txt", dir);
    const char *paths[3] = {pc, pi, pp};
    int (*readers[3])(Txt *, ColmapModel *, DnErr *) = {read_cameras_txt, read_images_txt, read_points_txt};
    for (int k = 0; k < 3; k++) {
        Txt t;
        if (txt_open(&t, paths[k], err)) { colmap_model_free(m); return -1; }
        int rc = readers[k](&t, m, err);
        txt_close(&t);
        if (rc) { colmap_model_free(m); return -1; }
    }
    if (check_model(m, pc, pi, pp, err)) { colmap_model_free(m); return -1; }
    return 0;
}

int colmap_model_read(const char *dir, ColmapModel *m, DnErr *err) {
    static const char *names[3] = {"cameras", "images", "points3D"};
    int nbin = 0, ntxt = 0;
    char p[4200];
    for (int k = 0; k < 3; k++) {
        snprintf(p, sizeof p, "%s/%s.bin", dir, names[k]);
        nbin += file_exists(p);
        snprintf(p, sizeof p, "%s/%s.txt", dir, names[k]);
        ntxt += file_exists(p);
    }
    memset(m, 0, sizeof *m);
    if (nbin == 3) return colmap_model_read_bin(dir, m, err);
    if (ntxt == 3) return colmap_model_read_txt(dir, m, err);
    if (nbin || ntxt)
        return dn_fail(err, "%s: incomplete COLMAP model (needs cameras, images and points3D, all .bin or all .txt)",
                       dir);
    return dn_fail(err, "%s: no COLMAP model here (cameras.bin/.txt, images.bin/.txt, points3D.bin/.txt)", dir);
}
