#include "../core/mem.h"
#include "render_rays.h"
#include <stdlib.h>
#include <string.h>
#include "../core/rng.h"
#include "../model/embed.h"
#include "hash_render.h"
#include "rays.h"
#include "sample.h"

static int pass_samples(const RenderSetup *s) { return s->fine ? s->N_samples + s->N_importance : s->N_samples; }

int render_work_alloc(RenderWork *w, const RenderSetup *s, int R, int for_training) {
    if (s->hash) return hash_render_alloc(w, s, R, for_training);
    memset(w, 0, sizeof *w);
    int S = s->N_samples, Nf = pass_samples(s);
    int in_ch = embed_dim(3, s->multires);
    int vdim = s->use_viewdirs ? embed_dim(3, s->multires_views) : 0;
    size_t rows_c = (size_t)R * S, rows_f = (size_t)R * Nf;
    w->R = R;
    w->S = S;
    w->Nf = Nf;
    w->vdim = vdim;
    w->in_dim = in_ch + vdim;
    int umax = S > s->N_importance ? S : s->N_importance;
    int cs = volume_cache_floats(S), cf = volume_cache_floats(Nf);
#define A(field, n) if (!(w->field = dn_alloc_real(n))) goto fail
    A(v, (size_t)R * 3); A(on, (size_t)R * 3); A(dn, (size_t)R * 3);
    A(vemb, (size_t)R * (vdim ? vdim : 1));
    A(zc, rows_c); A(zf, rows_f); A(zs, (size_t)R * (s->N_importance ? s->N_importance : 1));
    A(pts, rows_f * 3);
    A(inp_c, rows_c * w->in_dim);
    A(act_c, nerf_mlp_act_floats(s->coarse, (int)rows_c));
    A(raw_c, rows_c * 4);
    A(cache_c, (size_t)R * cs);
    A(w_c, rows_c);
    A(noise_c, rows_c);
    A(u, (size_t)R * umax + (size_t)R * S); /* + mids for sample_pdf */
    A(rgb_c, (size_t)R * 3); A(depth_c, R); A(acc_c, R);
    if (s->fine) {
        A(inp_f, rows_f * w->in_dim);
        A(act_f, nerf_mlp_act_floats(s->fine, (int)rows_f));
        A(raw_f, rows_f * 4);
        A(cache_f, (size_t)R * cf);
        A(w_f, rows_f);
        A(noise_f, rows_f);
        A(rgb_f, (size_t)R * 3); A(depth_f, R); A(acc_f, R);
    }
    if (for_training) {
        size_t sc = nerf_mlp_scratch_floats(s->coarse, (int)rows_c);
        if (s->fine) {
            size_t sf = nerf_mlp_scratch_floats(s->fine, (int)rows_f);
            if (sf > sc) sc = sf;
        }
        A(draw, rows_f * 4);
        A(dinp, rows_f * w->in_dim);
        A(scratch, sc);
        A(dpts, rows_f * 3);
        A(dvemb_acc, (size_t)R * (vdim ? vdim : 1));
        A(don, (size_t)R * 3); A(ddn, (size_t)R * 3); A(dv, (size_t)R * 3);
    }
#undef A
    return 0;
fail:
    render_work_free(w);
    return -1;
}

void render_work_free(RenderWork *w) {
    if (w->hw) {
        hash_render_free(w);
        return;
    }
    real **f[] = {&w->v, &w->on, &w->dn, &w->vemb, &w->zc, &w->zf, &w->zs, &w->pts, &w->inp_c, &w->inp_f,
                  &w->act_c, &w->act_f, &w->raw_c, &w->raw_f, &w->cache_c, &w->cache_f, &w->w_c, &w->w_f,
                  &w->noise_c, &w->noise_f, &w->u, &w->rgb_c, &w->rgb_f, &w->depth_c, &w->depth_f,
                  &w->acc_c, &w->acc_f, &w->draw, &w->dinp, &w->scratch, &w->dpts, &w->dvemb_acc,
                  &w->don, &w->ddn, &w->dv};
    dn_free_reals(f, sizeof f / sizeof f[0]);
}

const real *render_final_rgb(const RenderSetup *s, const RenderWork *w) { return s->fine ? w->rgb_f : w->rgb_c; }
const real *render_final_depth(const RenderSetup *s, const RenderWork *w) {
    return s->fine ? w->depth_f : w->depth_c;
}

/* Sample positions o + z d for n depths, then their encoding and the ray's
 * view encoding into n MLP input rows. */
static void fill_inputs(const RenderSetup *s, const RenderWork *w, int r, const real *z, int n, real *inp) {
    const real *o = w->on + 3 * r, *d = w->dn + 3 * r;
    real *pts = w->pts + (size_t)r * w->Nf * 3;
    for (int i = 0; i < n; i++)
        for (int c = 0; c < 3; c++) pts[3 * i + c] = o[c] + d[c] * z[i];
    embed_forward(pts, 3, n, 3, s->multires, inp, w->in_dim);
    if (w->vdim) {
        int in_ch = w->in_dim - w->vdim;
        for (int i = 0; i < n; i++) memcpy(inp + (size_t)i * w->in_dim + in_ch, w->vemb + (size_t)r * w->vdim,
                                           w->vdim * sizeof(real));
    }
}

/* n uniforms of ray r for a training step (NULL: deterministic, no jitter). */
static real *ray_uniforms(const RenderSetup *s, const RenderRng *rng, uint64_t stream, int r, int n, real *u) {
    if (!rng || !s->perturb) return NULL;
    uint64_t id = (uint64_t)(rng->ray_base + r);
    for (int i = 0; i < n; i++) u[i] = (real)rng_uniform(rng->seed, stream + rng->step, id * 4096u + i);
    return u;
}

static const real *draw_noise(const RenderSetup *s, const RenderRng *rng, int r, int pass, int n, real *noise) {
    if (!rng || !(s->raw_noise_std > 0)) return NULL;
    uint64_t id = (uint64_t)(rng->ray_base + r) * 2 + (uint64_t)pass;
    for (int i = 0; i < n - 1; i++)
        noise[i] = (real)(s->raw_noise_std * rng_normal(rng->seed, RNG_STREAM_NOISE + rng->step, id * 4096u + i));
    return noise;
}

void render_forward(const RenderSetup *s, const real *P, RenderWork *w, int nr, const real *o, const real *d,
                    const RenderRng *rng) {
    const int S = s->N_samples, Nf = w->Nf, NI = s->N_importance;
    const int umax = S > NI ? S : NI;
    if (s->hash) {
        hash_render_forward(s, P, w, nr, o, d, rng);
        return;
    }
    w->noise_used = rng && s->raw_noise_std > 0;

#pragma omp parallel for schedule(static)
    for (int r = 0; r < nr; r++) {
        const real *or_ = o + 3 * r, *dr = d + 3 * r;
        if (w->vdim) {
            normalize3_forward(dr, w->v + 3 * r);
            embed_forward(w->v + 3 * r, 3, 1, 3, s->multires_views, w->vemb + (size_t)r * w->vdim, w->vdim);
        }
        if (s->ndc) {
            ndc_forward(s->H, s->W, s->focal, 1.0, or_, dr, w->on + 3 * r, w->dn + 3 * r);
        } else {
            memcpy(w->on + 3 * r, or_, 3 * sizeof(real));
            memcpy(w->dn + 3 * r, dr, 3 * sizeof(real));
        }
        real *u = ray_uniforms(s, rng, RNG_STREAM_PERTURB, r, S, w->u + (size_t)r * umax);
        real *z = w->zc + (size_t)r * S;
        sample_stratified(S, (real)s->near, (real)s->far, s->lindisp, u, z);
        fill_inputs(s, w, r, z, S, w->inp_c + (size_t)r * S * w->in_dim);
    }

    nerf_mlp_forward(s->coarse, P, w->inp_c, nr * S, w->act_c, w->raw_c);

    const int cs = volume_cache_floats(S);
#pragma omp parallel for schedule(static)
    for (int r = 0; r < nr; r++) {
        const real *noise = draw_noise(s, rng, r, 0, S, w->noise_c + (size_t)r * S);
        volume_forward(&s->vol, w->raw_c + (size_t)r * S * 4, w->zc + (size_t)r * S, w->dn + 3 * r, S, noise,
                       w->rgb_c + 3 * r, w->depth_c + r, w->acc_c + r, w->w_c + (size_t)r * S,
                       w->cache_c + (size_t)r * cs);
        if (!s->fine) continue;
        const real *zc = w->zc + (size_t)r * S;
        real *mids = w->u + (size_t)nr * umax + (size_t)r * S;
        for (int i = 0; i < S - 1; i++) mids[i] = (real)0.5 * (zc[i] + zc[i + 1]);
        /* published: det = (perturb == 0) */
        real *u = ray_uniforms(s, rng, RNG_STREAM_PDF, r, NI, w->u + (size_t)r * umax);
        real *zs = w->zs + (size_t)r * NI;
        sample_pdf(mids, w->w_c + (size_t)r * S + 1, S - 1, NI, u, zs);
        merge_sorted_union(zc, S, zs, NI, w->zf + (size_t)r * Nf);
        fill_inputs(s, w, r, w->zf + (size_t)r * Nf, Nf, w->inp_f + (size_t)r * Nf * w->in_dim);
    }
    if (!s->fine) return;

    nerf_mlp_forward(s->fine, P, w->inp_f, nr * Nf, w->act_f, w->raw_f);

    const int cf = volume_cache_floats(Nf);
#pragma omp parallel for schedule(static)
    for (int r = 0; r < nr; r++) {
        const real *noise = draw_noise(s, rng, r, 1, Nf, w->noise_f + (size_t)r * Nf);
        volume_forward(&s->vol, w->raw_f + (size_t)r * Nf * 4, w->zf + (size_t)r * Nf, w->dn + 3 * r, Nf, noise,
                       w->rgb_f + 3 * r, w->depth_f + r, w->acc_f + r, w->w_f + (size_t)r * Nf,
                       w->cache_f + (size_t)r * cf);
    }
}

/* Backward of one pass (coarse or fine) from d rgb: accumulates MLP gradients,
 * and per ray d(NDC origin), d(NDC direction) and d(view encoding). */
static void pass_backward(const RenderSetup *s, const NerfMlp *mlp, const real *P, real *G, RenderWork *w, int nr,
                          int n, const real *z, const real *raw, const real *noise_buf, const real *cache,
                          const real *inp, const real *act, const real *drgb, int has_noise) {
    const int cn = volume_cache_floats(n);
#pragma omp parallel for schedule(static)
    for (int r = 0; r < nr; r++) {
        volume_backward(&s->vol, raw + (size_t)r * n * 4, z + (size_t)r * n, w->dn + 3 * r, n,
                        has_noise ? noise_buf + (size_t)r * n : NULL, cache + (size_t)r * cn, drgb + 3 * r, 0, NULL,
                        w->draw + (size_t)r * n * 4, w->ddn + 3 * r);
    }
    nerf_mlp_backward(mlp, P, G, inp, nr * n, act, w->draw, w->dinp, w->scratch);
    const int in_ch = w->in_dim - w->vdim;
#pragma omp parallel for schedule(static)
    for (int r = 0; r < nr; r++) {
        const real *zr = z + (size_t)r * n;
        const real *on = w->on + 3 * r, *dn = w->dn + 3 * r;
        real *pts = w->pts + (size_t)r * w->Nf * 3;
        real *dpts = w->dpts + (size_t)r * w->Nf * 3;
        const real *dinp = w->dinp + (size_t)r * n * w->in_dim;
        for (int i = 0; i < n; i++)
            for (int c = 0; c < 3; c++) {
                pts[3 * i + c] = on[c] + dn[c] * zr[i];
                dpts[3 * i + c] = 0;
            }
        embed_backward(pts, 3, n, 3, s->multires, dinp, w->in_dim, dpts, 3);
        real *don = w->don + 3 * r, *ddn = w->ddn + 3 * r;
        for (int i = 0; i < n; i++)
            for (int c = 0; c < 3; c++) {
                don[c] += dpts[3 * i + c];
                ddn[c] += zr[i] * dpts[3 * i + c];
            }
        if (w->vdim) {
            real *dve = w->dvemb_acc + (size_t)r * w->vdim;
            for (int i = 0; i < n; i++)
                for (int k = 0; k < w->vdim; k++) dve[k] += dinp[(size_t)i * w->in_dim + in_ch + k];
        }
    }
}

int render_concurrent_chunks(const RenderSetup *s) { return s->hash != NULL; }

void render_backward_local(const RenderSetup *s, const real *P, real *G, RenderWork *w, int nr, const real *o,
                           const real *d, const real *drgb_final, const real *drgb_c, real *d_o, real *d_d) {
    if (s->hash)
        hash_render_backward_local(s, P, w, nr, drgb_final, d_o || d_d);
    else
        render_backward(s, P, G, w, nr, o, d, drgb_final, drgb_c, d_o, d_d);
}

void render_backward_finish(const RenderSetup *s, const real *P, real *G, RenderWork *w, int nr, const real *o,
                            const real *d, real *d_o, real *d_d) {
    if (s->hash) hash_render_backward_finish(s, P, G, w, nr, o, d, d_o, d_d);
}

void render_backward(const RenderSetup *s, const real *P, real *G, RenderWork *w, int nr, const real *o,
                     const real *d, const real *drgb_final, const real *drgb_c, real *d_o, real *d_d) {
    const int S = s->N_samples, Nf = w->Nf;
    const int noisy = w->noise_used;
    if (s->hash) {
        hash_render_backward(s, P, G, w, nr, o, d, drgb_final, d_o, d_d);
        return;
    }
    memset(w->don, 0, (size_t)nr * 3 * sizeof(real));
    memset(w->ddn, 0, (size_t)nr * 3 * sizeof(real));
    if (w->vdim) memset(w->dvemb_acc, 0, (size_t)nr * w->vdim * sizeof(real));
    if (s->fine) {
        pass_backward(s, s->fine, P, G, w, nr, Nf, w->zf, w->raw_f, w->noise_f, w->cache_f, w->inp_f, w->act_f,
                      drgb_final, noisy);
        pass_backward(s, s->coarse, P, G, w, nr, S, w->zc, w->raw_c, w->noise_c, w->cache_c, w->inp_c, w->act_c,
                      drgb_c, noisy);
    } else {
        pass_backward(s, s->coarse, P, G, w, nr, S, w->zc, w->raw_c, w->noise_c, w->cache_c, w->inp_c, w->act_c,
                      drgb_final, noisy);
    }
    if (!d_o && !d_d) return;
#pragma omp parallel for schedule(static)
    for (int r = 0; r < nr; r++) {
        real go[3] = {0, 0, 0}, gd[3] = {0, 0, 0};
        if (s->ndc) {
            ndc_backward(s->H, s->W, s->focal, 1.0, o + 3 * r, d + 3 * r, w->don + 3 * r, w->ddn + 3 * r, go, gd);
        } else {
            for (int c = 0; c < 3; c++) {
                go[c] = w->don[3 * r + c];
                gd[c] = w->ddn[3 * r + c];
            }
        }
        if (w->vdim) {
            real dv[3] = {0, 0, 0};
            embed_backward(w->v + 3 * r, 3, 1, 3, s->multires_views, w->dvemb_acc + (size_t)r * w->vdim, w->vdim, dv,
                           3);
            normalize3_backward(d + 3 * r, dv, gd);
        }
        for (int c = 0; c < 3; c++) {
            if (d_o) d_o[3 * r + c] = go[c];
            if (d_d) d_d[3 * r + c] = gd[c];
        }
    }
}
