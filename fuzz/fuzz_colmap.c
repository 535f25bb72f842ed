/* colmap_model_read_bin / _txt on arbitrary files. The input is split at the
 * separator "\xffFZ\xff" into cameras, images and points3D (missing parts:
 * empty files); bit 0 of the first byte picks binary or text. */
#include <stdint.h>
#include <sys/stat.h>
#include "../src/io/colmap_model.h"
#include "fuzz_util.h"

static char dir[200];

static void put(const char *name, const uint8_t *p, size_t n) {
    char path[300];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "wb");
    if (!f || (n && fwrite(p, 1, n, f) != n) || fclose(f) != 0) abort();
}

static const uint8_t *next_part(const uint8_t *p, const uint8_t *end, size_t *len) {
    for (const uint8_t *q = p; q + 4 <= end; q++)
        if (!memcmp(q, "\xff" "FZ\xff", 4)) {
            *len = (size_t)(q - p);
            return q + 4;
        }
    *len = (size_t)(end - p);
    return end;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    if (size < 1) return 0;
    if (!dir[0]) {
        snprintf(dir, sizeof dir, "/dev/shm/dnfuzz_colmap_%ld", (long)getpid());
        mkdir(dir, 0700);
    }
    int bin = data[0] & 1;
    const uint8_t *p = data + 1, *end = data + size;
    static const char *const names[2][3] = {{"cameras.txt", "images.txt", "points3D.txt"},
                                            {"cameras.bin", "images.bin", "points3D.bin"}};
    for (int k = 0; k < 3; k++) {
        size_t len;
        const uint8_t *nx = next_part(p, end, &len);
        put(names[bin][k], p, len);
        p = nx;
    }
    ColmapModel m;
    DnErr err = {{0}};
    int rc = bin ? colmap_model_read_bin(dir, &m, &err) : colmap_model_read_txt(dir, &m, &err);
    if (rc != 0) {
        if (!err.msg[0] || strchr(err.msg, '\n')) {
            fprintf(stderr, "bad error message: '%s'\n", err.msg);
            abort();
        }
        return 0;
    }
    /* every reference the reader accepted must resolve */
    for (int i = 0; i < m.n_images; i++)
        if (colmap_find_camera(&m, m.images[i].camera_id) < 0 || !m.images[i].name) abort();
    colmap_model_free(&m);
    return 0;
}
