#include "optim.h"
#include <math.h>

double lr_run_factor(double lrate_final, double progress) {
    if (lrate_final == 1) return 1;
    return pow(lrate_final, progress < 0 ? 0 : progress > 1 ? 1 : progress);
}

double train_progress(const Config *c, long long it, double budget_share) {
    double progress = c->N_iters > 0 ? (double)it / (double)c->N_iters : 0;
    return budget_share > progress ? budget_share : progress;
}

void model_optimizer_step(Model *m, const Config *c, Adam *opt, long long it, int blur_used) {
    model_optimizer_step_at(m, c, opt, it, blur_used, 0);
}

void model_optimizer_step_at(Model *m, const Config *c, Adam *opt, long long it, int blur_used, double budget_share) {
    ParamGroup g[16];
    int n = model_param_groups(m, c, g, 16);
    const double progress = train_progress(c, it, budget_share);
    double decay = it == 0 ? 1.0 : lr_schedule(1.0, c->lrate_decay, it - 1);
    decay *= lr_run_factor(c->lrate_final, progress);
    adam_tick(opt);
    /* tensor by tensor, each with its own step count (torch's per-parameter
     * state); the element-wise update is the same whatever the partition */
    for (int ti = 0; ti < m->ps.ntensors; ti++) {
        if (!blur_used && ti >= m->blur_t0 && ti < m->blur_t1) continue; /* .grad None: not stepped */
        const ParamTensor *t = &m->ps.t[ti];
        int k = 0;
        while (k < n - 1 && t->offset >= g[k].end) k++;
        const long long tt = ++opt->tensor_t[ti];
        adam_step_range(opt, m->ps.data, m->ps.grad, t->offset, t->offset + t->count, g[k].lr * decay, g[k].eps,
                        g[k].weight_decay, tt);
    }
}

typedef struct {
    Model *m;
    HashFieldWork *w;
} OccCtx;

static void occ_density(void *ctx, const real *pts, int n, real *sigma) {
    OccCtx *o = ctx;
    /* the occupancy grid calls in batches no larger than the work's capacity */
    for (int i0 = 0; i0 < n; i0 += o->w->cap) {
        int k = n - i0 < o->w->cap ? n - i0 : o->w->cap;
        hash_field_density01(&o->m->field, o->m->ps.data, o->w, pts + 3 * (size_t)i0, k, sigma + i0);
    }
    /* threshold the optical thickness of one march step, as instant-ngp: a step
     * spans about march_step * |d| with |d| ~ 2 in NDC (z from -1 to 1), ~1 otherwise */
    const double step_len = o->m->rs.march_step * (o->m->rs.ndc ? 2.0 : 1.0);
    for (int i = 0; i < n; i++) sigma[i] = (real)(sigma[i] * step_len);
}


void model_rebuild_occupancy(Model *m, uint64_t seed, long long it) {
    if (!m->has_hash || m->has_prop) return; /* the proposal sampler does not use the grid */
    if (!m->occ_work.cap && hash_field_work_alloc(&m->occ_work, &m->field, 65536, 0) != 0) return;
    OccCtx ctx = {m, &m->occ_work};
    for (int k = 0; k < 4; k++) occgrid_update(&m->occ, occ_density, &ctx, seed, (uint64_t)it + 1000003u * k);
}

int model_update_occupancy(Model *m, long long it, uint64_t seed) {
    if (!m->has_hash || m->has_prop) return 0; /* the proposal sampler does not use the grid */
    const long long iter = it + 1;
    if (iter < m->occ_warmup || iter % m->occ_update_every != 0) return 0;
    if (!m->occ_work.cap && hash_field_work_alloc(&m->occ_work, &m->field, 65536, 0) != 0) return 0;
    OccCtx ctx = {m, &m->occ_work};
    occgrid_update(&m->occ, occ_density, &ctx, seed, (uint64_t)it);
    return 1;
}
