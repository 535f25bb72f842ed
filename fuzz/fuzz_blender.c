/* blender_load on an arbitrary transforms JSON (layout: fuzz_inputs.h). */
#include <stdint.h>
#include <sys/stat.h>
#include "../src/data/blender.h"
#include "fuzz_inputs.h"

static char dir[200];

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    if (!dir[0]) {
        snprintf(dir, sizeof dir, "/dev/shm/dnfuzz_blender_%ld", (long)getpid());
        mkdir(dir, 0700);
    }
    BlenderOptions o;
    if (fz_blender_unpack(dir, data, size, &o) != 0) return 0;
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
