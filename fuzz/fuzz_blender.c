/* blender_load on an arbitrary transforms JSON. The input (after the first
 * byte) becomes transforms.json (instant-ngp) or transforms_{train,test}.json
 * (NeRF layout) in a scene directory that also holds img.png (4x3 RGBA); the
 * first byte's bits pick the layout and the options. */
#include <stdint.h>
#include <sys/stat.h>
#include <stb_image_write.h>
#include "../src/data/blender.h"
#include "fuzz_util.h"

static char dir[200];

static void put(const char *name, const uint8_t *p, size_t n) {
    char path[300];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "wb");
    if (!f || (n && fwrite(p, 1, n, f) != n) || fclose(f) != 0) abort();
}

static void rm(const char *name) {
    char path[300];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    unlink(path);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    if (size < 1) return 0;
    if (!dir[0]) {
        snprintf(dir, sizeof dir, "/dev/shm/dnfuzz_blender_%ld", (long)getpid());
        mkdir(dir, 0700);
        unsigned char px[4 * 3 * 4];
        for (int i = 0; i < 48; i++) px[i] = (unsigned char)(i * 5);
        char path[300];
        snprintf(path, sizeof path, "%s/img.png", dir);
        if (!stbi_write_png(path, 4, 3, 4, px, 16)) abort();
    }
    int nerf = data[0] & 1;
    BlenderOptions o = {(data[0] >> 1) & 1, (data[0] >> 2) & 1, (data[0] >> 3) & 3, (data[0] >> 5) & 3,
                        (data[0] >> 7) & 1};
    rm("transforms.json");
    rm("transforms_train.json");
    rm("transforms_test.json");
    if (nerf) {
        put("transforms_train.json", data + 1, size - 1);
        put("transforms_test.json", data + 1, size - 1);
    } else {
        put("transforms.json", data + 1, size - 1);
    }
    Scene s;
    memset(&s, 0, sizeof s);
    DnErr err = {{0}};
    if (blender_load(dir, &o, &s, &err) != 0) {
        if (!err.msg[0] || strchr(err.msg, '\n')) {
            fprintf(stderr, "bad error message: '%s'\n", err.msg);
            abort();
        }
        return 0;
    }
    if (s.n <= 0 || s.H <= 0 || s.W <= 0 || s.n_train + s.n_test > s.n + s.n) abort();
    for (int i = 0; i < s.n_test; i++)
        if (s.i_test[i] < 0 || s.i_test[i] >= s.n) abort();
    for (int i = 0; i < s.n_train; i++)
        if (s.i_train[i] < 0 || s.i_train[i] >= s.n) abort();
    if (s.images) {
        volatile float sum = 0;
        for (size_t i = 0; i < (size_t)s.n * s.H * s.W * 3; i++) sum += s.images[i];
    }
    scene_free(&s);
    return 0;
}
