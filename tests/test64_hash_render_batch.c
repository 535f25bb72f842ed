/* The hash renderer's batching: rays rendered together must equal each ray
 * rendered alone, for the training path (all kept samples compacted into one
 * batch) and the inference path (rounds of a few samples per live ray, early
 * termination). Rays of different sample counts side by side exercise the
 * compaction (a right-to-left compaction once overwrote the tail of a long
 * ray with the head of the next, shifting samples to wrong depths).
 * Same samples, same arithmetic per sample: equal to 1e-12 relative (double). */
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

static void run(int ndc) {
    Config c;
    hash_fixture_config(&c, ndc, 1.0 / 40);
    c.perturb = 1;
    Model m;
    hash_fixture_build(&m, &c);
    const HashField *f = &m.field;
    /* large features: densities high enough that some rays terminate early */
    for (size_t i = 0; i < f->grid.table_floats; i++) m.ps.data[f->grid.table + i] = (real)(3.0 * rng_normal(1, 2, i));
    /* density output bias +2 (sigma ~ 7 e^noise): many rays end before their last sample */
    const TinyMlp *dm = &m.field.density;
    m.ps.data[dm->l[dm->nl - 1].b] += 2;
    /* an occupancy grid from the field: rays keep different numbers of samples */
    model_rebuild_occupancy(&m, 5, 1000);
    CHECK(m.rs.occ != NULL);
    real o[NR * 3], d[NR * 3];
    for (int r = 0; r < NR; r++) {
        for (int k = 0; k < 3; k++) {
            o[3 * r + k] = (real)(0.4 * rng_normal(4, 0, 3 * r + k));
            d[3 * r + k] = (real)(0.6 * rng_normal(4, 1, 3 * r + k));
        }
        d[3 * r + 2] = (real)(-1.0 - 0.1 * rng_uniform(4, 2, r));
    }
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

int main(void) {
    run(1);
    run(0);
    return tu_finish("test64_hash_render_batch");
}
