/* Blender / instant-ngp loader on tiny scenes written into a temp dir: 4x4
 * RGBA PNGs, NeRF-layout transforms_{train,test}.json and instant-ngp
 * transforms.json. Tolerances: intrinsics and poses are double arithmetic on
 * the same inputs (1e-12 relative); pixels are stored as float32, so 1e-6. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <stb_image_write.h>
#include "../src/data/blender.h"
#include "testutil.h"

static char ROOT[256];
static const double PI = 3.14159265358979323846;

static int close_rel(double a, double b, double tol) { return fabs(a - b) <= tol * (fabs(b) > 1 ? fabs(b) : 1); }

/* Pixel i (= 4 y + x) of frame f: the byte pattern every check derives from. */
static void px_bytes(int f, int i, unsigned char *p) {
    int x = i % 4, y = i / 4;
    p[0] = (unsigned char)(10 * x + 40 * y + f);
    p[1] = (unsigned char)(255 - p[0]);
    p[2] = (unsigned char)(7 * x + 3 * y);
    p[3] = (unsigned char)(17 * i); /* 0 .. 255 */
}

static void write_png(const char *dir, const char *rel, int f, int W, int H) {
    char p[1024];
    snprintf(p, sizeof p, "%s/%s", dir, rel);
    unsigned char buf[4 * 64 * 64];
    for (int i = 0; i < W * H; i++) px_bytes(f, i % 16, buf + 4 * i);
    CHECK(stbi_write_png(p, W, H, 4, buf, 4 * W) != 0);
}

static void write_text(const char *dir, const char *rel, const char *text) {
    char p[1024];
    snprintf(p, sizeof p, "%s/%s", dir, rel);
    FILE *f = fopen(p, "w");
    CHECK(f != NULL);
    if (!f) return;
    fputs(text, f);
    fclose(f);
}

static void mk(const char *dir, const char *sub) {
    char p[1024];
    snprintf(p, sizeof p, "%s/%s", dir, sub);
    mkdir(p, 0755);
}

static void rm_rf(const char *dir) {
    char cmd[512];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    if (system(cmd) != 0) fprintf(stderr, "could not remove %s\n", dir);
}

/* frames json: n frames named <prefix><k>[ext], translation (k, 2k, 4 + k) with k = k0 + index. */
static void frames_json(char *out, size_t cap, const char *head, const char *prefix, const char *ext, int n, int k0) {
    size_t len = (size_t)snprintf(out, cap, "{%s \"frames\": [", head);
    for (int i = 0; i < n; i++) {
        int k = k0 + i;
        len += (size_t)snprintf(out + len, cap - len,
                                "%s{\"file_path\": \"%s%d%s\", \"rotation\": 0.01, \"transform_matrix\": "
                                "[[1,0,0,%d],[0,1,0,%d],[0,0,1,%d],[0,0,0,1]]}",
                                i ? "," : "", prefix, i, ext, k, 2 * k, 4 + k);
    }
    snprintf(out + len, cap - len, "]}\n");
}

/* The NeRF layout: 3 train frames (file_path without extension), 3 test
 * frames (with .png), camera_angle_x. */
static void make_blender(const char *d) {
    char js[8192];
    mk(d, "train");
    mk(d, "test");
    for (int i = 0; i < 3; i++) {
        char rel[64];
        snprintf(rel, sizeof rel, "train/r_%d.png", i);
        write_png(d, rel, i, 4, 4);
        snprintf(rel, sizeof rel, "test/r_%d.png", i);
        write_png(d, rel, 10 + i, 4, 4);
    }
    frames_json(js, sizeof js, "\"camera_angle_x\": 0.6911112070083618,", "./train/r_", "", 3, 0);
    write_text(d, "transforms_train.json", js);
    frames_json(js, sizeof js, "\"camera_angle_x\": 0.6911112070083618,", "./test/r_", ".png", 3, 10);
    write_text(d, "transforms_test.json", js);
}

static double white(double c, double a) { return c * a + (1 - a); }

static void nerf_layout(void) {
    char d[300];
    snprintf(d, sizeof d, "%s/nerf", ROOT);
    mkdir(d, 0755);
    make_blender(d);
    Scene s;
    DnErr err;
    BlenderOptions o = {0, 1, 2, 8, 1}; /* white, testskip 2 */
    int rc = blender_load(d, &o, &s, &err);
    CHECK(rc == 0);
    if (rc) {
        fprintf(stderr, "%s\n", err.msg);
        return;
    }
    double f = 0.5 * 4 / tan(0.5 * 0.6911112070083618);
    CHECK(s.n == 5 && s.W == 4 && s.H == 4);
    CHECK(close_rel(s.focal, f, 1e-12) && close_rel(s.fx, f, 1e-12) && close_rel(s.fy, f, 1e-12));
    CHECK(fabs(f - 5.5555) < 1e-3); /* 0.5 * 4 / tan(0.34556) */
    CHECK(s.cx == 2 && s.cy == 2 && s.near == 2 && s.far == 6 && s.ndc_ok == 0 && s.bds == NULL);
    CHECK(!strcmp(s.format, "blender"));
    /* split: all train frames, test frames [::2] = 0, 2 */
    CHECK(s.n_train == 3 && s.n_test == 2);
    CHECK(s.i_train[0] == 0 && s.i_train[2] == 2 && s.i_test[0] == 3 && s.i_test[1] == 4);
    CHECK(!strcmp(s.names[0], "train/r_0.png") && !strcmp(s.names[4], "test/r_2.png"));
    /* poses: the first 3 rows of transform_matrix; test frame 2 has k = 12 */
    CHECK(s.poses[12 * 4 + 3] == 12 && s.poses[12 * 4 + 7] == 24 && s.poses[12 * 4 + 11] == 16);
    CHECK(s.poses[12 * 4 + 0] == 1 && s.poses[12 * 4 + 5] == 1 && s.poses[12 * 4 + 10] == 1);
    /* white compositing in float32 as NeRF: rgb * a + (1 - a) */
    double worst = 0;
    for (int v = 0; v < 5; v++) {
        int fr = v < 3 ? v : 10 + 2 * (v - 3);
        for (int i = 0; i < 16; i++) {
            unsigned char p[4];
            px_bytes(fr, i, p);
            for (int k = 0; k < 3; k++) {
                double want = white(p[k] / 255.0, p[3] / 255.0);
                double e = fabs(s.images[(size_t)v * 48 + 3 * i + k] - want);
                if (e > worst) worst = e;
            }
        }
    }
    printf("white compositing: max error %.3g\n", worst);
    CHECK(worst < 1e-6);
    /* by hand: frame 0, pixel 8 (x 0, y 2): r 80, a 136: (80 136 + 119 255) / 255^2 */
    CHECK(fabs(s.images[3 * 8] - 41225.0 / 65025.0) < 1e-6);
    CHECK(s.images[0] == 1.0f); /* a = 0: white */
    /* render path: pose_spherical(-180 + 9 j, -30, 4) */
    CHECK(s.n_render == 40);
    const double *r0 = s.render_poses;
    CHECK(fabs(r0[3]) < 1e-12 && fabs(r0[7] + 4 * cos(PI / 6)) < 1e-12 && fabs(r0[11] - 2) < 1e-12);
    for (int j = 0; j < 40; j++) {
        const double *p = s.render_poses + 12 * j;
        double rad = sqrt(p[3] * p[3] + p[7] * p[7] + p[11] * p[11]);
        /* looks at the origin: the back axis (column 2) is the position / radius; z up */
        double dot = (p[2] * p[3] + p[6] * p[7] + p[10] * p[11]) / rad;
        CHECK(fabs(rad - 4) < 1e-12 && fabs(dot - 1) < 1e-12 && fabs(p[11] - 2) < 1e-12);
    }
    double p90[12];
    blender_pose_spherical(90, -30, 4, p90); /* theta 90: x = -sin(90) cos(30) 4 * (-1) */
    CHECK(fabs(p90[3] - 4 * cos(PI / 6)) < 1e-12 && fabs(p90[7]) < 1e-12);
    scene_free(&s);

    /* not white: rgb as stored (NeRF: images[..., :3]); testskip 0 and 1: every test frame */
    BlenderOptions o2 = {0, 0, 0, 8, 1};
    CHECK(blender_load(d, &o2, &s, &err) == 0);
    if (s.n == 6) {
        unsigned char p[4];
        px_bytes(0, 8, p);
        CHECK(s.n_test == 3 && s.images[3 * 8] == (float)(p[0] / 255.0) && s.images[3 * 8 + 2] == (float)(p[2] / 255.0));
    } else CHECK(!"testskip 0 keeps 3 test frames");
    scene_free(&s);
    BlenderOptions o3 = {0, 0, 1, 8, 0}; /* no images */
    CHECK(blender_load(d, &o3, &s, &err) == 0 && s.n == 6 && s.images == NULL && s.W == 4);
    scene_free(&s);

    /* half_res: 2x2, focal / 2, each pixel the mean of its 2x2 RGBA block, then composited */
    BlenderOptions oh = {1, 1, 8, 8, 1};
    rc = blender_load(d, &oh, &s, &err);
    CHECK(rc == 0);
    if (rc == 0) {
        CHECK(s.W == 2 && s.H == 2 && close_rel(s.fx, f / 2, 1e-12) && s.cx == 1 && s.cy == 1 && s.n_test == 1);
        worst = 0;
        for (int oy = 0; oy < 2; oy++)
            for (int ox = 0; ox < 2; ox++) {
                double m[4] = {0, 0, 0, 0};
                for (int dy = 0; dy < 2; dy++)
                    for (int dx = 0; dx < 2; dx++) {
                        unsigned char p[4];
                        px_bytes(1, 4 * (2 * oy + dy) + 2 * ox + dx, p);
                        for (int k = 0; k < 4; k++) m[k] += 0.25 * (float)(p[k] / 255.0);
                    }
                for (int k = 0; k < 3; k++) {
                    double e = fabs(s.images[12 + 3 * (2 * oy + ox) + k] - white(m[k], m[3]));
                    if (e > worst) worst = e;
                }
            }
        printf("half_res: max error %.3g\n", worst);
        CHECK(worst < 1e-6);
        scene_free(&s);
    }
}

static void ngp_layout(void) {
    char d[300], js[8192];
    snprintf(d, sizeof d, "%s/ngp", ROOT);
    mkdir(d, 0755);
    mk(d, "images");
    for (int i = 0; i < 5; i++) {
        char rel[64];
        snprintf(rel, sizeof rel, "images/%d.png", i);
        write_png(d, rel, i, 4, 4);
    }
    /* frames listed in reverse name order: the loader sorts by file_path */
    size_t len = (size_t)snprintf(js, sizeof js,
                                  "{\"fl_x\": 3.0, \"fl_y\": 3.5, \"cx\": 1.9, \"cy\": 2.1, \"w\": 4, \"h\": 4, "
                                  "\"k1\": 0, \"aabb_scale\": 1, \"frames\": [");
    for (int i = 4; i >= 0; i--)
        len += (size_t)snprintf(js + len, sizeof js - len,
                                "%s{\"file_path\": \"images/%d.png\", \"transform_matrix\": "
                                "[[1,0,0,%d],[0,1,0,0],[0,0,1,4],[0,0,0,1]]}",
                                i < 4 ? "," : "", i, i);
    snprintf(js + len, sizeof js - len, "]}\n");
    write_text(d, "transforms.json", js);
    Scene s;
    DnErr err;
    BlenderOptions o = {0, 1, 8, 2, 1}; /* llffhold 2 */
    int rc = blender_load(d, &o, &s, &err);
    CHECK(rc == 0);
    if (rc) {
        fprintf(stderr, "%s\n", err.msg);
        return;
    }
    CHECK(s.n == 5 && s.fx == 3.0 && s.fy == 3.5 && s.cx == 1.9 && s.cy == 2.1 && s.focal == 3.0);
    CHECK(s.near < 0 && s.far < 0 && s.ndc_ok == 0 && !strcmp(s.format, "instant-ngp"));
    CHECK(s.n_test == 3 && s.i_test[0] == 0 && s.i_test[1] == 2 && s.i_test[2] == 4 && s.n_train == 2);
    CHECK(!strcmp(s.names[0], "images/0.png") && s.poses[3] == 0 && s.poses[12 * 3 + 3] == 3);
    /* radius of the circle: mean distance of the training cameras (1, 4) and (3, 4) */
    const double *r = s.render_poses;
    double rad = sqrt(r[3] * r[3] + r[7] * r[7] + r[11] * r[11]);
    CHECK(close_rel(rad, 0.5 * (sqrt(17.0) + 5.0), 1e-12));
    scene_free(&s);
    /* half_res scales the intrinsics by the size ratio */
    BlenderOptions oh = {1, 1, 8, 2, 0};
    CHECK(blender_load(d, &oh, &s, &err) == 0 && s.fx == 1.5 && s.fy == 1.75 && s.cx == 0.95 && s.W == 2);
    scene_free(&s);
    /* llffhold 0: nothing held out */
    BlenderOptions o0 = {0, 1, 8, 0, 0};
    CHECK(blender_load(d, &o0, &s, &err) == 0 && s.n_test == 0 && s.n_train == 5);
    scene_free(&s);

    /* the fl_x-less path: camera_angle_x / camera_angle_y */
    frames_json(js, sizeof js, "\"camera_angle_x\": 1.0, \"camera_angle_y\": 0.8,", "images/", ".png", 5, 0);
    write_text(d, "transforms.json", js);
    CHECK(blender_load(d, &o, &s, &err) == 0 && close_rel(s.fx, 2 / tan(0.5), 1e-12) &&
          close_rel(s.fy, 2 / tan(0.4), 1e-12) && s.cx == 2);
    scene_free(&s);
    CHECK(blender_is_scene(d) == 1 && blender_is_scene(ROOT) == 0);
}

/* Writes the NeRF layout into a fresh dir, applies one change, expects an error with both needles. */
typedef struct {
    const char *file, *text; /* file replaced by text (NULL text: deleted) */
    const char *need1, *need2;
} ErrCase;

static void errors(void) {
    char js[8192];
    frames_json(js, sizeof js, "", "./train/r_", "", 3, 0);
    static char no_angle[8192], inf_angle[8192], zero_angle[8192], matrix34[8192], inf_entry[8192], empty[256],
        nofile[8192], fl0[8192], dist[8192], wbad[8192];
    snprintf(no_angle, sizeof no_angle, "%s", js);
    frames_json(inf_angle, sizeof inf_angle, "\"camera_angle_x\": 1e999,", "./train/r_", "", 3, 0);
    frames_json(zero_angle, sizeof zero_angle, "\"camera_angle_x\": 0,", "./train/r_", "", 3, 0);
    frames_json(fl0, sizeof fl0, "\"fl_x\": 0,", "./train/r_", "", 3, 0);
    frames_json(dist, sizeof dist, "\"fl_x\": 5, \"k1\": 0.01,", "./train/r_", "", 3, 0);
    frames_json(wbad, sizeof wbad, "\"fl_x\": 5, \"w\": 800,", "./train/r_", "", 3, 0);
    frames_json(matrix34, sizeof matrix34, "\"camera_angle_x\": 0.69,", "./train/r_", "", 3, 0);
    char *m = strstr(matrix34, "},{") + 3; /* frames[1]: drop the last row */
    m = strstr(m, ",[0,0,0,1]");
    memmove(m, m + 10, strlen(m + 10) + 1);
    frames_json(inf_entry, sizeof inf_entry, "\"camera_angle_x\": 0.69,", "./train/r_", "", 3, 0);
    m = strstr(inf_entry, "[[1,0,0,0]") + 2; /* frames[0]: 1 -> 1e999 */
    memmove(m + 5, m + 1, strlen(m + 1) + 1);
    memcpy(m, "1e999", 5);
    snprintf(empty, sizeof empty, "{\"camera_angle_x\": 0.69, \"frames\": []}");
    frames_json(nofile, sizeof nofile, "\"camera_angle_x\": 0.69,", "./train/q_", "", 3, 0);
    const ErrCase cases[] = {
        {"transforms_train.json", no_angle, "transforms_train.json: ", "missing camera_angle_x"},
        {"transforms_train.json", inf_angle, "transforms_train.json: ", "camera_angle_x must be a finite number"},
        {"transforms_train.json", zero_angle, "transforms_train.json: ", "camera_angle_x must be in (0, pi)"},
        {"transforms_train.json", fl0, "transforms_train.json: ", "fl_x must be positive"},
        {"transforms_train.json", dist, "transforms_train.json: ", "k1 = 0.01: lens distortion"},
        {"transforms_train.json", wbad, "transforms_train.json: ", "w is 800 but the images are 4 wide"},
        {"transforms_train.json", matrix34, "transforms_train.json: ", "frames[1].transform_matrix must be a 4x4"},
        {"transforms_train.json", inf_entry, "transforms_train.json: ", "frames[0].transform_matrix has a non-finite"},
        {"transforms_train.json", empty, "transforms_train.json: ", "frames is empty"},
        {"transforms_train.json", "{\"camera_angle_x\": 0.69}", "transforms_train.json: ", "missing frames"},
        {"transforms_train.json", "{\"frames\": 3}", "transforms_train.json: ", "frames must be an array"},
        {"transforms_train.json", "{\"frames\": [{\"transform_matrix\": []}]}", "transforms_train.json: ",
         "frames[0]: missing file_path"},
        {"transforms_train.json", "{\"frames\": [{\"file_path\": \"./train/r_0\"}]}", "transforms_train.json: ",
         "frames[0]: missing transform_matrix"},
        {"transforms_train.json", nofile, "transforms_train.json: ", "frames[0].file_path: no image"},
        {"transforms_train.json", "{\"camera_angle_x\": 0.69,\n\"frames\": [\n  {\"file_path\": }\n]}",
         "transforms_train.json: ", "invalid JSON at line 3"},
        {"transforms_train.json", "[1, 2]", "transforms_train.json: ", "expected a JSON object"},
        {"transforms_test.json", NULL, "transforms_test.json: ", "cannot open"},
        {"transforms_train.json", NULL, "no transforms_train.json or transforms.json", ""},
        {"train/r_1.png", "", "train/r_1.png: ", "cannot decode image: not a PNG or JPEG file"},
        {"train/r_1.png", "resize", "r_1.png: image is 2x2 but", "r_0.png is 4x4"},
        {"transforms_test.json", "{\"camera_angle_x\": 0.5, \"frames\": [{\"file_path\": \"./test/r_0\", "
                                 "\"transform_matrix\": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}]}",
         "transforms_test.json: ", "camera intrinsics differ"},
    };
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        char d[300], p[600];
        snprintf(d, sizeof d, "%s/err%zu", ROOT, c);
        mkdir(d, 0755);
        make_blender(d);
        snprintf(p, sizeof p, "%s/%s", d, cases[c].file);
        if (!cases[c].text) remove(p);
        else if (!strcmp(cases[c].text, "resize")) write_png(d, cases[c].file, 1, 2, 2);
        else write_text(d, cases[c].file, cases[c].text);
        Scene s;
        DnErr err;
        BlenderOptions o = {0, 1, 8, 8, 1};
        int rc = blender_load(d, &o, &s, &err);
        int ok = rc == -1 && strstr(err.msg, cases[c].need1) && strstr(err.msg, cases[c].need2) &&
                 !strchr(err.msg, '\n');
        printf("error case %zu: %s\n", c, rc ? err.msg : "(loaded)");
        CHECK(ok);
        if (rc == 0) scene_free(&s);
    }
    /* instant-ngp: a hold-out that leaves nothing to train on */
    char d[300];
    snprintf(d, sizeof d, "%s/ngp1", ROOT);
    mkdir(d, 0755);
    mk(d, "train");
    write_png(d, "train/r_0.png", 0, 4, 4);
    frames_json(js, sizeof js, "\"camera_angle_x\": 0.69,", "./train/r_", "", 1, 0);
    write_text(d, "transforms.json", js);
    Scene s;
    DnErr err;
    BlenderOptions o = {0, 1, 8, 1, 0};
    CHECK(blender_load(d, &o, &s, &err) == -1 && strstr(err.msg, "transforms.json: no training views"));
    BlenderOptions bad = {0, 1, -1, 8, 0};
    CHECK(blender_load(d, &bad, &s, &err) == -1 && strstr(err.msg, "testskip"));
}

int main(void) {
    snprintf(ROOT, sizeof ROOT, "/tmp/dn_blender_XXXXXX");
    if (!mkdtemp(ROOT)) {
        perror("mkdtemp");
        return 1;
    }
    nerf_layout();
    ngp_layout();
    errors();
    rm_rf(ROOT);
    return tu_finish("test64_blender");
}
