/* Turbo colour map and depth colouring: known table values, clamping, the
 * robust range, near = warm. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "../src/io/colormap.h"
#include "testutil.h"

int main(void) {
    /* Entries 0, 64, 128, 192, 255 of Google's Turbo table (typed here from its published
     * listing, independently of the table in colormap.c): t = i / 255 hits entry i; the
     * table is float, so 1e-6. Halfway between entries 128 and 129: their mean. */
    static const double lut[5][4] = {{0, 0.18995, 0.07176, 0.23217},
                                     {64, 0.15844, 0.73551, 0.92305},
                                     {128, 0.64362, 0.98999, 0.23356},
                                     {192, 0.98360, 0.49291, 0.12849},
                                     {255, 0.47960, 0.01583, 0.01055}};
    for (int i = 0; i < 5; i++) {
        float c[3];
        colormap_turbo(lut[i][0] / 255.0, c);
        for (int k = 0; k < 3; k++) CHECK(fabs(c[k] - lut[i][1 + k]) < 1e-6);
    }
    {
        static const double e129[3] = {0.65394, 0.98775, 0.22835};
        float c[3];
        colormap_turbo(128.5 / 255.0, c);
        for (int k = 0; k < 3; k++) CHECK(fabs(c[k] - 0.5 * (lut[2][1 + k] + e129[k])) < 1e-6);
    }

    /* endpoints and clamping: 0 is dark blue, 1 dark red, outside clamps, NaN -> 0 */
    float c0[3], c1[3], c[3];
    colormap_turbo(0, c0);
    colormap_turbo(1, c1);
    CHECK(c0[2] > c0[0] && c0[2] > c0[1]);
    CHECK(c1[0] > c1[1] && c1[0] > c1[2]);
    colormap_turbo(-3, c);
    CHECK(!memcmp(c, c0, sizeof c));
    colormap_turbo(7, c);
    CHECK(!memcmp(c, c1, sizeof c));
    colormap_turbo(NAN, c);
    CHECK(!memcmp(c, c0, sizeof c));
    for (int i = 0; i <= 100; i++) {
        colormap_turbo(i / 100.0, c);
        for (int k = 0; k < 3; k++) CHECK(c[k] >= 0 && c[k] <= 1);
    }

    /* robust range: 0..99 plus non-finite values; nearest-rank 1% and 99% */
    float v[104];
    for (int i = 0; i < 100; i++) v[i] = (float)((i * 37) % 100); /* a permutation of 0..99 */
    v[100] = NAN;
    v[101] = INFINITY;
    v[102] = -INFINITY;
    v[103] = NAN;
    double lo, hi;
    size_t m = colormap_range(v, 104, 0.01, 0.99, &lo, &hi);
    CHECK(m == 100);
    CHECK(lo == 1 && hi == 98);
    m = colormap_range(v, 104, 0, 1, &lo, &hi);
    CHECK(lo == 0 && hi == 99);
    float nan1 = NAN;
    m = colormap_range(&nan1, 1, 0.01, 0.99, &lo, &hi);
    CHECK(m == 0 && lo == 0 && hi == 1);
    /* big inputs are subsampled: 1e6 values 0..1 still give about 0.01 and 0.99 */
    static float big[1000000];
    for (int i = 0; i < 1000000; i++) big[i] = (float)(i / 999999.0);
    colormap_range(big, 1000000, 0.01, 0.99, &lo, &hi);
    CHECK(fabs(lo - 0.01) < 1e-3 && fabs(hi - 0.99) < 1e-3);

    /* depth: near (lo) warm = turbo(1), far (hi) cold = turbo(0), mid turbo(0.5), clamped, NaN black */
    float d[6] = {2, 6, 4, 1, 9, NAN}, rgb[18], t5[3];
    colormap_depth(d, 6, 2, 6, rgb);
    colormap_turbo(0.5, t5);
    CHECK(!memcmp(rgb + 0, c1, sizeof c1));
    CHECK(!memcmp(rgb + 3, c0, sizeof c0));
    CHECK(!memcmp(rgb + 6, t5, sizeof t5));
    CHECK(!memcmp(rgb + 9, c1, sizeof c1));
    CHECK(!memcmp(rgb + 12, c0, sizeof c0));
    CHECK(rgb[15] == 0 && rgb[16] == 0 && rgb[17] == 0);
    CHECK(rgb[0] - rgb[2] > 0.4 && rgb[5] - rgb[3] > 0); /* near red-dominant, far blue-dominant */
    colormap_depth(d, 1, 3, 3, rgb); /* empty range: the middle colour */
    CHECK(!memcmp(rgb, t5, sizeof t5));
    /* in between: linear in depth, t = (hi - d) / (hi - lo) */
    float d3 = 3, q[3], t75[3];
    colormap_depth(&d3, 1, 2, 6, q);
    colormap_turbo(0.75, t75);
    CHECK(!memcmp(q, t75, sizeof q));
    return tu_finish("test64_colormap");
}
