/* checkpoint_load into a fixed small layout. The FNV-1a checksum would stop
 * almost every mutation at the first check, so the harness rewrites the last
 * 8 bytes to the right checksum, except for sizes = 7 mod 8 (keeps the
 * mismatch path covered). A failed load must not touch the caller's state. */
#include <stdint.h>
#include "../src/train/checkpoint.h"
#include "ckpt_layout.h"
#include "fuzz_util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    static ParamSet ps;
    static Adam adam;
    static int ready;
    if (!ready) {
        fz_layout(&ps);
        if (params_alloc(&ps) != 0 || adam_init(&adam, ps.total) != 0) abort();
        ready = 1;
    }
    unsigned char *buf = malloc(size ? size : 1);
    memcpy(buf, data, size);
    if (size >= 16 && size % 8 != 7) {
        uint64_t h = 14695981039346656037ull;
        for (size_t i = 0; i < size - 8; i++) h = (h ^ buf[i]) * 1099511628211ull;
        for (int i = 0; i < 8; i++) buf[size - 8 + i] = (unsigned char)(h >> (8 * i));
    }
    const char *path = fz_write("checkpoint", buf, size);
    free(buf);
    for (size_t i = 0; i < ps.total; i++) ps.data[i] = adam.m[i] = adam.v[i] = (real)7;
    adam.t = 7;
    CkptState st = {7, 7, 7, 7, 7};
    DnErr err = {{0}};
    int use_adam = size & 1; /* render/eval load without the optimiser */
    if (checkpoint_load(path, &ps, use_adam ? &adam : NULL, &st, &err) != 0) {
        fz_check_msg(err.msg, path);
        for (size_t i = 0; i < ps.total; i++)
            if (ps.data[i] != 7 || adam.m[i] != 7 || adam.v[i] != 7) abort();
        if (adam.t != 7 || st.step != 7 || st.seed != 7 || st.epoch != 7 || st.batch_pos != 7 || st.train_s != 7) abort();
    } else if (!(st.train_s >= 0 && st.train_s < 1e12)) {
        abort(); /* a loaded run's seconds are always usable as a budget's */
    }
    return 0;
}
