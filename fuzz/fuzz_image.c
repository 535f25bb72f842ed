/* image_load (stb) on arbitrary bytes, both alpha modes: clean failure, or
 * W*H*3 values in [0, 1]. */
#include <stdint.h>
#include "../src/io/image.h"
#include "fuzz_util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    const char *path = fz_write("image", data, size);
    float *rgb;
    int W = -1, H = -1;
    DnErr err = {{0}};
    if (image_load(path, (int)(size & 1), &rgb, &W, &H, &err) != 0) {
        fz_check_msg(err.msg, path);
        if (rgb) abort();
        return 0;
    }
    if (W <= 0 || H <= 0) abort();
    size_t n = (size_t)W * (size_t)H * 3;
    for (size_t i = 0; i < n; i++)
        if (!(rgb[i] >= 0.0f && rgb[i] <= 1.0f)) abort();
    free(rgb);
    return 0;
}
