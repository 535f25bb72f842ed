/* Writes a valid checkpoint of the fuzzer's layout (ckpt_layout.h) with
 * recognisable values; built as float and as double for both element sizes. */
#include <stdio.h>
#include "../src/train/checkpoint.h"
#include "ckpt_layout.h"

int main(int argc, char **argv) {
    if (argc != 2) return 2;
    ParamSet ps;
    Adam adam;
    fz_layout(&ps);
    if (params_alloc(&ps) != 0 || adam_init(&adam, ps.total) != 0) return 1;
    for (size_t i = 0; i < ps.total; i++) {
        ps.data[i] = (real)(0.25 * (double)i - 3);
        adam.m[i] = (real)(0.01 * (double)i);
        adam.v[i] = (real)(1e-4 * (double)i);
    }
    adam.t = 2;
    CkptState st = {2, 42, 1, 1024, 60};
    DnErr err;
    if (checkpoint_save(argv[1], &ps, &adam, &st, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        return 1;
    }
    return 0;
}
