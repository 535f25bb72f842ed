/* npy_load on arbitrary bytes: must fail cleanly or return an array whose
 * every element can be read. */
#include <stdint.h>
#include "../src/io/npy.h"
#include "fuzz_util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    const char *path = fz_write("npy", data, size);
    NpyArray a;
    DnErr err = {{0}};
    if (npy_load(path, &a, &err) != 0) {
        fz_check_msg(err.msg, path);
        if (a.data) abort(); /* a failed load owns nothing */
        return 0;
    }
    size_t n = 1;
    for (int d = 0; d < a.ndim; d++) n *= (size_t)a.shape[d];
    if (n != a.count || a.ndim < 0 || a.ndim > NPY_MAX_DIMS) abort();
    volatile double s = 0;
    for (size_t i = 0; i < a.count; i++) s += npy_get(&a, i); /* ASan: every element is in the buffer */
    (void)s;
    npy_free(&a);
    return 0;
}
