/* blur_pyramid (src/train/pyramid.c): the stage schedule, the Gaussian blur of
 * the targets and the pixel offsets of the model, whose expectations must
 * match: both sides of the loss are the image blurred once more by the same
 * Gaussian. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "../src/core/rng.h"
#include "../src/train/pyramid.h"
#include "testutil.h"

static double gauss(double x, double s) { return exp(-0.5 * x * x / (s * s)); }

int main(void) {
    /* stages: sigma0 8 -> 8, 4, 2, 1 over equal quarters of the first 0.3, then 0 */
    CHECK(pyramid_sigma(8, 0.3, 0) == 8);
    CHECK(pyramid_sigma(8, 0.3, 0.074) == 8);
    CHECK(pyramid_sigma(8, 0.3, 0.076) == 4);
    CHECK(pyramid_sigma(8, 0.3, 0.16) == 2);
    CHECK(pyramid_sigma(8, 0.3, 0.299) == 1);
    CHECK(pyramid_sigma(8, 0.3, 0.3) == 0);
    CHECK(pyramid_sigma(8, 0.3, 1) == 0);
    CHECK(pyramid_sigma(0, 0.3, 0) == 0);
    CHECK(pyramid_sigma(0.5, 1, 0.9) == 0.5); /* under 1 px: one stage */
    CHECK(pyramid_sigma(3, 1, 0.49) == 3 && pyramid_sigma(3, 1, 0.51) == 1.5);

    /* the blur of an impulse is the normalised 2-D Gaussian, per channel */
    const int H = 41, W = 51;
    float *img = calloc((size_t)H * W * 3, sizeof(float)), *out = calloc((size_t)H * W * 3, sizeof(float));
    const int cy = 20, cx = 25;
    const double s = 2.5;
    img[((size_t)cy * W + cx) * 3 + 1] = 1;
    gauss_blur_image(img, out, H, W, s);
    double norm = 0;
    for (int k = -8; k <= 8; k++) norm += gauss(k, s);
    double worst = 0, total = 0;
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            const double want = gauss(x - cx, s) * gauss(y - cy, s) / (norm * norm);
            const double got = out[((size_t)y * W + x) * 3 + 1];
            const double ok = abs(x - cx) <= 8 && abs(y - cy) <= 8 ? want : 0; /* radius ceil(3 s) = 8 */
            if (fabs(got - ok) > worst) worst = fabs(got - ok);
            total += got;
            CHECK(out[((size_t)y * W + x) * 3] == 0 && out[((size_t)y * W + x) * 3 + 2] == 0);
        }
    printf("impulse: worst error %.3g, total %.9f\n", worst, total);
    CHECK(worst < 1e-7);            /* float rounding of values <= 0.026 */
    CHECK(fabs(total - 1) < 1e-5);  /* interior: nothing clamped away */
    /* a constant image stays constant, edges included (clamped, not zero-padded) */
    for (size_t i = 0; i < (size_t)H * W * 3; i++) img[i] = 0.7f;
    gauss_blur_image(img, out, H, W, 6);
    worst = 0;
    for (size_t i = 0; i < (size_t)H * W * 3; i++)
        if (fabs(out[i] - 0.7) > worst) worst = fabs(out[i] - 0.7);
    printf("constant: worst error %.3g\n", worst);
    CHECK(worst < 1e-6);

    /* offsets: N(0, sigma^2) per axis, the same for the same (seed, step), kept in the image */
    const int B = 20000;
    real *px = malloc(sizeof(real) * B), *py = malloc(sizeof(real) * B);
    real *qx = malloc(sizeof(real) * B), *qy = malloc(sizeof(real) * B);
    for (int i = 0; i < B; i++) px[i] = qx[i] = 500.5, py[i] = qy[i] = 300.5;
    pyramid_jitter(4, 7, 123, B, 1000, 600, px, py);
    pyramid_jitter(4, 7, 123, B, 1000, 600, qx, qy);
    double mx = 0, my = 0, vx = 0, vy = 0, cxy = 0;
    int same = 1;
    for (int i = 0; i < B; i++) {
        same &= px[i] == qx[i] && py[i] == qy[i];
        mx += px[i] - 500.5, my += py[i] - 300.5;
        vx += (px[i] - 500.5) * (px[i] - 500.5), vy += (py[i] - 300.5) * (py[i] - 300.5);
        cxy += (px[i] - 500.5) * (py[i] - 300.5);
    }
    mx /= B, my /= B, vx /= B, vy /= B, cxy /= B;
    printf("offsets: mean %.4f %.4f, std %.4f %.4f, corr %.4f\n", mx, my, sqrt(vx), sqrt(vy), cxy / 16);
    CHECK(same);
    /* standard errors: mean 4 / sqrt(B) = 0.028, std 4 / sqrt(2B) = 0.02: 5 of them */
    CHECK(fabs(mx) < 0.15 && fabs(my) < 0.15);
    CHECK(fabs(sqrt(vx) - 4) < 0.1 && fabs(sqrt(vy) - 4) < 0.1);
    CHECK(fabs(cxy / 16) < 0.04);
    pyramid_jitter(4, 7, 124, B, 1000, 600, qx, qy); /* another step draws others */
    CHECK(qx[0] != px[0] || qx[1] != px[1]);
    for (int i = 0; i < B; i++) px[i] = 0.5, py[i] = 9.5;
    pyramid_jitter(30, 1, 0, B, 10, 10, px, py);
    int inside = 1;
    for (int i = 0; i < B; i++) inside &= px[i] >= 0 && px[i] <= 10 && py[i] >= 0 && py[i] <= 10;
    CHECK(inside);
    pyramid_jitter(0, 1, 0, 1, 10, 10, px, py); /* sigma 0: unchanged */
    CHECK(px[0] >= 0);

    free(img), free(out), free(px), free(py), free(qx), free(qy);
    return tu_finish("test64_pyramid");
}
