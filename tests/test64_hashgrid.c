/* Hash encoding (double build): a plain-loop reference, finite differences for
 * the table and the positions, dense and hashed levels, determinism across runs
 * and thread counts, init range. */
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/model/hashgrid.h"
#include "testutil.h"

/* Reference: each corner's weight as a product over axes, index from the spec. */
static void ref_forward(const HashGrid *g, const double *tab, const double *x, double *out, double *dfdx) {
    double b = g->L > 1 ? exp((log(g->finest_res) - log(g->base_res)) / (g->L - 1)) : 1.0;
    for (int l = 0; l < g->L; l++) {
        int N = (int)floor(g->base_res * pow(b, l) + 1e-6);
        uint64_t R = (uint64_t)N + 1, T = 1ull << g->log2T;
        int dense = R * R * R <= T;
        size_t off = 0;
        for (int m = 0; m < l; m++) off += (size_t)g->size[m] * g->F;
        int c[3];
        double f[3], s[3];
        for (int a = 0; a < 3; a++) {
            double v = x[a];
            s[a] = N;
            if (isnan(v) || v < 0) v = 0, s[a] = 0;
            if (v > 1) v = 1, s[a] = 0;
            c[a] = (int)floor(v * N);
            if (c[a] > N - 1) c[a] = N - 1;
            f[a] = v * N - c[a];
        }
        for (int k = 0; k < g->F; k++) {
            double val = 0, d[3] = {0, 0, 0};
            for (int j = 0; j < 8; j++) {
                uint32_t p[3];
                double w[3];
                for (int a = 0; a < 3; a++) {
                    int bit = (j >> a) & 1;
                    p[a] = (uint32_t)(c[a] + bit);
                    w[a] = bit ? f[a] : 1 - f[a];
                }
                uint64_t e;
                if (dense)
                    e = p[0] + R * p[1] + R * R * p[2];
                else
                    e = (uint32_t)(p[0] * 1u ^ p[1] * 2654435761u ^ p[2] * 805459861u) % T;
                double v = tab[off + e * g->F + k];
                val += w[0] * w[1] * w[2] * v;
                for (int a = 0; a < 3; a++) {
                    double dw = ((j >> a) & 1) ? 1 : -1;
                    for (int q = 0; q < 3; q++)
                        if (q != a) dw *= w[q];
                    d[a] += s[a] * dw * v;
                }
            }
            out[l * g->F + k] = val;
            for (int a = 0; a < 3; a++) dfdx[(l * g->F + k) * 3 + a] = d[a];
        }
    }
}

static void setup(HashGrid *g, ParamSet *ps, int L, int F, int log2T, double base, double finest) {
    memset(g, 0, sizeof *g);
    g->L = L, g->F = F, g->log2T = log2T, g->base_res = base, g->finest_res = finest;
    params_init(ps);
    hashgrid_register(g, ps, "hash");
    if (params_alloc(ps) != 0) {
        fprintf(stderr, "out of memory\n");
        exit(1);
    }
    /* O(1) entries so relative checks are not dominated by the 1e-4 init scale */
    for (size_t i = 0; i < g->table_floats; i++) ps->data[g->table + i] = 2 * rng_uniform(5, 1, i) - 1;
}

/* Random points whose fraction is at least 1e-3 from a cell face at every level,
 * so central differences with eps 1e-6 stay inside one cell. */
static void interior_points(const HashGrid *g, double *x, int n, uint64_t seed) {
    uint64_t k = 0;
    for (int i = 0; i < n; i++) {
        for (;;) {
            int ok = 1;
            for (int a = 0; a < 3; a++) x[i * 3 + a] = rng_uniform(seed, 2, k++);
            for (int l = 0; l < g->L && ok; l++)
                for (int a = 0; a < 3; a++) {
                    double p = x[i * 3 + a] * g->res[l], fr = p - floor(p);
                    if (fr < 1e-3 || fr > 1 - 1e-3) ok = 0;
                }
            if (ok) break;
        }
    }
}

static double maxabs(const double *v, int n) {
    double m = 0;
    for (int i = 0; i < n; i++) m = fabs(v[i]) > m ? fabs(v[i]) : m;
    return m;
}

static double loss(const HashGrid *g, const double *P, const double *x, int n, const double *r, double *out) {
    hashgrid_forward(g, P, x, n, out, g->out_dim, NULL);
    double s = 0;
    for (size_t i = 0; i < (size_t)n * g->out_dim; i++) s += r[i] * out[i];
    return s;
}

static void check_config(int L, int F, int log2T, double base, double finest) {
    char lab[96];
    HashGrid g;
    ParamSet ps;
    setup(&g, &ps, L, F, log2T, base, finest);
    int nd = 0, nh = 0;
    for (int l = 0; l < L; l++) nd += g.dense[l], nh += !g.dense[l];
    printf("config L=%d F=%d log2T=%d: %d dense, %d hashed levels, finest N=%d\n", L, F, log2T, nd, nh, g.res[L - 1]);
    CHECK(nd > 0 && nh > 0); /* both kinds exercised */
    CHECK(g.res[0] == (int)base && g.res[L - 1] == (int)finest);
    CHECK(g.out_dim == L * F);

    /* (1) forward vs reference, interior + boundary / outside / NaN points.
     * Tolerance 1e-12: same arithmetic up to reordering of O(1) sums. */
    const int n = 300, od = g.out_dim;
    double *x = malloc(sizeof(double) * n * 3), *out = malloc(sizeof(double) * n * od);
    double *dfdx = malloc(sizeof(double) * n * od * 3), *ro = malloc(sizeof(double) * n * od);
    double *rd = malloc(sizeof(double) * n * od * 3);
    interior_points(&g, x, n, 3);
    const double special[][3] = {{0, 0, 0}, {1, 1, 1}, {1, 0.5, 0}, {-0.5, 0.3, 1.5}, {NAN, 0.2, 0.7}, {0.25, 0.5, 0.75}};
    for (int i = 0; i < 6; i++) memcpy(x + i * 3, special[i], sizeof special[i]);
    hashgrid_forward(&g, ps.data, x, n, out, od, dfdx);
    for (int i = 0; i < n; i++) ref_forward(&g, ps.data + g.table, x + i * 3, ro + i * od, rd + i * od * 3);
    snprintf(lab, sizeof lab, "F=%d forward vs reference", F);
    tu_close(lab, out, ro, (size_t)n * od, 1e-12, 1e-12);
    snprintf(lab, sizeof lab, "F=%d dfdx vs reference", F);
    tu_close(lab, dfdx, rd, (size_t)n * od * 3, 1e-12, 1e-12 * finest);
    /* clamped axes have zero derivative */
    CHECK(dfdx[(3 * od + 0) * 3 + 0] == 0 && dfdx[(3 * od + 0) * 3 + 2] == 0 && dfdx[(3 * od + 0) * 3 + 1] != 0);

    /* (2) finite differences of loss = sum r * out (eps 1e-6, central). The loss
     * is linear in the table and, inside a cell, in each coordinate, so there is
     * no truncation error; the round-off of O(1) outputs divided by eps (~1e-10)
     * is what remains, so: 1e-6 relative plus 1e-7 of the largest gradient. */
    interior_points(&g, x, n, 4);
    double *r = malloc(sizeof(double) * n * od), *dx = malloc(sizeof(double) * n * 3);
    for (int i = 0; i < n * od; i++) r[i] = rng_normal(6, 1, i);
    for (int i = 0; i < n * 3; i++) dx[i] = 0.5; /* backward must ADD */
    params_zero_grad(&ps);
    hashgrid_forward(&g, ps.data, x, n, out, od, dfdx);
    hashgrid_backward(&g, ps.data, ps.grad, x, n, r, od, dfdx, dx);
    const double eps = 1e-6;
    int nfd = 0;
    double got[64], want[64];
    for (int t = 0; t < 64; t++) {
        /* an entry touched by point t (random corner, random level), plus some random entries */
        size_t j;
        if (t < 48) {
            int l = (int)(rng_uniform(7, 1, t) * L), i = t;
            uint32_t c[3];
            for (int a = 0; a < 3; a++) c[a] = (uint32_t)floor(x[i * 3 + a] * g.res[l]) + (rng_bits(7, 2, t * 3 + a) & 1);
            uint64_t R = g.res[l] + 1, e;
            if (g.dense[l])
                e = c[0] + R * c[1] + R * R * c[2];
            else
                e = (c[0] ^ c[1] * 2654435761u ^ c[2] * 805459861u) & (g.size[l] - 1);
            j = g.level_off[l] + e * F + (rng_bits(7, 3, t) % F);
        } else {
            j = rng_bits(7, 4, t) % g.table_floats;
        }
        double *p = ps.data + g.table + j, keep = *p;
        *p = keep + eps;
        double lp = loss(&g, ps.data, x, n, r, ro);
        *p = keep - eps;
        double lm = loss(&g, ps.data, x, n, r, ro);
        *p = keep;
        want[nfd] = (lp - lm) / (2 * eps);
        got[nfd++] = ps.grad[g.table + j];
    }
    snprintf(lab, sizeof lab, "F=%d d table vs finite differences", F);
    tu_close(lab, got, want, nfd, 1e-6, 1e-7 * maxabs(want, nfd));
    double *fdx = malloc(sizeof(double) * n * 3);
    for (int i = 0; i < n; i++)
        for (int a = 0; a < 3; a++) {
            double xp[3] = {x[i * 3], x[i * 3 + 1], x[i * 3 + 2]};
            xp[a] = x[i * 3 + a] + eps;
            double lp = loss(&g, ps.data, xp, 1, r + i * od, ro);
            xp[a] = x[i * 3 + a] - eps;
            double lm = loss(&g, ps.data, xp, 1, r + i * od, ro);
            fdx[i * 3 + a] = (lp - lm) / (2 * eps);
        }
    for (int i = 0; i < n * 3; i++) dx[i] -= 0.5; /* exact enough: ulp(0.5) ~ 1e-16 */
    snprintf(lab, sizeof lab, "F=%d d x (added to 0.5) vs FD", F);
    tu_close(lab, dx, fdx, (size_t)n * 3, 1e-6, 1e-7 * maxabs(fdx, n * 3));
    free(fdx), free(r), free(dx), free(x), free(out), free(dfdx), free(ro), free(rd);
    params_free(&ps);
}

/* (4) bit-identical G across runs and across 1, 2, 3 threads; forward too. */
static void check_determinism(void) {
    HashGrid g;
    ParamSet ps;
    setup(&g, &ps, 8, 2, 12, 4, 64);
    const int n = 20000, od = g.out_dim; /* several blocks, above the dx parallel threshold */
    double *x = malloc(sizeof(double) * n * 3), *r = malloc(sizeof(double) * n * od);
    for (int i = 0; i < n * 3; i++) x[i] = rng_uniform(8, 1, i);
    for (int i = 0; i < n * od; i++) r[i] = rng_normal(8, 2, i);
    size_t no = (size_t)n * od, nt = g.table_floats;
    double *out[3], *dfdx[3], *G[3], *dx[3];
    for (int run = 0; run < 3; run++) {
        int threads = run == 0 ? 1 : run == 1 ? 2 : 3;
        omp_set_num_threads(threads);
        out[run] = malloc(sizeof(double) * no), dfdx[run] = malloc(sizeof(double) * no * 3);
        G[run] = malloc(sizeof(double) * nt), dx[run] = calloc((size_t)n * 3, sizeof(double));
        hashgrid_forward(&g, ps.data, x, n, out[run], od, dfdx[run]);
        params_zero_grad(&ps);
        hashgrid_backward(&g, ps.data, ps.grad, x, n, r, od, dfdx[run], dx[run]);
        memcpy(G[run], ps.grad + g.table, sizeof(double) * nt);
        if (run == 1) { /* same thread count again */
            params_zero_grad(&ps);
            hashgrid_backward(&g, ps.data, ps.grad, x, n, r, od, dfdx[run], NULL);
            CHECK(memcmp(G[run], ps.grad + g.table, sizeof(double) * nt) == 0);
        }
    }
    omp_set_num_threads(2);
    for (int run = 1; run < 3; run++) {
        CHECK(memcmp(out[0], out[run], sizeof(double) * no) == 0);
        CHECK(memcmp(dfdx[0], dfdx[run], sizeof(double) * no * 3) == 0);
        CHECK(memcmp(G[0], G[run], sizeof(double) * nt) == 0);
        CHECK(memcmp(dx[0], dx[run], sizeof(double) * n * 3) == 0);
    }
    int nz = 0;
    for (size_t i = 0; i < nt; i++) nz += G[0][i] != 0;
    CHECK(nz > (int)(nt / 2)); /* the comparison is not vacuous */
    printf("determinism: 1/2/3 threads and repeated backward bit-identical (%d nonzero G)\n", nz);
    for (int run = 0; run < 3; run++) free(out[run]), free(dfdx[run]), free(G[run]), free(dx[run]);
    free(x), free(r);
    params_free(&ps);
}

/* (6) init: uniform in [-1e-4, 1e-4]. */
static void check_init(void) {
    HashGrid g = {0};
    ParamSet ps;
    g.L = 16, g.F = 2, g.log2T = 14, g.base_res = 16, g.finest_res = 2048;
    params_init(&ps);
    hashgrid_register(&g, &ps, "hash");
    CHECK(params_alloc(&ps) == 0);
    CHECK(params_find(&ps, "hash.table") != NULL && params_find(&ps, "hash.table")->count == g.table_floats);
    hashgrid_init(&g, ps.data, 1, RNG_STREAM_INIT);
    double mn = 1, mx = -1, mean = 0;
    for (size_t i = 0; i < g.table_floats; i++) {
        double v = ps.data[g.table + i];
        mn = v < mn ? v : mn, mx = v > mx ? v : mx, mean += v;
    }
    mean /= g.table_floats;
    printf("init: %zu floats in [%.3g, %.3g], mean %.3g\n", g.table_floats, mn, mx, mean);
    CHECK(mn >= -1e-4 && mx <= 1e-4 && mn < -0.99e-4 && mx > 0.99e-4);
    CHECK(fabs(mean) < 1e-6); /* sd of the mean ~ 5.8e-5 / sqrt(n) ~ 5e-8 */
    /* layout: 16 levels, base 16 .. finest 2048, 2^14 entries: levels 0, 1 (23^3 = 12167) are dense */
    CHECK(g.res[0] == 16 && g.res[1] == 22 && g.res[15] == 2048 && g.dense[1] && !g.dense[2] && g.size[2] == 1u << 14);
    params_free(&ps);
}

int main(void) {
    check_config(8, 2, 12, 4, 64);
    check_config(5, 3, 10, 3, 40);
    check_config(4, 1, 9, 2, 30);
    check_determinism();
    check_init();
    return tu_finish("test64_hashgrid");
}
