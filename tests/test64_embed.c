/* Positional encoding against the float64 golden `embedder`, and its backward by
 * central differences. Tolerance: rtol 1e-9 plus atol 1e-14. freq * x is exact
 * (powers of two), so both sides evaluate sin/cos of the same double; they can
 * differ only by libm rounding (~1 ulp), which is relative except for results
 * near 0 (e.g. sin near a multiple of pi), hence the tiny absolute floor. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "../src/core/rng.h"
#include "../src/model/embed.h"
#include "testutil.h"

static void golden(const char *xname, int in_dim, int L, const char *outname) {
    size_t nx, no;
    real *x = tu_load("embedder", xname, &nx);
    double *want = tu_load_f64("embedder", outname, &no);
    int n = (int)(nx / in_dim), E = embed_dim(in_dim, L);
    CHECK((size_t)n * E == no);
    /* write into a wider buffer to exercise the output stride */
    int ldo = E + 5;
    real *out = calloc((size_t)n * ldo, sizeof(real)), *packed = malloc(no * sizeof(real));
    embed_forward(x, in_dim, n, in_dim, L, out, ldo);
    for (int r = 0; r < n; r++)
        for (int j = 0; j < E; j++) packed[(size_t)r * E + j] = out[(size_t)r * ldo + j];
    char label[64];
    snprintf(label, sizeof label, "embedder %s", outname);
    tu_close(label, packed, want, no, 1e-9, 1e-14);
    for (int r = 0; r < n; r++) CHECK(out[(size_t)r * ldo + E] == 0); /* nothing past E */
    free(x), free(want), free(out), free(packed);
}

static double loss(const real *x, int n, int d, int L, const real *g, real *buf) {
    int E = embed_dim(d, L);
    embed_forward(x, d, n, d, L, buf, E);
    double s = 0;
    for (size_t i = 0; i < (size_t)n * E; i++) s += (double)buf[i] * g[i];
    return s;
}

/* d sum(PE(x) * g) / dx by central differences; embed_backward must ADD into dx. */
static void fd_check(int n, int d, int L) {
    int E = embed_dim(d, L);
    real *x = malloc(sizeof(real) * n * d), *g = malloc(sizeof(real) * n * E), *buf = malloc(sizeof(real) * n * E);
    real *dx = malloc(sizeof(real) * n * d);
    double *num = malloc(sizeof(double) * n * d);
    for (int i = 0; i < n * d; i++) x[i] = (real)(4 * rng_uniform(7, 1, i) - 2);
    for (int i = 0; i < n * E; i++) g[i] = (real)rng_normal(7, 2, i);
    for (int i = 0; i < n * d; i++) dx[i] = 1; /* pre-existing gradient */
    embed_backward(x, d, n, d, L, g, E, dx, d);
    for (int i = 0; i < n * d; i++) dx[i] -= 1;
    const double eps = 1e-6;
    for (int i = 0; i < n * d; i++) {
        real x0 = x[i];
        x[i] = x0 + eps;
        double lp = loss(x, n, d, L, g, buf);
        x[i] = x0 - eps;
        double lm = loss(x, n, d, L, g, buf);
        x[i] = x0;
        num[i] = (lp - lm) / (2 * eps);
    }
    char label[64];
    snprintf(label, sizeof label, "embed_backward FD d=%d L=%d", d, L);
    /* FD error ~ eps^2 * 2^(3(L-1)) / 6 * |g| plus round-off |loss| * 1e-16 / eps;
     * for L=10 the third derivative is ~1.3e8, so compare norm-wise at 1e-6. */
    tu_close_norm(label, dx, num, (size_t)n * d, 1e-6);
    free(x), free(g), free(buf), free(dx), free(num);
}

int main(void) {
    CHECK(embed_dim(3, 10) == 63);
    CHECK(embed_dim(3, 4) == 27);
    CHECK(embed_dim(2, 2) == 10);
    golden("x", 3, 10, "pe_L10");
    golden("x", 3, 4, "pe_L4");
    golden("x2d", 2, 2, "pe2d_L2");
    fd_check(8, 3, 10);
    fd_check(8, 3, 4);
    fd_check(8, 2, 2);
    return tu_finish("test64_embed");
}
