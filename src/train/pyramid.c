#include "pyramid.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "../core/rng.h"

double pyramid_sigma(double sigma0, double end, double progress) {
    if (!(sigma0 > 0) || !(end > 0) || progress >= end) return 0;
    const int K = sigma0 >= 1 ? (int)floor(log2(sigma0)) + 1 : 1; /* stages down to 1 px */
    int k = (int)floor(progress / end * K);
    k = k < 0 ? 0 : k > K - 1 ? K - 1 : k;
    return sigma0 / (double)(1 << k);
}

static void blur_rows(const float *src, float *dst, int H, int W, int sx, int sy, const double *g, int rad) {
    /* along the axis of stride sx (length W), for each of the H lines of stride sy */
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double acc[3] = {0, 0, 0};
            for (int k = -rad; k <= rad; k++) {
                int xx = x + k;
                xx = xx < 0 ? 0 : xx > W - 1 ? W - 1 : xx;
                const float *p = src + (size_t)y * sy + (size_t)xx * sx;
                for (int c = 0; c < 3; c++) acc[c] += g[k + rad] * p[c];
            }
            float *q = dst + (size_t)y * sy + (size_t)x * sx;
            for (int c = 0; c < 3; c++) q[c] = (float)acc[c];
        }
}

void gauss_blur_image(const float *src, float *dst, int H, int W, double sigma) {
    const size_t n = (size_t)H * W * 3;
    if (!(sigma > 0)) {
        memmove(dst, src, n * sizeof(float));
        return;
    }
    int rad = (int)ceil(3 * sigma);
    double *g = malloc(sizeof(double) * (2 * (size_t)rad + 1));
    float *tmp = malloc(n * sizeof(float));
    if (!g || !tmp) { /* callers allocate far more than this; fall back to a copy */
        free(g);
        free(tmp);
        memmove(dst, src, n * sizeof(float));
        return;
    }
    double sum = 0;
    for (int k = -rad; k <= rad; k++) sum += g[k + rad] = exp(-0.5 * k * k / (sigma * sigma));
    for (int k = 0; k <= 2 * rad; k++) g[k] /= sum;
    blur_rows(src, tmp, H, W, 3, 3 * W, g, rad); /* along x */
    blur_rows(tmp, dst, W, H, 3 * W, 3, g, rad); /* along y: lines are columns */
    free(g);
    free(tmp);
}

int pyramid_update(Pyramid *p, const Scene *s, double sigma) {
    if (sigma == p->sigma) return 0;
    if (!(sigma > 0)) {
        free(p->images);
        p->images = NULL;
        p->sigma = 0;
        return 1;
    }
    const size_t per = (size_t)s->H * s->W * 3;
    if (!p->images && !(p->images = malloc(per * (size_t)s->n * sizeof(float)))) return -1;
#pragma omp parallel for schedule(dynamic, 1)
    for (int v = 0; v < s->n; v++) gauss_blur_image(s->images + per * v, p->images + per * v, s->H, s->W, sigma);
    p->sigma = sigma;
    return 1;
}

const float *pyramid_images(const Pyramid *p, const Scene *s) { return p->images ? p->images : s->images; }

void pyramid_jitter(double sigma, uint64_t seed, long long step, int B, int W, int H, real *px, real *py) {
    if (!(sigma > 0)) return;
    const uint64_t stream = RNG_STREAM_PYRAMID + (uint64_t)step;
    for (int q = 0; q < B; q++) {
        double x = (double)px[q] + sigma * rng_normal(seed, stream, 2 * (uint64_t)q);
        double y = (double)py[q] + sigma * rng_normal(seed, stream, 2 * (uint64_t)q + 1);
        /* inside the image: [0, W] x [0, H], whose edges the blurred target clamps */
        px[q] = (real)(x < 0 ? 0 : x > W ? W : x);
        py[q] = (real)(y < 0 ? 0 : y > H ? H : y);
    }
}

void pyramid_free(Pyramid *p) {
    free(p->images);
    memset(p, 0, sizeof *p);
}
