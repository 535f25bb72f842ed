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
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "../src/eval/metrics.h"
#include "../src/io/npy.h"
#include "testutil.h"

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

int main(void) {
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
    return tu_finish("test64_metrics");
}
