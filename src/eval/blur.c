#include <math.h>
#include "blur.h"
#include <stdlib.h>

static uint8_t to_byte(float v) {
    if (!(v > 0)) return 0;
    if (v >= 1) return 255;
    return (uint8_t)(v * 255.0f + 0.5f);
}

void blur_gray_u8(const float *rgb, int W, int H, uint8_t *gray) {
    /* cv::cvtColor's 8-bit path: coefficients in 14-bit fixed point, round half up. */
    enum { SHIFT = 14, CR = 4899, CG = 9617, CB = 1868 };
    size_t n = (size_t)W * (size_t)H;
    for (size_t i = 0; i < n; i++) {
        unsigned r = to_byte(rgb[3 * i]), g = to_byte(rgb[3 * i + 1]), b = to_byte(rgb[3 * i + 2]);
        gray[i] = (uint8_t)((r * CR + g * CG + b * CB + (1u << (SHIFT - 1))) >> SHIFT);
    }
}

/* BORDER_REFLECT_101: -1 -> 1, n -> n - 2 (a size-1 axis reflects onto itself). */
static int reflect101(int i, int n) {
    if (n == 1) return 0;
    if (i < 0) return -i;
    if (i >= n) return 2 * n - 2 - i;
    return i;
}

double blur_laplacian_var_gray(const uint8_t *gray, int W, int H) {
    if (W <= 0 || H <= 0) return 0;
    /* Two passes (mean, then squared deviations) as numpy's var: values are
     * integers up to 1020 in magnitude, so sums in double are exact enough. */
    double sum = 0, sq = 0;
    for (int pass = 0; pass < 2; pass++) {
        double mean = sum / ((double)W * H);
        for (int y = 0; y < H; y++) {
            const uint8_t *row = gray + (size_t)y * W;
            const uint8_t *up = gray + (size_t)reflect101(y - 1, H) * W;
            const uint8_t *dn = gray + (size_t)reflect101(y + 1, H) * W;
            for (int x = 0; x < W; x++) {
                int l = row[reflect101(x - 1, W)], r = row[reflect101(x + 1, W)];
                double lap = (double)(up[x] + dn[x] + l + r - 4 * row[x]);
                if (pass == 0) sum += lap;
                else sq += (lap - mean) * (lap - mean);
            }
        }
    }
    return sq / ((double)W * H);
}

double blur_laplacian_var(const float *rgb, int W, int H) {
    if (W <= 0 || H <= 0) return 0;
    uint8_t *g = malloc((size_t)W * (size_t)H);
    if (!g) return -1;
    blur_gray_u8(rgb, W, H, g);
    double v = blur_laplacian_var_gray(g, W, H);
    free(g);
    return v;
}

double blur_directionality(const float *rgb, int W, int H) {
    /* structure tensor of the gray image's central-difference gradients, summed
     * over the image: coherence (l1 - l2) / (l1 + l2) of its eigenvalues */
    double sxx = 0, syy = 0, sxy = 0;
    for (int y = 1; y + 1 < H; y++)
        for (int x = 1; x + 1 < W; x++) {
            const float *l = rgb + ((size_t)y * W + x - 1) * 3, *r = rgb + ((size_t)y * W + x + 1) * 3;
            const float *u = rgb + ((size_t)(y - 1) * W + x) * 3, *d = rgb + ((size_t)(y + 1) * W + x) * 3;
            double gx = 0.299 * (r[0] - l[0]) + 0.587 * (r[1] - l[1]) + 0.114 * (r[2] - l[2]);
            double gy = 0.299 * (d[0] - u[0]) + 0.587 * (d[1] - u[1]) + 0.114 * (d[2] - u[2]);
            sxx += gx * gx;
            syy += gy * gy;
            sxy += gx * gy;
        }
    double tr = sxx + syy, disc = sqrt((sxx - syy) * (sxx - syy) + 4 * sxy * sxy);
    return tr > 0 ? disc / tr : 0;
}
