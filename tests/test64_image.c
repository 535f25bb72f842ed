/* Image I/O: PNG round trip (values quantised to round(x*255)/255, clamped),
 * grey replication, RGBA alpha drop / white compositing exactly as the
 * published float32 arithmetic, and errors naming the file. All comparisons are
 * exact: 8-bit PNG is lossless and the conversions are specified bit for bit. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <stb_image_write.h>
#include "../src/io/image.h"
#include "testutil.h"

static int exists(const char *p) {
    struct stat st;
    return stat(p, &st) == 0;
}

static void rgb_round_trip(void) {
    enum { W = 7, H = 5 };
    float img[W * H * 3];
    for (int i = 0; i < W * H * 3; i++) img[i] = (float)((i * 37 % 101) / 100.0 * 1.2 - 0.1); /* some outside [0,1] */
    img[0] = 0.6f / 255.0f;       /* rounds up to level 1 */
    img[1] = 0.49f / 255.0f;      /* rounds down */
    img[2] = NAN;                 /* treated as 0 */
    DnErr err;
    CHECK(image_save_png("imgtest_rgb.png", img, W, H, &err) == 0);
    CHECK(!exists("imgtest_rgb.png.tmp"));
    float *back = NULL;
    int w = 0, h = 0;
    CHECK(image_load("imgtest_rgb.png", 0, &back, &w, &h, &err) == 0);
    CHECK(w == W && h == H);
    int bad = 0;
    for (int i = 0; back && i < W * H * 3; i++) {
        double x = isnan(img[i]) ? 0 : img[i] < 0 ? 0 : img[i] > 1 ? 1 : img[i];
        float want = (float)(floor(x * 255.0 + 0.5) / 255.0);
        if (back[i] != want) bad++;
    }
    printf("rgb round trip: %d of %d values differ\n", bad, W * H * 3);
    CHECK(bad == 0);
    CHECK(back && back[0] == (float)(1 / 255.0) && back[1] == 0.0f && back[2] == 0.0f);
    free(back);
}

static void grey(void) {
    float v[6] = {0, 0.2f, 0.4f, 0.6f, 0.8f, 1.5f};
    DnErr err;
    CHECK(image_save_png_gray("imgtest_grey.png", v, 3, 2, &err) == 0);
    float *back = NULL;
    int w, h;
    CHECK(image_load("imgtest_grey.png", 1, &back, &w, &h, &err) == 0);
    CHECK(w == 3 && h == 2);
    for (int i = 0; back && i < 6; i++) {
        float want = (float)(floor((v[i] > 1 ? 1 : v[i]) * 255.0 + 0.5) / 255.0);
        for (int k = 0; k < 3; k++) CHECK(back[i * 3 + k] == want);
    }
    free(back);
}

static void rgba(void) {
    unsigned char px[4 * 4] = {10, 20, 30, 255, 200, 100, 50, 0, 255, 0, 128, 128, 1, 2, 3, 77};
    CHECK(stbi_write_png("imgtest_rgba.png", 2, 2, 4, px, 8) != 0);
    DnErr err;
    float *drop = NULL, *white = NULL;
    int w, h;
    CHECK(image_load("imgtest_rgba.png", 0, &drop, &w, &h, &err) == 0);
    CHECK(image_load("imgtest_rgba.png", 1, &white, &w, &h, &err) == 0);
    for (int i = 0; drop && white && i < 4; i++) {
        float a = (float)(px[i * 4 + 3] / 255.0);
        for (int k = 0; k < 3; k++) {
            float c = (float)(px[i * 4 + k] / 255.0);
            CHECK(drop[i * 3 + k] == c);
            float ca = c * a; /* float32, as numpy evaluates rgb*a + (1-a) */
            CHECK(white[i * 3 + k] == ca + (1.0f - a));
        }
    }
    /* Fully transparent pixel becomes white, opaque one keeps its colour. */
    CHECK(white && white[3] == 1.0f && white[4] == 1.0f && white[0] == (float)(10 / 255.0));
    free(drop);
    free(white);
}

static void errors(void) {
    DnErr err = {{0}};
    float *px = (float *)1;
    int w, h;
    CHECK(image_load("imgtest_missing.png", 0, &px, &w, &h, &err) != 0);
    CHECK(px == NULL);
    CHECK(strstr(err.msg, "imgtest_missing.png") != NULL);
    printf("missing: %s\n", err.msg);
    FILE *f = fopen("imgtest_corrupt.png", "wb");
    fputs("\x89PNG\r\n\x1a\n this is not really a png", f);
    fclose(f);
    CHECK(image_load("imgtest_corrupt.png", 0, &px, &w, &h, &err) != 0);
    CHECK(strstr(err.msg, "imgtest_corrupt.png") != NULL);
    printf("corrupt: %s\n", err.msg);
    /* A chunk that declares 2 GB in a 60-byte file is refused before stb
     * allocates for it (stb 2.27 reallocs to the declared length first). */
    static const unsigned char big[] = {
        0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n',
        0, 0, 0, 13, 'I', 'H', 'D', 'R', 0, 0, 0, 4, 0, 0, 0, 4, 8, 2, 0, 0, 0, 0, 0, 0, 0,
        0, 0, 0, 1, 'I', 'D', 'A', 'T', 0x78, 0, 0, 0, 0,
        0x7f, 0xff, 0, 0, 'I', 'D', 'A', 'T', 0x9c, 0, 0, 0, 0, 0, 0, 0};
    f = fopen("imgtest_idat_2gb.png", "wb");
    fwrite(big, 1, sizeof big, f);
    fclose(f);
    CHECK(image_load("imgtest_idat_2gb.png", 0, &px, &w, &h, &err) != 0);
    CHECK(px == NULL);
    CHECK(strstr(err.msg, "imgtest_idat_2gb.png") && strstr(err.msg, "longer than the file"));
    printf("chunk past the end: %s\n", err.msg);
    float one[3] = {1, 1, 1};
    CHECK(image_save_png("no_such_dir/x.png", one, 1, 1, &err) != 0);
    CHECK(strstr(err.msg, "no_such_dir/x.png") != NULL);
    printf("unwritable: %s\n", err.msg);
    /* over IMAGE_MAX_PIXELS (a kernel picture drawn too large): refused before
     * the pixels are read, so a one-pixel buffer stands in; nothing written */
    CHECK(image_save_png("imgtest_huge.png", one, 16385, 8192, &err) != 0);
    CHECK(strstr(err.msg, "imgtest_huge.png: 16385x8192 is too large to write") != NULL);
    CHECK(access("imgtest_huge.png", F_OK) != 0 && access("imgtest_huge.png.tmp", F_OK) != 0);
    printf("too large: %s\n", err.msg);
}

/* The JPEG table checks (image.c) refuse only broken files: baseline,
 * progressive and greyscale JPEGs from libjpeg's cjpeg load with their size. */
static void jpegs(void) {
    static const struct { const char *name; int w, h; } f[] = {
        {"tiny.jpg", 16, 11}, {"tiny_gray.jpg", 9, 7}, {"tiny_progressive.jpg", 16, 11}};
    for (size_t i = 0; i < sizeof f / sizeof f[0]; i++) {
        char path[1024];
        snprintf(path, sizeof path, "%s/fuzz/corpus/image/%s", DN_SOURCE_DIR, f[i].name);
        float *px = NULL;
        int w = 0, h = 0;
        DnErr err = {{0}};
        CHECK(image_load(path, 0, &px, &w, &h, &err) == 0);
        CHECK(w == f[i].w && h == f[i].h);
        if (err.msg[0]) fprintf(stderr, "%s\n", err.msg);
        free(px);
    }
}

int main(void) {
    rgb_round_trip();
    jpegs();
    grey();
    rgba();
    errors();
    return tu_finish("test64_image");
}
