/* COLMAP model readers (bin and txt) and the COLMAP -> LLFF conversion on the
 * tiny fixture of tests/data/colmap_tiny (see its make_fixture.py), against
 * values worked out by hand; camera-model focals; malformed models; the
 * similarity alignment used by `colmap --compare-poses`. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "../src/data/colmap_to_llff.h"
#include "../src/io/colmap_model.h"
#include "../src/core/cmp.h"
#include "testutil.h"

#define PI 3.14159265358979323846
#define FIX DN_SOURCE_DIR "/tests/data/colmap_tiny"

/* The text fixture writes doubles with repr(), so both formats must agree
 * bit for bit: compare with ==. */
static void same_models(const ColmapModel *a, const ColmapModel *b) {
    CHECK(a->n_cameras == 3 && b->n_cameras == 3);
    CHECK(a->n_images == 3 && b->n_images == 3);
    CHECK(a->n_points == 6 && b->n_points == 6);
    if (a->n_cameras != b->n_cameras || a->n_images != b->n_images || a->n_points != b->n_points) return;
    for (int i = 0; i < a->n_cameras; i++) {
        const ColmapCamera *x = &a->cameras[i], *y = &b->cameras[i];
        CHECK(x->id == y->id && x->model == y->model && x->width == y->width && x->height == y->height);
        CHECK(x->num_params == y->num_params);
        for (int k = 0; k < x->num_params; k++) CHECK(x->params[k] == y->params[k]);
    }
    for (int i = 0; i < a->n_images; i++) {
        const ColmapImage *x = &a->images[i], *y = &b->images[i];
        CHECK(x->id == y->id && x->camera_id == y->camera_id && !strcmp(x->name, y->name));
        for (int k = 0; k < 4; k++) CHECK(x->qvec[k] == y->qvec[k]);
        for (int k = 0; k < 3; k++) CHECK(x->tvec[k] == y->tvec[k]);
        CHECK(x->num_points2d == y->num_points2d);
        if (x->num_points2d != y->num_points2d) continue;
        for (long k = 0; k < x->num_points2d; k++) {
            CHECK(x->xy[2 * k] == y->xy[2 * k] && x->xy[2 * k + 1] == y->xy[2 * k + 1]);
            CHECK(x->point3d_ids[k] == y->point3d_ids[k]);
        }
    }
    for (long i = 0; i < a->n_points; i++) {
        const ColmapPoint *x = &a->points[i], *y = &b->points[i];
        CHECK(x->id == y->id && x->error == y->error && x->track_len == y->track_len);
        for (int k = 0; k < 3; k++) CHECK(x->xyz[k] == y->xyz[k] && x->rgb[k] == y->rgb[k]);
        if (x->track_len != y->track_len) continue;
        for (long k = 0; k < 2 * x->track_len; k++) CHECK(x->track[k] == y->track[k]);
    }
}

static void test_read(void) {
    ColmapModel t, b, d;
    DnErr err;
    int rt = colmap_model_read(FIX "/sparse_txt", &t, &err);
    if (rt) fprintf(stderr, "txt: %s\n", err.msg);
    int rb = colmap_model_read(FIX "/sparse_bin", &b, &err);
    if (rb) fprintf(stderr, "bin: %s\n", err.msg);
    CHECK(rt == 0 && rb == 0);
    if (rt || rb) return;
    CHECK(!t.is_binary && b.is_binary);
    same_models(&t, &b);
    /* a few fields against make_fixture.py */
    CHECK(b.cameras[0].model == COLMAP_SIMPLE_RADIAL && b.cameras[0].width == 8 && b.cameras[0].height == 6);
    CHECK(b.cameras[0].params[3] == 0.01);
    CHECK(b.cameras[2].model == COLMAP_OPENCV && b.cameras[2].num_params == 8 && b.cameras[2].params[7] == 0.001);
    CHECK(b.images[1].id == 1 && !strcmp(b.images[1].name, "b.png") && b.images[1].tvec[2] == 3.0);
    CHECK(b.images[0].num_points2d == 8 && b.images[0].point3d_ids[0] == -1 && b.images[0].point3d_ids[2] == 10);
    CHECK(b.points[0].id == 10 && b.points[0].track_len == 4 && b.points[0].rgb[0] == 200);
    CHECK(b.points[5].id == 30 && b.points[5].xyz[2] == 1.5 && b.points[5].error == 0.375);
    /* colmap_model_read of the binary set is colmap_model_read_bin */
    CHECK(colmap_model_read_bin(FIX "/sparse_bin", &d, &err) == 0);
    same_models(&b, &d);
    colmap_model_free(&d);
    colmap_model_free(&t);
    colmap_model_free(&b);
}

/* Hand values. Rows sorted by name (a, b, c). LLFF columns are COLMAP's c2w
 * columns (y, x, -z), then the centre, then (h, w, f) = (6, 8, 10).
 *   a: c2w = I.
 *   b: R = Ry(90) = [[0,0,1],[0,1,0],[-1,0,0]], c2w rot = R^T, centre -R^T t
 *      = (3, -2, -1); depth = 3 - X.
 *   c: R = diag(1,-1,-1), centre (0, 0, 5); depth = 5 - Z.
 * Depths of the points each image sees (point 10 seen twice by a counts once):
 *   a {2, 1, 3, 4, 2.5, 1.5}, b {2, 3, 4, 2.5}, c {3, 2, 2.5, 3.5}.
 * np.percentile linear, q = 0.1: index (n-1) * 0.001; q = 99.9: (n-1) * 0.999:
 *   a: 1 + 0.5 * 0.005 = 1.0025,   3 + 1 * 0.995 = 3.995
 *   b: 2 + 0.5 * 0.003 = 2.0015,   3 + 1 * 0.997 = 3.997
 *   c: 2 + 0.5 * 0.003 = 2.0015,   3 + 0.5 * 0.997 = 3.4985
 * Tolerance 1e-12: the only error is the rounding of sqrt(0.5) in b's qvec. */
static const double WANT[3][17] = {
    {0, 1, 0, 0, 6, 1, 0, 0, 0, 8, 0, 0, -1, 0, 10, 1.0025, 3.995},
    {0, 0, 1, 3, 6, 1, 0, 0, -2, 8, 0, 1, 0, -1, 10, 2.0015, 3.997},
    {0, 1, 0, 0, 6, -1, 0, 0, 0, 8, 0, 0, 1, 5, 10, 2.0015, 3.4985},
};

static void test_convert(const char *dir) {
    ColmapModel m;
    DnErr err;
    LlffPoses lp;
    if (colmap_model_read(dir, &m, &err)) { fprintf(stderr, "%s\n", err.msg); CHECK(0); return; }
    int rc = colmap_to_llff(&m, dir, &lp, &err);
    if (rc) fprintf(stderr, "%s\n", err.msg);
    CHECK(rc == 0);
    if (!rc) {
        CHECK(lp.n == 3);
        CHECK(!strcmp(lp.names[0], "a.png") && !strcmp(lp.names[1], "b.png") && !strcmp(lp.names[2], "c.png"));
        CHECK(lp.width == 8 && lp.height == 6 && lp.focal == 10.0);
        double worst = 0;
        for (int i = 0; i < 3; i++)
            for (int k = 0; k < 17; k++) {
                double e = fabs(lp.rows[i * 17 + k] - WANT[i][k]);
                if (e > 1e-12) fprintf(stderr, "%s row %d col %d: %.17g, want %.17g\n", dir, i, k, lp.rows[i * 17 + k],
                                       WANT[i][k]);
                if (e > worst) worst = e;
            }
        printf("%s: conversion vs hand values, max abs error %.3g\n", dir, worst);
        CHECK(worst <= 1e-12);
        /* the SIMPLE_RADIAL k is reported, not dropped */
        CHECK(strstr(lp.notes, "distortion k=0.01") != NULL);
        llff_poses_free(&lp);
    }
    /* An image no 3D point sees has no bounds: drop c.png (id 5) from every track. */
    for (long p = 0; p < m.n_points; p++) {
        long w = 0;
        for (long k = 0; k < m.points[p].track_len; k++)
            if (m.points[p].track[2 * k] != 5) {
                m.points[p].track[2 * w] = m.points[p].track[2 * k];
                m.points[p].track[2 * w + 1] = m.points[p].track[2 * k + 1];
                w++;
            }
        m.points[p].track_len = w;
    }
    CHECK(colmap_to_llff(&m, dir, &lp, &err) == -1);
    CHECK(strstr(err.msg, dir) && strstr(err.msg, "c.png") && strstr(err.msg, "no 3D point"));
    colmap_model_free(&m);
}

static void test_percentile(void) {
    /* numpy: np.percentile([5,1,4,2,3], [0.1, 50, 99.9]) = 1.004, 3, 4.996 */
    double v[5] = {5, 1, 4, 2, 3};
    CHECK(fabs(dn_percentile(v, 5, 0.1) - 1.004) < 1e-15);
    CHECK(dn_percentile(v, 5, 50) == 3.0);
    CHECK(fabs(dn_percentile(v, 5, 99.9) - 4.996) < 1e-15);
    double one = 7;
    CHECK(dn_percentile(&one, 1, 0.1) == 7 && dn_percentile(&one, 1, 99.9) == 7);
}

static ColmapCamera cam(int model, const double *p) {
    ColmapCamera c;
    memset(&c, 0, sizeof c);
    c.id = 1;
    c.model = model;
    c.width = 100;
    c.height = 80;
    c.num_params = colmap_camera_model_num_params(model);
    memcpy(c.params, p, (size_t)c.num_params * sizeof *p);
    return c;
}

static void test_focal(void) {
    DnErr err;
    char note[512];
    double f;
    struct {
        int model;
        double p[12];
        double f;
        const char *note; /* substring expected in the note, "" for none */
    } ok[] = {
        {COLMAP_SIMPLE_PINHOLE, {70, 50, 40}, 70, ""},
        {COLMAP_PINHOLE, {70, 70.05, 50, 40}, 70, ""},                      /* 0.07%: within 0.1% */
        {COLMAP_PINHOLE, {70, 71, 50, 40}, 70, "fx 70 and fy 71 differ"},  /* 1.4% */
        {COLMAP_SIMPLE_RADIAL, {65, 50, 40, 0}, 65, ""},
        {COLMAP_SIMPLE_RADIAL, {65, 50, 40, -0.02}, 65, "distortion k=-0.02 "},
        {COLMAP_RADIAL, {66, 50, 40, 0.1, -0.01}, 66, "distortion k1=0.1 k2=-0.01 "},
        {COLMAP_OPENCV, {67, 67, 50, 40, 0.1, 0, 0, 0.003}, 67, "distortion k1=0.1 p2=0.003 "},
        {COLMAP_OPENCV, {68, 68, 60, 40, 0, 0, 0, 0}, 68, "principal point (60, 40)"},
    };
    for (size_t i = 0; i < sizeof ok / sizeof *ok; i++) {
        ColmapCamera c = cam(ok[i].model, ok[i].p);
        note[0] = 0;
        int rc = colmap_camera_focal(&c, &f, note, sizeof note, &err);
        CHECK(rc == 0 && f == ok[i].f);
        if (*ok[i].note) {
            if (!strstr(note, ok[i].note)) fprintf(stderr, "case %zu note '%s', want '%s'\n", i, note, ok[i].note);
            CHECK(strstr(note, ok[i].note) != NULL);
        } else {
            if (note[0]) fprintf(stderr, "case %zu: unexpected note '%s'\n", i, note);
            CHECK(note[0] == 0);
        }
    }
    int bad[] = {COLMAP_OPENCV_FISHEYE, COLMAP_FULL_OPENCV, COLMAP_FOV, COLMAP_SIMPLE_RADIAL_FISHEYE,
                 COLMAP_RADIAL_FISHEYE, COLMAP_THIN_PRISM_FISHEYE};
    double p[12] = {50, 50, 50, 40};
    for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
        ColmapCamera c = cam(bad[i], p);
        CHECK(colmap_camera_focal(&c, &f, note, sizeof note, &err) == -1);
        CHECK(strstr(err.msg, colmap_camera_model_name(bad[i])) && strstr(err.msg, "not supported"));
    }
    CHECK(colmap_camera_model_id("OPENCV") == COLMAP_OPENCV && colmap_camera_model_id("BOGUS") == -1);
}

/* ---- malformed models ------------------------------------------------------------ */

static char g_tmp[256];

static unsigned char *read_all(const char *path, size_t *n) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    unsigned char *b = malloc(1 << 16);
    *n = fread(b, 1, 1 << 16, f);
    fclose(f);
    return b;
}
static void write_all(const char *path, const void *b, size_t n) {
    FILE *f = fopen(path, "wb");
    if (f) { fwrite(b, 1, n, f); fclose(f); }
}
/* g_tmp/<sub>/ holding copies of the fixture's files of kind ext. */
static const char *copy_model(const char *sub, const char *ext) {
    static char dir[512];
    snprintf(dir, sizeof dir, "%s/%s", g_tmp, sub);
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "mkdir -p '%s' && cp '%s/sparse_%s/'* '%s/'", dir, FIX, ext, dir);
    if (system(cmd) != 0) fprintf(stderr, "cannot copy the fixture to %s\n", dir);
    return dir;
}
/* Expects the read of dir to fail with every substring in want[] in the message. */
static void expect_fail(const char *dir, const char *const *want, int nwant) {
    ColmapModel m;
    DnErr err;
    int rc = colmap_model_read(dir, &m, &err);
    CHECK(rc == -1);
    if (rc == 0) { colmap_model_free(&m); fprintf(stderr, "%s: read succeeded, expected an error\n", dir); return; }
    int ok = strchr(err.msg, '\n') == NULL;
    for (int i = 0; i < nwant; i++) ok &= strstr(err.msg, want[i]) != NULL;
    printf("  error as expected: %s\n", err.msg);
    if (!ok) fprintf(stderr, "message lacks an expected part or is not one line\n");
    CHECK(ok);
}

static void edit_text(const char *path, const char *from, const char *to) {
    size_t n;
    unsigned char *b = read_all(path, &n);
    if (!b) { CHECK(0); return; }
    b[n] = 0;
    char *hit = strstr((char *)b, from);
    CHECK(hit != NULL);
    if (!hit) { free(b); return; }
    FILE *f = fopen(path, "wb");
    fwrite(b, 1, (size_t)(hit - (char *)b), f);
    fputs(to, f);
    fputs(hit + strlen(from), f);
    fclose(f);
    free(b);
}

static void test_errors(void) {
    char p[600];
    size_t n;
    unsigned char *b;

    /* truncated images.bin: cut in the middle of the second image */
    const char *d = copy_model("trunc", "bin");
    snprintf(p, sizeof p, "%s/images.bin", d);
    b = read_all(p, &n);
    write_all(p, b, 300);
    free(b);
    expect_fail(d, (const char *[]){"images.bin", "truncated", "record 2"}, 3);

    /* truncated points3D.bin: last byte missing */
    d = copy_model("trunc_pts", "bin");
    snprintf(p, sizeof p, "%s/points3D.bin", d);
    b = read_all(p, &n);
    write_all(p, b, n - 1);
    free(b);
    expect_fail(d, (const char *[]){"points3D.bin", "truncated", "record 6"}, 3);

    /* trailing bytes after the declared cameras */
    d = copy_model("trailing", "bin");
    snprintf(p, sizeof p, "%s/cameras.bin", d);
    b = read_all(p, &n);
    b[n] = 0;
    write_all(p, b, n + 1);
    free(b);
    expect_fail(d, (const char *[]){"cameras.bin", "1 bytes after"}, 2);

    /* images.bin: the first image's camera id (after id + qvec + tvec) -> 9 */
    d = copy_model("badcam", "bin");
    snprintf(p, sizeof p, "%s/images.bin", d);
    b = read_all(p, &n);
    int32_t nine = 9;
    memcpy(b + 8 + 4 + 32 + 24, &nine, 4);
    write_all(p, b, n);
    free(b);
    expect_fail(d, (const char *[]){"images.bin", "record 1", "camera 9"}, 3);

    /* cameras.bin: unknown model id 42 */
    d = copy_model("badmodel", "bin");
    snprintf(p, sizeof p, "%s/cameras.bin", d);
    b = read_all(p, &n);
    int32_t m42 = 42;
    memcpy(b + 8 + 4, &m42, 4);
    write_all(p, b, n);
    free(b);
    expect_fail(d, (const char *[]){"cameras.bin", "unknown model id 42"}, 2);

    /* a count far larger than the file */
    d = copy_model("bigcount", "bin");
    snprintf(p, sizeof p, "%s/points3D.bin", d);
    b = read_all(p, &n);
    uint64_t big = 1000000000ULL;
    memcpy(b, &big, 8);
    write_all(p, b, n);
    free(b);
    expect_fail(d, (const char *[]){"points3D.bin", "1000000000 points"}, 2);

    /* text: non-finite coordinate */
    d = copy_model("nan", "txt");
    snprintf(p, sizeof p, "%s/points3D.txt", d);
    edit_text(p, "12 -1.0 0.5 3.0", "12 -1.0 nan 3.0");
    expect_fail(d, (const char *[]){"points3D.txt", "line 6", "not finite"}, 3);

    /* text: header count disagrees with the records */
    d = copy_model("count", "txt");
    snprintf(p, sizeof p, "%s/cameras.txt", d);
    edit_text(p, "Number of cameras: 3", "Number of cameras: 4");
    expect_fail(d, (const char *[]){"cameras.txt", "header says 4 cameras", "has 3"}, 3);

    /* text: bad camera id */
    d = copy_model("badcam_txt", "txt");
    snprintf(p, sizeof p, "%s/images.txt", d);
    edit_text(p, "3.0 1 b.png", "3.0 7 b.png");
    expect_fail(d, (const char *[]){"images.txt", "line 7", "camera 7"}, 3);

    /* text: wrong parameter count, unknown model */
    d = copy_model("params", "txt");
    snprintf(p, sizeof p, "%s/cameras.txt", d);
    edit_text(p, "2 PINHOLE 8 6 10.0 10.5 4.0 3.0", "2 PINHOLE 8 6 10.0 10.5 4.0");
    expect_fail(d, (const char *[]){"cameras.txt", "line 5", "PINHOLE needs 4 parameters"}, 3);
    d = copy_model("model_txt", "txt");
    snprintf(p, sizeof p, "%s/cameras.txt", d);
    edit_text(p, "2 PINHOLE", "2 PINHOL");
    expect_fail(d, (const char *[]){"cameras.txt", "line 5", "unknown camera model 'PINHOL'"}, 3);

    /* text: truncated images.txt (no POINTS2D line after the last image) */
    d = copy_model("trunc_txt", "txt");
    snprintf(p, sizeof p, "%s/images.txt", d);
    b = read_all(p, &n);
    b[n] = 0;
    char *last = strstr((char *)b, "c.png\n");
    write_all(p, b, (size_t)(last - (char *)b) + 6);
    free(b);
    expect_fail(d, (const char *[]){"images.txt", "line 9", "no POINTS2D line"}, 3);

    /* text: a track that disagrees with the image's observations */
    d = copy_model("track", "txt");
    snprintf(p, sizeof p, "%s/points3D.txt", d);
    edit_text(p, "0.25 2 3 1 2", "0.25 2 4 1 2");
    expect_fail(d, (const char *[]){"points3D.txt", "point 11", "belongs to point 12"}, 3);

    /* a missing or mixed model */
    d = copy_model("partial", "bin");
    snprintf(p, sizeof p, "%s/points3D.bin", d);
    unlink(p);
    expect_fail(d, (const char *[]){"incomplete COLMAP model"}, 1);
}

static void test_compare(void) {
    /* 6 cameras; B = s R A + t with s = 2.5, R about (1, 2, 3) by 40 deg; rotations likewise. */
    double A[6 * 17], B[6 * 17], R[9], Ri[9], s = 2.5, t[3] = {1, -2, 0.5};
    double ax[3] = {1, 2, 3}, an = sqrt(14.0), h = 40.0 * PI / 360.0;
    double q[4] = {cos(h), sin(h) * ax[0] / an, sin(h) * ax[1] / an, sin(h) * ax[2] / an};
    colmap_qvec_to_rotmat(q, R);
    memset(A, 0, sizeof A);
    for (int i = 0; i < 6; i++) {
        double qi[4] = {1, 0.1 * i, -0.05 * i, 0.02 * i * i};
        colmap_qvec_to_rotmat(qi, Ri);
        double c[3] = {cos(i * 1.1), sin(i * 0.7), 0.3 * i};
        for (int r = 0; r < 3; r++) {
            for (int k = 0; k < 3; k++) A[i * 17 + r * 5 + k] = Ri[r * 3 + k];
            A[i * 17 + r * 5 + 3] = c[r];
        }
        for (int r = 0; r < 3; r++) {
            for (int k = 0; k < 3; k++) {
                double v = 0;
                for (int j = 0; j < 3; j++) v += R[r * 3 + j] * Ri[j * 3 + k];
                B[i * 17 + r * 5 + k] = v;
            }
            B[i * 17 + r * 5 + 3] = s * (R[r * 3] * c[0] + R[r * 3 + 1] * c[1] + R[r * 3 + 2] * c[2]) + t[r];
        }
    }
    double rel, deg, sc;
    DnErr err;
    CHECK(compare_poses_bounds(A, B, 6, &rel, &deg, &sc, &err) == 0);
    printf("compare exact similarity: rel %.3g, max deg %.3g, scale %.15g\n", rel, deg, sc);
    CHECK(rel < 1e-12 && deg < 1e-9 && fabs(sc - 2.5) < 1e-12); /* round-off only */
    /* rotate view 3 of B by 3 deg about its own axis: max error 3 deg, centres untouched */
    double qz[4] = {cos(1.5 * PI / 180), 0, 0, sin(1.5 * PI / 180)}, Rz[9], tmp[9];
    colmap_qvec_to_rotmat(qz, Rz);
    for (int r = 0; r < 3; r++)
        for (int k = 0; k < 3; k++) {
            double v = 0;
            for (int j = 0; j < 3; j++) v += B[3 * 17 + r * 5 + j] * Rz[j * 3 + k];
            tmp[r * 3 + k] = v;
        }
    for (int r = 0; r < 3; r++)
        for (int k = 0; k < 3; k++) B[3 * 17 + r * 5 + k] = tmp[r * 3 + k];
    CHECK(compare_poses_bounds(A, B, 6, &rel, &deg, &sc, &err) == 0);
    CHECK(rel < 1e-12 && fabs(deg - 3.0) < 1e-9);
    /* moving one centre gives a positive position error */
    B[2 * 17 + 3] += 1.0;
    CHECK(compare_poses_bounds(A, B, 6, &rel, &deg, &sc, &err) == 0 && rel > 0.01);
    CHECK(compare_poses_bounds(A, B, 2, &rel, &deg, &sc, &err) == -1);
}

/* The bounds from the points 3 or more images see. Three cameras looking down
 * +z from (0,0,0), (-1,0,0), (-2,0,0) (identity rotations), so every depth is
 * the point's z. ntr points at z = 10, 11, ... are seen by all three, and one
 * point at z = 2 by b and c only (its track lists b twice: still 2 images).
 *   ntr = 20, the least that counts: every view's bounds from the 20:
 *     10 + 19 * 0.001 = 10.019 and 10 + 19 * 0.999 = 28.981 (all 21 points
 *     would give b and c 2 + 20 * 0.001 * 8 = 2.16); one note, naming b.png
 *     (b and c tie; the first) and 2 views.
 *   ntr = 19, fewer than 20: LLFF's rule over all points: a 10 + 18 * 0.001
 *     and 10 + 18 * 0.999; b and c 2 + 19 * 0.001 * 8 = 2.152 and
 *     27 + (19 * 0.999 - 18) = 27.981; no note. */
static void test_bounds_trusted(int ntr) {
    static char names[3][8] = {"a.png", "b.png", "c.png"};
    ColmapCamera c = cam(COLMAP_SIMPLE_PINHOLE, (const double[]){10, 50, 40});
    ColmapImage im[3];
    memset(im, 0, sizeof im);
    for (int i = 0; i < 3; i++) {
        im[i].id = i + 1;
        im[i].qvec[0] = 1;
        im[i].tvec[0] = i;
        im[i].camera_id = 1;
        im[i].name = names[i];
    }
    ColmapPoint pt[26];
    int32_t tr[26][6];
    memset(pt, 0, sizeof pt);
    for (int k = 0; k <= ntr; k++) {
        pt[k].id = k + 1;
        pt[k].track = tr[k];
        pt[k].track_len = 3;
        if (k < ntr) {
            pt[k].xyz[2] = 10 + k;
            for (int i = 0; i < 3; i++) tr[k][2 * i] = i + 1, tr[k][2 * i + 1] = k;
        } else {
            pt[k].xyz[2] = 2;
            const int32_t t2[6] = {2, 40, 3, 40, 2, 41};
            memcpy(tr[k], t2, sizeof t2);
        }
    }
    ColmapModel m = {1, 3, ntr + 1, &c, im, pt, 0};
    LlffPoses lp;
    DnErr err;
    int rc = colmap_to_llff(&m, "mem", &lp, &err);
    CHECK(rc == 0);
    if (rc) { fprintf(stderr, "%s\n", err.msg); return; }
    const double far = 10 + (ntr - 1) * 0.999, far_bc = ntr >= 20 ? far : 10 + ntr - 1 - ntr * 0.001;
    const double near_a = 10 + (ntr - 1) * 0.001, near_bc = ntr >= 20 ? near_a : 2 + ntr * 0.001 * 8;
    double worst = fabs(lp.rows[15] - near_a);
    for (int i = 0; i < 3; i++) {
        double e = fabs(lp.rows[i * 17 + 16] - (i ? far_bc : far));
        if (i) e = fmax(e, fabs(lp.rows[i * 17 + 15] - near_bc));
        worst = fmax(worst, e);
    }
    printf("bounds with %d 3-view points: near %.6g %.6g %.6g, max abs error %.3g\n", ntr, lp.rows[15], lp.rows[32],
           lp.rows[49], worst);
    CHECK(worst < 1e-12);
    const char *note = strstr(lp.notes, "3 or more images");
    if (ntr >= 20) CHECK(note && strstr(note, "of 2 views") && strstr(note, "b.png: 2.16 instead of 10.02"));
    else CHECK(note == NULL);
    llff_poses_free(&lp);
}

int main(void) {
    snprintf(g_tmp, sizeof g_tmp, "test64_colmap.XXXXXX");
    if (!mkdtemp(g_tmp)) { perror("mkdtemp"); return 1; }
    test_read();
    test_convert(FIX "/sparse_bin");
    test_convert(FIX "/sparse_txt");
    test_percentile();
    test_bounds_trusted(20);
    test_bounds_trusted(19);
    test_focal();
    test_errors();
    test_compare();
    char cmd[400];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_tmp);
    if (system(cmd) != 0) fprintf(stderr, "could not remove %s\n", g_tmp);
    return tu_finish("test64_colmap");
}
