/* Tiny MLPs in the float build (the program's): the vectorised kernels against the
 * plain-loop path, and determinism, for the field's two networks and an odd shape.
 * Tolerance 1e-5 relative norm-wise: float sums of <= 64 terms in other orders and
 * with FMA differ by ~K * 6e-8 ~ 4e-6 of the term scale in the worst entries; a
 * wrong term (index, padding, mask) is O(1) of the scale. Gradients sum over all
 * rows, so they are compared on n = 2000 (round-off grows ~sqrt(n) * eps).
 * Determinism is exact: two runs, and 1 vs 2 threads, bit-identical for outputs,
 * activations, d input and parameter gradients. */
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/model/tiny_mlp.h"
#include "testutil.h"

typedef struct {
    const char *name;
    int in, width, n_hidden, out;
} Shape;

typedef struct {
    real *out, *act, *G, *din;
} Result;

static void check_shape(const Shape *s, int n) {
    ParamSet ps;
    TinyMlp m;
    params_init(&ps);
    tiny_mlp_register(&m, &ps, s->name, s->in, s->width, s->n_hidden, s->out);
    if (params_alloc(&ps) != 0) exit(1);
    tiny_mlp_init(&m, ps.data, 8, RNG_STREAM_INIT);
    const int ldi = s->in + 1, ldo = s->out + 3, lddin = s->in + 2;
    const size_t no = (size_t)n * ldo, na = tiny_mlp_act_floats(&m, n), nd = (size_t)n * lddin, np = ps.total;
    real *in = malloc(sizeof(real) * n * ldi), *g = malloc(sizeof(real) * no);
    real *scratch = malloc(sizeof(real) * tiny_mlp_scratch_floats(&m, n));
    for (size_t i = 0; i < (size_t)n * ldi; i++) in[i] = (real)(2 * rng_uniform(7, 1, i) - 1);
    for (size_t i = 0; i < no; i++) g[i] = (real)rng_normal(7, 2, i);
    /* 0, 1: two runs; 2: one thread; 3: the scalar path; 4, 5: bf16 products (2, 1 threads) */
    const int nres = tiny_mlp_bf16_available() ? 6 : 4;
    Result res[6];
    for (int k = 0; k < nres; k++) {
        const int threads = k == 2 || k == 5 ? 1 : 2, scalar = k == 3;
        m.bf16 = k >= 4;
        Result *r = &res[k];
        r->out = calloc(no, sizeof(real)), r->act = calloc(na + 1, sizeof(real));
        r->G = malloc(sizeof(real) * np), r->din = calloc(nd, sizeof(real));
        omp_set_num_threads(threads);
        params_zero_grad(&ps);
        if (scalar) {
            tiny_mlp_forward_scalar(&m, ps.data, in, ldi, n, r->act, r->out, ldo);
            tiny_mlp_backward_scalar(&m, ps.data, ps.grad, in, ldi, n, r->act, g, ldo, r->din, lddin, scratch);
        } else {
            tiny_mlp_forward(&m, ps.data, in, ldi, n, r->act, r->out, ldo);
            /* bf16: the backward from the float forward's activations, so that the
             * ReLU masks are the same (a unit whose pre-activation the rounding
             * flips across 0 changes its gradient term by all of it) */
            tiny_mlp_backward(&m, ps.data, ps.grad, in, ldi, n, k >= 4 ? res[0].act : r->act, g, ldo, r->din, lddin,
                              scratch);
        }
        memcpy(r->G, ps.grad, sizeof(real) * np);
    }
    for (int k = 1; k < nres; k++) {
        if (k == 3 || k == 4) continue;
        const int a = k == 5 ? 4 : 0;
        int same = !memcmp(res[a].out, res[k].out, no * sizeof(real)) &&
                   !memcmp(res[a].act, res[k].act, na * sizeof(real)) &&
                   !memcmp(res[a].G, res[k].G, np * sizeof(real)) &&
                   !memcmp(res[a].din, res[k].din, nd * sizeof(real));
        printf("%s n=%d: %s bit-identical %s\n", s->name, n,
               k == 1 ? "two runs" : k == 2 ? "1 vs 2 threads" : "bf16, 1 vs 2 threads", same ? "ok" : "FAIL");
        CHECK(same);
    }
    size_t big = no > na ? no : na;
    big = big > nd ? big : nd, big = big > np ? big : np;
    double *ref = malloc(sizeof(double) * (big + 1));
    char label[96];
#define CMP(field, count, what)                                                   \
    for (size_t i = 0; i < (count); i++) ref[i] = res[3].field[i];                \
    snprintf(label, sizeof label, "%s n=%d vec vs scalar %s", s->name, n, what); \
    tu_close_norm(label, res[0].field, ref, (count), 1e-5);
    CMP(out, no, "out")
    CMP(act, na, "act")
    CMP(G, np, "grads")
    CMP(din, nd, "d input")
#undef CMP
    /* bf16 operands (8-bit mantissa, relative rounding <= 2^-9 each): a layer's
     * products are off by ~2e-3 of their scale (measured 1.5e-3 with one hidden
     * layer, 1e-8 for a single layer on bf16-exact inputs: the kernels are exact),
     * compounded over <= 4 layers; 1e-2 norm-wise holds that with room, while a
     * wrong index, pair or padding is O(1). It must also differ from the float
     * result by more than float round-off: else the bf16 path did not run. */
    if (nres > 4) {
        const real *bf[4] = {res[4].out, res[4].act, res[4].G, res[4].din};
        const real *fl[4] = {res[3].out, res[3].act, res[3].G, res[3].din};
        const size_t cnt[4] = {no, na, np, nd};
        const char *what[4] = {"out", "act", "grads", "d input"};
        for (int q = 0; q < 4; q++) {
            double e2 = 0, r2 = 0;
            for (size_t i = 0; i < cnt[q]; i++) {
                const double d = (double)bf[q][i] - fl[q][i];
                e2 += d * d, r2 += (double)fl[q][i] * fl[q][i];
            }
            const double rel = r2 > 0 ? sqrt(e2 / r2) : sqrt(e2);
            const int ok = rel < 1e-2 && rel > 1e-5;
            printf("%s n=%d bf16 vs float %s: relative error %.2e (want 1e-5 .. 1e-2) %s\n", s->name, n, what[q], rel,
                   ok ? "ok" : "FAIL");
            CHECK(ok);
        }
    }
    free(ref);
    for (int k = 0; k < nres; k++) free(res[k].out), free(res[k].act), free(res[k].G), free(res[k].din);
    free(in), free(g), free(scratch);
    params_free(&ps);
}

int main(void) {
    const Shape shapes[3] = {
        {"density", 32, 64, 1, 16}, {"color", 31, 64, 2, 3}, {"odd", 7, 48, 3, 21}};
    for (int k = 0; k < 3; k++) {
        check_shape(&shapes[k], 2000);
        check_shape(&shapes[k], 47); /* one partial block */
    }
    return tu_finish("test32_tiny_mlp");
}
