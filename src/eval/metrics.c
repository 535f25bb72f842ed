/* Image metrics replaying the published evaluation operation by operation:
 * compute_img_metric passes float32 images, and scikit-image 0.19 keeps
 * float32 through SSIM (scipy.ndimage.uniform_filter writes float32, every
 * elementwise op rounds to float32), so we do the same to get its bits, not
 * just its value. Reductions that NumPy does in float64 are done in double
 * with NumPy's pairwise summation. */
#include "metrics.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define WIN 7
#define HALF 3

/* NumPy's pairwise sum of a contiguous float64 buffer (loops_utils.h). */
static double pairwise(const double *a, size_t n) {
    if (n < 8) {
        double r = 0.;
        for (size_t i = 0; i < n; i++) r += a[i];
        return r;
    }
    if (n <= 128) {
        double r[8];
        for (int k = 0; k < 8; k++) r[k] = a[k];
        size_t i;
        for (i = 8; i < n - (n % 8); i += 8)
            for (int k = 0; k < 8; k++) r[k] += a[i + k];
        double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++) res += a[i];
        return res;
    }
    size_t n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise(a, n2) + pairwise(a + n2, n - n2);
}

/* x.mean(dtype=float64) of float32 data: the cast goes through NumPy's
 * 8192-element buffer, each buffer summed pairwise onto the running total. */
typedef struct {
    double buf[8192];
    size_t nbuf, count;
    double total;
} NpMean;

static void npmean_push(NpMean *s, float v) {
    s->buf[s->nbuf++] = (double)v;
    s->count++;
    if (s->nbuf == 8192) {
        s->total += pairwise(s->buf, s->nbuf);
        s->nbuf = 0;
    }
}

static double npmean_result(NpMean *s) {
    if (s->nbuf) s->total += pairwise(s->buf, s->nbuf);
    s->nbuf = 0;
    return s->count ? s->total / (double)s->count : NAN;
}

/* torch: (x * 2 - 1).clamp(-1, 1) in float32. */
static float to_pm1(float x) {
    float v = x * 2.0f - 1.0f;
    return v < -1.0f ? -1.0f : (v > 1.0f ? 1.0f : v);
}

/* skimage mean_squared_error: float32 difference and square, float64 mean. */
static double mse_pm1(const float *ref, const float *test, size_t n) {
    NpMean *s = calloc(1, sizeof *s);
    if (!s) return NAN;
    for (size_t i = 0; i < n; i++) {
        float d = to_pm1(ref[i]) - to_pm1(test[i]);
        npmean_push(s, d * d);
    }
    double m = npmean_result(s);
    free(s);
    return m;
}

/* skimage infers the range from image_true's dtype range (-1..1 for float):
 * 1 when it has no negative values, else 2. */
static double psnr_from(const float *ref, size_t n, double mse) {
    float mn = INFINITY;
    for (size_t i = 0; i < n; i++) {
        float v = to_pm1(ref[i]);
        if (v < mn) mn = v;
    }
    double range = mn >= 0.0f ? 1.0 : 2.0;
    if (mse == 0.0) return INFINITY; /* NumPy: 4 / 0 = inf, log10(inf) = inf */
    return 10.0 * log10(range * range / mse);
}

/* scipy.ndimage.uniform_filter1d, size 7, mode 'reflect' (d c b a | a b c d),
 * on one line of length L >= 4 with element stride `stride`: the window sum is
 * a double running sum started at the reflected left edge, divided per output
 * (SciPy >= 1.5 form), then stored as float32. */
static void box_line(const float *in, float *out, int L, long stride, double *ext) {
    for (int k = 0; k < L; k++) ext[HALF + k] = (double)in[(long)k * stride];
    for (int k = 0; k < HALF; k++) {
        ext[HALF - 1 - k] = ext[HALF + k];
        ext[HALF + L + k] = ext[HALF + L - 1 - k];
    }
    double tmp = 0.0;
    for (int k = 0; k < WIN; k++) tmp += ext[k];
    out[0] = (float)(tmp / WIN);
    for (int k = 1; k < L; k++) {
        tmp += ext[k + WIN - 1] - ext[k - 1];
        out[(long)k * stride] = (float)(tmp / WIN);
    }
}

/* uniform_filter(size=7) on an H x W float32 plane: axis 0, then axis 1,
 * the intermediate stored as float32 (the output array), as SciPy does. */
static void box2d(const float *in, float *tmp, float *out, int W, int H, double *ext) {
    for (int j = 0; j < W; j++) box_line(in + j, tmp + j, H, W, ext);
    for (int i = 0; i < H; i++) box_line(tmp + (long)i * W, out + (long)i * W, W, 1, ext);
}

/* Mean SSIM of one channel over the region cropped by 3 pixels, as float32
 * (skimage stores per-channel results in a float32 array). */
static float ssim_channel(const float *x, const float *y, int W, int H, float *buf, double *ext) {
    size_t n = (size_t)W * H;
    float *xx = buf, *yy = xx + n, *xy = yy + n, *tmp = xy + n;
    float *ux = tmp + n, *uy = ux + n, *uxx = uy + n, *uyy = uxx + n, *uxy = uyy + n;
    for (size_t i = 0; i < n; i++) {
        xx[i] = x[i] * x[i];
        yy[i] = y[i] * y[i];
        xy[i] = x[i] * y[i];
    }
    box2d(x, tmp, ux, W, H, ext);
    box2d(y, tmp, uy, W, H, ext);
    box2d(xx, tmp, uxx, W, H, ext);
    box2d(yy, tmp, uyy, W, H, ext);
    box2d(xy, tmp, uxy, W, H, ext);

    /* Python scalars become float32 in NumPy's float32 arithmetic. */
    const float cov_norm = (float)(49.0 / 48.0); /* NP / (NP - 1), sample covariance */
    const double R = 2.0;                          /* dtype range of float images */
    const float C1 = (float)((0.01 * R) * (0.01 * R));
    const float C2 = (float)((0.03 * R) * (0.03 * R));
    NpMean *s = calloc(1, sizeof *s);
    if (!s) return NAN;
    for (int i = HALF; i < H - HALF; i++)
        for (int j = HALF; j < W - HALF; j++) {
            size_t k = (size_t)i * W + j;
            float mx = ux[k], my = uy[k];
            float vx = cov_norm * (uxx[k] - mx * mx);
            float vy = cov_norm * (uyy[k] - my * my);
            float vxy = cov_norm * (uxy[k] - mx * my);
            float A1 = 2.0f * mx * my + C1;
            float A2 = 2.0f * vxy + C2;
            float B1 = mx * mx + my * my + C1;
            float B2 = vx + vy + C2;
            float D = B1 * B2;
            npmean_push(s, (A1 * A2) / D);
        }
    float m = (float)npmean_result(s);
    free(s);
    return m;
}

double metric_ssim(const float *ref, const float *test, int W, int H) {
    if (W < WIN || H < WIN) return NAN; /* skimage: win_size exceeds image extent */
    size_t n = (size_t)W * H;
    float *x = malloc(n * sizeof(float) * 11);
    double *ext = malloc(((size_t)(W > H ? W : H) + 2 * HALF) * sizeof(double));
    if (!x || !ext) {
        free(x);
        free(ext);
        return NAN;
    }
    float *y = x + n, *buf = y + n;
    float ch[3];
    for (int c = 0; c < 3; c++) {
        for (size_t i = 0; i < n; i++) {
            x[i] = to_pm1(ref[3 * i + c]);
            y[i] = to_pm1(test[3 * i + c]);
        }
        ch[c] = ssim_channel(x, y, W, H, buf, ext);
    }
    free(x);
    free(ext);
    /* np.mean of a float32 array: float32 sum from NumPy's identity 0 (same
     * bits as ((c0 + c1) + c2)), then float32 division by the count. */
    float sum = (ch[0] + ch[1]) + ch[2];
    return (double)(sum / 3.0f);
}

double metric_psnr(const float *ref, const float *test, int W, int H) {
    size_t n = (size_t)W * H * 3;
    return psnr_from(ref, n, mse_pm1(ref, test, n));
}

void image_metrics(const float *ref, const float *test, int W, int H, ImageMetrics *m) {
    size_t n = (size_t)W * H * 3;
    m->mse = mse_pm1(ref, test, n);
    m->psnr = psnr_from(ref, n, m->mse);
    m->ssim = metric_ssim(ref, test, W, H);
}
