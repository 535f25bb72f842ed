/* How the multi-file fuzz inputs become scene folders (shared by the fuzz
 * targets and tests/test64_fuzz_regress.c, so a saved crash input replays the
 * same files). */
#ifndef DN_FUZZ_INPUTS_H
#define DN_FUZZ_INPUTS_H
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <stb_image_write.h>
#include "../src/data/blender.h"

static void fz_put(const char *dir, const char *name, const uint8_t *p, size_t n) {
    char path[600];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "wb");
    if (!f || (n && fwrite(p, 1, n, f) != n) || fclose(f) != 0) abort();
}

static void fz_rm(const char *dir, const char *name) {
    char path[600];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    unlink(path);
}

static const uint8_t *fz_next_part(const uint8_t *p, const uint8_t *end, size_t *len) {
    for (const uint8_t *q = p; q + 4 <= end; q++)
        if (!memcmp(q, "\xff" "FZ\xff", 4)) {
            *len = (size_t)(q - p);
            return q + 4;
        }
    *len = (size_t)(end - p);
    return end;
}

/* COLMAP: bit 0 of the first byte picks binary (1) or text; the rest, split at
 * "\xffFZ\xff", becomes cameras, images and points3D (missing parts: empty).
 * Returns the binary flag, -1 for an empty input. */
static int fz_colmap_unpack(const char *dir, const uint8_t *data, size_t size) {
    if (size < 1) return -1;
    int bin = data[0] & 1;
    const uint8_t *p = data + 1, *end = data + size;
    static const char *const names[2][3] = {{"cameras.txt", "images.txt", "points3D.txt"},
                                            {"cameras.bin", "images.bin", "points3D.bin"}};
    for (int k = 0; k < 3; k++) {
        size_t len;
        const uint8_t *nx = fz_next_part(p, end, &len);
        fz_put(dir, names[bin][k], p, len);
        p = nx;
    }
    return bin;
}

/* Blender: the bytes after the first become transforms.json (instant-ngp) or
 * transforms_{train,test}.json (NeRF layout, bit 0) beside img.png (4x3 RGBA);
 * the first byte's other bits pick the options. -1 for an empty input. */
static int fz_blender_unpack(const char *dir, const uint8_t *data, size_t size, BlenderOptions *o) {
    if (size < 1) return -1;
    char path[600];
    snprintf(path, sizeof path, "%s/img.png", dir);
    if (access(path, F_OK) != 0) {
        unsigned char px[4 * 3 * 4];
        for (int i = 0; i < 48; i++) px[i] = (unsigned char)(i * 5);
        if (!stbi_write_png(path, 4, 3, 4, px, 16)) abort();
    }
    int nerf = data[0] & 1;
    BlenderOptions b = {(data[0] >> 1) & 1, (data[0] >> 2) & 1, (data[0] >> 3) & 3, (data[0] >> 5) & 3,
                        (data[0] >> 7) & 1};
    *o = b;
    fz_rm(dir, "transforms.json");
    fz_rm(dir, "transforms_train.json");
    fz_rm(dir, "transforms_test.json");
    if (nerf) {
        fz_put(dir, "transforms_train.json", data + 1, size - 1);
        fz_put(dir, "transforms_test.json", data + 1, size - 1);
    } else {
        fz_put(dir, "transforms.json", data + 1, size - 1);
    }
    return 0;
}
#endif
