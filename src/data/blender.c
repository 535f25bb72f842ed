/* Blender (NeRF synthetic) and instant-ngp scenes. The published NeRF
 * load_blender_data reads transforms_{train,val,test}.json; val is loaded there
 * but never used for training or testing, so it is not read here. */
#include "blender.h"
#include "../io/read_file.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <cJSON.h>
#include "../io/image.h"

#define BL_PI 3.14159265358979323846

static int is_file(const char *p) {
    struct stat st;
    return stat(p, &st) == 0 && S_ISREG(st.st_mode);
}

int blender_is_scene(const char *datadir) {
    char p[4200];
    snprintf(p, sizeof p, "%s/transforms_train.json", datadir);
    if (is_file(p)) return 1;
    snprintf(p, sizeof p, "%s/transforms.json", datadir);
    return is_file(p);
}

static void mat4_mul(const double *a, const double *b, double *c) {
    double t[16];
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) {
            double v = 0;
            for (int k = 0; k < 4; k++) v += a[i * 4 + k] * b[k * 4 + j];
            t[i * 4 + j] = v;
        }
    memcpy(c, t, sizeof t);
}

void blender_pose_spherical(double theta_deg, double phi_deg, double radius, double *c2w) {
    double ph = phi_deg / 180.0 * BL_PI, th = theta_deg / 180.0 * BL_PI;
    double m[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, radius, 0, 0, 0, 1};
    const double rp[16] = {1, 0, 0, 0, 0, cos(ph), -sin(ph), 0, 0, sin(ph), cos(ph), 0, 0, 0, 0, 1};
    const double rt[16] = {cos(th), 0, -sin(th), 0, 0, 1, 0, 0, sin(th), 0, cos(th), 0, 0, 0, 0, 1};
    const double sw[16] = {-1, 0, 0, 0, 0, 0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 1};
    mat4_mul(rp, m, m);
    mat4_mul(rt, m, m);
    mat4_mul(sw, m, m);
    memcpy(c2w, m, 12 * sizeof(double));
}

/* ---- JSON ---- */

static cJSON *read_json(const char *path, DnErr *err) {
    FILE *f = dn_fopen_regular(path, "rb");
    if (!f) {
        dn_fail(err, "%s: cannot open: %s", path, dn_open_reason(errno));
        return NULL;
    }
    size_t cap = 1 << 16, len = 0;
    char *buf = malloc(cap);
    for (size_t k; buf && (k = fread(buf + len, 1, cap - len, f)) > 0;) {
        len += k;
        if (len == cap) {
            char *nb = realloc(buf, cap *= 2);
            if (!nb) free(buf);
            buf = nb;
        }
    }
    int bad = ferror(f);
    fclose(f);
    if (!buf) {
        dn_fail(err, "%s: out of memory", path);
        return NULL;
    }
    if (bad) {
        free(buf);
        dn_fail(err, "%s: read error", path);
        return NULL;
    }
    const char *end = NULL;
    cJSON *j = cJSON_ParseWithLengthOpts(buf, len, &end, 0);
    if (!j) {
        int line = 1, col = 1;
        for (const char *p = buf; end && p < end && p < buf + len; p++) {
            if (*p == '\n') line++, col = 1;
            else col++;
        }
        dn_fail(err, "%s: invalid JSON at line %d, column %d", path, line, col);
    } else if (!cJSON_IsObject(j)) {
        cJSON_Delete(j);
        j = NULL;
        dn_fail(err, "%s: expected a JSON object at the top level", path);
    }
    free(buf);
    return j;
}

/* Optional finite number: 1 found, 0 absent, -1 error. */
static int get_num(const cJSON *o, const char *key, double *v, const char *path, const char *where, DnErr *err) {
    const cJSON *x = cJSON_GetObjectItemCaseSensitive(o, key);
    if (!x) return 0;
    if (!cJSON_IsNumber(x) || !isfinite(x->valuedouble))
        return dn_fail(err, "%s: %s%s must be a finite number", path, where, key);
    *v = x->valuedouble;
    return 1;
}

/* Camera intrinsics of one json, for images of W x H (full size). */
typedef struct {
    double fx, fy, cx, cy;
} Intr;

static int read_intrinsics(const cJSON *j, const char *path, int W, int H, Intr *in, DnErr *err) {
    double v = 0, ax = 0, ay = 0;
    int r;
    /* instant-ngp's w/h must describe the images they come with */
    if ((r = get_num(j, "w", &v, path, "", err)) < 0) return -1;
    if (r && v != W) return dn_fail(err, "%s: w is %g but the images are %d wide", path, v, W);
    if ((r = get_num(j, "h", &v, path, "", err)) < 0) return -1;
    if (r && v != H) return dn_fail(err, "%s: h is %g but the images are %d high", path, v, H);
    int hx = get_num(j, "fl_x", &in->fx, path, "", err);
    if (hx < 0) return -1;
    if (!hx) {
        int ha = get_num(j, "camera_angle_x", &ax, path, "", err);
        if (ha < 0) return -1;
        if (!ha) return dn_fail(err, "%s: missing camera_angle_x (or fl_x)", path);
        if (!(ax > 0 && ax < BL_PI)) return dn_fail(err, "%s: camera_angle_x must be in (0, pi) (got %g)", path, ax);
        in->fx = 0.5 * W / tan(0.5 * ax); /* NeRF: focal = .5 W / tan(.5 camera_angle_x) */
    }
    if (!(in->fx > 0)) return dn_fail(err, "%s: fl_x must be positive (got %g)", path, in->fx);
    int hy = get_num(j, "fl_y", &in->fy, path, "", err);
    if (hy < 0) return -1;
    if (!hy) {
        int ha = get_num(j, "camera_angle_y", &ay, path, "", err);
        if (ha < 0) return -1;
        if (ha && !(ay > 0 && ay < BL_PI))
            return dn_fail(err, "%s: camera_angle_y must be in (0, pi) (got %g)", path, ay);
        in->fy = ha ? 0.5 * H / tan(0.5 * ay) : in->fx;
    }
    if (!(in->fy > 0)) return dn_fail(err, "%s: fl_y must be positive (got %g)", path, in->fy);
    in->cx = 0.5 * W;
    in->cy = 0.5 * H;
    if (get_num(j, "cx", &in->cx, path, "", err) < 0 || get_num(j, "cy", &in->cy, path, "", err) < 0) return -1;
    /* Rays here are pinhole: lens distortion would be silently wrong. */
    static const char *const dist[] = {"k1", "k2", "k3", "k4", "p1", "p2", NULL};
    for (int i = 0; dist[i]; i++) {
        if ((r = get_num(j, dist[i], &v, path, "", err)) < 0) return -1;
        if (r && v != 0)
            return dn_fail(err, "%s: %s = %g: lens distortion is not supported (undistort the images first)", path,
                           dist[i], v);
    }
    return 0;
}

/* One frame to load: its image path, display name and pose. */
typedef struct {
    char *path, *name;
    double pose[12];
    int split; /* 0 train, 1 test */
} Frame;

typedef struct {
    Frame *f;
    int n, cap;
} Frames;

static void frames_free(Frames *fs) {
    for (int i = 0; i < fs->n; i++) {
        free(fs->f[i].path);
        free(fs->f[i].name);
    }
    free(fs->f);
    memset(fs, 0, sizeof *fs);
}

/* Appends frames[::skip] of json j (read from path) with the given split. */
static int read_frames(const cJSON *j, const char *path, const char *datadir, int skip, int split, Frames *fs,
                       DnErr *err) {
    const cJSON *arr = cJSON_GetObjectItemCaseSensitive(j, "frames");
    if (!arr) return dn_fail(err, "%s: missing frames", path);
    if (!cJSON_IsArray(arr)) return dn_fail(err, "%s: frames must be an array", path);
    int nf = cJSON_GetArraySize(arr);
    if (nf == 0) return dn_fail(err, "%s: frames is empty", path);
    if (skip < 1) skip = 1;
    int i = 0;
    for (const cJSON *fr = arr->child; fr; fr = fr->next, i++) {
        if (i % skip) continue;
        if (!cJSON_IsObject(fr)) return dn_fail(err, "%s: frames[%d] must be an object", path, i);
        const cJSON *fp = cJSON_GetObjectItemCaseSensitive(fr, "file_path");
        if (!fp) return dn_fail(err, "%s: frames[%d]: missing file_path", path, i);
        if (!cJSON_IsString(fp) || !fp->valuestring[0])
            return dn_fail(err, "%s: frames[%d].file_path must be a non-empty string", path, i);
        const cJSON *tm = cJSON_GetObjectItemCaseSensitive(fr, "transform_matrix");
        if (!tm) return dn_fail(err, "%s: frames[%d]: missing transform_matrix", path, i);
        double m[16];
        int ok = cJSON_IsArray(tm) && cJSON_GetArraySize(tm) == 4, r = 0;
        for (const cJSON *row = ok ? tm->child : NULL; row && ok; row = row->next, r++) {
            ok = cJSON_IsArray(row) && cJSON_GetArraySize(row) == 4;
            int c = 0;
            for (const cJSON *x = ok ? row->child : NULL; x && ok; x = x->next, c++) {
                ok = cJSON_IsNumber(x);
                if (ok) m[r * 4 + c] = x->valuedouble;
            }
        }
        if (!ok) return dn_fail(err, "%s: frames[%d].transform_matrix must be a 4x4 array of numbers", path, i);
        for (int k = 0; k < 16; k++)
            if (!isfinite(m[k]))
                return dn_fail(err, "%s: frames[%d].transform_matrix has a non-finite entry", path, i);

        /* file_path relative to datadir; NeRF appends ".png", instant-ngp gives the extension */
        const char *rel = fp->valuestring;
        while (rel[0] == '.' && rel[1] == '/') rel += 2;
        char full[8192];
        if (rel[0] == '/') snprintf(full, sizeof full, "%s", rel);
        else snprintf(full, sizeof full, "%s/%s", datadir, rel);
        const size_t fl = strlen(full);
        if (fl + 5 > sizeof full) return dn_fail(err, "%s: frames[%d].file_path is too long", path, i);
        if (!is_file(full)) {
            strcat(full, ".png");
            if (!is_file(full)) {
                full[fl] = 0;
                return dn_fail(err, "%s: frames[%d].file_path: no image %s or %s.png", path, i, full, full);
            }
        }
        if (fs->n == fs->cap) {
            int nc = fs->cap ? 2 * fs->cap : 64;
            Frame *nfp = realloc(fs->f, nc * sizeof *nfp);
            if (!nfp) return dn_fail(err, "%s: out of memory", path);
            fs->f = nfp;
            fs->cap = nc;
        }
        Frame *f = &fs->f[fs->n];
        const char *shown = rel;
        f->path = strdup(full);
        f->name = malloc(strlen(shown) + 5);
        if (!f->path || !f->name) {
            free(f->path);
            free(f->name);
            return dn_fail(err, "%s: out of memory", path);
        }
        strcpy(f->name, shown);
        if (strlen(full) > fl) strcat(f->name, ".png");
        memcpy(f->pose, m, sizeof f->pose); /* the first 3 rows: camera-to-world */
        f->split = split;
        fs->n++;
    }
    return 0;
}

static int cmp_frame_name(const void *a, const void *b) {
    return strcmp(((const Frame *)a)->name, ((const Frame *)b)->name);
}

/* Area resampling of an RGBA float image to W2 x H2 (cv2 INTER_AREA when
 * shrinking: each output pixel is the mean over its footprint). */
static void area_resize(const float *in, int W, int H, double *out, int W2, int H2) {
    const double sx = (double)W / W2, sy = (double)H / H2;
    for (int y = 0; y < H2; y++) {
        double y0 = y * sy, y1 = (y + 1) * sy;
        for (int x = 0; x < W2; x++) {
            double x0 = x * sx, x1 = (x + 1) * sx, acc[4] = {0, 0, 0, 0}, wsum = 0;
            for (int iy = (int)floor(y0); iy < H && iy < y1; iy++) {
                double wy = fmin(y1, iy + 1.0) - fmax(y0, (double)iy);
                if (wy <= 0) continue;
                for (int ix = (int)floor(x0); ix < W && ix < x1; ix++) {
                    double wx = fmin(x1, ix + 1.0) - fmax(x0, (double)ix);
                    if (wx <= 0) continue;
                    const float *p = in + ((size_t)iy * W + ix) * 4;
                    for (int k = 0; k < 4; k++) acc[k] += wx * wy * p[k];
                    wsum += wx * wy;
                }
            }
            for (int k = 0; k < 4; k++) out[((size_t)y * W2 + x) * 4 + k] = acc[k] / wsum;
        }
    }
}

/* Decodes one image into dst (H2 x W2 x 3), compositing as NeRF's run_nerf. */
static int load_frame_image(const char *path, int W, int H, int W2, int H2, const BlenderOptions *opt, float *dst,
                            DnErr *err) {
    int w, h;
    unsigned char *px; /* no alpha: a = 1 */
    if (image_load_rgba8(path, &px, &w, &h, err) != 0) return -1;
    if (w != W || h != H) {
        image_free_rgba8(px);
        return dn_fail(err, "%s: image changed size while loading", path);
    }
    const size_t np = (size_t)W * H;
    if (!opt->half_res) {
        /* float32 as NeRF: (imgs / 255.).astype(float32), then rgb * a + (1 - a) */
        for (size_t i = 0; i < np; i++) {
            float a = (float)(px[4 * i + 3] / 255.0);
            for (int k = 0; k < 3; k++) {
                float c = (float)(px[4 * i + k] / 255.0);
                dst[3 * i + k] = opt->white_bkgd ? c * a + (1.0f - a) : c;
            }
        }
        image_free_rgba8(px);
        return 0;
    }
    float *rgba = malloc(np * 4 * sizeof *rgba);
    double *half = malloc((size_t)W2 * H2 * 4 * sizeof *half);
    if (!rgba || !half) {
        free(rgba);
        free(half);
        image_free_rgba8(px);
        return dn_fail(err, "%s: out of memory", path);
    }
    for (size_t i = 0; i < np * 4; i++) rgba[i] = (float)(px[i] / 255.0);
    image_free_rgba8(px);
    /* NeRF resizes the RGBA image (into float64) and composites afterwards */
    area_resize(rgba, W, H, half, W2, H2);
    for (size_t i = 0; i < (size_t)W2 * H2; i++) {
        double a = half[4 * i + 3];
        for (int k = 0; k < 3; k++) {
            double c = half[4 * i + k];
            dst[3 * i + k] = (float)(opt->white_bkgd ? c * a + (1.0 - a) : c);
        }
    }
    free(rgba);
    free(half);
    return 0;
}

int blender_load(const char *datadir, const BlenderOptions *opt, Scene *s, DnErr *err) {
    memset(s, 0, sizeof *s);
    if (opt->testskip < 0) return dn_fail(err, "%s: testskip must be >= 0 (got %d)", datadir, opt->testskip);
    if (opt->llffhold < 0) return dn_fail(err, "%s: llffhold must be >= 0 (got %d)", datadir, opt->llffhold);
    char ptrain[4200], ptest[4200], pone[4200];
    snprintf(ptrain, sizeof ptrain, "%s/transforms_train.json", datadir);
    snprintf(ptest, sizeof ptest, "%s/transforms_test.json", datadir);
    snprintf(pone, sizeof pone, "%s/transforms.json", datadir);
    const int split_files = is_file(ptrain);
    if (!split_files && !is_file(pone))
        return dn_fail(err, "%s: no transforms_train.json or transforms.json (not a Blender / instant-ngp scene)",
                       datadir);

    cJSON *jtr = NULL, *jte = NULL;
    Frames fs = {0};
    Intr in = {0};
    const char *ipath = split_files ? ptrain : pone; /* the file whose intrinsics are used */
    int rc = -1;
    if (split_files) {
        if (!(jtr = read_json(ptrain, err))) goto done;
        if (!(jte = read_json(ptest, err))) goto done;
        if (read_frames(jtr, ptrain, datadir, 1, 0, &fs, err) != 0) goto done;
        if (read_frames(jte, ptest, datadir, opt->testskip, 1, &fs, err) != 0) goto done;
    } else {
        if (!(jtr = read_json(pone, err))) goto done;
        if (read_frames(jtr, pone, datadir, 1, 0, &fs, err) != 0) goto done;
        /* colmap2nerf writes frames in COLMAP's order: sort so the hold-out follows the names, as LLFF */
        qsort(fs.f, fs.n, sizeof *fs.f, cmp_frame_name);
        for (int i = 0; i < fs.n; i++) fs.f[i].split = opt->llffhold > 0 && i % opt->llffhold == 0;
    }

    /* Sizes from the headers: every image must match the first. */
    int W = 0, H = 0;
    for (int i = 0; i < fs.n; i++) {
        int w, h;
        if (image_info(fs.f[i].path, &w, &h, err) != 0) goto done;
        if (i == 0) {
            W = w;
            H = h;
        } else if (w != W || h != H) {
            dn_fail(err, "%s: image is %dx%d but %s is %dx%d", fs.f[i].path, w, h, fs.f[0].path, W, H);
            goto done;
        }
    }
    if (read_intrinsics(jtr, ipath, W, H, &in, err) != 0) goto done;
    if (jte) {
        /* NeRF takes camera_angle_x from the last split it read; they must agree */
        Intr it;
        if (read_intrinsics(jte, ptest, W, H, &it, err) != 0) goto done;
        if (fabs(it.fx - in.fx) > 1e-9 * in.fx || fabs(it.fy - in.fy) > 1e-9 * in.fy || it.cx != in.cx ||
            it.cy != in.cy) {
            dn_fail(err, "%s: camera intrinsics differ from those of %s", ptest, ptrain);
            goto done;
        }
    }
    int H2 = H, W2 = W;
    if (opt->half_res) {
        H2 = H / 2;
        W2 = W / 2;
        if (H2 < 1 || W2 < 1) {
            dn_fail(err, "%s: half_res: images of %dx%d are too small", ipath, W, H);
            goto done;
        }
        if (split_files) {
            /* NeRF: H // 2, W // 2, focal / 2; K's centre is W / 2 of the new size */
            in.fx /= 2;
            in.fy /= 2;
            in.cx = 0.5 * W2;
            in.cy = 0.5 * H2;
        } else {
            in.fx *= (double)W2 / W;
            in.cx *= (double)W2 / W;
            in.fy *= (double)H2 / H;
            in.cy *= (double)H2 / H;
        }
    }

    const int n = fs.n;
    s->n = n;
    s->H = H2;
    s->W = W2;
    s->fx = in.fx;
    s->fy = in.fy;
    s->cx = in.cx;
    s->cy = in.cy;
    s->focal = in.fx;
    s->near = split_files ? 2.0 : -1.0; /* run_nerf.py: near = 2., far = 6. for blender */
    s->far = split_files ? 6.0 : -1.0;
    s->ndc_ok = 0;
    s->format = split_files ? "blender" : "instant-ngp";
    s->poses = malloc((size_t)n * 12 * sizeof(double));
    s->names = calloc(n, sizeof(char *));
    s->i_train = malloc((size_t)n * sizeof(int));
    s->i_test = malloc((size_t)n * sizeof(int));
    if (!s->poses || !s->names || !s->i_train || !s->i_test) {
        dn_fail(err, "%s: out of memory", datadir);
        goto done;
    }
    for (int i = 0; i < n; i++) {
        memcpy(s->poses + 12 * i, fs.f[i].pose, 12 * sizeof(double));
        s->names[i] = fs.f[i].name;
        fs.f[i].name = NULL;
        if (fs.f[i].split) s->i_test[s->n_test++] = i;
        else s->i_train[s->n_train++] = i;
    }
    if (s->n_train == 0) {
        dn_fail(err, "%s: no training views (llffhold = %d holds out every frame)", ipath, opt->llffhold);
        goto done;
    }
    if (opt->load_images) {
        s->images = malloc((size_t)n * H2 * W2 * 3 * sizeof(float));
        if (!s->images) {
            dn_fail(err, "%s: out of memory for %d images of %dx%d", datadir, n, W2, H2);
            goto done;
        }
        for (int i = 0; i < n; i++)
            if (load_frame_image(fs.f[i].path, W, H, W2, H2, opt, s->images + (size_t)i * H2 * W2 * 3, err) != 0)
                goto done;
    }

    /* Render path: NeRF's 40 poses pose_spherical(angle, -30, 4), angle in
     * linspace(-180, 180, 41)[:-1]; for transforms.json the radius is the mean
     * distance of the training cameras from the origin (colmap2nerf centres the scene). */
    double radius = 4.0;
    if (!split_files) {
        radius = 0;
        for (int t = 0; t < s->n_train; t++) {
            const double *p = s->poses + 12 * s->i_train[t];
            radius += sqrt(p[3] * p[3] + p[7] * p[7] + p[11] * p[11]);
        }
        radius /= s->n_train;
    }
    s->n_render = 40;
    s->render_poses = malloc(40 * 12 * sizeof(double));
    if (!s->render_poses) {
        dn_fail(err, "%s: out of memory", datadir);
        goto done;
    }
    for (int j = 0; j < 40; j++) blender_pose_spherical(-180.0 + 9.0 * j, -30.0, radius, s->render_poses + 12 * j);
    rc = 0;

done:
    if (rc != 0) scene_free(s);
    frames_free(&fs);
    cJSON_Delete(jtr);
    cJSON_Delete(jte);
    return rc;
}
