/* The hash backbone's rendering of whole rays, differentiated with respect to
 * each ray's world origin and direction (the path by which the DSK learns:
 * sample positions through the hash grid's spatial derivative, the NDC map,
 * the interval lengths |d| and the SH of the view direction), and with respect
 * to parameters, against central finite differences in double; with the
 * colour activations sigmoid, exp and none (rgb_activate) and with the raw
 * density noise (raw_noise_std, fixed draws), and with the coarse-to-fine
 * level weights part-way (hash_anneal_iters), and with the distortion loss
 * (distortion_loss: its value against the double sum over sample pairs, its
 * gradient as above).
 * Tolerance: 1e-6 relative to max(|fd|, the largest gradient of the check) +
 * 1e-10 (eps 1e-6 on smooth functions: truncation ~1e-12, round-off ~1e-10). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/render/hash_render.h"
#include "../src/render/render_rays.h"
#include "../src/train/model.h"
#include "hash_fixture.h"
#include "testutil.h"

#define NR 6

/* rng: NULL, or a fixed stream (raw density noise; jitter off), the same draws every call */
static const RenderRng *loss_rng;
static double dist_w; /* weight of the distortion loss in the checked loss (0: off) */

static double loss_of(Model *m, RenderWork *w, const real *o, const real *d, const real *G) {
    return hash_fixture_loss(m, w, NR, o, d, G, loss_rng, dist_w);
}

/* The distortion loss of ray r by its definition, a double sum over sample pairs
 * (weights from the forward's densities; depths normalised over [near, far]). */
static double dist_brute(const RenderSetup *s, const RenderWork *w, int r) {
    const HashRenderWork *h = w->hw;
    const double dt = s->march_step, inv = 1 / (s->far - s->near);
    const real *dn = w->dn + 3 * r;
    const double len = sqrt((double)dn[0] * dn[0] + (double)dn[1] * dn[1] + (double)dn[2] * dn[2]);
    const int k0 = h->off[r], end = h->off[r + 1], ku = k0 + h->used[r];
    double wt[4096], T = 1, L = 0;
    for (int k = k0; k < ku; k++) {
        double a = (s->ndc && k == end - 1) ? 1 : 1 - exp(-(double)h->sigma[k] * dt * len);
        wt[k - k0] = T * a;
        T *= 1 - a;
    }
    for (int i = k0; i < ku; i++) {
        for (int j = k0; j < ku; j++) L += wt[i - k0] * wt[j - k0] * fabs((double)(h->t[i] - h->t[j])) * inv;
        L += wt[i - k0] * wt[i - k0] * ((s->ndc && i == end - 1) ? 0 : dt * inv) / 3;
    }
    return L;
}

/* act: rgb_activate; noise: raw_noise_std (fixed draws, so the loss is smooth in
 * everything else) */
static void run(int ndc, int white, const char *act, double noise, double anneal, double dist) {
    Config c;
    hash_fixture_config(&c, ndc, 1.0 / 24);
    c.white_bkgd = white;
    snprintf(c.rgb_activate, sizeof c.rgb_activate, "%s", act);
    Model m;
    hash_fixture_build(&m, &c);
    static const RenderRng rr = {7, 3, 0};
    m.rs.perturb = 0;
    m.rs.raw_noise_std = noise;
    loss_rng = noise > 0 ? &rr : NULL;
    if (anneal >= 0) hash_field_set_anneal(&m.field, anneal); /* coarse-to-fine weights part-way */
    /* features large enough that densities and colours vary along the rays */
    const HashField *f = &m.field;
    for (size_t i = 0; i < f->grid.table_floats; i++)
        m.ps.data[f->grid.table + i] = (real)(0.5 * rng_normal(1, 2, i));
    m.rs.occ = NULL; /* no skipping: every marched sample is evaluated */
    RenderWork w;
    if (render_work_alloc(&w, &m.rs, NR, 1) != 0) exit(1);
    w.need_ray_grad = 1;
    real o[NR * 3], d[NR * 3], G[NR * 3];
    for (int r = 0; r < NR; r++) {
        for (int k = 0; k < 3; k++) {
            o[3 * r + k] = (real)(0.1 * rng_normal(4, 0, 3 * r + k));
            d[3 * r + k] = (real)(0.25 * rng_normal(4, 1, 3 * r + k));
        }
        d[3 * r + 2] = (real)(-1.0 - 0.1 * rng_uniform(4, 2, r)); /* forward-facing: towards -z */
    }
    for (int i = 0; i < NR * 3; i++) G[i] = (real)rng_normal(4, 3, i);
    dist_w = dist;
    w.dist_scale = (real)dist;
    loss_of(&m, &w, o, d, G);
    if (dist > 0) {
        real v[NR];
        hash_render_distortion(&m.rs, &w, NR, v);
        double vmax = 0;
        for (int r = 0; r < NR; r++) {
            double b = dist_brute(&m.rs, &w, r);
            vmax = fmax(vmax, b);
            if (!(fabs(v[r] - b) <= 1e-12 + 1e-9 * b)) {
                printf("  distortion of ray %d: %.12g, by its definition %.12g: FAIL\n", r, (double)v[r], b);
                tu_failures++;
            }
        }
        CHECK(vmax > 1e-4); /* the rays' weights are spread: the loss is not trivially 0 */
    }
    params_zero_grad(&m.ps);
    real d_o[NR * 3], d_d[NR * 3];
    render_backward(&m.rs, m.ps.data, m.ps.grad, &w, NR, o, d, G, NULL, d_o, d_d);
    double scale = 0;
    for (int i = 0; i < NR * 3; i++) scale = fmax(scale, fmax(fabs(d_o[i]), fabs(d_d[i])));
    CHECK(scale > 1e-6); /* the check must see a real gradient */
    const double eps = 1e-6;
    int ok = 1;
    for (int i = 0; i < NR * 3; i++) {
        real keep = o[i];
        o[i] = keep + eps;
        double lp = loss_of(&m, &w, o, d, G);
        o[i] = keep - eps;
        double lm = loss_of(&m, &w, o, d, G);
        o[i] = keep;
        ok &= hash_fixture_check("d origin", d_o[i], (lp - lm) / (2 * eps), scale);
        keep = d[i];
        d[i] = keep + eps;
        lp = loss_of(&m, &w, o, d, G);
        d[i] = keep - eps;
        lm = loss_of(&m, &w, o, d, G);
        d[i] = keep;
        ok &= hash_fixture_check("d direction", d_d[i], (lp - lm) / (2 * eps), scale);
    }
    /* parameters: a few entries of every tensor */
    real *g = malloc(sizeof(real) * m.ps.total);
    memcpy(g, m.ps.grad, sizeof(real) * m.ps.total);
    int np = 0;
    for (int t = 0; t < m.ps.ntensors; t++) {
        const ParamTensor *T = &m.ps.t[t];
        if (!strncmp(T->name, "tonemapping", 11)) continue;
        double sc2 = 0;
        for (size_t i = 0; i < T->count; i++) sc2 = fmax(sc2, fabs(g[T->offset + i]));
        for (int k = 0; k < 5; k++) {
            size_t i = T->offset + (size_t)(rng_uniform(9, t, k) * T->count);
            real keep = m.ps.data[i];
            m.ps.data[i] = keep + eps;
            double lp = loss_of(&m, &w, o, d, G);
            m.ps.data[i] = keep - eps;
            double lm = loss_of(&m, &w, o, d, G);
            m.ps.data[i] = keep;
            ok &= hash_fixture_check(T->name, g[i], (lp - lm) / (2 * eps), sc2);
            np++;
        }
    }
    if (dist > 0) {
        real v[NR];
        render_forward(&m.rs, m.ps.data, &w, NR, o, d, loss_rng); /* the backward stored each ray's loss */
        hash_render_distortion(&m.rs, &w, NR, v);
        for (int r = 0; r < NR; r++) CHECK(fabs(w.hw->dist[r] - v[r]) <= 1e-12 + 1e-9 * fabs(v[r]));
    }
    dist_w = 0;
    printf("  ndc=%d white=%d rgb_activate=%s raw_noise_std=%g distortion=%g: rays d origin/d direction (%d values) and %d "
           "parameter entries: %s\n",
           ndc, white, act, noise, dist, NR * 6, np, ok ? "ok" : "FAIL");
    free(g);
    render_work_free(&w);
    model_free(&m);
}

int main(void) {
    run(1, 0, "sigmoid", 0, -1, 0);
    run(0, 0, "sigmoid", 0, -1, 0);
    run(0, 1, "sigmoid", 0, -1, 0);
    run(1, 0, "none", 1.0, -1, 0);
    run(0, 0, "exp", 0.5, -1, 0);
    run(1, 0, "sigmoid", 0, 0.4, 0); /* levels 0-1 on, 2 part-way, 3 off */
    run(1, 0, "sigmoid", 0, -1, 0.7); /* the distortion loss, NDC (far-end sample) and box */
    run(0, 1, "sigmoid", 0.5, -1, 0.7);
    /* the noise reaches the render: a different loss than without it */
    {
        Config c;
        hash_fixture_config(&c, 1, 1.0 / 24);
        Model m;
        hash_fixture_build(&m, &c);
        for (size_t i = 0; i < m.field.grid.table_floats; i++)
            m.ps.data[m.field.grid.table + i] = (real)(0.5 * rng_normal(1, 2, i));
        m.rs.occ = NULL;
        RenderWork w;
        if (render_work_alloc(&w, &m.rs, NR, 1) != 0) exit(1);
        real o[NR * 3] = {0}, d[NR * 3] = {0}, G[NR * 3];
        for (int r = 0; r < NR; r++) d[3 * r + 2] = -1, d[3 * r] = (real)(0.05 * r);
        for (int i = 0; i < NR * 3; i++) G[i] = 1;
        static const RenderRng rr = {7, 3, 0};
        m.rs.perturb = 0;
        loss_rng = &rr;
        double l0 = loss_of(&m, &w, o, d, G);
        m.rs.raw_noise_std = 1;
        double l1 = loss_of(&m, &w, o, d, G), l1b = loss_of(&m, &w, o, d, G);
        printf("  raw noise: loss %.9g without, %.9g with (again %.9g)\n", l0, l1, l1b);
        CHECK(fabs(l1 - l0) > 1e-9 * fabs(l0) && l1 == l1b); /* double: identical bits without an effect */
        render_work_free(&w);
        model_free(&m);
    }
    return tu_finish("test64_hash_render_fd");
}
