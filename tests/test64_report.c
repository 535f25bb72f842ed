/* The HTML report on a fixture experiment written here: a 9-view LLFF scene
 * of 8x6 PNGs (llffhold 8: test views 0 and 8), a train_log.csv with a
 * half-written last row, quality.csv, test_metrics.json, two testset_* folders,
 * kernel pictures and a video. Counts and numbers are exact (no tolerance):
 * they are text the generator writes from these files. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include "../src/io/config.h"
#include "../src/io/image.h"
#include "../src/io/npy.h"
#include "../src/report/report.h"
#include "testutil.h"

static char root[256];

static void put(const char *rel, const char *text) {
    char p[600];
    snprintf(p, sizeof p, "%s/%s", root, rel);
    FILE *f = fopen(p, "w");
    if (!f) {
        fprintf(stderr, "cannot write %s\n", p);
        exit(1);
    }
    fputs(text, f);
    fclose(f);
}
static void dir(const char *rel) {
    char p[600];
    snprintf(p, sizeof p, "%s/%s", root, rel);
    mkdir(p, 0755);
}
/* A W x H PNG of one colour (v, seeded by the view so the files differ). */
static void png(const char *rel, int W, int H, float v) {
    char p[600];
    DnErr err;
    snprintf(p, sizeof p, "%s/%s", root, rel);
    float *rgb = malloc(sizeof(float) * 3 * W * H);
    for (int i = 0; i < 3 * W * H; i++) rgb[i] = v * (float)(1 + i % 3) / 3;
    if (image_save_png(p, rgb, W, H, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        exit(1);
    }
    free(rgb);
}
static char *slurp(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *s = malloc((size_t)n + 1);
    size_t got = fread(s, 1, (size_t)n, f);
    s[got] = 0;
    fclose(f);
    return s;
}
static int count(const char *s, const char *needle) {
    int n = 0;
    for (const char *p = s; (p = strstr(p, needle)); p += strlen(needle)) n++;
    return n;
}
/* Points of the series path in the svg with this id: one "x,y" each. */
static int path_points(const char *html, const char *id) {
    char key[100];
    snprintf(key, sizeof key, "id=\"%s\"", id);
    const char *s = strstr(html, key);
    if (!s) return -1;
    const char *p = strstr(s, "class=\"series\"");
    const char *end = strstr(s, "</svg>");
    if (!p || !end || p > end) return -1;
    const char *d = strstr(p, " d=\"");
    int n = 0;
    for (d += 4; *d && *d != '"'; d++) n += *d == ',';
    return n;
}
static int same_file(const char *a, const char *b) {
    FILE *fa = fopen(a, "rb"), *fb = fopen(b, "rb");
    int same = fa && fb, ca, cb;
    while (same) {
        ca = fgetc(fa);
        cb = fgetc(fb);
        if (ca != cb) same = 0;
        if (ca == EOF || cb == EOF) break;
    }
    if (fa) fclose(fa);
    if (fb) fclose(fb);
    return same;
}

static void make_scene(void) {
    dir("scene");
    dir("scene/images_1");
    double pb[9 * 17];
    for (int i = 0; i < 9; i++) {
        double *p = pb + 17 * i;
        memset(p, 0, sizeof(double) * 17);
        /* camera centres on a line (x = 0.1 i): the nearest training view to test view 0 is 1, to 8 is 7 */
        p[0] = 1, p[6] = 1, p[12] = 1;
        p[3] = 0.1 * i;
        p[4] = 6, p[9] = 8, p[14] = 10; /* H, W, focal */
        p[15] = 1, p[16] = 10;
        char rel[64];
        snprintf(rel, sizeof rel, "scene/images_1/img%d.png", i);
        png(rel, 8, 6, 0.1f * (float)(i + 1));
    }
    long shape[2] = {9, 17};
    char p[600];
    DnErr err;
    snprintf(p, sizeof p, "%s/scene/poses_bounds.npy", root);
    if (npy_save(p, NPY_F64, 2, shape, pb, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        exit(1);
    }
}

static void make_experiment(const char *exp) {
    char rel[300], text[2000];
    dir(exp);
    snprintf(text, sizeof text,
             "expname = a<b>&\"c\ndatadir = %s/scene\ndataset_type = llff\nfactor = 1\nllffhold = 8\n"
             "backbone = hash\nkernel_type = deformablesparsekernel\nkernel_start_iter = 20\nN_iters = 50\n",
             root);
    snprintf(rel, sizeof rel, "%s/config.txt", exp);
    put(rel, text);
    /* 5 good rows (one with loss 0: left off the log axis) and a half-written one */
    snprintf(rel, sizeof rel, "%s/train_log.csv", exp);
    put(rel, "iteration,train_seconds,loss,psnr,align,dsk\n10,1.5,0.1,20.5,0.3,0\n20,3.0,0.05,21.5,0.3,0\n"
             "30,6.0,0.02,22.5,0.3,1\n40,9.0,0,23.5,0.3,1\n50,12.0,0.01,24.25,0.3,1\n60,13.");
    snprintf(rel, sizeof rel, "%s/quality.csv", exp);
    put(rel, "train_minutes,iteration,test_psnr,test_ssim\n0.05,20,19.5,0.5\n0.1,40,21.25,0.6\n0.2,50,22.0,0.7\n");
    snprintf(rel, sizeof rel, "%s/test_metrics.json", exp);
    put(rel, "{\"iter\": 50, \"mean_psnr\": 22.3456789, \"mean_ssim\": 0.654321, \"mean_mse\": 0.01, \"lpips\": null,\n"
             " \"views\": [{\"name\": \"img0<script>.png\", \"view\": 0, \"psnr\": 21.1234567, \"ssim\": 0.61111},\n"
             "           {\"name\": \"img8.png\", \"view\": 8, \"psnr\": 23.5678912, \"ssim\": 0.69876}]}\n");
    /* an older test folder (ignored) and the newest, with a depth map (not a view) */
    snprintf(rel, sizeof rel, "%s/testset_000020", exp);
    dir(rel);
    snprintf(rel, sizeof rel, "%s/testset_000020/000.png", exp);
    png(rel, 8, 6, 0.3f);
    snprintf(rel, sizeof rel, "%s/testset_000050", exp);
    dir(rel);
    for (int v = 0; v < 2; v++) {
        snprintf(rel, sizeof rel, "%s/testset_000050/%03d.png", exp, v);
        png(rel, 8, 6, 0.5f + 0.1f * (float)v);
    }
    snprintf(rel, sizeof rel, "%s/testset_000050/000_depth.png", exp);
    png(rel, 8, 6, 0.2f);
    snprintf(rel, sizeof rel, "%s/kernels_000050", exp);
    dir(rel);
    snprintf(rel, sizeof rel, "%s/kernels_000050/view 0.png", exp); /* a space: must be %20 in the URL */
    png(rel, 4, 4, 0.9f);
    snprintf(rel, sizeof rel, "%s/kernels_000050/view1.png", exp);
    png(rel, 4, 4, 0.8f);
    snprintf(rel, sizeof rel, "%s/spiral_000050", exp);
    dir(rel);
    snprintf(rel, sizeof rel, "%s/spiral_000050/video.mp4", exp);
    put(rel, "not really a video");
}

int main(void) {
    snprintf(root, sizeof root, "%s/test_report.XXXXXX", getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp");
    if (!mkdtemp(root)) return 1;
    make_scene();
    make_experiment("exp");
    char expdir[400], path[600];
    snprintf(expdir, sizeof expdir, "%s/exp", root);
    DnErr err;
    ReportSummary s;
    int rc = report_write(expdir, NULL, NULL, &s, &err);
    if (rc != 0) fprintf(stderr, "report_write: %s\n", err.msg);
    CHECK(rc == 0);
    snprintf(path, sizeof path, "%s/report.html", expdir);
    char *html = slurp(path);
    CHECK(html != NULL);
    if (!html) return tu_finish("test64_report");

    /* 2 views x (blurry, render, ground truth, and the wipe's two) + 2 kernel pictures */
    CHECK(s.views == 2 && s.kernels == 2 && s.videos == 1 && s.curves == 3);
    CHECK(count(html, "<img ") == 12 && s.images == 12);
    CHECK(strstr(html, "data-images=\"12\" data-curves=\"3\"") != NULL);
    CHECK(count(html, "<svg class=\"curve\"") == 3);
    CHECK(count(html, "<video ") == 1 && strstr(html, "src=\"spiral_000050/video.mp4\""));
    CHECK(count(html, "type=\"range\"") == 2);
    /* curves: one point per good row; the zero loss is not on the log axis */
    CHECK(path_points(html, "curve_loss") == 4);
    CHECK(path_points(html, "curve_psnr") == 5);
    CHECK(path_points(html, "curve_quality") == 3);
    CHECK(strstr(html, "1 malformed row(s) skipped") != NULL);
    CHECK(strstr(html, "DSK starts") != NULL);
    /* the newest renders, not the old folder; no depth map as a view */
    CHECK(strstr(html, "src=\"testset_000050/001.png\"") && !strstr(html, "testset_000020/"));
    CHECK(!strstr(html, "_depth.png"));
    CHECK(strstr(html, "src=\"kernels_000050/view%200.png\"") != NULL);
    /* the metrics table: PSNR %.3f, SSIM %.4f as train prints them */
    CHECK(strstr(html, "<td class=\"n\">21.123</td><td class=\"n\">0.6111</td>") != NULL);
    CHECK(strstr(html, "<td class=\"n\">23.568</td><td class=\"n\">0.6988</td>") != NULL);
    CHECK(strstr(html, "<td>mean</td><td class=\"n\">22.346</td><td class=\"n\">0.6543</td>") != NULL);
    /* escaping: the expname and a view name with markup in them */
    CHECK(strstr(html, "<h1>a&lt;b&gt;&amp;&quot;c</h1>") != NULL);
    CHECK(strstr(html, "img0&lt;script&gt;.png") != NULL && !strstr(html, "<b>") && !strstr(html, "img0<script>"));
    /* blurry input = nearest training view; copies byte for byte */
    char a[700], b[700];
    snprintf(a, sizeof a, "%s/report_files/blurry_000.png", expdir);
    snprintf(b, sizeof b, "%s/scene/images_1/img1.png", root);
    CHECK(same_file(a, b));
    snprintf(a, sizeof a, "%s/report_files/blurry_001.png", expdir);
    snprintf(b, sizeof b, "%s/scene/images_1/img7.png", root);
    CHECK(same_file(a, b));
    snprintf(a, sizeof a, "%s/report_files/gt_001.png", expdir);
    snprintf(b, sizeof b, "%s/scene/images_1/img8.png", root);
    CHECK(same_file(a, b));
    CHECK(strstr(html, "training view img7.png") != NULL);
    /* every referenced file exists: each src="..." relative to the folder (no %-escapes but the kernel's) */
    int missing = 0, refs = 0;
    for (const char *p = html; (p = strstr(p, " src=\"")); p += 6) {
        char rel[300];
        const char *q = p + 6, *e = strchr(q, '"');
        snprintf(rel, sizeof rel, "%.*s", (int)(e - q), q);
        char *pc = strstr(rel, "%20");
        if (pc) memmove(pc + 1, pc + 3, strlen(pc + 3) + 1), *pc = ' ';
        snprintf(a, sizeof a, "%s/%s", expdir, rel);
        struct stat st;
        refs++;
        if (stat(a, &st) != 0) {
            fprintf(stderr, "missing %s\n", a);
            missing++;
        }
    }
    CHECK(refs == 13 && missing == 0);
    free(html);
    /* written through a temporary name: none left */
    snprintf(path, sizeof path, "ls -a '%s' | grep -c tmp >/dev/null", expdir);
    CHECK(system(path) != 0);

    /* a second run over its own output gives the same page but the date line */
    CHECK(report_write(expdir, NULL, NULL, &s, &err) == 0 && s.images == 12);

    /* bare experiment (config only): notes, no images or curves, not an error */
    dir("bare");
    put("bare/config.txt", "expname = bare\ndatadir = /nonexistent/scene\n");
    snprintf(expdir, sizeof expdir, "%s/bare", root);
    rc = report_write(expdir, NULL, NULL, &s, &err);
    CHECK(rc == 0 && s.images == 0 && s.curves == 0 && s.notes >= 4);
    snprintf(path, sizeof path, "%s/report.html", expdir);
    html = slurp(path);
    CHECK(html && strstr(html, "data-images=\"0\" data-curves=\"0\"") && strstr(html, "no train_log.csv"));
    CHECK(html && strstr(html, "no testset_* renders yet"));
    free(html);

    /* a train_log.csv with a wrong header: its curves left out, with a note */
    put("bare/train_log.csv", "it,loss\n1,0.5\n");
    rc = report_write(expdir, NULL, NULL, &s, &err);
    html = slurp(path);
    CHECK(rc == 0 && s.curves == 0 && html && strstr(html, "header has no column"));
    free(html);

    /* values no axis can show: the tick loop once never ended for 1e17 and 1e17 + 16 (the
     * tick step under the values' rounding), and 1e308 / -1e308 wrote "nan" coordinates;
     * now the curve is left out with a note (a sane curve beside it stays) */
    put("bare/train_log.csv", "iteration,train_seconds,loss,psnr,align,dsk\n10,0.26,0.01,1e17,0,0\n"
                              "20,0.59,0.01,100000000000000016,0,0\n");
    rc = report_write(expdir, NULL, NULL, &s, &err);
    html = slurp(path);
    CHECK(rc == 0 && s.curves == 1 && html && strstr(html, "values no axis can show: PSNR curve left out"));
    CHECK(html && strstr(html, "id=\"curve_loss\"") && !strstr(html, "nan"));
    free(html);
    put("bare/train_log.csv", "iteration,train_seconds,loss,psnr,align,dsk\n10,0.26,0.01,1e308,0,0\n"
                              "20,0.59,0.01,-1e308,0,0\n");
    rc = report_write(expdir, NULL, NULL, &s, &err);
    html = slurp(path);
    CHECK(rc == 0 && s.curves == 1 && html && !strstr(html, "nan") && strstr(html, "PSNR curve left out"));
    free(html);
    put("bare/train_log.csv", "iteration,train_seconds,loss,psnr,align,dsk\n-1e17,0.26,0.01,20,0,0\n"
                              "-99999999999999984,0.59,0.01,21,0,0\n");
    rc = report_write(expdir, NULL, NULL, &s, &err);
    html = slurp(path);
    CHECK(rc == 0 && s.curves == 0 && html && strstr(html, "loss curve left out"));
    free(html);

    /* bad input: no folder, no config.txt, a bad config.txt: status 2, message names the file */
    snprintf(expdir, sizeof expdir, "%s/nothere", root);
    rc = report_write(expdir, NULL, NULL, &s, &err);
    CHECK(rc == 2 && strstr(err.msg, "nothere") && !strchr(err.msg, '\n'));
    dir("noconf");
    snprintf(expdir, sizeof expdir, "%s/noconf", root);
    rc = report_write(expdir, NULL, NULL, &s, &err);
    CHECK(rc == 2 && strstr(err.msg, "noconf/config.txt"));
    snprintf(path, sizeof path, "%s/noconf/report.html", root);
    CHECK(access(path, F_OK) != 0);
    put("noconf/config.txt", "N_iters = many\n");
    rc = report_write(expdir, NULL, NULL, &s, &err);
    CHECK(rc == 2 && strstr(err.msg, "config.txt"));

    if (getenv("KEEP")) return tu_finish("test64_report");
    snprintf(path, sizeof path, "rm -rf '%s'", root);
    if (system(path) != 0) fprintf(stderr, "could not remove %s\n", root);
    return tu_finish("test64_report");
}
