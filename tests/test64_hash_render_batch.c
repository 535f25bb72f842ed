/* The hash renderer's batching: rays rendered together must equal each ray
 * rendered alone, for the training path (all kept samples compacted into one
 * batch) and the inference path (rounds of a few samples per live ray, early
 * termination). Rays of different sample counts side by side exercise the
 * compaction (a right-to-left compaction once overwrote the tail of a long
 * ray with the head of the next, shifting samples to wrong depths).
 * Same samples, same arithmetic per sample: equal to 1e-12 relative (double).
 * And the training probe (train_early_stop) against the full batch. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/render/hash_render.h"
#include "../src/render/render_rays.h"
#include "../src/train/model.h"
#include "../src/train/optim.h"
#include "hash_fixture.h"
#include "testutil.h"

#define NR 48

/* The fixture with a dense field (perturbed training, raw_noise_std as given)
 * and an occupancy grid built from it. */
static void dense_model(Model *m, int ndc, double raw_noise_std) {
    Config c;
    hash_fixture_config(&c, ndc, 1.0 / 40);
    c.perturb = 1;
    c.raw_noise_std = raw_noise_std;
    hash_fixture_build(m, &c);
    const HashField *f = &m->field;
    /* large features: densities high enough that some rays terminate early */
    for (size_t i = 0; i < f->grid.table_floats; i++) m->ps.data[f->grid.table + i] = (real)(3.0 * rng_normal(1, 2, i));
    /* density output bias +2 (sigma ~ 7 e^noise): many rays end before their last sample */
    const TinyMlp *dm = &m->field.density;
    m->ps.data[dm->l[dm->nl - 1].b] += 2;
    /* an occupancy grid from the field: rays keep different numbers of samples */
    model_rebuild_occupancy(m, 5, 1000);
}

/* NR rays looking down -z from around the origin. */
static void test_rays(real *o, real *d) {
    for (int r = 0; r < NR; r++) {
        for (int k = 0; k < 3; k++) {
            o[3 * r + k] = (real)(0.4 * rng_normal(4, 0, 3 * r + k));
            d[3 * r + k] = (real)(0.6 * rng_normal(4, 1, 3 * r + k));
        }
        d[3 * r + 2] = (real)(-1.0 - 0.1 * rng_uniform(4, 2, r));
    }
}

static void run(int ndc) {
    Model m;
    dense_model(&m, ndc, 0);
    CHECK(m.rs.occ != NULL);
    real o[NR * 3], d[NR * 3];
    test_rays(o, d);
    RenderWork all, one, inf;
    if (render_work_alloc(&all, &m.rs, NR, 1) || render_work_alloc(&one, &m.rs, 1, 1) ||
        render_work_alloc(&inf, &m.rs, NR, 0))
        exit(1);
    RenderRng rng = {7, 3, 0};
    render_forward(&m.rs, m.ps.data, &all, NR, o, d, &rng);
    render_forward(&m.rs, m.ps.data, &inf, NR, o, d, &rng);
    double e_one = 0, e_inf = 0;
    int cmin = 1 << 30, cmax = 0, early = 0;
    for (int r = 0; r < NR; r++) {
        RenderRng r1 = {7, 3, r}; /* the same jitter as ray r of the batch */
        render_forward(&m.rs, m.ps.data, &one, 1, o + 3 * r, d + 3 * r, &r1);
        int cnt = all.hw->count[r];
        cmin = cnt < cmin ? cnt : cmin;
        cmax = cnt > cmax ? cnt : cmax;
        early += all.hw->used[r] < cnt;
        for (int k = 0; k < 3; k++) {
            double ref = one.rgb_c[k];
            e_one = fmax(e_one, fabs(all.rgb_c[3 * r + k] - ref) / fmax(fabs(ref), 1e-3));
            e_inf = fmax(e_inf, fabs(inf.rgb_c[3 * r + k] - ref) / fmax(fabs(ref), 1e-3));
        }
        e_one = fmax(e_one, fabs(all.depth_c[r] - one.depth_c[0]) / fmax(fabs(one.depth_c[0]), 1e-3));
        e_inf = fmax(e_inf, fabs(inf.depth_c[r] - one.depth_c[0]) / fmax(fabs(one.depth_c[0]), 1e-3));
        e_inf = fmax(e_inf, fabs(inf.acc_c[r] - one.acc_c[0]));
    }
    printf("  ndc=%d: %d rays, %d..%d samples each, %d terminated early: batch vs alone %.2g, inference vs alone %.2g\n",
           ndc, NR, cmin, cmax, early, e_one, e_inf);
    CHECK(cmax > cmin);  /* the case needs rays of different lengths */
    CHECK(early > 0);    /* and early termination */
    CHECK(e_one <= 1e-12);
    CHECK(e_inf <= 1e-12);
    render_work_free(&all);
    render_work_free(&one);
    render_work_free(&inf);
    model_free(&m);
}

/* train_early_stop: the density probe cuts each ray where its transmittance
 * falls under 1e-4, so the training forward evaluates fewer samples; the
 * composited samples are the same as without the probe (same depths, same
 * arithmetic), so colours, depths and parameter gradients agree to rounding.
 * Where the probe's running product exp(-x) and the compositing's 1 - alpha
 * disagree in the last bit at the threshold, a ray may keep one sample more
 * or less: such rays (there are none in practice) are only held to 1e-4. */
static void run_probe(int ndc) {
    Model m;
    dense_model(&m, ndc, 0.5); /* noise: the probe must draw the forward's */
    real o[NR * 3], d[NR * 3], g[NR * 3];
    test_rays(o, d);
    for (int i = 0; i < NR * 3; i++) g[i] = (real)rng_normal(4, 3, i);
    RenderWork pw, fw;
    if (render_work_alloc(&pw, &m.rs, NR, 1) || render_work_alloc(&fw, &m.rs, NR, 1)) exit(1);
    const size_t NP = m.ps.total;
    real *Gp = calloc(NP, sizeof(real)), *Gf = calloc(NP, sizeof(real));
    RenderRng rng = {7, 3, 0};
    m.rs.train_early_stop = 0;
    render_forward(&m.rs, m.ps.data, &fw, NR, o, d, &rng);
    render_backward(&m.rs, m.ps.data, Gf, &fw, NR, o, d, g, NULL, NULL, NULL);
    m.rs.train_early_stop = 1;
    render_forward(&m.rs, m.ps.data, &pw, NR, o, d, &rng);
    render_backward(&m.rs, m.ps.data, Gp, &pw, NR, o, d, g, NULL, NULL, NULL);
    int probed = 0, cut = 0, off_by_one = 0;
    double e = 0, e1 = 0;
    for (int r = 0; r < NR; r++) {
        const HashRenderWork *P = pw.hw, *F = fw.hw;
        probed += P->probe[r];
        CHECK(P->count[r] <= F->count[r]);
        cut += P->count[r] < F->count[r];
        int same = P->used[r] == F->used[r];
        off_by_one += !same;
        double er = fabs(pw.depth_c[r] - fw.depth_c[0 + r]) / fmax(fabs(fw.depth_c[r]), 1e-3);
        for (int k = 0; k < 3; k++) er = fmax(er, fabs(pw.rgb_c[3 * r + k] - fw.rgb_c[3 * r + k]));
        if (same)
            e = fmax(e, er);
        else
            e1 = fmax(e1, er);
    }
    double gn = 0, gd = 0;
    for (size_t i = 0; i < NP; i++) {
        gn += (double)Gf[i] * Gf[i];
        gd += ((double)Gp[i] - Gf[i]) * ((double)Gp[i] - Gf[i]);
    }
    const double eg = sqrt(gd / (gn > 0 ? gn : 1));
    printf("  probe ndc=%d: %d of %d rays probed, %d cut (samples %d -> %d), %d off by one; colour/depth %.2g, "
           "gradient %.2g\n",
           ndc, probed, NR, cut, fw.hw->total, pw.hw->total, off_by_one, e, eg);
    CHECK(probed > NR / 4);           /* the grid sees the dense field */
    CHECK(cut > NR / 4);              /* the case needs rays cut */
    CHECK(pw.hw->total < fw.hw->total);
    CHECK(pw.hw->probe_total > 0);
    CHECK(e <= 1e-12);
    CHECK(e1 <= 1e-4);
    CHECK(off_by_one <= NR / 16); /* rounding at the threshold only, not a rule */
    CHECK(eg <= (off_by_one ? 1e-3 : 1e-10));
    free(Gp);
    free(Gf);
    render_work_free(&pw);
    render_work_free(&fw);
    model_free(&m);
}

int main(void) {
    run(1);
    run(0);
    run_probe(1);
    run_probe(0);
    return tu_finish("test64_hash_render_batch");
}
