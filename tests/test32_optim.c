/* The optimizer step of a training iteration through the production code
 * (model_optimizer_step): the published schedule and its one-step lag, the
 * hash backbone's parameter groups (rate, epsilon, weight decay), and torch's
 * per-tensor step counts (a tensor without a gradient is neither moved nor
 * counted).
 *
 * Read-off: a fresh Adam's first update of an element with gradient g is
 * exactly -lr * g / (|g| + eps) (bias corrections cancel at t = 1), so with
 * g = 1, eps <= 1e-8 and parameters set to 0 first (p + dp = dp, no rounding
 * of a sum) a parameter moves by lr to a few float32 ulp (~1e-6 relative with
 * the rounded scalars), so rates are compared to 1e-5 relative. The lag being tested changes the rate by 0.23%
 * (0.1^(1/1000) at lrate_decay 1), and a wrong group rate by far more. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/train/optim.h"
#include "hash_fixture.h"
#include "testutil.h"

/* Rate applied to tensor ti by one first-ever update (unit gradients). */
static double observed_rate(const Model *m, const real *before, int ti) {
    const ParamTensor *t = &m->ps.t[ti];
    double worst = 0, first = before[t->offset] - m->ps.data[t->offset];
    for (size_t k = t->offset; k < t->offset + t->count; k++) {
        double d = before[k] - m->ps.data[k];
        if (fabs(d - first) > worst) worst = fabs(d - first);
    }
    if (worst > 1e-5 * fabs(first) + 1e-7) printf("  tensor %s: updates differ by %g\n", t->name, worst);
    return first;
}

static int find_tensor(const Model *m, const char *prefix) {
    for (int i = 0; i < m->ps.ntensors; i++)
        if (!strncmp(m->ps.t[i].name, prefix, strlen(prefix))) return i;
    fprintf(stderr, "no tensor %s\n", prefix);
    exit(1);
}

static void check_rate(const char *label, double got, double want) {
    double rel = fabs(got - want) / want;
    int ok = rel <= 1e-5;
    printf("%-52s %s got %.9g want %.9g (rel %.2g)\n", label, ok ? "ok  " : "FAIL", got, want, rel);
    if (!ok) tu_failures++;
}

/* One update at 0-based step `it` from a fresh optimizer, unit gradients;
 * returns the rate tensor ti moved by. */
static double rate_at(Model *m, const Config *c, long long it, int ti, int blur_used, Adam *opt) {
    real *before = malloc(sizeof(real) * m->ps.total);
    memcpy(before, m->ps.data, sizeof(real) * m->ps.total);
    memset(m->ps.data, 0, sizeof(real) * m->ps.total);
    for (size_t k = 0; k < m->ps.total; k++) m->ps.grad[k] = 1;
    adam_free(opt);
    adam_init(opt, m->ps.total);
    model_optimizer_step(m, c, opt, it, blur_used);
    real *zero = calloc(m->ps.total, sizeof(real));
    double r = observed_rate(m, zero, ti);
    free(zero);
    memcpy(m->ps.data, before, sizeof(real) * m->ps.total);
    free(before);
    return r;
}

int main(void) {
    Config c;
    hash_fixture_config(&c, 1, 1.0 / 64);
    snprintf(c.kernel_type, sizeof c.kernel_type, "deformablesparsekernel");
    c.lrate = 5e-3;
    c.lrate_decay = 1; /* decay_steps 1000 */
    c.lr_tables = 2e-2;
    c.lr_mlp = 1e-3;
    c.weight_decay_mlp = 0; /* rates first; weight decay below */
    c.eps_tables = c.eps_mlp = 1e-15;
    Model m;
    hash_fixture_build(&m, &c);
    const int ti_tab = find_tensor(&m, "field.encoding"), ti_mlp = find_tensor(&m, "field.density");
    const int ti_dsk = find_tensor(&m, "kernelsnet.");
    CHECK(m.blur_t0 == ti_dsk && m.blur_t1 > m.blur_t0);
    Adam opt;
    adam_init(&opt, m.ps.total);

    /* the schedule: step it updates with lrate * 0.1^((it - 1) / 1000), lrate at 0 and 1 */
    check_rate("DSK rate at step 0 (lrate)", rate_at(&m, &c, 0, ti_dsk, 1, &opt), 5e-3);
    check_rate("DSK rate at step 1 (still lrate: one-step lag)", rate_at(&m, &c, 1, ti_dsk, 1, &opt), 5e-3);
    check_rate("DSK rate at step 1000 (decay of step 999)", rate_at(&m, &c, 1000, ti_dsk, 1, &opt),
               5e-3 * pow(0.1, 999.0 / 1000.0));
    check_rate("DSK rate at step 2001 (decay of step 2000)", rate_at(&m, &c, 2001, ti_dsk, 1, &opt), 5e-3 * 0.01);
    /* groups: tables and MLPs their own rates, with the same decay */
    check_rate("tables rate at step 1000", rate_at(&m, &c, 1000, ti_tab, 1, &opt), 2e-2 * pow(0.1, 0.999));
    check_rate("MLP rate at step 1000", rate_at(&m, &c, 1000, ti_mlp, 1, &opt), 1e-3 * pow(0.1, 0.999));

    /* lrate_final: every rate further x lrate_final^(it / N_iters), or of the
     * progress given (a time budget's share), clamped to [0, 1] */
    c.lrate_final = 0.1;
    c.N_iters = 4000;
    check_rate("tables rate at step 2001 of 4000, lrate_final 0.1", rate_at(&m, &c, 2001, ti_tab, 1, &opt),
               2e-2 * 0.01 * pow(0.1, 2001.0 / 4000.0));
    CHECK(lr_run_factor(0.1, 1) == 0.1 && lr_run_factor(0.1, 7) == 0.1 && lr_run_factor(0.1, -1) == 1);
    CHECK(fabs(lr_run_factor(0.1, 0.5) - sqrt(0.1)) < 1e-15 && lr_run_factor(1, 0.3) == 1);
    c.lrate_final = 1;
    c.N_iters = 200000;

    /* a step that did not use the blur model: its tensors are not moved nor counted */
    rate_at(&m, &c, 5, ti_dsk, 0, &opt);
    for (int ti = 0; ti < m.ps.ntensors; ti++) {
        int blur = ti >= m.blur_t0 && ti < m.blur_t1;
        CHECK(opt.tensor_t[ti] == (blur ? 0 : 1));
    }
    CHECK(rate_at(&m, &c, 5, ti_dsk, 0, &opt) == 0);
    CHECK(opt.t == 1);
    /* then counts run per tensor: NeRF at 3, the DSK at 1 after a first DSK step */
    adam_free(&opt);
    adam_init(&opt, m.ps.total);
    for (size_t k = 0; k < m.ps.total; k++) m.ps.grad[k] = (real)0.5;
    model_optimizer_step(&m, &c, &opt, 0, 0);
    model_optimizer_step(&m, &c, &opt, 1, 0);
    model_optimizer_step(&m, &c, &opt, 2, 1);
    CHECK(opt.t == 3 && opt.tensor_t[ti_tab] == 3 && opt.tensor_t[ti_mlp] == 3 && opt.tensor_t[ti_dsk] == 1);

    /* weight decay (L2, as torch's Adam weight_decay) only on the MLP group:
     * with zero gradient the first update is -lr * sign(wd p) = -lr * sign(p) */
    c.weight_decay_mlp = 1e-6;
    adam_free(&opt);
    adam_init(&opt, m.ps.total);
    real *before = malloc(sizeof(real) * m.ps.total);
    memcpy(before, m.ps.data, sizeof(real) * m.ps.total);
    memset(m.ps.grad, 0, sizeof(real) * m.ps.total);
    model_optimizer_step(&m, &c, &opt, 0, 1);
    const ParamTensor *tm = &m.ps.t[ti_mlp], *tt = &m.ps.t[ti_tab];
    int moved_ok = 1, tab_still = 1;
    for (size_t k = tm->offset; k < tm->offset + tm->count; k++)
        if (before[k] != 0) {
            double d = m.ps.data[k] - before[k], want = before[k] > 0 ? -1e-3 : 1e-3;
            if (fabs(d - want) > 1e-5 * 1e-3 + 1e-7) moved_ok = 0;
        }
    for (size_t k = tt->offset; k < tt->offset + tt->count; k++) tab_still &= m.ps.data[k] == before[k];
    CHECK(moved_ok);
    CHECK(tab_still);
    free(before);

    adam_free(&opt);
    model_free(&m);
    return tu_finish("test32_optim");
}
