/* Golden case `metrics`: [mse, psnr, ssim] of 4 image pairs from the published
 * compute_img_metric (scikit-image 0.19). Metrics are computed on float32
 * images (no `real`), so this test would pass equally in either build.
 *
 * Tolerances:
 * - ssim: skimage returns a float32; we replay its float32 operations, so we
 *   demand the exact float32 (relative 1e-7 ~ 1 ulp would also admit a
 *   rounding tie flipped by a different libm; we assert exactness and also
 *   print the error).
 * - mse: float32 differences summed in float64 with NumPy's pairwise order:
 *   1e-14 relative (a few ulp of double).
 * - psnr: 10 log10(4 / mse): NumPy's log10 may be a SIMD (SVML) version up
 *   to ~4 ulp away from libm: 1e-14 relative.
 * pair3 is an image against itself: mse 0, psnr inf, ssim exactly 1. */
#define _POSIX_C_SOURCE 200809L
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "../src/eval/metrics.h"
#include "../src/eval/shift.h"
#include "../src/io/image.h"
#include "../src/io/npy.h"
#include "testutil.h"
/* cmd_eval lives in the executable, not a library: compile it in here. */
#include "../src/cli/cmd_eval.c"

static float *load_f32(const char *name, int *W, int *H) {
    NpyArray a;
    DnErr err;
    if (npy_load(tu_golden_path("metrics", name), &a, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        exit(1);
    }
    if (a.dtype != NPY_F32 || a.ndim != 3 || a.shape[2] != 3) {
        fprintf(stderr, "%s: expected float32 HxWx3\n", name);
        exit(1);
    }
    *H = (int)a.shape[0];
    *W = (int)a.shape[1];
    float *d = a.data; /* take ownership */
    return d;
}

static void check_rel(const char *label, double got, double want, double rtol) {
    double e = fabs(got - want);
    int ok = (isinf(want) && got == want) || e <= rtol * fabs(want);
    printf("%-24s %s got %.17g want %.17g (rel err %.3g)\n", label, ok ? "ok  " : "FAIL", got, want,
           want != 0 && !isinf(want) ? e / fabs(want) : (got == want ? 0.0 : e));
    if (!ok) tu_failures++;
}

static void save(const char *dir, const char *name, const float *rgb, int W, int H) {
    char p[512];
    DnErr err;
    snprintf(p, sizeof p, "%s/%s", dir, name);
    if (image_save_png(p, rgb, W, H, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        exit(1);
    }
}

/* Runs cmd_eval on a and b with stdout and stderr captured into out/errtext. */
static int run_eval(const char *a, const char *b, char *out, size_t nout, char *errtext, size_t nerr) {
    char *argv[] = {"deblur-nerf", "eval", (char *)a, (char *)b, NULL};
    fflush(stdout);
    fflush(stderr);
    int so = dup(1), se = dup(2);
    int fo = open("eval_stdout.txt", O_WRONLY | O_CREAT | O_TRUNC, 0644);
    int fe = open("eval_stderr.txt", O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fo, 1);
    dup2(fe, 2);
    int rc = cmd_eval(b ? 4 : 3, argv);
    fflush(stdout);
    fflush(stderr);
    dup2(so, 1);
    dup2(se, 2);
    close(fo);
    close(fe);
    close(so);
    close(se);
    const char *files[2] = {"eval_stdout.txt", "eval_stderr.txt"};
    char *bufs[2] = {out, errtext};
    size_t ns[2] = {nout, nerr};
    for (int k = 0; k < 2; k++) {
        FILE *f = fopen(files[k], "r");
        size_t got = f ? fread(bufs[k], 1, ns[k] - 1, f) : 0;
        bufs[k][got] = 0;
        if (f) fclose(f);
        remove(files[k]);
    }
    return rc;
}

/* cmd_eval: a table row per pair with the metrics of the re-read PNGs, the
 * mean, LPIPS as n/a with its footnote; exit 2 with one line naming the file
 * for different counts or sizes. Printed values have 5 (PSNR) and 6 (SSIM)
 * decimals, so they are compared to half a unit of the last digit. */
static void test_cmd_eval(void) {
    enum { W = 24, H = 16 };
    char da[] = "evalA_XXXXXX", db[] = "evalB_XXXXXX";
    if (!mkdtemp(da) || !mkdtemp(db)) {
        perror("mkdtemp");
        exit(1);
    }
    static float ga[2][W * H * 3], gb[2][W * H * 3];
    for (int i = 0; i < W * H * 3; i++) {
        ga[0][i] = (float)((i * 37) % 256) / 255.0f;
        gb[0][i] = (float)((i * 37 + (i % 11) * 9) % 256) / 255.0f;
        ga[1][i] = gb[1][i] = (float)((i * 13) % 200) / 255.0f;
    }
    save(da, "000.png", ga[0], W, H);
    save(da, "001.png", ga[1], W, H);
    save(db, "000.png", gb[0], W, H);
    save(db, "001.png", gb[1], W, H);
    char np[512];
    snprintf(np, sizeof np, "%s/notes.txt", da); /* not an image: ignored */
    FILE *f = fopen(np, "w");
    fputs("x", f);
    fclose(f);

    static char out[8192], errt[2048];
    int rc = run_eval(da, db, out, sizeof out, errt, sizeof errt);
    CHECK(rc == 0);
    /* Expected values from the PNGs as written (8-bit). */
    double ps[2], ss[2];
    for (int k = 0; k < 2; k++) {
        char pa[512], pb[512];
        float *a, *b;
        int w, h;
        DnErr err;
        snprintf(pa, sizeof pa, "%s/%03d.png", da, k);
        snprintf(pb, sizeof pb, "%s/%03d.png", db, k);
        CHECK(image_load(pa, 0, &a, &w, &h, &err) == 0 && image_load(pb, 0, &b, &w, &h, &err) == 0);
        ImageMetrics m;
        image_metrics(b, a, W, H, &m);
        ps[k] = m.psnr;
        ss[k] = m.ssim;
        free(a);
        free(b);
    }
    CHECK(isinf(ps[1]) && ss[1] == 1.0 && isfinite(ps[0]) && ss[0] < 1.0);
    double p0 = 0, s0 = 0, pm = 0, sm = 0;
    char lpips0[16] = "", lpipsm[16] = "";
    const char *r0 = strstr(out, "\n000.png"), *rm = strstr(out, "\nmean");
    CHECK(r0 && rm && strstr(out, "\n001.png") && strstr(out, "inf"));
    CHECK(r0 && sscanf(r0, " 000.png %lf %lf %15s", &p0, &s0, lpips0) == 3);
    CHECK(rm && sscanf(rm, " mean %lf %lf %15s", &pm, &sm, lpipsm) == 3);
    CHECK(fabs(p0 - ps[0]) <= 5e-6 && fabs(s0 - ss[0]) <= 5e-7);
    CHECK(isinf(pm) && fabs(sm - (ss[0] + 1.0) / 2) <= 5e-7);
    CHECK(!strcmp(lpips0, "n/a") && !strcmp(lpipsm, "n/a"));
    CHECK(strstr(out, "LPIPS: not computed (needs pretrained AlexNet weights, unavailable offline)") != NULL);
    printf("cmd_eval table:\n%s", out);

    /* Different counts. */
    save(db, "002.png", gb[0], W, H);
    rc = run_eval(da, db, out, sizeof out, errt, sizeof errt);
    CHECK(rc == 2 && strstr(errt, "has 2 png/jpg images but") && strchr(errt, '\n') == errt + strlen(errt) - 1);
    printf("count mismatch: rc %d: %s", rc, errt);
    /* Different sizes: the message names the file. */
    snprintf(np, sizeof np, "%s/002.png", db);
    remove(np);
    save(db, "001.png", gb[1], W, H - 1);
    rc = run_eval(da, db, out, sizeof out, errt, sizeof errt);
    CHECK(rc == 2 && strstr(errt, "001.png is 24x15 but") && strchr(errt, '\n') == errt + strlen(errt) - 1);
    printf("size mismatch: rc %d: %s", rc, errt);
    /* Usage and a missing directory. */
    CHECK(run_eval(da, NULL, out, sizeof out, errt, sizeof errt) == 2 && strstr(errt, "usage"));
    CHECK(run_eval(da, "no_such_dir_xyz", out, sizeof out, errt, sizeof errt) == 2 && strstr(errt, "no_such_dir_xyz"));

    const char *rmf[] = {"000.png", "001.png", "notes.txt"};
    for (int k = 0; k < 3; k++) {
        snprintf(np, sizeof np, "%s/%s", da, rmf[k]);
        remove(np);
        snprintf(np, sizeof np, "%s/%s", db, rmf[k]);
        remove(np);
    }
    CHECK(rmdir(da) == 0 && rmdir(db) == 0);
}

/* image_best_shift: a smooth image and the same image sampled (exactly, from its
 * formula) at positions moved by a known sub-pixel amount; the fit finds it to
 * the 0.125 px grid and gains the PSNR; an unshifted pair stays at 0. */
static float smooth_img(double x, double y, int c) {
    return (float)(0.5 + 0.2 * sin(0.21 * x + 0.5 * c) * cos(0.17 * y) + 0.15 * sin(0.05 * x * (1 + 0.3 * c) + 0.11 * y));
}
static void test_best_shift(void) {
    enum { W = 96, H = 64 };
    static float ref[W * H * 3], test[W * H * 3];
    static const double cases[][2] = {{1.25, -0.75}, {-1.875, 0.5}, {0, 0}};
    for (int k = 0; k < 3; k++) {
        const double dx = cases[k][0], dy = cases[k][1];
        for (int y = 0; y < H; y++)
            for (int x = 0; x < W; x++)
                for (int c = 0; c < 3; c++) {
                    ref[(y * W + x) * 3 + c] = smooth_img(x, y, c);
                    test[(y * W + x) * 3 + c] = smooth_img(x + dx, y + dy, c); /* test(x - dx) = ref(x) */
                }
        ShiftFit f;
        image_best_shift(ref, test, W, H, 2.0, &f);
        int ok = fabs(f.dx - dx) <= 0.0625 + 1e-9 && fabs(f.dy - dy) <= 0.0625 + 1e-9 && f.psnr >= f.psnr0;
        if (dx != 0 || dy != 0) ok &= f.psnr > f.psnr0 + 10 && f.psnr > 40;
        else ok &= f.dx == 0 && f.dy == 0 && f.psnr0 > 100;
        printf("best shift of an image moved by (%g, %g): (%g, %g), PSNR %.2f -> %.2f %s\n", dx, dy, f.dx, f.dy,
               f.psnr0, f.psnr, ok ? "ok" : "FAIL");
        if (!ok) tu_failures++;
    }
}

int main(void) {
    test_best_shift();
    for (int k = 0; k < 4; k++) {
        char na[32], nb[32], nv[32], lab[64];
        snprintf(na, sizeof na, "pair%d_a", k);
        snprintf(nb, sizeof nb, "pair%d_b", k);
        snprintf(nv, sizeof nv, "pair%d_values", k);
        int W, H, W2, H2;
        float *a = load_f32(na, &W, &H);
        float *b = load_f32(nb, &W2, &H2);
        CHECK(W == W2 && H == H2);
        size_t nvals;
        double *v = tu_load_f64("metrics", nv, &nvals);
        CHECK(nvals == 3);

        /* The published call is compute_img_metric(rendered, target): skimage's
         * image_true (which fixes the PSNR range) is the first argument. Every
         * golden image has values below 0.5, so the range is 2 either way and
         * the golden values cannot tell a from b; SSIM and MSE are symmetric. */
        ImageMetrics m, mr;
        image_metrics(a, b, W, H, &m);
        image_metrics(b, a, W, H, &mr);
        snprintf(lab, sizeof lab, "pair%d mse", k);
        check_rel(lab, m.mse, v[0], 1e-14);
        snprintf(lab, sizeof lab, "pair%d psnr", k);
        check_rel(lab, m.psnr, v[1], 1e-14);
        snprintf(lab, sizeof lab, "pair%d ssim", k);
        check_rel(lab, m.ssim, v[2], 0.0);
        CHECK(mr.mse == m.mse && mr.psnr == m.psnr && mr.ssim == m.ssim);
        CHECK(metric_psnr(a, b, W, H) == m.psnr && metric_ssim(a, b, W, H) == m.ssim);
        free(a);
        free(b);
        free(v);
    }

    /* Range inference: a reference with no value below 0.5 maps to [0,1] in
     * the [-1,1] space, so the range is 1 and PSNR drops by 10 log10(4). */
    {
        enum { W = 8, H = 8 };
        static float r[W * H * 3], t[W * H * 3];
        for (int i = 0; i < W * H * 3; i++) {
            r[i] = 0.5f + 0.5f * (float)(i % 7) / 7.0f;
            t[i] = r[i] - 0.0625f;
        }
        double p1 = metric_psnr(r, t, W, H); /* range 1 */
        double p2 = metric_psnr(t, r, W, H); /* t has values < 0.5: range 2 */
        double mse = 4.0 * 0.0625 * 0.0625;  /* (2 * 0.0625)^2, exact in float */
        check_rel("range-1 psnr", p1, 10.0 * log10(1.0 / mse), 1e-14);
        check_rel("range-2 psnr", p2, 10.0 * log10(4.0 / mse), 1e-14);
    }
    /* Inputs outside [0,1] are clamped before the metrics. */
    {
        enum { W = 8, H = 8 };
        static float r[W * H * 3], t[W * H * 3];
        for (int i = 0; i < W * H * 3; i++) {
            r[i] = (float)(i % 5) / 4.0f;
            t[i] = r[i] == 1.0f ? 1.5f : (r[i] == 0.0f ? -0.25f : r[i]);
        }
        ImageMetrics m;
        image_metrics(r, t, W, H, &m);
        CHECK(m.mse == 0.0 && isinf(m.psnr) && m.ssim == 1.0);
    }
    test_cmd_eval();
    return tu_finish("test64_metrics");
}
