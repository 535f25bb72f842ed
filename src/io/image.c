/* Image I/O through stb (Debian's libstb.so already holds the implementations,
 * so no STB_*_IMPLEMENTATION here). */
#include "image.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <stb_image.h>
#include <stb_image_write.h>

int image_load(const char *path, int white_bkgd, float **rgb, int *W, int *H, DnErr *err) {
    *rgb = NULL;
    FILE *f = fopen(path, "rb");
    if (!f) return dn_fail(err, "%s: cannot open: %s", path, strerror(errno));
    int w, h, n;
    unsigned char *px = stbi_load_from_file(f, &w, &h, &n, 0);
    fclose(f);
    if (!px) return dn_fail(err, "%s: cannot decode image: %s", path, stbi_failure_reason());
    if (w <= 0 || h <= 0 || n < 1 || n > 4) {
        stbi_image_free(px);
        return dn_fail(err, "%s: unsupported image layout (%dx%d, %d channels)", path, w, h, n);
    }
    size_t np = (size_t)w * (size_t)h;
    float *out = malloc(np * 3 * sizeof(float));
    if (!out) {
        stbi_image_free(px);
        return dn_fail(err, "%s: out of memory for %dx%d image", path, w, h);
    }
    int has_alpha = n == 2 || n == 4, grey = n <= 2;
    for (size_t i = 0; i < np; i++) {
        const unsigned char *p = px + i * (size_t)n;
        for (int k = 0; k < 3; k++) {
            /* numpy: uint8 / 255. in float64, then .astype(float32). */
            float c = (float)(p[grey ? 0 : k] / 255.0);
            if (has_alpha && white_bkgd) {
                /* Blender loader, in float32: rgb * a + (1 - a). */
                float a = (float)(p[n - 1] / 255.0);
                float ca = c * a;
                c = ca + (1.0f - a);
            }
            out[i * 3 + k] = c;
        }
    }
    stbi_image_free(px);
    *rgb = out;
    *W = w;
    *H = h;
    return 0;
}

static int save_png(const char *path, const float *v, int W, int H, int comp, DnErr *err) {
    if (W <= 0 || H <= 0) return dn_fail(err, "%s: bad image size %dx%d", path, W, H);
    size_t n = (size_t)W * (size_t)H * (size_t)comp;
    unsigned char *b = malloc(n);
    if (!b) return dn_fail(err, "%s: out of memory", path);
    for (size_t i = 0; i < n; i++) {
        double x = v[i];
        x = x > 1.0 ? 1.0 : x >= 0.0 ? x : 0.0; /* NaN -> 0 */
        b[i] = (unsigned char)lrint(floor(x * 255.0 + 0.5));
    }
    char tmp[4096];
    if (snprintf(tmp, sizeof tmp, "%s.tmp", path) >= (int)sizeof tmp) {
        free(b);
        return dn_fail(err, "%s: path too long", path);
    }
    int ok = stbi_write_png(tmp, W, H, comp, b, W * comp);
    free(b);
    if (!ok) {
        remove(tmp);
        return dn_fail(err, "%s: cannot write PNG", tmp);
    }
    if (rename(tmp, path) != 0) {
        int e = errno;
        remove(tmp);
        return dn_fail(err, "%s: cannot rename %s into place: %s", path, tmp, strerror(e));
    }
    return 0;
}

int image_save_png(const char *path, const float *rgb, int W, int H, DnErr *err) {
    return save_png(path, rgb, W, H, 3, err);
}

int image_save_png_gray(const char *path, const float *v, int W, int H, DnErr *err) {
    return save_png(path, v, W, H, 1, err);
}
