/* Hash encoding, float build, at the production layout (16 levels x 2 features,
 * base 16, finest 2048) with a small table so most levels hash: forward, dfdx,
 * table gradient and d x against a double reference written with plain loops. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/model/hashgrid.h"
#include "testutil.h"

/* Corner e of point xf at level l: table entry and weight; derivative weights dw. */
static void ref_corners(const HashGrid *g, int l, const float *xf, uint64_t e[8], double w[8], double dw[8][3]) {
    double b = exp((log(g->finest_res) - log(g->base_res)) / (g->L - 1));
    int N = (int)floor(g->base_res * pow(b, l) + 1e-6);
    uint64_t R = (uint64_t)N + 1, T = 1ull << g->log2T;
    int c[3];
    double f[3], s[3];
    for (int a = 0; a < 3; a++) {
        double v = xf[a];
        s[a] = N;
        if (isnan(v) || v < 0) v = 0, s[a] = 0;
        if (v > 1) v = 1, s[a] = 0;
        c[a] = (int)floor(v * N);
        if (c[a] > N - 1) c[a] = N - 1;
        f[a] = v * N - c[a];
    }
    for (int j = 0; j < 8; j++) {
        uint32_t p[3];
        double wa[3];
        for (int a = 0; a < 3; a++) {
            int bit = (j >> a) & 1;
            p[a] = (uint32_t)(c[a] + bit);
            wa[a] = bit ? f[a] : 1 - f[a];
        }
        e[j] = R * R * R <= T ? p[0] + R * p[1] + R * R * p[2]
                              : (uint32_t)(p[0] ^ p[1] * 2654435761u ^ p[2] * 805459861u) % T;
        w[j] = wa[0] * wa[1] * wa[2];
        for (int a = 0; a < 3; a++) {
            double d = s[a] * (((j >> a) & 1) ? 1 : -1);
            for (int q = 0; q < 3; q++)
                if (q != a) d *= wa[q];
            dw[j][a] = d;
        }
    }
}

int main(void) {
    HashGrid g = {0};
    ParamSet ps;
    g.L = 16, g.F = 2, g.log2T = 13, g.base_res = 16, g.finest_res = 2048;
    params_init(&ps);
    hashgrid_register(&g, &ps, "hash");
    if (params_alloc(&ps) != 0) return 1;
    /* n not a multiple of 8: the AVX-512 forward's scalar tail runs too */
    const int n = 3003, nb = 400, od = g.out_dim, F = g.F;
    real *tab = ps.data + g.table;
    for (size_t i = 0; i < g.table_floats; i++) tab[i] = (real)(2 * rng_uniform(9, 1, i) - 1);
    float *x = malloc(sizeof(float) * n * 3), *r = malloc(sizeof(float) * n * od);
    float *out = malloc(sizeof(float) * n * od), *dfdx = malloc(sizeof(float) * n * od * 3);
    float *dx = calloc((size_t)n * 3, sizeof(float));
    for (int i = 0; i < n * 3; i++) x[i] = (float)rng_uniform(9, 2, i);
    x[0] = 1.0f, x[4] = 0.0f, x[8] = 1.5f; /* boundaries and clamping */
    /* The last nb points sit one or two floats either side of a cell boundary
     * m / N_l of some level on every axis, where x N_l rounds onto the integer
     * in float: the cell must still be the one of the exact product. */
    for (int i = n - nb; i < n; i++) {
        int l = i % g.L, N = g.res[l];
        for (int a = 0; a < 3; a++) {
            int m = (int)(rng_uniform(9, 4, (uint64_t)i * 3 + a) * (N + 1));
            float v = (float)m / (float)N;
            for (int t = 0; t < 1 + (i + a) % 2; t++) v = nextafterf(v, (i + a) % 4 < 2 ? 2.0f : -1.0f);
            x[i * 3 + a] = v;
        }
    }
    for (int i = 0; i < n * od; i++) r[i] = (float)rng_normal(9, 3, i);
    hashgrid_forward(&g, ps.data, x, n, out, od, dfdx);
    hashgrid_backward(&g, ps.data, ps.grad, x, n, r, od, dfdx, dx);

    double *ro = calloc((size_t)n * od, sizeof(double)), *rd = calloc((size_t)n * od * 3, sizeof(double));
    double *rG = calloc(g.table_floats, sizeof(double)), *rdx = calloc((size_t)n * 3, sizeof(double));
    for (int i = 0; i < n; i++)
        for (int l = 0; l < g.L; l++) {
            uint64_t e[8];
            double w[8], dw[8][3];
            ref_corners(&g, l, x + i * 3, e, w, dw);
            for (int k = 0; k < F; k++) {
                int o = l * F + k;
                for (int j = 0; j < 8; j++) {
                    size_t t = g.level_off[l] + e[j] * F + k;
                    ro[(size_t)i * od + o] += w[j] * tab[t];
                    for (int a = 0; a < 3; a++) rd[((size_t)i * od + o) * 3 + a] += dw[j][a] * tab[t];
                    rG[t] += w[j] * r[(size_t)i * od + o];
                }
            }
        }
    for (int i = 0; i < n; i++)
        for (int o = 0; o < od; o++)
            for (int a = 0; a < 3; a++) rdx[i * 3 + a] += r[(size_t)i * od + o] * rd[((size_t)i * od + o) * 3 + a];
    int nh = 0;
    for (int l = 0; l < g.L; l++) nh += !g.dense[l];
    printf("%d of %d levels hashed\n", nh, g.L);
    CHECK(nh > 0 && nh < g.L);
    /* Float vs double: 1e-5 of the largest magnitude (outputs can cancel to ~0, so
     * a purely elementwise relative bound would be meaningless); float round-off of
     * 8-term blends of O(1) values is ~1e-7. The position is mapped in double, so
     * the fine-level fractions carry no extra error. */
    tu_close_norm("forward (float vs double ref)", out, ro, (size_t)n * od, 1e-5);
    /* Point by point: a wrong cell moves one point's outputs by O(1) (table values
     * in [-1, 1]), which the norm over all points would hide; float round-off of
     * the blend is ~1e-7. */
    double worst = 0;
    for (size_t k = 0; k < (size_t)n * od; k++) worst = fmax(worst, fabs(out[k] - ro[k]));
    printf("largest output error of a single point: %.3g\n", worst);
    CHECK(worst < 1e-5);
    tu_close_norm("dfdx", dfdx, rd, (size_t)n * od * 3, 1e-5);
    tu_close_norm("d table (sums of up to n terms)", ps.grad + g.table, rG, g.table_floats, 1e-5);
    tu_close_norm("d x", dx, rdx, (size_t)n * 3, 1e-5);
    free(x), free(r), free(out), free(dfdx), free(dx), free(ro), free(rd), free(rG), free(rdx);
    params_free(&ps);
    return tu_finish("test32_hashgrid");
}
