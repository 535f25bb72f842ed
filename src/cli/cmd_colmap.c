/* `deblur-nerf colmap`: run COLMAP on a folder of photos (or take an existing
 * model) and write an LLFF scene as LLFF's imgs2poses.py does. The scene is
 * built under a temporary name beside SCENE_DIR and renamed at the end, so a
 * failure never leaves a half-written SCENE_DIR. */
#include "cmd_colmap.h"
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include "../core/err.h"
#include "../data/colmap_to_llff.h"
#include "../io/colmap_model.h"
#include "../io/image.h"
#include "../io/npy.h"

#define PFX "deblur-nerf colmap: "
#define INSTALL_HINT "sudo apt-get install colmap"

typedef struct {
    const char *images_dir, *scene_dir, *sparse_dir, *cmp_a, *cmp_b;
    int convert, compare;
    int factor;
    const char *camera, *matcher;
    int max_image_size, max_features, threads;
    double tol_pos, tol_deg;
} Opts;

static volatile sig_atomic_t g_interrupted;
static void on_signal(int sig) { g_interrupted = sig; }

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static int is_dir(const char *p) {
    struct stat st;
    return stat(p, &st) == 0 && S_ISDIR(st.st_mode);
}
static int exists(const char *p) {
    struct stat st;
    return lstat(p, &st) == 0;
}

/* rm -r without following links. */
static void rm_rf(const char *path) {
    struct stat st;
    if (lstat(path, &st) != 0) return;
    if (S_ISDIR(st.st_mode)) {
        DIR *d = opendir(path);
        if (d) {
            struct dirent *e;
            while ((e = readdir(d))) {
                if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
                char sub[4200];
                snprintf(sub, sizeof sub, "%s/%s", path, e->d_name);
                rm_rf(sub);
            }
            closedir(d);
        }
        rmdir(path);
    } else {
        unlink(path);
    }
}

static int parse_int(const char *s, int lo, int *out) {
    char *e;
    errno = 0;
    long v = strtol(s, &e, 10);
    if (e == s || *e || errno || v < lo || v > 1000000) return -1;
    *out = (int)v;
    return 0;
}
static int parse_pos_double(const char *s, double *out) {
    char *e;
    double v = strtod(s, &e);
    if (e == s || *e || !isfinite(v) || v < 0) return -1;
    *out = v;
    return 0;
}

static int usage_err(const char *msg, const char *arg) {
    fprintf(stderr, PFX "%s%s%s (usage: colmap IMAGES_DIR SCENE_DIR [--factor N] [--camera SIMPLE_RADIAL|PINHOLE] "
                    "[--matcher exhaustive|sequential] | colmap --convert SPARSE_DIR SCENE_DIR [--images DIR] "
                    "[--factor N] | colmap --compare-poses A.npy B.npy [--tol_pos X] [--tol_deg D])\n",
            msg, arg ? " " : "", arg ? arg : "");
    return 2;
}

static int parse_opts(int argc, char **argv, Opts *o) {
    memset(o, 0, sizeof *o);
    o->camera = "SIMPLE_RADIAL";
    o->matcher = "exhaustive";
    o->factor = 1;
    o->tol_pos = 0.05;
    o->tol_deg = 2.0;
    const char *pos[2] = {NULL, NULL};
    int npos = 0;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--convert")) { o->convert = 1; continue; }
        if (!strcmp(a, "--compare-poses") || !strcmp(a, "--compare_poses")) { o->compare = 1; continue; }
        if (strncmp(a, "--", 2) != 0) {
            if (npos == 2) return usage_err("unexpected argument", a);
            pos[npos++] = a;
            continue;
        }
        if (!v) return usage_err("missing value for", a);
        i++;
        if (!strcmp(a, "--factor")) {
            if (parse_int(v, 1, &o->factor)) return usage_err("--factor needs an integer >= 1, got", v);
        } else if (!strcmp(a, "--camera")) {
            if (strcmp(v, "SIMPLE_RADIAL") && strcmp(v, "PINHOLE"))
                return usage_err("--camera takes SIMPLE_RADIAL or PINHOLE, got", v);
            o->camera = v;
        } else if (!strcmp(a, "--matcher")) {
            if (strcmp(v, "exhaustive") && strcmp(v, "sequential"))
                return usage_err("--matcher takes exhaustive or sequential, got", v);
            o->matcher = v;
        } else if (!strcmp(a, "--images")) {
            o->images_dir = v;
        } else if (!strcmp(a, "--max_image_size")) {
            if (parse_int(v, 16, &o->max_image_size)) return usage_err("--max_image_size needs an integer >= 16, got", v);
        } else if (!strcmp(a, "--max_features")) {
            if (parse_int(v, 16, &o->max_features)) return usage_err("--max_features needs an integer >= 16, got", v);
        } else if (!strcmp(a, "--threads")) {
            if (parse_int(v, 1, &o->threads)) return usage_err("--threads needs an integer >= 1, got", v);
        } else if (!strcmp(a, "--tol_pos")) {
            if (parse_pos_double(v, &o->tol_pos)) return usage_err("--tol_pos needs a number >= 0, got", v);
        } else if (!strcmp(a, "--tol_deg")) {
            if (parse_pos_double(v, &o->tol_deg)) return usage_err("--tol_deg needs a number >= 0, got", v);
        } else {
            return usage_err("unknown option", a);
        }
    }
    if (o->convert + o->compare > 1) return usage_err("--convert and --compare-poses exclude each other", NULL);
    if (npos != 2) return usage_err("expected two paths", NULL);
    if (o->compare) {
        o->cmp_a = pos[0];
        o->cmp_b = pos[1];
    } else if (o->convert) {
        o->sparse_dir = pos[0];
        o->scene_dir = pos[1];
    } else {
        if (o->images_dir) return usage_err("--images is for --convert (the photos are the first argument)", NULL);
        o->images_dir = pos[0];
        o->scene_dir = pos[1];
    }
    return 0;
}

/* ---- --compare-poses -------------------------------------------------------------- */

static int load_rows(const char *path, double **rows, int *n) {
    NpyArray a;
    DnErr err;
    if (npy_load(path, &a, &err)) {
        fprintf(stderr, PFX "%s\n", err.msg);
        return -1;
    }
    if (a.ndim != 2 || a.shape[1] != 17 || a.shape[0] < 1 || (a.dtype != NPY_F32 && a.dtype != NPY_F64)) {
        npy_free(&a);
        fprintf(stderr, PFX "%s: expected a float (N, 17) poses_bounds array\n", path);
        return -1;
    }
    *n = (int)a.shape[0];
    *rows = malloc(a.count * sizeof **rows);
    if (!*rows) { npy_free(&a); fprintf(stderr, PFX "%s: out of memory\n", path); return -1; }
    for (size_t i = 0; i < a.count; i++) {
        (*rows)[i] = npy_get(&a, i);
        if (!isfinite((*rows)[i])) {
            fprintf(stderr, PFX "%s: non-finite value in row %zu, column %zu\n", path, i / 17, i % 17);
            npy_free(&a);
            free(*rows);
            return -1;
        }
    }
    npy_free(&a);
    return 0;
}

static int run_compare(const Opts *o) {
    double *a = NULL, *b = NULL;
    int na, nb;
    if (load_rows(o->cmp_a, &a, &na)) return 2;
    if (load_rows(o->cmp_b, &b, &nb)) { free(a); return 2; }
    if (na != nb) {
        fprintf(stderr, PFX "%s has %d poses but %s has %d (rows are paired in order)\n", o->cmp_a, na, o->cmp_b, nb);
        free(a);
        free(b);
        return 2;
    }
    double rel, deg, s;
    DnErr err;
    int rc = compare_poses_bounds(a, b, na, &rel, &deg, &s, &err);
    free(a);
    free(b);
    if (rc) { fprintf(stderr, PFX "%s vs %s: %s\n", o->cmp_a, o->cmp_b, err.msg); return 2; }
    int ok = rel <= o->tol_pos && deg <= o->tol_deg;
    printf("poses      %d, A aligned onto B by a similarity (scale %.6g)\n", na, s);
    printf("position   RMS centre error %.6f of the scene size (RMS distance of B's centres from their mean)\n", rel);
    printf("rotation   max error %.4f deg\n", deg);
    printf("%s (tol_pos %g, tol_deg %g)\n", ok ? "within tolerance" : "OUT OF TOLERANCE", o->tol_pos, o->tol_deg);
    return ok ? 0 : 1;
}

/* ---- images ---------------------------------------------------------------------- */

/* The names llff.c lists: ending JPG, jpg or png (case-sensitive, as published). */
static int llff_ext(const char *f) {
    size_t n = strlen(f);
    return n >= 3 && (!strcmp(f + n - 3, "JPG") || !strcmp(f + n - 3, "jpg") || !strcmp(f + n - 3, "png"));
}
static int photo_ext(const char *f) {
    const char *d = strrchr(f, '.');
    if (!d) return 0;
    static const char *ext[] = {"jpg", "jpeg", "png", "bmp", "tif", "tiff"};
    for (size_t i = 0; i < sizeof ext / sizeof *ext; i++)
        if (!strcasecmp(d + 1, ext[i])) return 1;
    return 0;
}

/* COLMAP names may hold '/' (images in subfolders): flatten for LLFF's one folder. */
static void flat_name(const char *name, char *out, size_t cap, int force_png_stem) {
    snprintf(out, cap, "%s", name);
    for (char *p = out; *p; p++)
        if (*p == '/') *p = '_';
    if (force_png_stem) {
        char *d = strrchr(out, '.');
        if (d) *d = 0;
        strncat(out, ".png", cap - strlen(out) - 1);
    } else if (!llff_ext(out)) {
        strncat(out, ".png", cap - strlen(out) - 1);
    }
}

static int copy_file(const char *src, const char *dst, DnErr *err) {
    int in = open(src, O_RDONLY);
    if (in < 0) return dn_fail(err, "%s: cannot open: %s", src, strerror(errno));
    int out = open(dst, O_WRONLY | O_CREAT | O_EXCL, 0644);
    if (out < 0) { close(in); return dn_fail(err, "%s: cannot create: %s", dst, strerror(errno)); }
    char buf[1 << 16];
    ssize_t r;
    int rc = 0;
    while ((r = read(in, buf, sizeof buf)) > 0) {
        for (ssize_t off = 0; off < r;) {
            ssize_t w = write(out, buf + off, (size_t)(r - off));
            if (w < 0) { rc = dn_fail(err, "%s: write error: %s", dst, strerror(errno)); break; }
            off += w;
        }
        if (rc) break;
    }
    if (r < 0 && !rc) rc = dn_fail(err, "%s: read error: %s", src, strerror(errno));
    if (close(out) != 0 && !rc) rc = dn_fail(err, "%s: write error: %s", dst, strerror(errno));
    close(in);
    return rc;
}

/* f x f box average (remainder rows/columns dropped, as LLFF's minify_v0). */
static float *box_down(const float *rgb, int W, int H, int f, int *w2, int *h2) {
    int w = W / f, h = H / f;
    float *o = malloc((size_t)w * h * 3 * sizeof *o);
    if (!o) return NULL;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++)
            for (int c = 0; c < 3; c++) {
                double s = 0;
                for (int dy = 0; dy < f; dy++)
                    for (int dx = 0; dx < f; dx++) s += rgb[((size_t)(y * f + dy) * W + (x * f + dx)) * 3 + c];
                o[((size_t)y * w + x) * 3 + c] = (float)(s / ((double)f * f));
            }
    *w2 = w;
    *h2 = h;
    return o;
}

/* Names must sort (strcmp, as llff.c lists them) in the poses' order. */
static int check_order(char **names, int n, const char *dir, DnErr *err) {
    for (int i = 1; i < n; i++)
        if (strcmp(names[i - 1], names[i]) >= 0)
            return dn_fail(err, "%s: output names %s and %s would not list in the poses' order (rename the photos)",
                           dir, names[i - 1], names[i]);
    return 0;
}

/* images/ (originals, or PNG where llff.c would not list the name) and, for
 * factor > 1, images_<factor>/ box-downscaled PNGs. -2: the photos are bad
 * input (missing, undecodable, not the camera's size, names out of order). */
static int write_images(const char *src_dir, const LlffPoses *lp, int factor, const char *dst, DnErr *err) {
    int n = lp->n, rc = -1;
    char **o1 = calloc((size_t)n, sizeof *o1), **of = calloc((size_t)n, sizeof *of);
    char d1[4200], df[4200], sp[8400], dp[8400];
    if (!o1 || !of) { free(o1); free(of); return dn_fail(err, "out of memory"); }
    for (int i = 0; i < n; i++) {
        char b[4096];
        flat_name(lp->names[i], b, sizeof b, 0);
        o1[i] = strdup(b);
        flat_name(lp->names[i], b, sizeof b, 1);
        of[i] = strdup(b);
        if (!o1[i] || !of[i]) { dn_fail(err, "out of memory"); goto done; }
    }
    snprintf(d1, sizeof d1, "%s/images", dst);
    snprintf(df, sizeof df, "%s/images_%d", dst, factor);
    if (check_order(o1, n, d1, err) || (factor > 1 && check_order(of, n, df, err))) { rc = -2; goto done; }
    if (mkdir(d1, 0755) || (factor > 1 && mkdir(df, 0755))) {
        dn_fail(err, "%s: cannot create image folders: %s", dst, strerror(errno));
        goto done;
    }
    for (int i = 0; i < n; i++) {
        snprintf(sp, sizeof sp, "%s/%s", src_dir, lp->names[i]);
        int w, h;
        if (!exists(sp)) {
            dn_fail(err, "%s: registered image is missing", sp);
            rc = -2;
            goto done;
        }
        if (image_info(sp, &w, &h, err) != 0) {
            rc = -2;
            goto done;
        }
        if (w != lp->width || h != lp->height) {
            dn_fail(err, "%s: image is %dx%d but its COLMAP camera is %ldx%ld", sp, w, h, lp->width, lp->height);
            rc = -2;
            goto done;
        }
        snprintf(dp, sizeof dp, "%s/%s", d1, o1[i]);
        float *rgb = NULL;
        int need_pixels = factor > 1 || !llff_ext(lp->names[i]);
        if (need_pixels && image_load(sp, 0, &rgb, &w, &h, err)) goto done;
        int r = llff_ext(lp->names[i]) ? copy_file(sp, dp, err) : image_save_png(dp, rgb, w, h, err);
        if (!r && factor > 1) {
            int w2, h2;
            float *small = box_down(rgb, w, h, factor, &w2, &h2);
            if (!small) r = dn_fail(err, "%s: out of memory", sp);
            else {
                snprintf(dp, sizeof dp, "%s/%s", df, of[i]);
                r = image_save_png(dp, small, w2, h2, err);
                free(small);
            }
        }
        free(rgb);
        if (r) goto done;
    }
    rc = 0;
done:
    for (int i = 0; i < n; i++) {
        free(o1[i]);
        free(of[i]);
    }
    free(o1);
    free(of);
    return rc;
}

/* ---- the model -------------------------------------------------------------------- */

static int has_model_files(const char *dir) {
    char p[8400];
    snprintf(p, sizeof p, "%s/images.bin", dir);
    if (exists(p)) return 1;
    snprintf(p, sizeof p, "%s/images.txt", dir);
    return exists(p);
}

/* dir itself, or (COLMAP's sparse/ with 0/, 1/, ...) its subfolder model with
 * the most registered images. */
static int read_best_model(const char *dir, ColmapModel *m, char *chosen, size_t cap, int *n_models, DnErr *err) {
    *n_models = 0;
    if (has_model_files(dir)) {
        snprintf(chosen, cap, "%s", dir);
        *n_models = 1;
        return colmap_model_read(dir, m, err);
    }
    DIR *d = opendir(dir);
    if (!d) return dn_fail(err, "%s: cannot open: %s", dir, strerror(errno));
    struct dirent *e;
    char **subs = NULL;
    int ns = 0;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.') continue;
        char p[4200];
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        if (!is_dir(p) || !has_model_files(p)) continue;
        char **nsubs = realloc(subs, (size_t)(ns + 1) * sizeof *subs);
        if (!nsubs) break;
        subs = nsubs;
        subs[ns++] = strdup(p);
    }
    closedir(d);
    if (!ns) { free(subs); return dn_fail(err, "%s: no COLMAP model here or in its subfolders", dir); }
    int best = -1, rc = 0;
    memset(m, 0, sizeof *m);
    for (int i = 0; i < ns; i++) {
        ColmapModel t;
        if (!subs[i] || colmap_model_read(subs[i], &t, err)) { rc = -1; break; }
        if (best < 0 || t.n_images > m->n_images ||
            (t.n_images == m->n_images && strcmp(subs[i], subs[best]) < 0)) {
            colmap_model_free(m);
            *m = t;
            best = i;
        } else {
            colmap_model_free(&t);
        }
    }
    if (!rc) {
        snprintf(chosen, cap, "%s", subs[best]);
        *n_models = ns;
    } else {
        colmap_model_free(m);
    }
    for (int i = 0; i < ns; i++) free(subs[i]);
    free(subs);
    return rc;
}

static void print_notes(const char *notes) {
    const char *p = notes;
    while (*p) {
        const char *nl = strchr(p, '\n');
        int len = nl ? (int)(nl - p) : (int)strlen(p);
        printf("note       %.*s\n", len, p);
        p += len + (nl ? 1 : 0);
    }
}

/* poses_bounds.npy (float64, as LLFF's np.save) into dir. */
static int save_rows(const char *dir, const LlffPoses *lp, DnErr *err) {
    char p[4400];
    snprintf(p, sizeof p, "%s/poses_bounds.npy", dir);
    long shape[2] = {lp->n, 17};
    return npy_save(p, NPY_F64, 2, shape, lp->rows, err);
}

/* A temporary folder beside path: <parent>/.<base>.tmp-XXXXXX. */
static int make_temp_beside(const char *path, char *out, size_t cap) {
    char buf[4096];
    snprintf(buf, sizeof buf, "%s", path);
    size_t n = strlen(buf);
    while (n > 1 && buf[n - 1] == '/') buf[--n] = 0;
    char *slash = strrchr(buf, '/');
    const char *base = slash ? slash + 1 : buf;
    if (slash == buf) snprintf(out, cap, "/.%s.tmp-XXXXXX", base);
    else if (slash) {
        *slash = 0;
        snprintf(out, cap, "%s/.%s.tmp-XXXXXX", buf, base);
    } else {
        snprintf(out, cap, ".%s.tmp-XXXXXX", base);
    }
    return mkdtemp(out) ? 0 : -1;
}

static int finish_scene(const char *tmp, const char *scene) {
    if (rename(tmp, scene) != 0) {
        fprintf(stderr, PFX "%s: cannot rename the finished scene %s into place: %s\n", scene, tmp, strerror(errno));
        rm_rf(tmp);
        return 1;
    }
    return 0;
}

/* ---- --convert -------------------------------------------------------------------- */

static int run_convert(const Opts *o) {
    DnErr err;
    ColmapModel m;
    char chosen[4200];
    int nmodels;
    if (o->factor > 1 && !o->images_dir)
        return usage_err("--factor with --convert needs --images DIR (the photos to downscale)", NULL);
    if (!is_dir(o->sparse_dir)) { fprintf(stderr, PFX "%s: no such directory\n", o->sparse_dir); return 2; }
    if (o->images_dir && !is_dir(o->images_dir)) {
        fprintf(stderr, PFX "%s: no such directory\n", o->images_dir);
        return 2;
    }
    int in_place = is_dir(o->scene_dir) && !o->images_dir;
    if (exists(o->scene_dir) && !in_place) {
        fprintf(stderr, PFX "%s: already exists (remove it, or name a new scene folder)\n", o->scene_dir);
        return 2;
    }
    if (read_best_model(o->sparse_dir, &m, chosen, sizeof chosen, &nmodels, &err)) {
        fprintf(stderr, PFX "%s\n", err.msg);
        return 2;
    }
    LlffPoses lp;
    if (colmap_to_llff(&m, chosen, &lp, &err)) {
        colmap_model_free(&m);
        fprintf(stderr, PFX "%s\n", err.msg);
        return 2;
    }
    long npts = m.n_points;
    int is_bin = m.is_binary;
    colmap_model_free(&m);
    printf("model      %s (%s, %d images, %ld points%s)\n", chosen, is_bin ? "binary" : "text", lp.n, npts,
           nmodels > 1 ? ", the largest of several" : "");
    printf("camera     %ldx%ld, focal %.4f px\n", lp.width, lp.height, lp.focal);
    print_notes(lp.notes);
    int rc = 0;
    if (in_place) {
        if (save_rows(o->scene_dir, &lp, &err)) { fprintf(stderr, PFX "%s\n", err.msg); rc = 1; }
        else printf("wrote      %s/poses_bounds.npy (%d views; the scene's images/ must hold the same %d photos)\n",
                    o->scene_dir, lp.n, lp.n);
    } else {
        char tmp[4200];
        if (make_temp_beside(o->scene_dir, tmp, sizeof tmp)) {
            fprintf(stderr, PFX "%s: cannot create a temporary folder beside it: %s\n", o->scene_dir, strerror(errno));
            llff_poses_free(&lp);
            return 1;
        }
        int wr = save_rows(tmp, &lp, &err);
        if (!wr && o->images_dir) wr = write_images(o->images_dir, &lp, o->factor, tmp, &err);
        if (wr) {
            fprintf(stderr, PFX "%s\n", err.msg);
            rm_rf(tmp);
            rc = wr == -2 ? 2 : 1;
        } else if (!(rc = finish_scene(tmp, o->scene_dir))) {
            printf("wrote      %s: poses_bounds.npy (%d views)%s", o->scene_dir, lp.n, o->images_dir ? ", images/" : "");
            if (o->images_dir && o->factor > 1) printf(", images_%d/", o->factor);
            printf("%s\n", o->images_dir ? "" : " (no --images: add the photos as images/)");
        }
    }
    llff_poses_free(&lp);
    return rc;
}

/* ---- the full pipeline -------------------------------------------------------------- */

static int find_colmap(char *out, size_t cap) {
    const char *path = getenv("PATH");
    if (!path) return -1;
    const char *p = path;
    while (*p) {
        const char *c = strchr(p, ':');
        size_t len = c ? (size_t)(c - p) : strlen(p);
        if (len) {
            snprintf(out, cap, "%.*s/colmap", (int)len, p);
            struct stat st;
            if (stat(out, &st) == 0 && S_ISREG(st.st_mode) && access(out, X_OK) == 0) return 0;
        }
        p += len + (c ? 1 : 0);
    }
    return -1;
}

/* Runs argv (argv[0] = the colmap path) with stdout and stderr into logfd. */
static int run_tool(char *const *argv, int logfd, const char *what, const char *logpath) {
    dprintf(logfd, "\n$");
    for (int i = 0; argv[i]; i++) dprintf(logfd, " %s", argv[i]);
    dprintf(logfd, "\n");
    printf("colmap     %s ... ", what);
    fflush(stdout);
    double t0 = now_s();
    pid_t pid = fork();
    if (pid < 0) {
        printf("\n");
        fprintf(stderr, PFX "cannot start colmap: %s\n", strerror(errno));
        return -1;
    }
    if (pid == 0) {
        dup2(logfd, 1);
        dup2(logfd, 2);
        int nul = open("/dev/null", O_RDONLY);
        if (nul >= 0) dup2(nul, 0);
        execv(argv[0], argv);
        dprintf(logfd, "cannot run %s: %s\n", argv[0], strerror(errno));
        _exit(127);
    }
    int st;
    for (;;) {
        pid_t r = waitpid(pid, &st, 0);
        if (r == pid) break;
        if (r < 0 && errno == EINTR) {
            if (g_interrupted) kill(pid, SIGTERM);
            continue;
        }
        printf("\n");
        fprintf(stderr, PFX "waiting for colmap: %s\n", strerror(errno));
        return -1;
    }
    if (g_interrupted) {
        printf("interrupted\n");
        return -1;
    }
    if (!WIFEXITED(st) || WEXITSTATUS(st) != 0) {
        printf("failed\n");
        if (WIFEXITED(st))
            fprintf(stderr, PFX "colmap %s failed (exit status %d); see %s\n", what, WEXITSTATUS(st), logpath);
        else
            fprintf(stderr, PFX "colmap %s was killed by signal %d; see %s\n", what, WTERMSIG(st), logpath);
        return -1;
    }
    printf("%.1f s\n", now_s() - t0);
    return 0;
}

/* Photos COLMAP will read (relative names, recursive, as its ImageReader). */
static int list_photos(const char *root, const char *rel, char ***names, int *n, int *cap) {
    char p[4200];
    snprintf(p, sizeof p, "%s%s%s", root, *rel ? "/" : "", rel);
    DIR *d = opendir(p);
    if (!d) return -1;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.') continue;
        char r[4200], full[8400];
        snprintf(r, sizeof r, "%s%s%s", rel, *rel ? "/" : "", e->d_name);
        snprintf(full, sizeof full, "%s/%s", root, r);
        if (is_dir(full)) {
            list_photos(root, r, names, n, cap);
            continue;
        }
        if (!photo_ext(e->d_name)) continue;
        if (*n == *cap) {
            *cap = *cap ? 2 * *cap : 64;
            char **nn = realloc(*names, (size_t)*cap * sizeof *nn);
            if (!nn) break;
            *names = nn;
        }
        (*names)[(*n)++] = strdup(r);
    }
    closedir(d);
    return 0;
}
static int cmp_str(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

/* Moves the log out of the work folder before it is removed. */
static void keep_log(const char *log) {
    const char *td = getenv("TMPDIR");
    char dst[4200];
    snprintf(dst, sizeof dst, "%s/deblur-nerf-colmap-XXXXXX", td && *td ? td : "/tmp");
    int fd = mkstemp(dst);
    DnErr err;
    if (fd < 0) return;
    close(fd);
    unlink(dst);
    if (rename(log, dst) == 0 || copy_file(log, dst, &err) == 0)
        fprintf(stderr, PFX "colmap's output is in %s\n", dst);
}

static int run_pipeline(const Opts *o) {
    char colmap[4200];
    if (find_colmap(colmap, sizeof colmap)) {
        fprintf(stderr, PFX "the colmap program is not installed (install it with: %s)\n", INSTALL_HINT);
        return 2;
    }
    if (!is_dir(o->images_dir)) { fprintf(stderr, PFX "%s: no such directory\n", o->images_dir); return 2; }
    if (exists(o->scene_dir)) {
        fprintf(stderr, PFX "%s: already exists (remove it, or name a new scene folder)\n", o->scene_dir);
        return 2;
    }
    char **photos = NULL;
    int nph = 0, cap = 0;
    list_photos(o->images_dir, "", &photos, &nph, &cap);
    if (nph < 2) {
        fprintf(stderr, PFX "%s: found %d photos (jpg, png, tif, bmp); COLMAP needs at least 2\n", o->images_dir, nph);
        for (int i = 0; i < nph; i++) free(photos[i]);
        free(photos);
        return 2;
    }
    qsort(photos, (size_t)nph, sizeof *photos, cmp_str);

    char tmp[4200], db[4300], sparse[4300], log[4300];
    if (make_temp_beside(o->scene_dir, tmp, sizeof tmp)) {
        fprintf(stderr, PFX "%s: cannot create a temporary folder beside it: %s\n", o->scene_dir, strerror(errno));
        for (int i = 0; i < nph; i++) free(photos[i]);
        free(photos);
        return 1;
    }
    snprintf(db, sizeof db, "%s/database.db", tmp);
    snprintf(sparse, sizeof sparse, "%s/sparse", tmp);
    snprintf(log, sizeof log, "%s/colmap.log", tmp);
    int rc = 1, logfd = open(log, O_WRONLY | O_CREAT | O_TRUNC | O_APPEND, 0644);
    ColmapModel m;
    memset(&m, 0, sizeof m);
    LlffPoses lp;
    memset(&lp, 0, sizeof lp);
    struct sigaction sa, old_int, old_term;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal; /* no SA_RESTART: waitpid returns on Ctrl-C and we clean up */
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &old_int);
    sigaction(SIGTERM, &sa, &old_term);
    if (logfd < 0 || mkdir(sparse, 0755)) {
        fprintf(stderr, PFX "%s: cannot write: %s\n", tmp, strerror(errno));
        goto fail;
    }
    printf("photos     %d in %s\n", nph, o->images_dir);

    char thr[16] = "-1", mis[16], mnf[16];
    if (o->threads) snprintf(thr, sizeof thr, "%d", o->threads);
    snprintf(mis, sizeof mis, "%d", o->max_image_size);
    snprintf(mnf, sizeof mnf, "%d", o->max_features);
    char *fe[32] = {colmap, "feature_extractor", "--database_path", db, "--image_path", (char *)o->images_dir,
                    "--ImageReader.single_camera", "1", "--ImageReader.camera_model", (char *)o->camera,
                    "--SiftExtraction.use_gpu", "0", "--SiftExtraction.num_threads", thr};
    int k = 14;
    if (o->max_image_size) fe[k++] = "--SiftExtraction.max_image_size", fe[k++] = mis;
    if (o->max_features) fe[k++] = "--SiftExtraction.max_num_features", fe[k++] = mnf;
    fe[k] = NULL;
    char matcher[32];
    snprintf(matcher, sizeof matcher, "%s_matcher", o->matcher);
    char *ma[] = {colmap, matcher, "--database_path", db, "--SiftMatching.use_gpu", "0",
                  "--SiftMatching.num_threads", thr, NULL};
    /* LLFF's mapper settings (init_min_tri_angle 4 suits forward-facing captures) */
    char *mp[] = {colmap, "mapper", "--database_path", db, "--image_path", (char *)o->images_dir, "--output_path",
                  sparse, "--Mapper.num_threads", thr, "--Mapper.init_min_tri_angle", "4",
                  "--Mapper.extract_colors", "0", NULL};
    double t0 = now_s();
    if (run_tool(fe, logfd, "feature_extractor", log) || run_tool(ma, logfd, matcher, log) ||
        run_tool(mp, logfd, "mapper", log))
        goto fail;
    printf("colmap     %.1f s in all\n", now_s() - t0);

    DnErr err;
    char chosen[4300];
    int nmodels;
    if (read_best_model(sparse, &m, chosen, sizeof chosen, &nmodels, &err)) {
        if (strstr(err.msg, "no COLMAP model"))
            fprintf(stderr, PFX "COLMAP registered none of the %d photos (no model); blurry images often fail to "
                            "register: try --matcher exhaustive, fewer or sharper views\n", nph);
        else
            fprintf(stderr, PFX "%s\n", err.msg);
        goto fail;
    }
    if (colmap_to_llff(&m, chosen, &lp, &err)) {
        fprintf(stderr, PFX "%s\n", err.msg);
        goto fail;
    }
    printf("model      sparse/%s: %d of %d photos registered, %ld points%s\n", strrchr(chosen, '/') + 1, lp.n, nph,
           m.n_points, nmodels > 1 ? " (the largest of several models)" : "");
    printf("camera     %s %ldx%ld, focal %.4f px\n", o->camera, lp.width, lp.height, lp.focal);
    print_notes(lp.notes);
    if (lp.n < nph) {
        printf("unregistered %d:", nph - lp.n);
        for (int i = 0; i < nph; i++) {
            char **hit = bsearch(&photos[i], lp.names, (size_t)lp.n, sizeof *lp.names, cmp_str);
            if (!hit) printf(" %s", photos[i]);
        }
        printf("\nwarning    COLMAP could not register %d of %d photos. Blurry images often fail to register; %s. "
               "The scene contains only the %d registered images.\n",
               nph - lp.n, nph,
               strcmp(o->matcher, "exhaustive") ? "try --matcher exhaustive, or fewer or sharper views"
                                                : "try fewer or sharper views",
               lp.n);
    }
    if (save_rows(tmp, &lp, &err) || write_images(o->images_dir, &lp, o->factor, tmp, &err)) {
        fprintf(stderr, PFX "%s\n", err.msg);
        goto fail;
    }
    unlink(db); /* the features database is large and only COLMAP reads it */
    close(logfd);
    logfd = -1;
    if (finish_scene(tmp, o->scene_dir)) goto done_nolog;
    char down[32] = "";
    if (o->factor > 1) snprintf(down, sizeof down, ", images_%d/", o->factor);
    printf("wrote      %s: poses_bounds.npy (%d views), images/%s, sparse/, colmap.log\n", o->scene_dir, lp.n, down);
    if (o->factor > 1) printf("train with --datadir %s --dataset_type llff --factor %d\n", o->scene_dir, o->factor);
    else printf("train with --datadir %s --dataset_type llff --factor 0\n", o->scene_dir);
    rc = 0;
    goto done_nolog;
fail:
    if (logfd >= 0) close(logfd);
    logfd = -1;
    if (exists(log)) keep_log(log);
    rm_rf(tmp);
    if (g_interrupted) rc = 130;
done_nolog:
    sigaction(SIGINT, &old_int, NULL);
    sigaction(SIGTERM, &old_term, NULL);
    colmap_model_free(&m);
    llff_poses_free(&lp);
    for (int i = 0; i < nph; i++) free(photos[i]);
    free(photos);
    return rc;
}

int cmd_colmap(int argc, char **argv) {
    int skip = argc >= 2 && !strcmp(argv[1], "colmap") ? 2 : 1;
    Opts o;
    if (parse_opts(argc - skip, argv + skip, &o)) return 2;
    setvbuf(stdout, NULL, _IOLBF, 0);
    if (o.compare) return run_compare(&o);
    if (o.convert) return run_convert(&o);
    return run_pipeline(&o);
}
