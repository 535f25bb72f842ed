/* Variance-of-Laplacian blur estimate (src/eval/blur.c) against values worked
 * out by hand. The estimate is a sum of small integers, so the exact cases are
 * checked to 1e-9 relative (double round-off only). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "../src/eval/blur.h"
#include "testutil.h"

static int near(double a, double b) { return fabs(a - b) <= 1e-9 * fabs(b) + 1e-12; }

static float *grey_rgb(const float *v, int n) {
    float *rgb = malloc(sizeof(float) * 3 * (size_t)n);
    for (int i = 0; i < n; i++) rgb[3 * i] = rgb[3 * i + 1] = rgb[3 * i + 2] = v[i];
    return rgb;
}

int main(void) {
    enum { W = 12, H = 10, N = W * H };
    float v[N];

    /* Constant image: the Laplacian is 0 everywhere (borders reflect onto equal values). */
    for (int i = 0; i < N; i++) v[i] = 0.4f;
    float *rgb = grey_rgb(v, N);
    double c = blur_laplacian_var(rgb, W, H);
    printf("constant      %.6f (expected 0)\n", c);
    CHECK(c == 0);
    free(rgb);

    /* 1-pixel checkerboard of 0 / 255: every pixel's 4 neighbours are the other
     * colour, also at the borders (REFLECT_101 keeps parity), so the Laplacian is
     * +-4*255 = +-1020 with mean 0 (N even): variance 1020^2 = 1040400. */
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) v[y * W + x] = (float)((x + y) & 1);
    rgb = grey_rgb(v, N);
    double chk = blur_laplacian_var(rgb, W, H);
    printf("checkerboard  %.6f (expected 1040400)\n", chk);
    CHECK(near(chk, 1040400.0));

    /* Impulse: one 255 pixel in the middle of a black 5x5 image. Laplacian -1020
     * at the centre, 255 at its 4 neighbours, 0 elsewhere; mean 0, so the
     * variance is (1020^2 + 4 * 255^2) / 25 = 52020. */
    {
        float imp[25] = {0};
        imp[12] = 1;
        float *ri = grey_rgb(imp, 25);
        double vi = blur_laplacian_var(ri, 5, 5);
        printf("impulse       %.6f (expected 52020)\n", vi);
        CHECK(near(vi, 52020.0));
        free(ri);
    }

    /* Gray conversion as OpenCV's 8-bit cvtColor: pure red 255 -> (255*4899 + 8192) >> 14 = 76,
     * green -> 150, blue -> 29, white -> 255. */
    {
        float px[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1};
        uint8_t g[4];
        blur_gray_u8(px, 4, 1, g);
        printf("gray          %d %d %d %d (expected 76 150 29 255)\n", g[0], g[1], g[2], g[3]);
        CHECK(g[0] == 76 && g[1] == 150 && g[2] == 29 && g[3] == 255);
    }

    /* A textured image (random bytes, fixed seed) is sharper than its 3x3 box blur,
     * which is sharper than a 5x5 box blur. */
    {
        enum { TW = 32, TH = 24 };
        static float t[TW * TH * 3], b3[TW * TH * 3], b5[TW * TH * 3];
        unsigned s = 12345;
        for (int i = 0; i < TW * TH; i++) {
            s = s * 1103515245u + 12345u;
            float g = (float)((s >> 16) & 255) / 255.0f;
            t[3 * i] = t[3 * i + 1] = t[3 * i + 2] = g;
        }
        for (int pass = 0; pass < 2; pass++) {
            int r = pass ? 2 : 1;
            float *out = pass ? b5 : b3;
            for (int y = 0; y < TH; y++)
                for (int x = 0; x < TW; x++) {
                    double acc = 0;
                    int n = 0;
                    for (int dy = -r; dy <= r; dy++)
                        for (int dx = -r; dx <= r; dx++) {
                            int yy = y + dy, xx = x + dx;
                            if (yy < 0 || yy >= TH || xx < 0 || xx >= TW) continue;
                            acc += t[3 * (yy * TW + xx)];
                            n++;
                        }
                    float m = (float)(acc / n);
                    for (int k = 0; k < 3; k++) out[3 * (y * TW + x) + k] = m;
                }
        }
        double vs = blur_laplacian_var(t, TW, TH), v3 = blur_laplacian_var(b3, TW, TH),
               v5 = blur_laplacian_var(b5, TW, TH);
        printf("random %.1f > box3 %.1f > box5 %.1f\n", vs, v3, v5);
        CHECK(vs > 2 * v3 && v3 > v5 && v5 > 0);
    }

    /* Checkerboard vs its 3x3 box blur: blur lowers the estimate. */
    {
        float vb[N];
        for (int y = 0; y < H; y++)
            for (int x = 0; x < W; x++) {
                double acc = 0;
                int n = 0;
                for (int dy = -1; dy <= 1; dy++)
                    for (int dx = -1; dx <= 1; dx++) {
                        int yy = y + dy, xx = x + dx;
                        if (yy < 0 || yy >= H || xx < 0 || xx >= W) continue;
                        acc += v[yy * W + xx];
                        n++;
                    }
                vb[y * W + x] = (float)(acc / n);
            }
        float *rb = grey_rgb(vb, N);
        double vb_var = blur_laplacian_var(rb, W, H);
        printf("checker box3  %.1f < %.1f\n", vb_var, chk);
        CHECK(vb_var < chk / 4);
        free(rb);
    }
    /* Directionality: random texture blurred along x (camera shake) against
     * the same texture blurred alike in x and y (defocus); a pure x ramp is
     * fully directional, a flat image 0. */
    {
        enum { DW = 64, DH = 64, L = 7 };
        static float t[DW * DH * 3], bx[DW * DH * 3], bb[DW * DH * 3];
        uint32_t st = 12345;
        for (int i = 0; i < DW * DH; i++) {
            st = st * 1664525u + 1013904223u;
            for (int k = 0; k < 3; k++) t[3 * i + k] = (float)((st >> 24) / 255.0);
        }
        for (int y = 0; y < DH; y++)
            for (int x = 0; x < DW; x++) {
                double ax = 0, ab = 0;
                int nx = 0, nb = 0;
                for (int d = -L / 2; d <= L / 2; d++) {
                    int xx = (x + d + DW) % DW;
                    ax += t[3 * (y * DW + xx)], nx++;
                    for (int e = -L / 2; e <= L / 2; e++) /* an L x L box: the same in x and y */
                        ab += t[3 * (((y + e + DH) % DH) * DW + xx)], nb++;
                }
                for (int k = 0; k < 3; k++) {
                    bx[3 * (y * DW + x) + k] = (float)(ax / nx);
                    bb[3 * (y * DW + x) + k] = (float)(ab / nb);
                }
            }
        double ds = blur_directionality(t, DW, DH), dx = blur_directionality(bx, DW, DH),
               db = blur_directionality(bb, DW, DH);
        printf("directionality: sharp %.3f, blurred along x %.3f, blurred alike %.3f\n", ds, dx, db);
        CHECK(ds < 0.1 && dx > 0.5 && db < 0.2);
        for (int y = 0; y < DH; y++)
            for (int x = 0; x < DW; x++)
                for (int k = 0; k < 3; k++) t[3 * (y * DW + x) + k] = (float)x / DW, bx[3 * (y * DW + x) + k] = 0.5f;
        CHECK(fabs(blur_directionality(t, DW, DH) - 1) < 1e-9 && blur_directionality(bx, DW, DH) == 0);
    }
    free(rgb);
    return tu_finish("test64_blur");
}
