/* The fixed model layout of the checkpoint fuzzer and its seeds: a few
 * tensors with alignment gaps between them (offsets 0, 16, 32). */
#ifndef DN_FUZZ_CKPT_LAYOUT_H
#define DN_FUZZ_CKPT_LAYOUT_H
#include "../src/core/params.h"

static void fz_layout(ParamSet *ps) {
    params_init(ps);
    params_add(ps, "mlp.pts_linears.0.weight", 2, (const int[]){3, 4});
    params_add(ps, "mlp.pts_linears.0.bias", 1, (const int[]){3});
    params_add(ps, "kernel.pattern_pos", 3, (const int[]){2, 2, 2});
}
#endif
