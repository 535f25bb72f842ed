/* LLFF loader against the published load_llff_data (golden cases
 * llff_room1_motion_f2, llff_fern and llff_fern_rows), plus its error cases. */
#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include "testutil.h"
#include "../src/data/llff.h"
#include "../src/io/image.h"
#include "../src/io/npy.h"

/* The golden poses/bds/render_poses are float32 and the published loader works in float32
 * after the axis reorder; we compute in double. 1e-5 relative, with 1e-6 absolute for
 * entries near 0 (float32 round-off of O(1) quantities is ~1e-7). */
#define RTOL 1e-5
#define ATOL 1e-6

static LlffOptions default_opts(int factor, int load_images) {
    LlffOptions o = {factor, 8, 1.0, 1.0, load_images, 0};
    return o;
}

/* Golden (n, 3, 5) -> 3x4 part and column 4 (H, W, focal) per pose. */
static void split_poses(const double *g, int n, double *p34, double *hwf) {
    for (int i = 0; i < n; i++)
        for (int r = 0; r < 3; r++) {
            for (int c = 0; c < 4; c++) p34[i * 12 + r * 4 + c] = g[i * 15 + r * 5 + c];
            hwf[i * 3 + r] = g[i * 15 + r * 5 + 4];
        }
}

static void compare_golden(const char *gcase, const Scene *s, int check_pixels) {
    size_t np, nb, nr, ns;
    double *gp = tu_load_f64(gcase, "poses", &np);
    double *gb = tu_load_f64(gcase, "bds", &nb);
    double *gr = tu_load_f64(gcase, "render_poses", &nr);
    double *gs = tu_load_f64(gcase, "image_shape", &ns);
    char label[128];
    CHECK(ns == 4);
    CHECK(s->n == (int)gs[0] && s->H == (int)gs[1] && s->W == (int)gs[2] && gs[3] == 3);
    CHECK(np == (size_t)s->n * 15 && nb == (size_t)s->n * 2);
    CHECK(nr == 120 * 15 && s->n_render == 120);
    if (np != (size_t)s->n * 15 || nr != 120 * 15) goto done;
    {
        double *p34 = malloc(np * sizeof(double)), *hwf = malloc(s->n * 3 * sizeof(double));
        double *r34 = malloc(120 * 12 * sizeof(double)), *rhwf = malloc(120 * 3 * sizeof(double));
        split_poses(gp, s->n, p34, hwf);
        split_poses(gr, 120, r34, rhwf);
        snprintf(label, sizeof label, "%s poses", gcase);
        tu_close(label, s->poses, p34, (size_t)s->n * 12, RTOL, ATOL);
        snprintf(label, sizeof label, "%s bds", gcase);
        tu_close(label, s->bds, gb, (size_t)s->n * 2, RTOL, ATOL);
        snprintf(label, sizeof label, "%s render_poses", gcase);
        tu_close(label, s->render_poses, r34, 120 * 12, RTOL, ATOL);
        /* H, W exact; focal/factor stored as float32: 1e-6 relative */
        double mine[3] = {s->H, s->W, s->focal};
        snprintf(label, sizeof label, "%s hwf (pose 0)", gcase);
        tu_close(label, mine, hwf, 3, 1e-6, 0);
        snprintf(label, sizeof label, "%s hwf (render pose 0)", gcase);
        tu_close(label, mine, rhwf, 3, 1e-6, 0);
        free(p34); free(hwf); free(r34); free(rhwf);
    }
    if (check_pixels) {
        double *gsum = tu_load_f64(gcase, "image0_pixel_sum", NULL);
        double sum = 0;
        for (size_t i = 0; i < (size_t)s->H * s->W * 3; i++) sum += s->images[i];
        /* byte/255 values stored as float32 (as published): 1e-7 relative covers their rounding */
        snprintf(label, sizeof label, "%s image0_pixel_sum", gcase);
        tu_close(label, &sum, gsum, 1, 1e-7, 0);
        free(gsum);
    }
done:
    free(gp); free(gb); free(gr); free(gs);
}

static void test_room1(void) {
    Scene s;
    DnErr err;
    LlffOptions o = default_opts(2, 1);
    int rc = llff_load(DN_SOURCE_DIR "/demo/room1_motion", &o, &s, &err);
    if (rc) printf("room1: %s\n", err.msg);
    CHECK(rc == 0);
    if (rc) return;
    compare_golden("llff_room1_motion_f2", &s, 1);
    /* llffhold 8 over 34 views: test 0, 8, 16, 24, 32 */
    CHECK(s.n_test == 5 && s.n_train == 29);
    for (int k = 0; k < s.n_test && k < 5; k++) CHECK(s.i_test[k] == 8 * k);
    CHECK(s.i_train[0] == 1 && s.i_train[6] == 7 && s.i_train[7] == 9 && s.i_train[28] == 33);
    CHECK(!strcmp(s.names[0], "000.png") && !strcmp(s.names[33], "033.png"));
    scene_free(&s);
}

/* ---- temp scene helpers ---- */

static int copy_file(const char *src, const char *dst) {
    FILE *a = fopen(src, "rb"), *b = a ? fopen(dst, "wb") : NULL;
    char buf[8192];
    size_t k;
    int ok = a && b;
    while (ok && (k = fread(buf, 1, sizeof buf, a)) > 0) ok = fwrite(buf, 1, k, b) == k;
    if (a) fclose(a);
    if (b && fclose(b)) ok = 0;
    return ok ? 0 : -1;
}

static void rm_tree(const char *dir) {
    DIR *d = opendir(dir);
    if (!d) return;
    struct dirent *e;
    char p[4096];
    while ((e = readdir(d))) {
        if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        struct stat st;
        if (stat(p, &st) == 0 && S_ISDIR(st.st_mode)) rm_tree(p);
        else unlink(p);
    }
    closedir(d);
    rmdir(dir);
}

/* Writes n flat grey W x H PNGs named 000.png.. into dir/sub. */
static int write_images(const char *dir, const char *sub, int n, int W, int H) {
    char p[4096];
    snprintf(p, sizeof p, "%s/%s", dir, sub);
    mkdir(p, 0755);
    float *img = malloc((size_t)W * H * 3 * sizeof(float));
    for (size_t i = 0; i < (size_t)W * H * 3; i++) img[i] = 0.5f;
    DnErr err;
    int rc = 0;
    for (int i = 0; i < n && !rc; i++) {
        snprintf(p, sizeof p, "%s/%s/%03d.png", dir, sub, i);
        rc = image_save_png(p, img, W, H, &err);
        if (rc) printf("write_images: %s\n", err.msg);
    }
    free(img);
    return rc;
}

static int make_tmp(char *buf, size_t cap) {
    snprintf(buf, cap, "/tmp/dn_llff_XXXXXX");
    return mkdtemp(buf) ? 0 : -1;
}

/* Loads and expects failure with a message containing `want`. */
static void expect_fail(const char *what, const char *dir, const LlffOptions *o, const char *want) {
    Scene s;
    DnErr err;
    err.msg[0] = 0;
    int rc = llff_load(dir, o, &s, &err);
    int ok = rc == -1 && strstr(err.msg, want) != NULL;
    printf("%-44s %s  \"%s\"\n", what, ok ? "ok  " : "FAIL", err.msg);
    if (!ok) tu_failures++;
    if (rc == 0) scene_free(&s);
}

/* Writes dir/poses_bounds.npy from raw fern poses, modified by `edit`. */
static int write_npy(const char *dir, const double *raw, int n, int cols) {
    char p[4096];
    snprintf(p, sizeof p, "%s/poses_bounds.npy", dir);
    long shape[2] = {n, cols};
    DnErr err;
    double *buf = malloc((size_t)n * cols * sizeof(double));
    for (int i = 0; i < n; i++)
        for (int j = 0; j < cols; j++) buf[i * cols + j] = raw[i * 17 + (j < 17 ? j : 16)];
    int rc = npy_save(p, NPY_F64, 2, shape, buf, &err);
    if (rc) printf("write_npy: %s\n", err.msg);
    free(buf);
    return rc;
}

static void test_fern_and_errors(void) {
    const char *fern_npy = DN_SOURCE_DIR "/tests/data/fern/poses_bounds.npy";
    char tmp[256], p[4096];
    if (make_tmp(tmp, sizeof tmp)) { CHECK(!"mkdtemp"); return; }
    snprintf(p, sizeof p, "%s/poses_bounds.npy", tmp);
    CHECK(copy_file(fern_npy, p) == 0);
    /* fern images are not shipped: 20 placeholders of the images_8 size (504 x 378) */
    CHECK(write_images(tmp, "images_8", 20, 504, 378) == 0);

    Scene s;
    DnErr err;
    LlffOptions o = default_opts(8, 0);
    int rc = llff_load(tmp, &o, &s, &err);
    if (rc) printf("fern: %s\n", err.msg);
    CHECK(rc == 0);
    if (rc == 0) {
        CHECK(s.images == NULL);
        compare_golden("llff_fern", &s, 0);
        CHECK(s.n_test == 3 && s.i_test[1] == 8 && s.i_test[2] == 16 && s.n_train == 17);
        scene_free(&s);
    }
    /* radius scale touches x and y of the spiral only; focus scale moves the look-at point */
    {
        LlffOptions o2 = o;
        o2.render_radius_scale = 0.5;
        Scene a, b;
        if (llff_load(tmp, &o, &a, &err) == 0 && llff_load(tmp, &o2, &b, &err) == 0) {
            double diff = 0;
            for (int i = 0; i < a.n * 12; i++) diff = fmax(diff, fabs(a.poses[i] - b.poses[i]));
            CHECK(diff == 0);
            CHECK(fabs(a.render_poses[3] - b.render_poses[3]) > 1e-6); /* render pose 0 x translation */
            scene_free(&a);
            scene_free(&b);
        } else CHECK(!"load with radius scale");
    }

    /* factor 1 with no images_1/: falls back to images/, focal not divided */
    {
        char t1[256];
        if (make_tmp(t1, sizeof t1) == 0) {
            snprintf(p, sizeof p, "%s/poses_bounds.npy", t1);
            CHECK(copy_file(fern_npy, p) == 0);
            CHECK(write_images(t1, "images", 20, 40, 30) == 0);
            LlffOptions o1 = default_opts(1, 1);
            Scene s1, s8;
            LlffOptions o8 = default_opts(8, 0);
            int r1 = llff_load(t1, &o1, &s1, &err);
            if (r1) printf("factor 1: %s\n", err.msg);
            CHECK(r1 == 0);
            if (r1 == 0 && llff_load(tmp, &o8, &s8, &err) == 0) {
                CHECK(s1.H == 30 && s1.W == 40 && s1.images != NULL && fabs(s1.images[7] - 128.0 / 255) < 1e-7);
                printf("factor 1 focal %.6f, factor 8 focal %.6f\n", s1.focal, s8.focal);
                CHECK(fabs(s1.focal - 8 * s8.focal) < 1e-9 * s1.focal);
                scene_free(&s8);
            }
            if (r1 == 0) scene_free(&s1);
            LlffOptions o0 = default_opts(0, 0);
            rc = llff_load(t1, &o0, &s1, &err);
            CHECK(rc == 0);
            if (rc == 0) scene_free(&s1);
            LlffOptions o4 = default_opts(4, 0);
            expect_fail("missing images_4/", t1, &o4, "/images_4: no such directory");
            rm_tree(t1);
        }
    }

    /* error cases */
    expect_fail("missing datadir", "/nonexistent/dn_scene", &o, "/nonexistent/dn_scene: no such directory");
    LlffOptions bad = o;
    bad.llffhold = 0;
    expect_fail("llffhold 0", tmp, &bad, "llffhold must be > 0");

    snprintf(p, sizeof p, "%s/images_8/019.png", tmp);
    unlink(p);
    char want[4200];
    snprintf(want, sizeof want, "%s/images_8: 19 images but poses_bounds.npy has 20 poses", tmp);
    expect_fail("wrong image count", tmp, &o, want);
    /* a differently sized image */
    {
        float px[3 * 8 * 6] = {0};
        CHECK(image_save_png(p, px, 8, 6, &err) == 0);
        LlffOptions ol = default_opts(8, 1);
        expect_fail("image size mismatch", tmp, &ol, "019.png: image is 8x6 but 000.png is 504x378");
    }

    NpyArray a;
    if (npy_load(fern_npy, &a, &err) == 0) {
        int n = (int)a.shape[0];
        double *raw = malloc(a.count * sizeof(double));
        for (size_t i = 0; i < a.count; i++) raw[i] = npy_get(&a, i);
        npy_free(&a);
        CHECK(write_npy(tmp, raw, n, 16) == 0);
        expect_fail("bad npy shape (20, 16)", tmp, &o, "poses_bounds.npy: expected shape (N, 17), got (20, 16)");
        raw[3 * 17 + 15] = -0.5;
        CHECK(write_npy(tmp, raw, n, 17) == 0);
        expect_fail("negative bound", tmp, &o, "bounds of row 3 must be positive");
        raw[3 * 17 + 15] = 1;
        raw[5 * 17 + 3] = NAN;
        CHECK(write_npy(tmp, raw, n, 17) == 0);
        expect_fail("NaN in poses", tmp, &o, "non-finite value in row 5, column 3");
        free(raw);
    } else {
        printf("cannot load %s: %s\n", fern_npy, err.msg);
        CHECK(0);
    }
    snprintf(p, sizeof p, "%s/poses_bounds.npy", tmp);
    unlink(p);
    expect_fail("missing poses_bounds.npy", tmp, &o, "poses_bounds.npy");
    rm_tree(tmp);
}

static void v_norm(double *v) {
    double n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (int k = 0; k < 3; k++) v[k] /= n;
}

/* spherify: 20 cameras at distance 3 from a point C, all looking at it, bounds
 * 0.5 and 1.5 times that distance. Recentring, the bound rescale and spherify
 * are similarities, so afterwards every camera is at distance 1 from the origin
 * looking at it, the bounds are 0.5 / 1.5, and the render circle lies on the
 * unit sphere at the cameras' mean height, looking at the origin. */
static void test_spherify(void) {
    char tmp[] = "/tmp/dn_llff_sph_XXXXXX";
    CHECK(mkdtemp(tmp) != NULL);
    char d[4200], p[4300];
    snprintf(d, sizeof d, "%s/images_8", tmp);
    mkdir(d, 0755);
    const int n = 20;
    float px[3 * 8 * 6] = {0};
    DnErr err;
    for (int i = 0; i < n; i++) {
        snprintf(p, sizeof p, "%s/%03d.png", d, i);
        CHECK(image_save_png(p, px, 8, 6, &err) == 0);
    }
    const double C[3] = {0.4, -1.2, 2.0}, r = 3.0;
    double raw[20 * 17];
    for (int i = 0; i < n; i++) {
        double th = 2.3 * i, el = 0.2 + 0.05 * (i % 7); /* a spread over the upper sphere */
        double u[3] = {cos(th) * cos(el), sin(th) * cos(el), sin(el)}, pos[3], z[3], x[3], y[3];
        double up[3] = {0, 0, 1};
        for (int k = 0; k < 3; k++) pos[k] = C[k] + r * u[k], z[k] = u[k]; /* z: backward */
        x[0] = up[1] * z[2] - up[2] * z[1], x[1] = up[2] * z[0] - up[0] * z[2], x[2] = up[0] * z[1] - up[1] * z[0];
        v_norm(x);
        y[0] = z[1] * x[2] - z[2] * x[1], y[1] = z[2] * x[0] - z[0] * x[2], y[2] = z[0] * x[1] - z[1] * x[0];
        for (int k = 0; k < 3; k++) { /* LLFF's raw columns: [-y, x, z, pos, hwf] */
            double *row = raw + i * 17 + k * 5;
            row[0] = -y[k], row[1] = x[k], row[2] = z[k], row[3] = pos[k];
        }
        raw[i * 17 + 4] = 6, raw[i * 17 + 9] = 8, raw[i * 17 + 14] = 10;
        raw[i * 17 + 15] = 0.5 * r, raw[i * 17 + 16] = 1.5 * r;
    }
    CHECK(write_npy(tmp, raw, n, 17) == 0);
    LlffOptions o = default_opts(8, 0);
    o.spherify = 1;
    Scene s;
    CHECK(llff_load(tmp, &o, &s, &err) == 0);
    double worst_r = 0, worst_dir = 0, worst_b = 0, worst_orth = 0, zh = 0;
    for (int i = 0; i < s.n; i++) {
        const double *q = s.poses + i * 12;
        double t[3] = {q[3], q[7], q[11]}, len = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
        zh += t[2] / s.n;
        worst_r = fmax(worst_r, fabs(len - 1));
        for (int k = 0; k < 3; k++) worst_dir = fmax(worst_dir, fabs(q[k * 4 + 2] - t[k] / len));
        worst_b = fmax(worst_b, fmax(fabs(s.bds[2 * i] - 0.5), fabs(s.bds[2 * i + 1] - 1.5)));
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++) {
                double dot = q[a] * q[b] + q[4 + a] * q[4 + b] + q[8 + a] * q[8 + b];
                worst_orth = fmax(worst_orth, fabs(dot - (a == b)));
            }
    }
    printf("spherify: |t|-1 %.2e, z axis %.2e, bounds %.2e, orthonormality %.2e\n", worst_r, worst_dir, worst_b,
           worst_orth);
    CHECK(worst_r < 1e-9 && worst_dir < 1e-9 && worst_b < 1e-9 && worst_orth < 1e-9);
    CHECK(fabs(s.near - 0.45) < 1e-9 && fabs(s.far - 1.5) < 1e-9);
    CHECK(s.n_render == 120);
    double worst_path = 0;
    for (int j = 0; j < s.n_render; j++) {
        const double *m = s.render_poses + j * 12;
        double t[3] = {m[3], m[7], m[11]}, len = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
        worst_path = fmax(worst_path, fabs(len - 1) + fabs(t[2] - zh));
        for (int k = 0; k < 3; k++) worst_path = fmax(worst_path, fabs(m[k * 4 + 2] - t[k]));
        /* the published x axis: normalize(z x (0, 0, -1)) */
        double x[3] = {-t[1], t[0], 0};
        v_norm(x);
        for (int k = 0; k < 3; k++) worst_path = fmax(worst_path, fabs(m[k * 4] - x[k]));
    }
    /* np.linspace(0, 2 pi, 120): the last pose repeats the first */
    const double *f = s.render_poses, *l = s.render_poses + 119 * 12;
    for (int k = 0; k < 12; k++) worst_path = fmax(worst_path, fabs(f[k] - l[k]));
    printf("spherify: render circle error %.2e (height %.4f)\n", worst_path, zh);
    CHECK(worst_path < 1e-9);
    scene_free(&s);
    /* all optical axes parallel: refused */
    for (int i = 0; i < n; i++)
        for (int k = 0; k < 3; k++) {
            double *row = raw + i * 17 + k * 5;
            row[0] = -(k == 1), row[1] = (k == 0), row[2] = (k == 2), row[3] = 0.1 * i * (k + 1);
        }
    CHECK(write_npy(tmp, raw, n, 17) == 0);
    CHECK(llff_load(tmp, &o, &s, &err) != 0 && strstr(err.msg, "parallel") && strstr(err.msg, tmp));
    rm_tree(tmp);
}

/* Rows of two fern images (images_8) as loaded, against the published
 * loader's (llff_fern_rows): they catch flipped rows, swapped channels or a
 * wrong image order. The project ships those two photos (tests/data/fern/
 * images_8: image000.png, image007.png); the scene is fern's poses_bounds with
 * 18 grey placeholders named to sort between and after them, so the photos
 * load as images 0 and 7 exactly as in the full scene. */
static void test_fern_rows(void) {
    char dir[256], p[4096], src[4096];
    if (make_tmp(dir, sizeof dir)) { CHECK(!"mkdtemp"); return; }
    snprintf(p, sizeof p, "%s/poses_bounds.npy", dir);
    CHECK(copy_file(DN_SOURCE_DIR "/tests/data/fern/poses_bounds.npy", p) == 0);
    CHECK(write_images(dir, "images_8", 20, 504, 378) == 0); /* 000.png ... 019.png */
    static const char *const photo[2] = {"image000.png", "image007.png"};
    static const int slot[2] = {0, 7};
    for (int k = 0; k < 2; k++) {
        snprintf(p, sizeof p, "%s/images_8/%03d.png", dir, slot[k]);
        remove(p);
        snprintf(p, sizeof p, "%s/images_8/%03d_%s", dir, slot[k], photo[k]); /* sorts where NNN.png was */
        snprintf(src, sizeof src, DN_SOURCE_DIR "/tests/data/fern/images_8/%s", photo[k]);
        CHECK(copy_file(src, p) == 0);
    }
    Scene s;
    DnErr err;
    LlffOptions o = default_opts(8, 1);
    int rc = llff_load(dir, &o, &s, &err);
    if (rc) printf("fern rows: %s\n", err.msg);
    CHECK(rc == 0);
    if (rc) return;
    CHECK(s.n == 20 && s.W == 504 && s.H == 378);
    static const struct {
        const char *name;
        int image, row0;
    } cases[] = {{"image0_rows_0_4", 0, 0}, {"image7_rows_100_104", 7, 100}};
    for (int c = 0; c < 2 && s.n == 20 && s.W == 504 && s.H == 378; c++) {
        size_t n;
        double *g = tu_load_f64("llff_fern_rows", cases[c].name, &n);
        CHECK(n == (size_t)4 * s.W * 3);
        if (n == (size_t)4 * s.W * 3) {
            real *mine = malloc(n * sizeof(real));
            const float *src = s.images + ((size_t)cases[c].image * s.H + cases[c].row0) * s.W * 3;
            for (size_t i = 0; i < n; i++) mine[i] = (real)src[i];
            /* bytes / 255 in float32 both sides: 1e-6 absolute covers the rounding
             * (6e-8 for values <= 1); one grey level is 3.9e-3 */
            char label[128];
            snprintf(label, sizeof label, "llff_fern_rows %s (%s)", cases[c].name, s.names[cases[c].image]);
            tu_close(label, mine, g, n, 0, 1e-6);
            free(mine);
        }
        free(g);
    }
    scene_free(&s);
    rm_tree(dir);
}

/* llff_near_outlier: the median of the near bounds 2.2, 2.0, 1.9, 2.1, x is
 * 2.0 (for x below it), so x = 0.9 (0.45 x) is flagged as view 4, x = 1.1
 * (0.55 x) is not; no bounds (Blender) never is. */
static void test_near_outlier(void) {
    double bds[10] = {2.2, 8, 2.0, 8, 1.9, 8, 2.1, 8, 0.9, 8};
    Scene s;
    memset(&s, 0, sizeof s);
    s.n = 5;
    s.bds = bds;
    int v = -1;
    double r = 0;
    CHECK(llff_near_outlier(&s, &v, &r) == 1 && v == 4 && fabs(r - 0.45) < 1e-12);
    printf("near outlier: view %d, %.3f x the median\n", v, r);
    bds[8] = 1.1;
    v = -1;
    CHECK(llff_near_outlier(&s, &v, &r) == 0 && v == -1);
    CHECK(bds[0] == 2.2 && bds[4] == 1.9); /* the bounds are left as they were */
    /* an even count: the median is the mean of the middle two, (2.0 + 2.1) / 2
     * = 2.05 for 2.2, 2.0, 2.1, x: x = 1.0 is 0.4878 x it, x = 1.03 (0.5024 x)
     * is not flagged (the upper middle alone, 2.1, would flag it) */
    double b4[8] = {2.2, 8, 2.0, 8, 2.1, 8, 1.0, 8};
    s.n = 4;
    s.bds = b4;
    CHECK(llff_near_outlier(&s, &v, &r) == 1 && v == 3 && fabs(r - 1.0 / 2.05) < 1e-12);
    b4[6] = 1.03;
    CHECK(llff_near_outlier(&s, &v, &r) == 0);
    s.bds = NULL;
    CHECK(llff_near_outlier(&s, &v, &r) == 0);
}

int main(void) {
    test_room1();
    test_fern_and_errors();
    test_fern_rows();
    test_spherify();
    test_near_outlier();
    return tu_finish("test64_llff");
}
