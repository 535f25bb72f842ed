/* Float build of the NeRF MLP against the float64 golden `nerf_mlp`: norm-wise
 * max|err| / max|want| <= 1e-4 per tensor. Float round-off through 8 layers of width
 * 64 with K <= 127 sums is ~1e-6 of the scale; 1e-4 leaves headroom while any layout
 * or indexing error shows up at O(1). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/model/nerf_mlp.h"
#include "testutil.h"

#define PREFIX "mlp_coarse"

int main(void) {
    ParamSet ps;
    NerfMlp m;
    params_init(&ps);
    nerf_mlp_register(&m, &ps, PREFIX, 8, 64, 63, 27, 1);
    CHECK(params_alloc(&ps) == 0);
    char gname[128];
    for (int t = 0; t < ps.ntensors; t++) {
        size_t cnt;
        snprintf(gname, sizeof gname, "param.%s", ps.t[t].name + strlen(PREFIX) + 1);
        real *p = tu_load("nerf_mlp", gname, &cnt);
        CHECK(cnt == ps.t[t].count);
        memcpy(ps.data + ps.t[t].offset, p, sizeof(real) * (cnt < ps.t[t].count ? cnt : ps.t[t].count));
        free(p);
    }
    size_t nin;
    real *in = tu_load("nerf_mlp", "input", &nin), *G = tu_load("nerf_mlp", "G", NULL);
    double *want_raw = tu_load_f64("nerf_mlp", "raw", NULL);
    int n = (int)(nin / 90);
    real *act = malloc(sizeof(real) * nerf_mlp_act_floats(&m, n));
    real *scratch = malloc(sizeof(real) * nerf_mlp_scratch_floats(&m, n));
    real *raw = malloc(sizeof(real) * 4 * n), *din = malloc(sizeof(real) * nin);
    nerf_mlp_forward(&m, ps.data, in, n, act, raw);
    tu_close_norm("nerf_mlp raw (f32)", raw, want_raw, (size_t)4 * n, 1e-4);
    nerf_mlp_backward(&m, ps.data, ps.grad, in, n, act, G, din, scratch);
    for (int t = 0; t < ps.ntensors; t++) {
        size_t cnt;
        snprintf(gname, sizeof gname, "grad.%s", ps.t[t].name + strlen(PREFIX) + 1);
        double *want = tu_load_f64("nerf_mlp", gname, &cnt);
        tu_close_norm(gname, ps.grad + ps.t[t].offset, want, cnt, 1e-4);
        free(want);
    }
    double *want_din = tu_load_f64("nerf_mlp", "grad.input", NULL);
    tu_close_norm("grad.input (f32)", din, want_din, nin, 1e-4);
    free(want_din), free(act), free(scratch), free(raw), free(din), free(in), free(G), free(want_raw);
    params_free(&ps);
    return tu_finish("test32_nerf_mlp");
}
