/* COLMAP -> LLFF conversion, following LLFF's pose_utils.py (load_colmap_data,
 * save_poses) but with the bounds from well-seen points (colmap_to_llff.h),
 * and with images looked up by id rather than by position
 * (pose_utils indexes cams[image_id - 1], which is only right when the ids are
 * 1..N in file order, as COLMAP's mapper writes them). */
#include "colmap_to_llff.h"
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../core/cmp.h"

#define C2L_PI 3.14159265358979323846

static void note_add(char *note, size_t cap, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
static void note_add(char *note, size_t cap, const char *fmt, ...) {
    if (!note || !cap) return;
    size_t k = strlen(note);
    if (k + 1 >= cap) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(note + k, cap - k, fmt, ap);
    va_end(ap);
    k = strlen(note);
    if (k + 1 < cap) note[k] = '\n', note[k + 1] = 0;
}

int colmap_camera_focal(const ColmapCamera *c, double *focal, char *note, size_t note_cap, DnErr *err) {
    const char *mname = colmap_camera_model_name(c->model);
    /* Distortion parameter names and their offsets in params. */
    static const char *k_names[] = {"k1", "k2", "p1", "p2"};
    int first = 0, count = 0;
    const char *const *names = k_names;
    static const char *k_single[] = {"k"};
    switch (c->model) {
    case COLMAP_SIMPLE_PINHOLE: break;
    case COLMAP_PINHOLE: break;
    case COLMAP_SIMPLE_RADIAL: first = 3, count = 1, names = k_single; break;
    case COLMAP_RADIAL: first = 3, count = 2; break;
    case COLMAP_OPENCV: first = 4, count = 4; break;
    default:
        return dn_fail(err, "camera %d: model %s is not supported (use SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, "
                            "RADIAL or OPENCV; undistort the images first, e.g. colmap image_undistorter)",
                       c->id, mname ? mname : "?");
    }
    double f = c->params[0];
    if (!(f > 0)) return dn_fail(err, "camera %d (%s): focal length %g is not positive", c->id, mname, f);
    *focal = f;
    int two_f = c->model == COLMAP_PINHOLE || c->model == COLMAP_OPENCV;
    double cx = c->params[two_f ? 2 : 1], cy = c->params[two_f ? 3 : 2];
    if (two_f && fabs(c->params[1] - f) > 1e-3 * f)
        note_add(note, note_cap, "camera %d (%s): fx %.6g and fy %.6g differ by %.2f%%; LLFF keeps one focal, fx",
                 c->id, mname, f, c->params[1], 100.0 * fabs(c->params[1] - f) / f);
    if (count) {
        char buf[256] = "";
        size_t k = 0;
        for (int i = 0; i < count; i++)
            if (c->params[first + i] != 0 && k < sizeof buf - 40)
                k += snprintf(buf + k, sizeof buf - k, "%s%s=%.6g", k ? " " : "", names[i], c->params[first + i]);
        if (k)
            note_add(note, note_cap,
                     "camera %d (%s): distortion %s is not used (LLFF and NeRF assume a pinhole camera)", c->id,
                     mname, buf);
    }
    if (fabs(cx - 0.5 * c->width) > 0.01 * c->width || fabs(cy - 0.5 * c->height) > 0.01 * c->height)
        note_add(note, note_cap,
                 "camera %d (%s): principal point (%.6g, %.6g) is not the image centre (%.6g, %.6g); LLFF assumes "
                 "it is",
                 c->id, mname, cx, cy, 0.5 * c->width, 0.5 * c->height);
    return 0;
}

void colmap_qvec_to_rotmat(const double *qv, double *R) {
    double n = sqrt(qv[0] * qv[0] + qv[1] * qv[1] + qv[2] * qv[2] + qv[3] * qv[3]);
    double w = qv[0] / n, x = qv[1] / n, y = qv[2] / n, z = qv[3] / n;
    R[0] = 1 - 2 * y * y - 2 * z * z;
    R[1] = 2 * x * y - 2 * w * z;
    R[2] = 2 * z * x + 2 * w * y;
    R[3] = 2 * x * y + 2 * w * z;
    R[4] = 1 - 2 * x * x - 2 * z * z;
    R[5] = 2 * y * z - 2 * w * x;
    R[6] = 2 * z * x - 2 * w * y;
    R[7] = 2 * y * z + 2 * w * x;
    R[8] = 1 - 2 * x * x - 2 * y * y;
}

void llff_poses_free(LlffPoses *p) {
    if (!p) return;
    free(p->rows);
    if (p->names)
        for (int i = 0; i < p->n; i++) free(p->names[i]);
    free(p->names);
    free(p->image_index);
    memset(p, 0, sizeof *p);
}

static const ColmapModel *g_sort_model; /* qsort has no context argument in C11 */
static int cmp_by_name(const void *a, const void *b) {
    return strcmp(g_sort_model->images[*(const int *)a].name, g_sort_model->images[*(const int *)b].name);
}

typedef struct {
    int id, idx;
} IdPos;
static int cmp_idpos(const void *a, const void *b) {
    int x = ((const IdPos *)a)->id, y = ((const IdPos *)b)->id;
    return (x > y) - (x < y);
}

/* The near/far bounds come from the points this many images see ... */
#define BOUNDS_MIN_VIEWS 3
/* ... where a view has at least this many of them (else from all its points) */
#define BOUNDS_MIN_TRUSTED 20

/* how many distinct images a point's track holds (it may list one twice) */
static int track_images(const ColmapPoint *pt) {
    int c = 0;
    for (long k = 0; k < pt->track_len; k++) {
        int dup = 0;
        for (long j = 0; j < k && !dup; j++) dup = pt->track[2 * j] == pt->track[2 * k];
        c += !dup;
        if (c >= BOUNDS_MIN_VIEWS) break;
    }
    return c;
}

int colmap_to_llff(const ColmapModel *m, const char *model_name, LlffPoses *out, DnErr *err) {
    memset(out, 0, sizeof *out);
    int n = m->n_images;
    if (n < 1) return dn_fail(err, "%s: the model has no registered images", model_name);
    out->n = n;
    out->rows = calloc((size_t)n * 17, sizeof *out->rows);
    out->names = calloc((size_t)n, sizeof *out->names);
    out->image_index = malloc((size_t)n * sizeof *out->image_index);
    double *c2w = malloc((size_t)n * 12 * sizeof *c2w); /* COLMAP axes, model order */
    long *nz = calloc((size_t)n, sizeof *nz), *last = malloc((size_t)n * sizeof *last);
    long *nzt = calloc((size_t)n, sizeof *nzt);
    double **z = calloc((size_t)n, sizeof *z), **zt = calloc((size_t)n, sizeof *zt);
    IdPos *ids = malloc((size_t)n * sizeof *ids);
    double *hwf = malloc((size_t)n * 3 * sizeof *hwf);
    int rc = -1, moved = 0, worst_moved = 0; /* views whose near the 2-view points would pull in */
    double moved_from = INFINITY, moved_to = 0;
    if (!out->rows || !out->names || !out->image_index || !c2w || !nz || !nzt || !last || !z || !zt || !ids || !hwf) {
        dn_fail(err, "%s: out of memory", model_name);
        goto done;
    }

    /* Intrinsics: one hwf per image from its camera; LLFF has one camera. */
    int cam0 = colmap_find_camera(m, m->images[0].camera_id);
    for (int i = 0; i < n; i++) {
        int ci = colmap_find_camera(m, m->images[i].camera_id);
        if (ci < 0) {
            dn_fail(err, "%s: image %d (%s) references camera %d, which the model does not have", model_name,
                    m->images[i].id, m->images[i].name, m->images[i].camera_id);
            goto done;
        }
        const ColmapCamera *c = &m->cameras[ci];
        if (c->width != m->cameras[cam0].width || c->height != m->cameras[cam0].height) {
            dn_fail(err, "%s: images %s and %s come from cameras of different sizes (%ldx%ld, %ldx%ld); an LLFF "
                         "scene has one image size",
                    model_name, m->images[0].name, m->images[i].name, m->cameras[cam0].width,
                    m->cameras[cam0].height, c->width, c->height);
            goto done;
        }
        double f;
        /* each camera's notes once: at the first image that uses it */
        int seen = 0;
        for (int j = 0; j < i && !seen; j++) seen = m->images[j].camera_id == c->id;
        if (colmap_camera_focal(c, &f, seen ? NULL : out->notes, sizeof out->notes, err)) goto done;
        hwf[i * 3] = (double)c->height;
        hwf[i * 3 + 1] = (double)c->width;
        hwf[i * 3 + 2] = f;
        if (fabs(f - hwf[2]) > 1e-3 * hwf[2] && !seen)
            note_add(out->notes, sizeof out->notes,
                     "cameras %d and %d have focal lengths %.6g and %.6g; the LLFF loader uses the first view's",
                     m->images[0].camera_id, c->id, hwf[2], f);
    }
    out->width = m->cameras[cam0].width;
    out->height = m->cameras[cam0].height;
    out->focal = hwf[2];

    /* c2w = inv([R | t]) = [R^T | -R^T t] */
    for (int i = 0; i < n; i++) {
        const ColmapImage *im = &m->images[i];
        double R[9], *q = c2w + i * 12;
        colmap_qvec_to_rotmat(im->qvec, R);
        for (int r = 0; r < 3; r++) {
            for (int c = 0; c < 3; c++) q[r * 4 + c] = R[c * 3 + r];
            q[r * 4 + 3] = -(R[0 * 3 + r] * im->tvec[0] + R[1 * 3 + r] * im->tvec[1] + R[2 * 3 + r] * im->tvec[2]);
        }
        ids[i].id = im->id;
        ids[i].idx = i;
        last[i] = -1;
    }
    qsort(ids, (size_t)n, sizeof *ids, cmp_idpos);

    /* Depths: pose_utils' zvals = sum(-(X - c) * back) = (X - c) . forward,
     * for each image that sees the point (once per image, as its 0/1 mask);
     * zt keeps those of the points that 3 or more images see. */
    for (int pass = 0; pass < 2; pass++) {
        for (long p = 0; p < m->n_points; p++) {
            const ColmapPoint *pt = &m->points[p];
            const int trusted = track_images(pt) >= BOUNDS_MIN_VIEWS;
            for (long k = 0; k < pt->track_len; k++) {
                IdPos key = {pt->track[2 * k], 0};
                IdPos *hit = bsearch(&key, ids, (size_t)n, sizeof *ids, cmp_idpos);
                if (!hit) {
                    dn_fail(err, "%s: point %lld is seen by image %d, which the model does not have", model_name,
                            (long long)pt->id, key.id);
                    goto done;
                }
                int i = hit->idx;
                if (last[i] == p) continue;
                last[i] = p;
                if (pass == 0) {
                    nz[i]++;
                    nzt[i] += trusted;
                    continue;
                }
                const double *q = c2w + i * 12;
                double d = 0;
                for (int r = 0; r < 3; r++) d += (pt->xyz[r] - q[r * 4 + 3]) * q[r * 4 + 2];
                z[i][nz[i]++] = d;
                if (trusted) zt[i][nzt[i]++] = d;
            }
        }
        if (pass == 0) {
            for (int i = 0; i < n; i++) {
                if (!nz[i]) {
                    dn_fail(err, "%s: image %d (%s) is seen by no 3D point of points3D, so it has no near/far "
                                 "bounds",
                            model_name, m->images[i].id, m->images[i].name);
                    goto done;
                }
                z[i] = malloc((size_t)nz[i] * sizeof **z);
                zt[i] = malloc((size_t)(nzt[i] > 0 ? nzt[i] : 1) * sizeof **zt);
                if (!z[i] || !zt[i]) { dn_fail(err, "%s: out of memory", model_name); goto done; }
                nz[i] = 0;
                nzt[i] = 0;
                last[i] = -1;
            }
        }
    }

    for (int i = 0; i < n; i++) out->image_index[i] = i;
    g_sort_model = m;
    qsort(out->image_index, (size_t)n, sizeof *out->image_index, cmp_by_name);
    for (int j = 0; j < n; j++) {
        int i = out->image_index[j];
        if (j && !strcmp(m->images[i].name, out->names[j - 1])) {
            dn_fail(err, "%s: two images are named %s", model_name, m->images[i].name);
            goto done;
        }
        out->names[j] = strdup(m->images[i].name);
        if (!out->names[j]) { dn_fail(err, "%s: out of memory", model_name); goto done; }
        const double *q = c2w + i * 12;
        double *row = out->rows + (size_t)j * 17;
        for (int r = 0; r < 3; r++) {
            /* [r, -u, t] -> [-u, r, -t]: COLMAP's (x, y, z) columns as (y, x, -z) */
            row[r * 5 + 0] = q[r * 4 + 1];
            row[r * 5 + 1] = q[r * 4 + 0];
            row[r * 5 + 2] = -q[r * 4 + 2];
            row[r * 5 + 3] = q[r * 4 + 3];
            row[r * 5 + 4] = hwf[i * 3 + r];
        }
        /* LLFF's percentiles, over the points 3 or more images see where
         * the view has enough of them: a sparse model (blurry photos) has a
         * few hundred points a view, so the 0.1 percentile is its nearest
         * point, and a 2-view point triangulated with little parallax can sit
         * at a fifth of the scene's depth; the scene's smallest near sets the
         * NDC scale, and would squash the whole scene into a sliver of it. */
        const int use_t = nzt[i] >= BOUNDS_MIN_TRUSTED;
        double *zz = use_t ? zt[i] : z[i];
        const long nn = use_t ? nzt[i] : nz[i];
        double zn = dn_percentile(zz, nn, 0.1);
        double zf = dn_percentile(zz, nn, 99.9);
        if (use_t) {
            const double zn_all = dn_percentile(z[i], nz[i], 0.1);
            if (zn_all < 0.9 * zn) {
                moved++;
                /* the note names the nearest: the one that would set the NDC scale */
                if (zn_all < moved_from) worst_moved = j, moved_from = zn_all, moved_to = zn;
            }
        }
        if (!(zn > 0) || !(zf > 0)) {
            dn_fail(err, "%s: image %d (%s): near/far depths %g, %g are not positive (points behind the camera)",
                    model_name, m->images[i].id, m->images[i].name, zn, zf);
            goto done;
        }
        row[15] = zn;
        row[16] = zf;
    }
    if (moved)
        note_add(out->notes, sizeof out->notes,
                 "near/far bounds from the 3D points that 3 or more images see: the 2-view points would put the "
                 "near bound of %d view%s closer by 10%% or more (%s: %.4g instead of %.4g)",
                 moved, moved > 1 ? "s" : "", out->names[worst_moved], moved_from, moved_to);
    rc = 0;
done:
    if (z)
        for (int i = 0; i < n; i++) free(z[i]);
    if (zt)
        for (int i = 0; i < n; i++) free(zt[i]);
    free(z);
    free(zt);
    free(nzt);
    free(c2w);
    free(nz);
    free(last);
    free(ids);
    free(hwf);
    if (rc) llff_poses_free(out);
    return rc;
}

/* ---- pose comparison -------------------------------------------------------- */

/* Jacobi eigen decomposition of a symmetric 4x4; eigenvectors in columns of V. */
static void jacobi4(double A[4][4], double V[4][4], double ev[4]) {
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) V[i][j] = i == j;
    for (int sweep = 0; sweep < 100; sweep++) {
        double off = 0;
        for (int i = 0; i < 4; i++)
            for (int j = i + 1; j < 4; j++) off += A[i][j] * A[i][j];
        if (off < 1e-300) break;
        for (int p = 0; p < 4; p++)
            for (int q = p + 1; q < 4; q++) {
                if (A[p][q] == 0) continue;
                double th = (A[q][q] - A[p][p]) / (2 * A[p][q]);
                double t = (th >= 0 ? 1 : -1) / (fabs(th) + sqrt(th * th + 1));
                double c = 1 / sqrt(t * t + 1), s = t * c;
                for (int k = 0; k < 4; k++) {
                    double akp = A[k][p], akq = A[k][q];
                    A[k][p] = c * akp - s * akq;
                    A[k][q] = s * akp + c * akq;
                }
                for (int k = 0; k < 4; k++) {
                    double apk = A[p][k], aqk = A[q][k];
                    A[p][k] = c * apk - s * aqk;
                    A[q][k] = s * apk + c * aqk;
                }
                for (int k = 0; k < 4; k++) {
                    double vkp = V[k][p], vkq = V[k][q];
                    V[k][p] = c * vkp - s * vkq;
                    V[k][q] = s * vkp + c * vkq;
                }
            }
    }
    for (int i = 0; i < 4; i++) ev[i] = A[i][i];
}

/* Umeyama's similarity; the rotation by Horn's quaternion method (the best
 * proper rotation, so no reflection case), the scale as Umeyama's
 * trace(DS) / sigma_a^2 = sum b'.(R a') / sum |a'|^2. */
int similarity_umeyama(const double *a, const double *b, int n, double *s, double *R, double *t, DnErr *err) {
    if (n < 3) return dn_fail(err, "need at least 3 cameras to align, got %d", n);
    double ma[3] = {0, 0, 0}, mb[3] = {0, 0, 0};
    for (int i = 0; i < n; i++)
        for (int k = 0; k < 3; k++) ma[k] += a[i * 3 + k] / n, mb[k] += b[i * 3 + k] / n;
    double S[3][3] = {{0}}, va = 0, vb = 0;
    for (int i = 0; i < n; i++) {
        double x[3], y[3];
        for (int k = 0; k < 3; k++) x[k] = a[i * 3 + k] - ma[k], y[k] = b[i * 3 + k] - mb[k];
        for (int r = 0; r < 3; r++) {
            va += x[r] * x[r];
            vb += y[r] * y[r];
            for (int c = 0; c < 3; c++) S[r][c] += x[r] * y[c];
        }
    }
    if (!(va > 0) || !(vb > 0)) return dn_fail(err, "camera centres coincide: nothing to align");
    double N[4][4] = {
        {S[0][0] + S[1][1] + S[2][2], S[1][2] - S[2][1], S[2][0] - S[0][2], S[0][1] - S[1][0]},
        {S[1][2] - S[2][1], S[0][0] - S[1][1] - S[2][2], S[0][1] + S[1][0], S[2][0] + S[0][2]},
        {S[2][0] - S[0][2], S[0][1] + S[1][0], -S[0][0] + S[1][1] - S[2][2], S[1][2] + S[2][1]},
        {S[0][1] - S[1][0], S[2][0] + S[0][2], S[1][2] + S[2][1], -S[0][0] - S[1][1] + S[2][2]},
    };
    double V[4][4], ev[4];
    jacobi4(N, V, ev);
    int best = 0;
    for (int i = 1; i < 4; i++)
        if (ev[i] > ev[best]) best = i;
    double q[4] = {V[0][best], V[1][best], V[2][best], V[3][best]};
    colmap_qvec_to_rotmat(q, R);
    double num = 0;
    for (int i = 0; i < n; i++) {
        double x[3], y[3];
        for (int k = 0; k < 3; k++) x[k] = a[i * 3 + k] - ma[k], y[k] = b[i * 3 + k] - mb[k];
        for (int r = 0; r < 3; r++) num += y[r] * (R[r * 3] * x[0] + R[r * 3 + 1] * x[1] + R[r * 3 + 2] * x[2]);
    }
    *s = num / va;
    for (int r = 0; r < 3; r++) t[r] = mb[r] - *s * (R[r * 3] * ma[0] + R[r * 3 + 1] * ma[1] + R[r * 3 + 2] * ma[2]);
    return 0;
}

int compare_poses_bounds(const double *a, const double *b, int n, double *rel_rms, double *max_deg, double *scale,
                         DnErr *err) {
    size_t nn = (size_t)(n > 0 ? n : 1);
    double *ca = calloc(nn * 6, sizeof *ca);
    if (!ca) return dn_fail(err, "out of memory");
    double *cb = ca + nn * 3;
    for (int i = 0; i < n; i++)
        for (int r = 0; r < 3; r++) ca[i * 3 + r] = a[i * 17 + r * 5 + 3], cb[i * 3 + r] = b[i * 17 + r * 5 + 3];
    double s, R[9], t[3];
    if (similarity_umeyama(ca, cb, n, &s, R, t, err)) { free(ca); return -1; }
    double mb[3] = {0, 0, 0}, se = 0, sb = 0, worst = 0;
    for (int i = 0; i < n; i++)
        for (int r = 0; r < 3; r++) mb[r] += cb[i * 3 + r] / n;
    for (int i = 0; i < n; i++) {
        for (int r = 0; r < 3; r++) {
            double p = s * (R[r * 3] * ca[i * 3] + R[r * 3 + 1] * ca[i * 3 + 1] + R[r * 3 + 2] * ca[i * 3 + 2]) + t[r];
            se += (p - cb[i * 3 + r]) * (p - cb[i * 3 + r]);
            sb += (cb[i * 3 + r] - mb[r]) * (cb[i * 3 + r] - mb[r]);
        }
        /* angle of M = Rb^T (R Ra) from atan2(|axis part|, cos part): acos of
         * the trace alone cannot resolve angles below ~1e-6 degrees */
        double RA[9], M[9];
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++) {
                RA[r * 3 + c] = 0;
                for (int k = 0; k < 3; k++) RA[r * 3 + c] += R[r * 3 + k] * a[i * 17 + k * 5 + c];
            }
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++) {
                M[r * 3 + c] = 0;
                for (int k = 0; k < 3; k++) M[r * 3 + c] += b[i * 17 + k * 5 + r] * RA[k * 3 + c];
            }
        double sx = M[7] - M[5], sy = M[2] - M[6], sz = M[3] - M[1];
        double deg = atan2(0.5 * sqrt(sx * sx + sy * sy + sz * sz), 0.5 * (M[0] + M[4] + M[8] - 1)) * 180.0 / C2L_PI;
        if (deg > worst) worst = deg;
    }
    free(ca);
    *rel_rms = sqrt(se / n) / sqrt(sb / n);
    *max_deg = worst;
    *scale = s;
    return 0;
}
