#include "mem_estimate.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../model/embed.h"
#include "../render/render_image.h"
#include "../render/volume.h"
#include "step.h"

#define MIB (1024.0 * 1024.0)

/* floats of the plain-MLP render work for R rays (render_work_alloc, training) */
static double mlp_render_floats(const RenderSetup *s, double R) {
    const double S = s->N_samples, Ni = s->fine ? s->N_importance : 0, Nf = S + Ni;
    const double in_dim = embed_dim(3, s->multires) + (s->use_viewdirs ? embed_dim(3, s->multires_views) : 0);
    const double rc = R * S, rf = R * Nf;
    double f = R * (3 * 6 + in_dim + Ni + (S > Ni ? S : Ni) + S + 9);
    f += rc * (1 + in_dim + 4 + 2) + (double)nerf_mlp_act_floats(s->coarse, 1) * rc + R * volume_cache_floats((int)S);
    f += rf * (1 + 3);
    if (s->fine) f += rf * (in_dim + 4 + 2) + (double)nerf_mlp_act_floats(s->fine, 1) * rf + R * volume_cache_floats((int)Nf);
    const NerfMlp *big = s->fine && s->fine->W > s->coarse->W ? s->fine : s->coarse;
    f += rf * (4 + in_dim + 3) + 2 * rf * big->W; /* backward: draw, dinp, dpts, scratch */
    return f;
}

/* floats of the hash render work for R rays (hash_render_alloc + hash_field_work_alloc, training) */
static double hash_render_floats(const RenderSetup *s, double R) {
    const HashField *f = s->hash;
    const double per_ray = s->prop ? s->prop_fine + 2 : ceil((s->far - s->near) / s->march_step) + 2, N = R * per_ray;
    const double SD = f->sh_dim, E = f->grid.out_dim, G = f->geo_dim, cin = f->color.in;
    double fl = R * (3 * 3 + 3 + 2 + SD * 2 + 1 + 6);
    fl += N * (2 + 3 + SD + 1 + 3) + N * (1 + 3 + 3 + SD);                           /* samples, + backward */
    if (s->prop) { /* the proposal's bins and field (prop_field_work_alloc), the field's weights */
        const PropField *p = s->prop;
        const double NP = R * s->prop_samples, Ep = p->grid.out_dim;
        fl += NP * (3 + 4) + N + R;
        fl += NP * (3 + 2 * Ep + 2) + (double)tiny_mlp_act_floats(&p->mlp, 1) * NP +
              (double)tiny_mlp_scratch_floats(&p->mlp, (int)NP);
    }
    fl += N * (3 + E + G + cin + 3) + (double)tiny_mlp_act_floats(&f->density, 1) * N +
          (double)tiny_mlp_act_floats(&f->color, 1) * N;                               /* field forward */
    fl += N * (3 * E + E + G + cin + 3);                                               /* field backward */
    double s1 = (double)tiny_mlp_scratch_floats(&f->density, 1), s2 = (double)tiny_mlp_scratch_floats(&f->color, 1);
    return fl + s1 + s2; /* one scratch each: the backward's two halves (hash_field_backward_local) */
}

/* floats of the model's training render work for R rays */
static double render_work_floats(const Model *m, double R) {
    return m->has_hash ? hash_render_floats(&m->rs, R) : mlp_render_floats(&m->rs, R);
}

double mem_render_work_bytes(const Model *m, int R) { return sizeof(real) * render_work_floats(m, R); }

void mem_estimate_train(const Model *m, const Scene *s, int N_rand, int netchunk, int threads, MemEstimate *e) {
    memset(e, 0, sizeof *e);
    const double rs = sizeof(real), HW = (double)s->H * s->W, B = N_rand;
    e->images = (double)s->n * HW * 3 * sizeof(float);
    e->pool = 2 * (double)s->n_train * HW * sizeof(long long) + B * (sizeof(int) + 5 * rs);
    e->params = 4 * (double)m->ps.total * rs;

    /* step_work_alloc: the batch is rendered in chunks of px_chunk pixels x P rays */
    const int P = blur_rays_per_pixel_max(&m->blur);
    int Ri, pxi;
    step_chunk_size(m, N_rand, netchunk > 0 ? netchunk : 65536, &Ri, &pxi);
    const double px = pxi, BP = B * P, C3 = px * 3;
    double f = 0;
    f += (double)blur_act_floats(&m->blur, (int)B) + BP * 14; /* activations; rays, weights and their gradients */
    f += C3 * 8 + 2.0 * tonemap_act_floats(&m->tm, 3) * px + B * 6;
    f += C3 * 16 + px * 2 + 4.0 * tonemap_act_floats(&m->tm, 3) * px; /* the paired estimates' buffers */
    /* the chunks rendered at once, each with its rays' buffers and render work */
    const int nw = step_chunk_works(m, N_rand, netchunk > 0 ? netchunk : 65536, threads);
    const double Rc = step_chunk_rays_max(m, N_rand, netchunk > 0 ? netchunk : 65536);
    f += nw * (Rc * 18 + render_work_floats(m, Rc));
    if (m->shake.patches > 0) {
        /* shake_step.c: a render work of Rc rays per Rc sharp rays, all at once; the
         * sharp grids counted with 8 px of path around each patch (they grow with
         * longer paths), the lookups and the Gauss-Newton buffers */
        const double S = m->shake.size, nb = m->shake.patches * S * S, rays = m->shake.patches * (S + 16) * (S + 16);
        const double works = ceil(rays / Rc);
        f += works * render_work_floats(m, Rc) +
             rays * (m->shake.edge > 0 ? 21 : 18) + nb * (27 + tonemap_act_floats(&m->tm, 3)) +
             nb * m->shake.exposures * 3;
    }
    e->step = f * rs;

    double x = 64 * MIB + (threads > 0 ? threads : 1) * 16 * MIB; /* program, OpenBLAS buffers, thread stacks */
    if (m->has_hash) {
        const double cells = (double)m->occ.res * m->occ.res * m->occ.res;
        x += cells * (sizeof(float) + 2) + cells / 8 + 65536.0 * (3 * rs + rs + 4);
        const HashField *hf = &m->field;
        x += 65536.0 * rs * (3 + hf->grid.out_dim + hf->geo_dim + hf->color.in + 3 +
                             (double)tiny_mlp_act_floats(&hf->density, 1) + (double)tiny_mlp_act_floats(&hf->color, 1));
    }
    /* the test views' renders (render_image_until): on the hash backbone a
     * work per thread, on the mlp backbone one; each with its tone-curve work
     * (the works count their training buffers too: an upper bound) */
    const RenderSetup ts = model_test_setup(m);
    const int Rr = render_chunk_rays(&ts), Tr = m->has_hash && threads > 1 ? threads : 1;
    x += Tr * rs * ((m->has_hash ? hash_render_floats(&ts, Rr) : mlp_render_floats(&ts, Rr)) +
                    (double)tonemap_act_floats(&m->tm, 3 * RENDER_CHUNK_MAX) + 1);
    /* and their images (experiment_eval_test, experiment_render_views): the test
     * views' colours, one view's colour, depth and depth colours */
    x += ((double)s->n_test * 3 + 7) * HW * sizeof(float);
    e->extra = x;
    e->total = e->images + e->pool + e->params + e->step + e->extra;
}

/* "Key:   123 kB" of /proc/meminfo, in bytes; -1 if absent. */
static double meminfo(const char *key) {
    FILE *f = fopen("/proc/meminfo", "r");
    if (!f) return -1;
    char line[256];
    double v = -1;
    size_t n = strlen(key);
    while (fgets(line, sizeof line, f))
        if (!strncmp(line, key, n) && line[n] == ':') {
            v = strtod(line + n + 1, NULL) * 1024.0;
            break;
        }
    fclose(f);
    return v;
}

/* A number of bytes in a one-line file; -1 if absent or "max" (no limit). */
static double file_bytes(const char *path) {
    FILE *f = fopen(path, "r");
    if (!f) return -1;
    char buf[64] = {0};
    double v = -1;
    if (fgets(buf, sizeof buf, f) && buf[0] >= '0' && buf[0] <= '9') v = strtod(buf, NULL);
    fclose(f);
    return v;
}

double mem_available_bytes(void) {
    const char *hook = getenv("DN_MEM_AVAILABLE_MIB");
    if (hook && *hook) return strtod(hook, NULL) * MIB;
    double avail = meminfo("MemAvailable");
    double lim = file_bytes("/sys/fs/cgroup/memory.max"), used = file_bytes("/sys/fs/cgroup/memory.current");
    if (lim < 0) { /* cgroup v1; an unlimited one reports a huge number */
        lim = file_bytes("/sys/fs/cgroup/memory/memory.limit_in_bytes");
        used = file_bytes("/sys/fs/cgroup/memory/memory.usage_in_bytes");
        if (lim > 1e18) lim = -1;
    }
    if (lim > 0) {
        double room = lim - (used > 0 ? used : 0);
        if (room < 0) room = 0;
        if (avail < 0 || room < avail) avail = room;
    }
    return avail;
}
