/* LLFF loader, following the published load_llff_data (recenter=True,
 * bd_factor=0.75, spherify as configured, path_epi=False) but in double throughout.
 * The published code rounds poses/bounds to float32 after the reorder; we do
 * not (differences are ~1e-7 relative). */
#include "llff.h"
#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../core/cmp.h"
#include "../io/image.h"
#include "../io/npy.h"
#include "scene_folder.h"

#define LLFF_PI 3.14159265358979323846

/* Published filter: f.endswith('JPG') or 'jpg' or 'png' (case-sensitive, no dot). */
static int is_image_name(const char *f) {
    size_t n = strlen(f);
    if (n < 3) return 0;
    const char *e = f + n - 3;
    return !strcmp(e, "JPG") || !strcmp(e, "jpg") || !strcmp(e, "png");
}

/* Python sorts str by code point; strcmp on UTF-8 bytes gives the same order. */
static int cmp_name(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

static void free_names(char **names, int n) {
    if (!names) return;
    for (int i = 0; i < n; i++) free(names[i]);
    free(names);
}

/* Sorted image file names of dir; *count set. */
static int list_images(const char *dir, char ***out, int *count, DnErr *err) {
    DIR *d = opendir(dir);
    if (!d) return dn_fail(err, "%s: cannot open image directory", dir);
    int n = 0, cap = 64;
    char **names = malloc(cap * sizeof *names);
    if (!names) { closedir(d); return dn_fail(err, "%s: out of memory", dir); }
    struct dirent *e;
    while ((e = readdir(d))) {
        if (!is_image_name(e->d_name)) continue;
        if (n == cap) {
            cap *= 2;
            char **nn = realloc(names, cap * sizeof *names);
            if (!nn) { free_names(names, n); closedir(d); return dn_fail(err, "%s: out of memory", dir); }
            names = nn;
        }
        names[n] = strdup(e->d_name);
        if (!names[n]) { free_names(names, n); closedir(d); return dn_fail(err, "%s: out of memory", dir); }
        n++;
    }
    closedir(d);
    qsort(names, n, sizeof *names, cmp_name);
    *out = names;
    *count = n;
    return 0;
}

static void normalize(double *v) {
    double n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    v[0] /= n; v[1] /= n; v[2] /= n;
}

static void cross(const double *a, const double *b, double *c) {
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* Published viewmatrix(z, up, pos): columns [normalize(up x z') , z' x vec0, z', pos]. */
static void viewmatrix(const double *z, const double *up, const double *pos, double *m /* 3x4 */) {
    double v2[3] = {z[0], z[1], z[2]}, v0[3], v1[3];
    normalize(v2);
    cross(up, v2, v0);
    normalize(v0);
    cross(v2, v0, v1);
    normalize(v1);
    for (int r = 0; r < 3; r++) {
        m[r * 4 + 0] = v0[r];
        m[r * 4 + 1] = v1[r];
        m[r * 4 + 2] = v2[r];
        m[r * 4 + 3] = pos[r];
    }
}

/* Published poses_avg: centre = mean translation, z = normalize(sum z axes), up = sum y axes. */
static void poses_avg(const double *poses, int n, double *c2w) {
    double c[3] = {0, 0, 0}, z[3] = {0, 0, 0}, up[3] = {0, 0, 0};
    for (int i = 0; i < n; i++)
        for (int r = 0; r < 3; r++) {
            const double *p = poses + i * 12 + r * 4;
            c[r] += p[3];
            z[r] += p[2];
            up[r] += p[1];
        }
    for (int r = 0; r < 3; r++) c[r] /= n;
    normalize(z);
    viewmatrix(z, up, c, c2w);
}

/* Published spherify_poses: the point nearest to all optical axes becomes the
 * origin, the mean direction from it to the cameras the z axis, the cameras'
 * RMS distance 1 (bounds scaled alike); the render path is a circle of 120
 * poses (np.linspace(0, 2 pi, 120), both ends included) at the cameras' mean
 * height, looking at the origin. Returns -1 when the optical axes are all
 * parallel (no nearest point). */
static int spherify_poses(double *poses, double *bds, int n, double *render /* 120 x 12 */) {
    /* min_line_dist: inv(mean(A^T A)) mean(A o), A = I - d d^T */
    double M[9] = {0}, b[3] = {0};
    for (int i = 0; i < n; i++) {
        const double *q = poses + i * 12;
        double d[3] = {q[2], q[6], q[10]}, o[3] = {q[3], q[7], q[11]}, A[9], Ao[3] = {0, 0, 0};
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++) A[r * 3 + c] = (r == c) - d[r] * d[c];
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++) {
                double v = 0;
                for (int k = 0; k < 3; k++) v += A[k * 3 + r] * A[k * 3 + c];
                M[r * 3 + c] += v / n;
                Ao[r] += A[r * 3 + c] * o[c];
            }
        for (int r = 0; r < 3; r++) b[r] += Ao[r] / n;
    }
    double det = M[0] * (M[4] * M[8] - M[5] * M[7]) - M[1] * (M[3] * M[8] - M[5] * M[6]) +
                 M[2] * (M[3] * M[7] - M[4] * M[6]);
    double tr = M[0] + M[4] + M[8];
    if (!(fabs(det) > 1e-12 * tr * tr * tr)) return -1;
    double inv[9] = {(M[4] * M[8] - M[5] * M[7]) / det, (M[2] * M[7] - M[1] * M[8]) / det,
                     (M[1] * M[5] - M[2] * M[4]) / det, (M[5] * M[6] - M[3] * M[8]) / det,
                     (M[0] * M[8] - M[2] * M[6]) / det, (M[2] * M[3] - M[0] * M[5]) / det,
                     (M[3] * M[7] - M[4] * M[6]) / det, (M[1] * M[6] - M[0] * M[7]) / det,
                     (M[0] * M[4] - M[1] * M[3]) / det};
    double center[3];
    for (int r = 0; r < 3; r++) center[r] = inv[r * 3] * b[0] + inv[r * 3 + 1] * b[1] + inv[r * 3 + 2] * b[2];

    double up[3] = {0, 0, 0};
    for (int i = 0; i < n; i++)
        for (int r = 0; r < 3; r++) up[r] += (poses[i * 12 + r * 4 + 3] - center[r]) / n;
    double vec0[3] = {up[0], up[1], up[2]}, vec1[3], vec2[3], t[3] = {.1, .2, .3};
    normalize(vec0);
    cross(t, vec0, vec1);
    normalize(vec1);
    cross(vec0, vec1, vec2);
    normalize(vec2);
    /* poses = inv([vec1 vec2 vec0 | center]) @ poses; the rotation is orthonormal */
    const double *R[3] = {vec1, vec2, vec0};
    double ss = 0;
    for (int i = 0; i < n; i++) {
        double *q = poses + i * 12, out[12];
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 4; c++) {
                double v = 0;
                for (int k = 0; k < 3; k++) v += R[r][k] * (q[k * 4 + c] - (c == 3 ? center[k] : 0));
                out[r * 4 + c] = v;
            }
        memcpy(q, out, sizeof out);
        ss += q[3] * q[3] + q[7] * q[7] + q[11] * q[11];
    }
    double rad = sqrt(ss / n), sc = 1.0 / rad;
    double centroid[3] = {0, 0, 0};
    for (int i = 0; i < n; i++) {
        for (int r = 0; r < 3; r++) {
            poses[i * 12 + r * 4 + 3] *= sc;
            centroid[r] += poses[i * 12 + r * 4 + 3] / n;
        }
        bds[i * 2] *= sc;
        bds[i * 2 + 1] *= sc;
    }
    rad *= sc;
    const double zh = centroid[2], radcircle = sqrt(rad * rad - zh * zh);
    for (int j = 0; j < 120; j++) {
        double th = 2.0 * LLFF_PI * j / 119.0;
        /* published: vec2 = o, vec0 = vec2 x (0, 0, -1), vec1 = vec2 x vec0; that is
         * viewmatrix(o, up = (0, 0, 1), o) */
        double o[3] = {radcircle * cos(th), radcircle * sin(th), zh}, upv[3] = {0, 0, 1.0};
        viewmatrix(o, upv, o, render + j * 12);
    }
    return 0;
}

/* Reads poses_bounds.npy into raw (n x 17 doubles). */
static int read_poses_bounds(const char *path, double **raw, int *n_out, DnErr *err) {
    NpyArray a;
    if (npy_load(path, &a, err) != 0) return -1;
    if (a.dtype != NPY_F32 && a.dtype != NPY_F64) {
        npy_free(&a);
        return dn_fail(err, "%s: expected float32 or float64 data", path);
    }
    if (a.ndim != 2 || a.shape[1] != 17) {
        char shp[128] = "";
        size_t k = 0;
        for (int i = 0; i < a.ndim && k < sizeof shp - 24; i++)
            k += snprintf(shp + k, sizeof shp - k, i ? ", %ld" : "%ld", a.shape[i]);
        npy_free(&a);
        return dn_fail(err, "%s: expected shape (N, 17), got (%s)", path, shp);
    }
    int n = (int)a.shape[0];
    if (n < 1) { npy_free(&a); return dn_fail(err, "%s: no poses", path); }
    double *r = malloc((size_t)n * 17 * sizeof *r);
    if (!r) { npy_free(&a); return dn_fail(err, "%s: out of memory", path); }
    for (size_t i = 0; i < (size_t)n * 17; i++) r[i] = npy_get(&a, i);
    npy_free(&a);
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < 17; j++)
            if (!isfinite(r[i * 17 + j])) {
                free(r);
                return dn_fail(err, "%s: non-finite value in row %d, column %d", path, i, j);
            }
        if (!(r[i * 17 + 15] > 0) || !(r[i * 17 + 16] > 0)) {
            double nb = r[i * 17 + 15], fb = r[i * 17 + 16];
            free(r);
            return dn_fail(err, "%s: bounds of row %d must be positive (got %g, %g)", path, i, nb, fb);
        }
        if (!(r[i * 17 + 14] > 0)) { /* hwf's focal: rays would divide by it */
            double fo = r[i * 17 + 14];
            free(r);
            return dn_fail(err, "%s: focal length of row %d (column 14) must be positive (got %g)", path, i, fo);
        }
    }
    *raw = r;
    *n_out = n;
    return 0;
}

/* Image directory for a factor: images_<f>/; for factor 0 or 1 images_1/ if present, else images/. */
static int pick_image_dir(const char *datadir, int factor, char *out, size_t cap, DnErr *err) {
    if (factor <= 1) {
        snprintf(out, cap, "%s/images_1", datadir);
        if (fs_is_dir(out)) return 0;
        snprintf(out, cap, "%s/images", datadir);
        if (fs_is_dir(out)) return 0;
        return dn_fail(err, "%s: neither images_1/ nor images/ exists", datadir);
    }
    snprintf(out, cap, "%s/images_%d", datadir, factor);
    if (!fs_is_dir(out))
        return dn_fail(err, "%s: no such directory (downscaled images are not generated; make images_%d/ first)",
                       out, factor);
    return 0;
}

void scene_free(Scene *s) {
    if (!s) return;
    free(s->poses);
    free(s->bds);
    free(s->images);
    free_names(s->names, s->n);
    free(s->render_poses);
    free(s->i_train);
    free(s->i_test);
    memset(s, 0, sizeof *s);
}

int llff_load(const char *datadir, const LlffOptions *opt, Scene *s, DnErr *err) {
    memset(s, 0, sizeof *s);
    if (opt->factor < 0) return dn_fail(err, "%s: factor must be >= 0 (got %d)", datadir, opt->factor);
    if (opt->llffhold <= 0) return dn_fail(err, "%s: llffhold must be > 0 (got %d)", datadir, opt->llffhold);
    if (!fs_is_dir(datadir)) return dn_fail(err, "%s: no such directory", datadir);

    char path[8192], imgdir[4096];
    snprintf(path, sizeof path, "%s/poses_bounds.npy", datadir);
    double *raw = NULL;
    int n = 0;
    if (read_poses_bounds(path, &raw, &n, err) != 0) return -1;
    if (pick_image_dir(datadir, opt->factor, imgdir, sizeof imgdir, err) != 0) { free(raw); return -1; }

    char **names = NULL;
    int nimg = 0;
    if (list_images(imgdir, &names, &nimg, err) != 0) { free(raw); return -1; }
    if (nimg != n) {
        free(raw);
        free_names(names, nimg);
        return dn_fail(err, "%s: %d images but poses_bounds.npy has %d poses", imgdir, nimg, n);
    }
    s->n = n;
    s->names = names;

    /* Images (all the same size as the first; H, W come from it, not from the npy). */
    int ninload = opt->load_images ? n : 1;
    for (int i = 0; i < ninload; i++) {
        float *rgb = NULL;
        int W = 0, H = 0;
        snprintf(path, sizeof path, "%s/%s", imgdir, names[i]);
        if (image_load(path, 0, &rgb, &W, &H, err) != 0) goto fail;
        if (i == 0) {
            s->H = H;
            s->W = W;
            if (opt->load_images) {
                s->images = malloc((size_t)n * H * W * 3 * sizeof(float));
                if (!s->images) { free(rgb); dn_fail(err, "%s: out of memory", imgdir); goto fail; }
            }
        } else if (W != s->W || H != s->H) {
            free(rgb);
            dn_fail(err, "%s: image is %dx%d but %s is %dx%d", path, W, H, names[0], s->W, s->H);
            goto fail;
        }
        if (s->images) memcpy(s->images + (size_t)i * H * W * 3, rgb, (size_t)H * W * 3 * sizeof(float));
        free(rgb);
    }
    /* The published code divides focal by factor (factor None -> 1); factor 0 means full size here. */
    s->focal = raw[14] / (opt->factor > 1 ? opt->factor : 1);

    /* Axis reorder [c1, -c0, c2, c3] of each 3x5 pose, and bounds. */
    s->poses = malloc((size_t)n * 12 * sizeof(double));
    s->bds = malloc((size_t)n * 2 * sizeof(double));
    if (!s->poses || !s->bds) { dn_fail(err, "%s: out of memory", datadir); goto fail; }
    double bmin = INFINITY, bmax = -INFINITY;
    for (int i = 0; i < n; i++) {
        const double *p = raw + i * 17;
        double *q = s->poses + i * 12;
        for (int r = 0; r < 3; r++) {
            q[r * 4 + 0] = p[r * 5 + 1];
            q[r * 4 + 1] = -p[r * 5 + 0];
            q[r * 4 + 2] = p[r * 5 + 2];
            q[r * 4 + 3] = p[r * 5 + 3];
        }
        s->bds[i * 2] = p[15];
        s->bds[i * 2 + 1] = p[16];
        for (int k = 0; k < 2; k++) {
            if (s->bds[i * 2 + k] < bmin) bmin = s->bds[i * 2 + k];
            if (s->bds[i * 2 + k] > bmax) bmax = s->bds[i * 2 + k];
        }
    }
    free(raw);
    raw = NULL;

    /* Rescale so that the nearest bound is 1 / bd_factor. */
    double sc = 1.0 / (bmin * 0.75);
    for (int i = 0; i < n; i++) {
        for (int r = 0; r < 3; r++) s->poses[i * 12 + r * 4 + 3] *= sc;
        s->bds[i * 2] *= sc;
        s->bds[i * 2 + 1] *= sc;
    }
    bmin *= sc;
    bmax *= sc;
    s->fx = s->fy = s->focal;
    s->cx = 0.5 * s->W;
    s->cy = 0.5 * s->H;
    s->near = 0.9 * bmin; /* run_nerf.py for no_ndc: near = 0.9 min(bds), far = max(bds) */
    s->far = bmax;
    s->ndc_ok = 1;
    s->format = "llff";

    /* Recentre: poses = inv(avg) @ poses; avg is rigid, so inv = [R^T | -R^T c]. */
    double avg[12];
    poses_avg(s->poses, n, avg);
    for (int i = 0; i < n; i++) {
        double *q = s->poses + i * 12, out[12];
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 4; c++) {
                double v = 0;
                for (int k = 0; k < 3; k++) v += avg[k * 4 + r] * (q[k * 4 + c] - (c == 3 ? avg[k * 4 + 3] : 0));
                out[r * 4 + c] = v;
            }
        memcpy(q, out, sizeof out);
    }

    if (opt->spherify) {
        s->n_render = 120;
        s->render_poses = malloc(120 * 12 * sizeof(double));
        if (!s->render_poses) { dn_fail(err, "%s: out of memory", datadir); goto fail; }
        if (spherify_poses(s->poses, s->bds, n, s->render_poses) != 0) {
            dn_fail(err, "%s: spherify: the cameras' optical axes are parallel (no centre to orbit)", datadir);
            goto fail;
        }
        bmin = INFINITY, bmax = -INFINITY;
        for (int i = 0; i < 2 * n; i++) {
            if (s->bds[i] < bmin) bmin = s->bds[i];
            if (s->bds[i] > bmax) bmax = s->bds[i];
        }
        s->near = 0.9 * bmin;
        s->far = bmax;
        goto split;
    }

    /* Spiral render path (render_path_spiral, N 120, rots 2, zrate 0.5). */
    double c2w[12], up[3] = {0, 0, 0};
    poses_avg(s->poses, n, c2w);
    for (int i = 0; i < n; i++)
        for (int r = 0; r < 3; r++) up[r] += s->poses[i * 12 + r * 4 + 1];
    normalize(up);
    double close_depth = bmin * 0.9, inf_depth = bmax * 5.0, dt = 0.75;
    double mean_dz = 1.0 / ((1.0 - dt) / close_depth + dt / inf_depth);
    double focus = mean_dz * opt->render_focuspoint_scale;
    double rads[4], *tmp = malloc((size_t)n * sizeof *tmp);
    if (!tmp) { dn_fail(err, "%s: out of memory", datadir); goto fail; }
    for (int k = 0; k < 3; k++) {
        for (int i = 0; i < n; i++) tmp[i] = fabs(s->poses[i * 12 + k * 4 + 3]);
        rads[k] = dn_percentile(tmp, n, 90.0);
    }
    free(tmp);
    rads[0] *= opt->render_radius_scale; /* the published code scales x and y only */
    rads[1] *= opt->render_radius_scale;
    rads[3] = 1.0;

    const int N = 120;
    const double rots = 2.0, zrate = 0.5;
    s->n_render = N;
    s->render_poses = malloc((size_t)N * 12 * sizeof(double));
    if (!s->render_poses) { dn_fail(err, "%s: out of memory", datadir); goto fail; }
    for (int j = 0; j < N; j++) {
        /* np.linspace(0, 2 pi rots, N + 1)[:-1]: j * step */
        double theta = j * ((2.0 * LLFF_PI * rots) / N);
        double h[4] = {cos(theta) * rads[0], -sin(theta) * rads[1], -sin(theta * zrate) * rads[2], rads[3]};
        double c[3], z[3];
        for (int r = 0; r < 3; r++) {
            c[r] = c2w[r * 4] * h[0] + c2w[r * 4 + 1] * h[1] + c2w[r * 4 + 2] * h[2] + c2w[r * 4 + 3] * h[3];
            double look = c2w[r * 4 + 2] * (-focus) + c2w[r * 4 + 3];
            z[r] = c[r] - look;
        }
        viewmatrix(z, up, c, s->render_poses + j * 12);
    }

split:
    /* Hold-out split as run_nerf.py: i_test = arange(n)[::llffhold]. */
    s->i_test = malloc((size_t)n * sizeof(int));
    s->i_train = malloc((size_t)n * sizeof(int));
    if (!s->i_test || !s->i_train) { dn_fail(err, "%s: out of memory", datadir); goto fail; }
    for (int i = 0; i < n; i++) {
        if (i % opt->llffhold == 0) s->i_test[s->n_test++] = i;
        else s->i_train[s->n_train++] = i;
    }
    return 0;

fail:
    free(raw);
    scene_free(s);
    return -1;
}

int llff_near_outlier(const Scene *s, int *view, double *ratio) {
    if (!s->bds || s->n < 1) return 0;
    double *nr = malloc((size_t)s->n * sizeof *nr);
    if (!nr) return 0;
    int lo = 0;
    for (int i = 0; i < s->n; i++) {
        nr[i] = s->bds[i * 2];
        if (nr[i] < nr[lo]) lo = i;
    }
    const double med = dn_percentile(nr, s->n, 50);
    free(nr);
    if (!(med > 0) || !(s->bds[lo * 2] < 0.5 * med)) return 0;
    *view = lo;
    *ratio = s->bds[lo * 2] / med;
    return 1;
}
