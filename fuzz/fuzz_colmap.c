/* colmap_model_read_bin / _txt on arbitrary files (layout: fuzz_inputs.h). */
#include <stdint.h>
#include <sys/stat.h>
#include "../src/io/colmap_model.h"
#include "fuzz_inputs.h"

static char dir[200];

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    if (!dir[0]) {
        snprintf(dir, sizeof dir, "/dev/shm/dnfuzz_colmap_%ld", (long)getpid());
        mkdir(dir, 0700);
    }
    int bin = fz_colmap_unpack(dir, data, size);
    if (bin < 0) return 0;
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
