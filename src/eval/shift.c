#include "shift.h"
#include <math.h>
#include <stddef.h>

/* mean squared error over the interior [b, W-b) x [b, H-b) of ref against test
 * translated by (dx, dy), bilinear */
static double shifted_mse(const float *ref, const float *test, int W, int H, int b, double dx, double dy) {
    const double fx = floor(-dx), fy = floor(-dy);
    const int ox = (int)fx, oy = (int)fy;
    const double ax = -dx - fx, ay = -dy - fy; /* test(x - dx) = test(x + ox + ax) */
    const double w00 = (1 - ax) * (1 - ay), w10 = ax * (1 - ay), w01 = (1 - ax) * ay, w11 = ax * ay;
    double s = 0;
    for (int y = b; y < H - b; y++) {
        const float *r0 = test + ((size_t)(y + oy) * W) * 3, *r1 = r0 + (size_t)W * 3;
        const float *rr = ref + (size_t)y * W * 3;
        for (int x = b; x < W - b; x++) {
            const int xs = (x + ox) * 3;
            for (int c = 0; c < 3; c++) {
                double v = w00 * r0[xs + c] + w10 * r0[xs + 3 + c] + w01 * r1[xs + c] + w11 * r1[xs + 3 + c];
                double e = v - rr[x * 3 + c];
                s += e * e;
            }
        }
    }
    return s / (3.0 * (W - 2 * b) * (H - 2 * b));
}

static double psnr_of(double mse) { return 10 * log10(1 / (mse > 1e-12 ? mse : 1e-12)); }

void image_best_shift(const float *ref, const float *test, int W, int H, double max_px, ShiftFit *out) {
    const int b = (int)ceil(max_px) + 1;
    out->dx = out->dy = out->psnr0 = out->psnr = 0;
    if (W - 2 * b < 1 || H - 2 * b < 1) return;
    double best = shifted_mse(ref, test, W, H, b, 0, 0), bx = 0, by = 0;
    out->psnr0 = psnr_of(best);
    const int n = (int)floor(max_px / 0.5);
    for (int j = -n; j <= n; j++)
        for (int i = -n; i <= n; i++) {
            double e = shifted_mse(ref, test, W, H, b, 0.5 * i, 0.5 * j);
            if (e < best) best = e, bx = 0.5 * i, by = 0.5 * j;
        }
    const double cx = bx, cy = by;
    for (int j = -3; j <= 3; j++)
        for (int i = -3; i <= 3; i++) {
            double dx = cx + 0.125 * i, dy = cy + 0.125 * j;
            if (fabs(dx) > max_px || fabs(dy) > max_px) continue;
            double e = shifted_mse(ref, test, W, H, b, dx, dy);
            if (e < best) best = e, bx = dx, by = dy;
        }
    out->dx = bx;
    out->dy = by;
    out->psnr = psnr_of(best);
}
