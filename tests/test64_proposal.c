/* The proposal sampler (render/proposal.h, model/prop_field.h), in double:
 * the bins' weights and their backward against central finite differences;
 * the interlevel loss against its definition (a bound from every bin that
 * overlaps the interval, found by a plain overlap test) and its gradient
 * against finite differences; the inverse-transform sampler on histograms
 * whose quantiles are known; the proposal field's parameter gradients; and
 * the hash renderer with a proposal field: the main field's gradients against
 * finite differences (the samples depend only on the proposal field), the
 * interlevel loss reaching the proposal field alone (stop-gradient).
 * Tolerance as test64_hash_render_fd: 1e-6 relative to max(|fd|, the largest
 * gradient of the check) + 1e-10 (eps 1e-6: truncation ~1e-12, round-off ~1e-10). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/render/hash_render.h"
#include "../src/render/proposal.h"
#include "../src/render/render_rays.h"
#include "../src/train/model.h"
#include "hash_fixture.h"
#include "testutil.h"

#define PB 24

static double weights_loss(const real *sigma, real x, const real *g) {
    real w[PB];
    prop_weights(sigma, PB, x, w);
    double L = 0;
    for (int i = 0; i < PB; i++) L += g[i] * w[i];
    return L;
}

static void test_weights(void) {
    real sigma[PB], g[PB], ds[PB];
    const real x = (real)0.07;
    for (int i = 0; i < PB; i++) {
        sigma[i] = (real)(3 * rng_uniform(11, 0, i) * (i > 8 && i < 14 ? 10 : 1));
        g[i] = (real)rng_normal(11, 1, i);
    }
    prop_weights_backward(sigma, PB, x, g, ds);
    double scale = 0;
    for (int i = 0; i < PB; i++) scale = fmax(scale, fabs(ds[i]));
    CHECK(scale > 1e-3);
    int ok = 1;
    for (int i = 0; i < PB; i++) {
        const real keep = sigma[i], eps = (real)1e-6;
        sigma[i] = keep + eps;
        double lp = weights_loss(sigma, x, g);
        sigma[i] = keep - eps;
        double lm = weights_loss(sigma, x, g);
        sigma[i] = keep;
        ok &= hash_fixture_check("d sigma of the bin weights", ds[i], (lp - lm) / (2 * eps), scale);
    }
    printf("  bin weights backward (%d bins): %s\n", PB, ok ? "ok" : "FAIL");
}

/* the interlevel loss by its definition: the bound of interval k sums every
 * bin [t0 + i D, t0 + (i+1) D] with a common part of positive length (or, for
 * an interval of no length, the bin holding it) */
static double interlevel_brute(const real *t, const real *dt, const real *wf, int n, const real *wp, double t0,
                               double t1) {
    const double D = (t1 - t0) / PB;
    double L = 0;
    for (int k = 0; k < n; k++) {
        const double a = t[k] - 0.5 * dt[k], b = t[k] + 0.5 * dt[k];
        double B = 0;
        for (int i = 0; i < PB; i++) {
            const double lo = t0 + i * D, hi = lo + D;
            if ((b > a && fmin(b, hi) > fmax(a, lo)) || (b <= a && a >= lo && a < hi)) B += wp[i];
        }
        const double e = wf[k] - B;
        if (e > 0) L += e * e / (wf[k] + 1.1920929e-7);
    }
    return L;
}

static void test_interlevel(void) {
    enum { NF = 10 };
    const double t0 = 0.2, t1 = 1.4;
    real wp[PB], t[NF], dt[NF], wf[NF], dwp[PB];
    for (int i = 0; i < PB; i++) wp[i] = (real)(0.1 * rng_uniform(12, 0, i));
    /* fine intervals: contiguous, of uneven lengths, some inside one bin, some
     * over several; edges off the bin edges (the bound is flat in wp there) */
    double e = t0 + 0.013;
    for (int k = 0; k < NF; k++) {
        const double len = (k % 3 == 0 ? 0.21 : 0.027) + 0.01 * rng_uniform(12, 1, k);
        t[k] = (real)(e + 0.5 * len);
        dt[k] = (real)len;
        e += len;
        wf[k] = (real)(0.3 * rng_uniform(12, 2, k));
    }
    memset(dwp, 0, sizeof dwp);
    const double L = prop_interlevel(t, dt, wf, NF, wp, PB, t0, t1, 1.0, dwp);
    const double Lb = interlevel_brute(t, dt, wf, NF, wp, t0, t1);
    int active = 0;
    if (!(fabs(L - Lb) <= 1e-12 + 1e-9 * Lb)) {
        printf("  interlevel loss %.12g, by its definition %.12g: FAIL\n", L, Lb);
        tu_failures++;
    }
    CHECK(L > 1e-3); /* some intervals exceed their bound */
    double scale = 0;
    for (int i = 0; i < PB; i++) scale = fmax(scale, fabs(dwp[i]));
    int ok = 1;
    for (int i = 0; i < PB; i++) {
        const real keep = wp[i], eps = (real)1e-6;
        wp[i] = keep + eps;
        double lp = interlevel_brute(t, dt, wf, NF, wp, t0, t1);
        wp[i] = keep - eps;
        double lm = interlevel_brute(t, dt, wf, NF, wp, t0, t1);
        wp[i] = keep;
        ok &= hash_fixture_check("d wp of the interlevel loss", dwp[i], (lp - lm) / (2 * eps), scale);
        active += dwp[i] != 0;
    }
    CHECK(active >= 3);
    /* a bound from bins that hold more than the interval: no loss, no gradient */
    for (int i = 0; i < PB; i++) wp[i] = 1;
    memset(dwp, 0, sizeof dwp);
    CHECK(prop_interlevel(t, dt, wf, NF, wp, PB, t0, t1, 1.0, dwp) == 0);
    for (int i = 0; i < PB; i++) CHECK(dwp[i] == 0);
    printf("  interlevel loss (%d intervals over %d bins): value %.6g as defined, gradient %s\n", NF, PB, L,
           ok ? "ok" : "FAIL");
}

static void test_resample(void) {
    enum { N = 15 };
    const double t0 = 0, t1 = 1;
    real w[PB], t[N], dt[N];
    /* uniform weights: the edges are the quantiles themselves */
    for (int i = 0; i < PB; i++) w[i] = (real)0.02;
    prop_resample(w, PB, 0.01, t0, t1, N, 0.5, t, dt);
    double worst = 0;
    for (int k = 0; k < N; k++) {
        const double a = (k + 0.5) / (N + 1), b = (k + 1.5) / (N + 1);
        worst = fmax(worst, fmax(fabs(t[k] - 0.5 * (a + b)), fabs(dt[k] - (b - a))));
    }
    CHECK(worst < 1e-12);
    /* all weight in bin 10: its share of the histogram is 0.9 / (0.9 + 24 x 0.01) */
    for (int i = 0; i < PB; i++) w[i] = 0;
    w[10] = (real)0.9;
    prop_resample(w, PB, 0.01, t0, t1, N, 0.3, t, dt);
    const double lo = 10.0 / PB, hi = 11.0 / PB;
    double inside = 0, prev = -1;
    int sorted = 1;
    for (int k = 0; k < N; k++) {
        inside += fmax(0, fmin(t[k] + 0.5 * dt[k], hi) - fmax(t[k] - 0.5 * dt[k], lo)) > 0 ? 1 : 0;
        sorted &= t[k] > prev && dt[k] >= 0 && t[k] - 0.5 * dt[k] >= t0 - 1e-12 && t[k] + 0.5 * dt[k] <= t1 + 1e-12;
        if (k > 0) sorted &= fabs((t[k - 1] + 0.5 * dt[k - 1]) - (t[k] - 0.5 * dt[k])) < 1e-12; /* contiguous */
        prev = t[k];
    }
    CHECK(sorted);
    const double share = 0.9 / (0.9 + PB * 0.01);
    CHECK(inside >= floor(share * (N + 1)) - 1); /* 12 of 16 quantiles fall in the bin */
    printf("  inverse transform: uniform edges within %.1e; %g of %d intervals in the heavy bin (share %.2f): %s\n",
           worst, inside, N, share, sorted ? "sorted, contiguous" : "FAIL");
}

/* The model of the renderer checks with a proposal field of 3 levels. */
static void build(Model *m, int ndc, double dist) {
    Config c;
    hash_fixture_config(&c, ndc, 1.0 / 24);
    c.prop_samples = 32;
    c.prop_fine = 12;
    c.prop_levels = 3;
    c.prop_log2_size = 10;
    c.prop_finest_res = 32;
    c.prop_hidden = 16;
    c.distortion_loss = dist;
    hash_fixture_build(m, &c);
    for (size_t i = 0; i < m->field.grid.table_floats; i++)
        m->ps.data[m->field.grid.table + i] = (real)(0.5 * rng_normal(1, 2, i));
    for (size_t i = 0; i < m->prop.grid.table_floats; i++)
        m->ps.data[m->prop.grid.table + i] = (real)(0.5 * rng_normal(1, 5, i));
    m->rs.perturb = 0;
    m->rs.raw_noise_std = 0;
}

#define NR 6
static void rays(real *o, real *d, real *G) {
    for (int r = 0; r < NR; r++) {
        for (int k = 0; k < 3; k++) {
            o[3 * r + k] = (real)(0.1 * rng_normal(4, 0, 3 * r + k));
            d[3 * r + k] = (real)(0.25 * rng_normal(4, 1, 3 * r + k));
        }
        d[3 * r + 2] = (real)(-1.0 - 0.1 * rng_uniform(4, 2, r));
    }
    for (int i = 0; i < NR * 3; i++) G[i] = (real)rng_normal(4, 3, i);
}

static double render_loss(Model *m, RenderWork *w, const real *o, const real *d, const real *G, double dist) {
    return hash_fixture_loss(m, w, NR, o, d, G, NULL, dist);
}

static void test_render(int ndc, double dist) {
    Model m;
    build(&m, ndc, dist);
    RenderWork w;
    if (render_work_alloc(&w, &m.rs, NR, 1) != 0) exit(1);
    w.need_ray_grad = 1;
    real o[NR * 3], d[NR * 3], G[NR * 3], d_o[NR * 3], d_d[NR * 3];
    rays(o, d, G);
    /* the main field's gradients, with the interlevel loss off and on */
    real *g0 = malloc(sizeof(real) * m.ps.total), *g1 = malloc(sizeof(real) * m.ps.total);
    w.dist_scale = (real)dist;
    for (int pass = 0; pass < 2; pass++) {
        w.prop_scale = pass ? (real)0.5 : 0;
        render_loss(&m, &w, o, d, G, dist);
        params_zero_grad(&m.ps);
        render_backward(&m.rs, m.ps.data, m.ps.grad, &w, NR, o, d, G, NULL, d_o, d_d);
        memcpy(pass ? g1 : g0, m.ps.grad, sizeof(real) * m.ps.total);
    }
    int ok = 1, np = 0, same = 1, prop_moved = 0;
    for (int t = 0; t < m.ps.ntensors; t++) {
        const ParamTensor *T = &m.ps.t[t];
        const int is_prop = !strncmp(T->name, "prop.", 5);
        for (size_t i = T->offset; i < T->offset + T->count; i++) {
            if (is_prop) {
                prop_moved += g1[i] != 0;
                same &= g0[i] == 0; /* no interlevel loss: nothing reaches the proposal field */
            } else {
                same &= g0[i] == g1[i]; /* the interlevel loss never reaches the main field */
            }
        }
        if (is_prop || !strncmp(T->name, "tonemapping", 11)) continue;
        double sc = 0;
        for (size_t i = 0; i < T->count; i++) sc = fmax(sc, fabs(g0[T->offset + i]));
        for (int k = 0; k < 5; k++) {
            const size_t i = T->offset + (size_t)(rng_uniform(9, t, k) * T->count);
            const real keep = m.ps.data[i], eps = (real)1e-6;
            m.ps.data[i] = keep + eps;
            double lp = render_loss(&m, &w, o, d, G, dist);
            m.ps.data[i] = keep - eps;
            double lm = render_loss(&m, &w, o, d, G, dist);
            m.ps.data[i] = keep;
            ok &= hash_fixture_check(T->name, g0[i], (lp - lm) / (2 * eps), sc);
            np++;
        }
    }
    CHECK(same);
    CHECK(prop_moved > 10);
    /* the stored per-ray interlevel loss is the one of the forward's weights */
    double il = 0;
    for (int r = 0; r < NR; r++) il += w.hw->il[r];
    CHECK(il > 0);
    /* the proposal field's gradient is the chain of the three checked pieces:
     * FD of the interlevel loss through the proposal weights, samples held */
    {
        HashRenderWork *h = w.hw;
        const int P0 = h->P0;
        real *ps = malloc(sizeof(real) * NR * P0);
        memcpy(ps, h->p_sigma, sizeof(real) * NR * P0);
        double worst = 0, gmax = 0;
        for (int r = 0; r < NR; r++) {
            const real *dn = w.dn + 3 * r;
            const real len = (real)sqrt((double)dn[0] * dn[0] + (double)dn[1] * dn[1] + (double)dn[2] * dn[2]);
            const real x = (real)((m.rs.far - m.rs.near) / P0 * len);
            const int k0 = h->off[r], n = h->used[r] - (h->far[r] && h->used[r] == h->count[r]);
            for (int i = 0; i < P0; i++) {
                double Lpm[2];
                for (int s = 0; s < 2; s++) {
                    real sg[1024], wp[1024], dummy[1024] = {0};
                    memcpy(sg, ps + (size_t)r * P0, sizeof(real) * P0);
                    sg[i] += (real)(s ? -1e-6 : 1e-6);
                    prop_weights(sg, P0, x, wp);
                    Lpm[s] = prop_interlevel(h->t + k0, h->dts + k0, h->wf + k0, n, wp, P0, m.rs.near, m.rs.far, 1,
                                             dummy);
                }
                const double fd = 0.5 * (Lpm[0] - Lpm[1]) / 1e-6 * 0.5; /* prop_scale 0.5 */
                worst = fmax(worst, fabs(fd - h->p_ds[(size_t)r * P0 + i]));
                gmax = fmax(gmax, fabs(fd));
            }
        }
        CHECK(gmax > 1e-4);
        CHECK(worst <= 1e-6 * gmax + 1e-10);
        free(ps);
    }
    printf("  render with a proposal field, ndc=%d distortion=%g: %d main-field entries %s; interlevel loss %.4g "
           "only into the proposal field (%d entries): %s\n",
           ndc, dist, np, ok ? "ok" : "FAIL", il, prop_moved, same ? "ok" : "FAIL");
    free(g0);
    free(g1);
    render_work_free(&w);
    model_free(&m);
}

/* The proposal field's parameter gradients: L = sum g_i sigma_i. */
static void test_prop_field(void) {
    Model m;
    build(&m, 1, 0);
    const PropField *f = &m.prop;
    enum { NP = 40 };
    PropFieldWork pw;
    if (prop_field_work_alloc(&pw, f, NP, 1) != 0) exit(1);
    real pts[NP * 3], sg[NP], g[NP];
    for (int i = 0; i < NP * 3; i++) pts[i] = (real)(1.6 * rng_uniform(13, 0, i) - 0.8);
    for (int i = 0; i < NP; i++) g[i] = (real)rng_normal(13, 1, i);
    prop_field_forward(f, m.ps.data, &pw, pts, NP, sg);
    params_zero_grad(&m.ps);
    prop_field_backward(f, m.ps.data, m.ps.grad, &pw, NP, g);
    int ok = 1, np = 0;
    for (int t = 0; t < m.ps.ntensors; t++) {
        const ParamTensor *T = &m.ps.t[t];
        if (strncmp(T->name, "prop.", 5)) continue;
        double sc = 0;
        for (size_t i = 0; i < T->count; i++) sc = fmax(sc, fabs(m.ps.grad[T->offset + i]));
        CHECK(sc > 0);
        for (int k = 0; k < 6; k++) {
            const size_t i = T->offset + (size_t)(rng_uniform(14, t, k) * T->count);
            const real keep = m.ps.data[i], eps = (real)1e-6;
            double L[2];
            for (int s = 0; s < 2; s++) {
                m.ps.data[i] = keep + (s ? -eps : eps);
                prop_field_forward(f, m.ps.data, &pw, pts, NP, sg);
                L[s] = 0;
                for (int j = 0; j < NP; j++) L[s] += g[j] * sg[j];
            }
            m.ps.data[i] = keep;
            ok &= hash_fixture_check(T->name, m.ps.grad[i], (L[0] - L[1]) / (2 * eps), sc);
            np++;
        }
    }
    printf("  proposal field: %d parameter entries: %s\n", np, ok ? "ok" : "FAIL");
    prop_field_work_free(&pw);
    model_free(&m);
}

int main(void) {
    test_weights();
    test_interlevel();
    test_resample();
    test_prop_field();
    test_render(1, 0);
    test_render(0, 0.7);
    return tu_finish("proposal");
}
