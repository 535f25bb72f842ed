#include "../core/mem.h"
#include "hash_render.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "../core/rng.h"
#include "../model/sh.h"
#include "occgrid.h"
#include "proposal.h"
#include "rays.h"

#define T_STOP 1e-4
/* Inference marches in rounds of this many samples per live ray, so the field
 * is not evaluated behind surfaces (training needs every kept sample's
 * activations for the backward pass and evaluates them in one batch). */
#define INFER_SEGMENT 16

/* Training probe: rounds of this many density-only samples per live ray find
 * where each ray's transmittance falls under T_STOP (see probe_truncate). */
#define PROBE_SEGMENT 16
/* ... on the rays whose optical depth the occupancy grid puts above ln(1 / T_STOP) */
#define PROBE_DEPTH 9.2103

/* Opacity of sample k of a ray of `end` samples: when the ray ends with NDC's
 * far-end sample (far = 1) that one is opaque, the published infinite last
 * interval; otherwise 1 - exp(-sigma dt |d|). */
static inline real sample_alpha(int far, int k, int end, real sigma, real dt, real len) {
    return (far && k == end - 1) ? (real)1 : (real)(1.0 - exp(-(double)sigma * dt * len));
}

/* |d| of a ray's (NDC) direction, in double */
static inline double dir_len(const real *dn) {
    return sqrt((double)dn[0] * dn[0] + (double)dn[1] * dn[1] + (double)dn[2] * dn[2]);
}

int hash_render_alloc(RenderWork *w, const RenderSetup *s, int R, int for_training) {
    memset(w, 0, sizeof *w);
    HashRenderWork *h = calloc(1, sizeof *h);
    if (!h) return -1;
    w->hw = h;
    w->R = R;
    const HashField *f = s->hash;
    double span = s->far - s->near;
    h->R = R;
    /* the proposal's fine samples and NDC's far-end one, or every marched step */
    h->per_ray = s->prop ? s->prop_fine + 2 : (int)ceil(span / s->march_step) + 2;
    h->P0 = s->prop ? s->prop_samples : 0;
    h->N = R * h->per_ray;
    size_t N = (size_t)h->N, SD = (size_t)f->sh_dim;
    h->count = calloc(R, sizeof(int));
    h->used = calloc(R, sizeof(int));
    h->off = calloc(R + 1, sizeof(int));
    h->far = calloc(R, sizeof(unsigned char));
    h->probe = calloc(R, sizeof(unsigned char));
    if (!h->count || !h->used || !h->off || !h->far || !h->probe) goto fail;
#define A(fl, k) if (!(fl = dn_alloc_real(k))) goto fail
    A(w->v, (size_t)R * 3); A(w->on, (size_t)R * 3); A(w->dn, (size_t)R * 3);
    A(w->rgb_c, (size_t)R * 3); A(w->depth_c, R); A(w->acc_c, R);
    A(h->t, N); A(h->dts, N); A(h->pts, N * 3); A(h->sh_s, N * SD); A(h->sigma, N); A(h->rgb, N * 3);
    A(h->sh, (size_t)R * SD); A(h->ray_T, R);
    if (for_training) {
        A(h->noise, N); A(h->dist, R); A(h->dsigma, N); A(h->drgb, N * 3); A(h->dpts, N * 3); A(h->dsh_s, N * SD); A(h->dsh, (size_t)R * SD);
        A(w->don, (size_t)R * 3); A(w->ddn, (size_t)R * 3);
    } else { /* the inference rounds' (forward_segmented) */
        A(h->wk, N);
        if (!(h->coff = calloc(R + 1, sizeof(int))) || !(h->rows = calloc(N, sizeof(int)))) goto fail;
    }
    if (s->prop) {
        const size_t NP = (size_t)R * h->P0;
        A(h->p_pts, NP * 3); A(h->p_sigma, NP); A(h->p_w, NP);
        if (for_training) {
            A(h->p_dw, NP); A(h->p_ds, NP); A(h->wf, N); A(h->il, R);
        }
        if (prop_field_work_alloc(&h->pw, s->prop, (int)NP, for_training) != 0) goto fail;
    }
#undef A
    if (hash_field_work_alloc(&h->fw, f, h->N, for_training) != 0) goto fail;
    return 0;
fail:
    hash_render_free(w);
    return -1;
}

void hash_render_free(RenderWork *w) {
    HashRenderWork *h = w->hw;
    if (h) {
        free(h->count);
        free(h->used);
        free(h->off);
        free(h->far);
        free(h->probe);
        free(h->coff);
        free(h->rows);
        real *p[] = {h->t,    h->dts,  h->pts,   h->sh_s, h->sigma, h->rgb,  h->dsigma, h->drgb, h->dpts,
                     h->dsh_s, h->sh,  h->dsh,  h->ray_T, h->noise, h->dist, h->wk,     h->p_pts, h->p_sigma,
                     h->p_w,   h->p_dw, h->p_ds, h->wf,    h->il};
        for (size_t i = 0; i < sizeof p / sizeof p[0]; i++) free(p[i]);
        hash_field_work_free(&h->fw);
        prop_field_work_free(&h->pw);
        free(h);
    }
    real *q[] = {w->v, w->on, w->dn, w->rgb_c, w->depth_c, w->acc_c, w->don, w->ddn};
    for (size_t i = 0; i < sizeof q / sizeof q[0]; i++) free(q[i]);
    memset(w, 0, sizeof *w);
}

/* One round of the inference forward or the training probe: up to seg of each
 * live ray's next samples (from cur = h->used) get their offsets in h->off and
 * their positions in h->pts; a ray is live while its transmittance is at least
 * T_STOP and it has samples left. The probe only takes marked rays (h->probe)
 * and never their far-end sample (opaque by definition). Returns the count. */
static int round_begin(RenderWork *w, int nr, int seg, int probing) {
    HashRenderWork *h = w->hw;
    const int K = h->per_ray, *cur = h->used;
    h->off[0] = 0;
    for (int r = 0; r < nr; r++) {
        const int live = h->ray_T[r] >= (real)T_STOP && (!probing || h->probe[r]);
        const int left = live ? h->count[r] - (probing ? h->far[r] : 0) - cur[r] : 0;
        h->off[r + 1] = h->off[r] + (left < seg ? left : seg);
    }
    const int n = h->off[nr];
    if (n == 0) return 0;
#pragma omp parallel for schedule(dynamic, 16)
    for (int r = 0; r < nr; r++) {
        const real *on = w->on + 3 * r, *dn = w->dn + 3 * r;
        for (int q = h->off[r]; q < h->off[r + 1]; q++) {
            real t = h->t[(size_t)r * K + cur[r] + (q - h->off[r])];
            for (int c = 0; c < 3; c++) h->pts[3 * (size_t)q + c] = on[c] + t * dn[c];
        }
    }
    return n;
}

/* Inference: the same samples and arithmetic as the one-batch path below, in
 * rounds of INFER_SEGMENT samples per live ray; a ray leaves once its
 * transmittance falls under T_STOP or its samples run out. Each round takes
 * the densities first, and the colour only of the samples composited (not of
 * those behind the point where the ray turned opaque). */
static void forward_segmented(const RenderSetup *s, const real *P, RenderWork *w, int nr) {
    HashRenderWork *h = w->hw;
    const HashField *f = s->hash;
    const int SD = f->sh_dim, K = h->per_ray;
    int *cur = h->used; /* samples composited so far */
    for (int r = 0; r < nr; r++) {
        cur[r] = 0;
        h->ray_T[r] = 1;
        w->rgb_c[3 * r] = w->rgb_c[3 * r + 1] = w->rgb_c[3 * r + 2] = 0;
        w->depth_c[r] = w->acc_c[r] = 0;
    }
    h->total = 0;
    for (;;) {
        const int n = round_begin(w, nr, INFER_SEGMENT, 0);
        if (n == 0) break;
        h->total += n;
        hash_field_forward_density(f, P, &h->fw, h->pts, n, NULL, h->sigma, 0);
        /* weights, depth and opacity in compositing order; coff[r + 1]: this round's
         * samples of ray r up to and including the one that made it opaque */
#pragma omp parallel for schedule(dynamic, 16)
        for (int r = 0; r < nr; r++) {
            const real *dn = w->dn + 3 * r;
            const real len = (real)dir_len(dn);
            real T = h->ray_T[r];
            const int end = h->count[r];
            int q = h->off[r];
            for (; q < h->off[r + 1]; q++) {
                const int k = cur[r]++;
                real alpha = sample_alpha(h->far[r], k, end, h->sigma[q], h->dts[(size_t)r * K + k], len);
                real wk = alpha * T;
                h->wk[q] = wk;
                w->depth_c[r] += wk * h->t[(size_t)r * K + k];
                w->acc_c[r] += wk;
                T *= 1 - alpha;
                if (T < (real)T_STOP) {
                    q++;
                    break;
                }
            }
            h->coff[r + 1] = q - h->off[r];
            h->ray_T[r] = T;
        }
        /* counts -> each ray's first colour row */
        h->coff[0] = 0;
        for (int r = 0; r < nr; r++) h->coff[r + 1] += h->coff[r];
        const int m = h->coff[nr];
#pragma omp parallel for schedule(dynamic, 16)
        for (int r = 0; r < nr; r++)
            for (int i = 0; i < h->coff[r + 1] - h->coff[r]; i++) {
                const int j = h->coff[r] + i;
                h->rows[j] = h->off[r] + i;
                memcpy(h->sh_s + (size_t)j * SD, h->sh + (size_t)r * SD, sizeof(real) * SD);
            }
        hash_field_forward_color(f, P, &h->fw, h->rows, m, h->sh_s, SD, h->rgb);
#pragma omp parallel for schedule(dynamic, 16)
        for (int r = 0; r < nr; r++) {
            real *rgb = w->rgb_c + 3 * r;
            for (int i = 0; i < h->coff[r + 1] - h->coff[r]; i++) {
                const real wk = h->wk[h->off[r] + i];
                for (int c = 0; c < 3; c++) rgb[c] += wk * h->rgb[3 * (size_t)(h->coff[r] + i) + c];
            }
        }
    }
    if (s->vol.white_bkgd)
        for (int r = 0; r < nr; r++)
            for (int c = 0; c < 3; c++) w->rgb_c[3 * r + c] += 1 - w->acc_c[r];
}

/* The published raw density noise of kept sample k of ray r (training). */
static inline real sample_noise(const RenderSetup *s, const RenderRng *rng, int r, int k) {
    const uint64_t id = (uint64_t)(rng->ray_base + r) * 2;
    return (real)(s->raw_noise_std * rng_normal(rng->seed, RNG_STREAM_NOISE + rng->step, id * 65536u + (uint64_t)k));
}

/* Training: the samples behind the point where a ray's transmittance falls
 * under T_STOP carry weights < T_STOP and nearly no gradient, but cost a full
 * forward and backward each. Density-only rounds of PROBE_SEGMENT samples per
 * live ray (the same density and noise as the training forward) find that
 * point, and each ray's kept samples are cut after it (it loses its far-end
 * sample then: the ray is opaque before it). Rays that never get there keep
 * all their samples, so the result is the full one up to weights < T_STOP.
 * Only the rays marked in h->probe (the grid expects them to turn opaque) are
 * probed: a hazy field would pay for the probe and save nothing.
 * Runs on the per-ray slots of step 1 (before compaction). */
static void probe_truncate(const RenderSetup *s, const real *P, RenderWork *w, int nr, const RenderRng *rng) {
    HashRenderWork *h = w->hw;
    const int K = h->per_ray;
    const int noisy = rng && s->raw_noise_std > 0;
    int *cur = h->used;
    for (int r = 0; r < nr; r++) {
        cur[r] = 0;
        h->ray_T[r] = 1;
    }
    for (;;) {
        const int n = round_begin(w, nr, PROBE_SEGMENT, 1);
        if (n == 0) break;
        h->probe_total += n;
        hash_field_density(s->hash, P, &h->fw, h->pts, n, h->sigma);
#pragma omp parallel for schedule(dynamic, 16)
        for (int r = 0; r < nr; r++) {
            const real *dn = w->dn + 3 * r;
            const real len = (real)dir_len(dn);
            real T = h->ray_T[r];
            for (int q = h->off[r]; q < h->off[r + 1]; q++) {
                const int k = cur[r]++;
                real sg = h->sigma[q];
                if (noisy) sg = (real)((double)sg * exp((double)sample_noise(s, rng, r, k)));
                T *= (real)exp(-(double)sg * h->dts[(size_t)r * K + k] * len);
                if (T < (real)T_STOP) {
                    h->count[r] = k + 1;
                    h->far[r] = 0;
                    break;
                }
            }
            h->ray_T[r] = T;
        }
    }
}

void hash_render_forward(const RenderSetup *s, const real *P, RenderWork *w, int nr, const real *o, const real *d,
                         const RenderRng *rng) {
    HashRenderWork *h = w->hw;
    const HashField *f = s->hash;
    const int SD = f->sh_dim, K = h->per_ray;
    const real dt = (real)s->march_step, t0 = (real)s->near, t1 = (real)s->far;
    real lo[3], hi[3];
    for (int c = 0; c < 3; c++) {
        lo[c] = (real)f->lo[c];
        hi[c] = (real)f->hi[c];
    }
    /* 1: per ray: view direction, NDC, then its samples (depths and intervals
     * into a per-ray slot): marched, or placed by the proposal field (1b) */
    const int P0 = h->P0;
    const double D = P0 ? ((double)t1 - t0) / P0 : 0;
#pragma omp parallel for schedule(dynamic, 16)
    for (int r = 0; r < nr; r++) {
        const real *or_ = o + 3 * r, *dr = d + 3 * r;
        normalize3_forward(dr, w->v + 3 * r);
        sh_forward(w->v + 3 * r, 1, f->sh_degree, h->sh + (size_t)r * SD, SD);
        if (s->ndc) {
            ndc_forward(s->H, s->W, s->focal, 1.0, or_, dr, w->on + 3 * r, w->dn + 3 * r);
        } else {
            memcpy(w->on + 3 * r, or_, 3 * sizeof(real));
            memcpy(w->dn + 3 * r, dr, 3 * sizeof(real));
        }
        real jit = (rng && s->perturb) ? (real)rng_uniform(rng->seed, RNG_STREAM_PERTURB + rng->step,
                                                           (uint64_t)(rng->ray_base + r))
                                       : (real)0.5;
        real *tr = h->t + (size_t)r * K, *dtr = h->dts + (size_t)r * K;
        if (s->prop) { /* one point per proposal bin, at the ray's jitter */
            const real *on = w->on + 3 * r, *dn = w->dn + 3 * r;
            real *pp = h->p_pts + (size_t)r * P0 * 3;
            for (int i = 0; i < P0; i++) {
                const real ti = (real)(t0 + (i + jit) * D);
                for (int c = 0; c < 3; c++) pp[3 * i + c] = on[c] + ti * dn[c];
            }
            continue;
        }
        int c = occgrid_march(s->occ, w->on + 3 * r, w->dn + 3 * r, lo, hi, t0, t1 - dt, dt, jit, tr, K - 1);
        for (int k = 0; k < c; k++) dtr[k] = dt;
        h->count[r] = c;
    }
    /* 1b: the proposal's densities and weights over its bins, then prop_fine
     * intervals from their histogram (stratified in training) */
    if (s->prop) {
        prop_field_forward(s->prop, P, &h->pw, h->p_pts, nr * P0, h->p_sigma);
#pragma omp parallel for schedule(dynamic, 16)
        for (int r = 0; r < nr; r++) {
            const real *dn = w->dn + 3 * r;
            const real len = (real)dir_len(dn);
            real *pw = h->p_w + (size_t)r * P0;
            prop_weights(h->p_sigma + (size_t)r * P0, P0, (real)(D * len), pw);
            const double ju = (rng && s->perturb) ? rng_uniform(rng->seed, RNG_STREAM_PDF + rng->step,
                                                                (uint64_t)(rng->ray_base + r))
                                                  : 0.5;
            prop_resample(pw, P0, s->prop_padding, t0, t1, s->prop_fine, ju, h->t + (size_t)r * K, h->dts + (size_t)r * K);
            h->count[r] = s->prop_fine;
        }
    }
    /* 1c: per ray: NDC's far-end sample, the near-plane mask, the probe's choice */
#pragma omp parallel for schedule(dynamic, 16)
    for (int r = 0; r < nr; r++) {
        real *tr = h->t + (size_t)r * K, *dtr = h->dts + (size_t)r * K;
        int c = h->count[r];
        /* Forward-facing (NDC): a last sample at the far end with alpha 1, as the
         * published renderer's infinite last interval. In a box there is nothing
         * behind the far end: no such sample, so the background (white_bkgd) shows. */
        if (s->ndc) {
            tr[c] = t1;
            dtr[c++] = 0;
        }
        h->far[r] = (unsigned char)(s->ndc != 0);
        /* render_rmnearplane (test views): the published mask z[i+1] > rmnear zeroes
         * the density of the samples next to the near plane; here those samples
         * are dropped (the far-end sample stays) */
        if (s->vol.rmnear > 0) {
            int drop = 0;
            while (drop < c - (s->ndc ? 1 : 0) && tr[drop] + dtr[drop] <= s->vol.rmnear) drop++;
            if (drop) {
                memmove(tr, tr + drop, sizeof(real) * (size_t)(c - drop));
                memmove(dtr, dtr + drop, sizeof(real) * (size_t)(c - drop));
            }
            c -= drop;
        }
        h->count[r] = c;
        /* train_early_stop: probe only the rays the grid expects to turn opaque
         * (its EMA is a running max, so it rather overestimates) */
        if (s->prop) { /* ... or, with a proposal field, its optical depth (it bounds the field's weights) */
            const real *dn = w->dn + 3 * r, *ps = h->p_sigma + (size_t)r * P0;
            double depth = 0;
            for (int i = 0; i < P0; i++) depth += ps[i];
            depth *= D * dir_len(dn);
            h->probe[r] = h->dsigma && s->train_early_stop && depth > PROBE_DEPTH;
        } else {
            h->probe[r] = h->dsigma && s->train_early_stop && s->occ &&
                          occgrid_thickness(s->occ, w->on + 3 * r, w->dn + 3 * r, lo, hi, tr, c - h->far[r]) >
                              PROBE_DEPTH;
        }
    }
    if (!h->dsigma) {
        forward_segmented(s, P, w, nr);
        return;
    }
    h->probe_total = 0;
    if (s->train_early_stop) probe_truncate(s, P, w, nr, rng);
    /* 2: compact the per-ray slots into one batch */
    h->off[0] = 0;
    for (int r = 0; r < nr; r++) h->off[r + 1] = h->off[r] + h->count[r];
    const int n = h->off[nr];
    h->total = n;
    /* Left to right: ray r goes to [off[r], off[r+1]) with off[r+1] <= (r+1) K, the
     * first slot of the rays not yet moved, so no unread sample is overwritten
     * (memmove handles a ray's overlap with its own slot). */
    for (int r = 0; r < nr; r++)
        if (h->off[r] != r * K) {
            memmove(h->t + h->off[r], h->t + (size_t)r * K, sizeof(real) * h->count[r]);
            memmove(h->dts + h->off[r], h->dts + (size_t)r * K, sizeof(real) * h->count[r]);
        }
#pragma omp parallel for schedule(dynamic, 16)
    for (int r = 0; r < nr; r++) {
        const real *on = w->on + 3 * r, *dn = w->dn + 3 * r;
        for (int k = h->off[r]; k < h->off[r + 1]; k++) {
            for (int c = 0; c < 3; c++) h->pts[3 * (size_t)k + c] = on[c] + h->t[k] * dn[c];
            memcpy(h->sh_s + (size_t)k * SD, h->sh + (size_t)r * SD, sizeof(real) * SD);
        }
    }
    /* 3: the field on every kept sample, with the published raw density noise
     * in training (drawn per ray and marched sample, as the mlp renderer's) */
    const real *noise = NULL;
    if (rng && s->raw_noise_std > 0) {
#pragma omp parallel for schedule(dynamic, 16)
        for (int r = 0; r < nr; r++)
            for (int k = h->off[r]; k < h->off[r + 1]; k++) h->noise[k] = sample_noise(s, rng, r, k - h->off[r]);
        noise = h->noise;
    }
    hash_field_forward(f, P, &h->fw, h->pts, n, h->sh_s, SD, noise, h->sigma, h->rgb, h->dsigma && w->need_ray_grad);
    /* 4: composite front to back */
#pragma omp parallel for schedule(dynamic, 16)
    for (int r = 0; r < nr; r++) {
        const real *dn = w->dn + 3 * r;
        const real len = (real)dir_len(dn);
        real T = 1, acc = 0, rgb[3] = {0, 0, 0}, depth = 0;
        int k = h->off[r], end = h->off[r + 1];
        for (; k < end; k++) {
            real alpha = sample_alpha(h->far[r], k, end, h->sigma[k], h->dts[k], len);
            real wk = alpha * T;
            for (int c = 0; c < 3; c++) rgb[c] += wk * h->rgb[3 * (size_t)k + c];
            depth += wk * h->t[k];
            acc += wk;
            T *= 1 - alpha;
            if (T < (real)T_STOP) {
                k++;
                break;
            }
        }
        h->used[r] = k - h->off[r];
        h->ray_T[r] = T;
        for (int c = 0; c < 3; c++) w->rgb_c[3 * r + c] = rgb[c] + (s->vol.white_bkgd ? 1 - acc : 0);
        w->depth_c[r] = depth;
        w->acc_c[r] = acc;
    }
}

void hash_render_distortion(const RenderSetup *s, const RenderWork *w, int nr, real *out) {
    const HashRenderWork *h = w->hw;
    const real inv = (real)(1.0 / (s->far - s->near)), t0 = (real)s->near;
    for (int r = 0; r < nr; r++) {
        const real *dn = w->dn + 3 * r;
        const real len = (real)dir_len(dn);
        const int k0 = h->off[r], end = h->off[r + 1], ku = k0 + h->used[r];
        double T = 1, W = 0, MW = 0, L = 0;
        for (int k = k0; k < ku; k++) {
            const double alpha = sample_alpha(h->far[r], k, end, h->sigma[k], h->dts[k], len), wk = T * alpha;
            const double m = (h->t[k] - t0) * inv, sk = (h->far[r] && k == end - 1) ? 0 : h->dts[k] * inv;
            L += 2 * wk * (m * W - MW) + wk * wk * sk / 3;
            W += wk;
            MW += wk * m;
            T *= 1 - alpha;
        }
        out[r] = (real)L;
    }
}

/* The interlevel loss of each ray of the last forward into the proposal
 * field: the field's weights of the composited samples (held constant; NDC's
 * far-end sample has no interval and is left out) against the proposal's. */
static void prop_backward_local(const RenderSetup *s, const real *P, RenderWork *w, int nr) {
    HashRenderWork *h = w->hw;
    const int P0 = h->P0;
    const double t0 = s->near, t1 = s->far;
    const real scale = w->prop_scale;
    const double D = (t1 - t0) / P0;
#pragma omp parallel for schedule(dynamic, 16)
    for (int r = 0; r < nr; r++) {
        const real *dn = w->dn + 3 * r;
        const real len = (real)dir_len(dn);
        const int k0 = h->off[r], end = h->off[r + 1], ku = k0 + h->used[r];
        int n = 0;
        real T = 1;
        for (int k = k0; k < ku; k++) {
            const real a = sample_alpha(h->far[r], k, end, h->sigma[k], h->dts[k], len);
            if (!(h->far[r] && k == end - 1)) n++;
            h->wf[k] = T * a;
            T *= 1 - a;
        }
        real *dw = h->p_dw + (size_t)r * P0;
        memset(dw, 0, sizeof(real) * (size_t)P0);
        h->il[r] = (real)prop_interlevel(h->t + k0, h->dts + k0, h->wf + k0, n, h->p_w + (size_t)r * P0, P0, t0, t1,
                                         scale, dw);
        /* the bin length x |d| exactly as the forward's prop_weights had it */
        prop_weights_backward(h->p_sigma + (size_t)r * P0, P0, (real)(D * len), dw, h->p_ds + (size_t)r * P0);
    }
    prop_field_backward_local(s->prop, P, &h->pw, nr * P0, h->p_ds);
}

void hash_render_backward_local(const RenderSetup *s, const real *P, RenderWork *w, int nr, const real *drgb,
                                int ray_grad) {
    HashRenderWork *h = w->hw;
    const HashField *f = s->hash;
    const int SD = f->sh_dim, n = h->total;
    if (s->prop && w->prop_scale > 0) prop_backward_local(s, P, w, nr);
    /* 1: compositing backward per ray, without divisions:
     * rgb = sum_k T_k a_k c_k; d rgb / d a_k = T_k (c_k - A_k), A_k = colour of the
     * samples after k as seen with unit transmittance (A_k = a_{k+1} c_{k+1} + (1 - a_{k+1}) A_{k+1}). */
#pragma omp parallel for schedule(dynamic, 16)
    for (int r = 0; r < nr; r++) {
        const real *dn = w->dn + 3 * r;
        const real len = (real)dir_len(dn);
        const int k0 = h->off[r], end = h->off[r + 1], ku = k0 + h->used[r];
        const real *g = drgb + 3 * r;
        real dlen = 0;
        const real wb = s->vol.white_bkgd ? (real)1 : (real)0; /* white: rgb += 1 - sum w */
        /* forward transmittances again, then a reverse sweep */
        real A[3] = {0, 0, 0}, Aacc = 0;
        /* T_k for k in [k0, ku): recompute from the front, store in dsigma temporarily */
        real T = 1;
        /* distortion loss: total weight and weighted depth, then in the reverse sweep
         * d L / d w_k = 2 sum_j w_j |m_k - m_j| + 2/3 w_k s_k from the sums after k,
         * and d L / d a_k = T_k (g_k - G_k) with G_k = the g behind k seen with unit
         * transmittance (the colour's rule, g in place of c) */
        const real ds = w->dist_scale, inv = (real)(1.0 / (s->far - s->near)), t0 = (real)s->near;
        real Wt = 0, MWt = 0;
        for (int k = k0; k < ku; k++) {
            h->dsigma[k] = T;
            real alpha = sample_alpha(h->far[r], k, end, h->sigma[k], h->dts[k], len);
            if (ds > 0) {
                Wt += T * alpha;
                MWt += T * alpha * (h->t[k] - t0) * inv;
            }
            T *= 1 - alpha;
        }
        real SW = 0, SMW = 0, Gd = 0, Ld = 0;
        for (int k = ku - 1; k >= k0; k--) {
            real Tk = h->dsigma[k];
            int last = h->far[r] && k == end - 1;
            const real dt = h->dts[k];
            real alpha = sample_alpha(h->far[r], k, end, h->sigma[k], dt, len);
            const real *ck = h->rgb + 3 * (size_t)k;
            real da = 0;
            for (int c = 0; c < 3; c++) {
                da += g[c] * Tk * (ck[c] - A[c]);
                h->drgb[3 * (size_t)k + c] = g[c] * Tk * alpha;
            }
            da -= wb * (g[0] + g[1] + g[2]) * Tk * (1 - Aacc); /* d(1 - acc) / d a_k */
            if (ds > 0) {
                const real wk = Tk * alpha, m = (h->t[k] - t0) * inv, sk = last ? 0 : dt * inv;
                const real Wlt = Wt - wk - SW, MWlt = MWt - wk * m - SMW; /* sums before k */
                const real gk = 2 * (m * Wlt - MWlt + SMW - m * SW) + (real)(2.0 / 3.0) * wk * sk;
                Ld += 2 * wk * (m * Wlt - MWlt) + wk * wk * sk / 3;
                da += ds * Tk * (gk - Gd);
                Gd = alpha * gk + (1 - alpha) * Gd;
                SW += wk;
                SMW += wk * m;
            }
            for (int c = 0; c < 3; c++) A[c] = alpha * ck[c] + (1 - alpha) * A[c];
            Aacc = alpha + (1 - alpha) * Aacc;
            if (last) {
                h->dsigma[k] = 0;
            } else {
                real e = 1 - alpha; /* d a / d(sigma dt len) = exp(-x) */
                h->dsigma[k] = da * e * dt * len;
                dlen += da * e * h->sigma[k] * dt;
            }
        }
        for (int k = ku; k < end; k++) {
            h->dsigma[k] = 0;
            h->drgb[3 * (size_t)k] = h->drgb[3 * (size_t)k + 1] = h->drgb[3 * (size_t)k + 2] = 0;
        }
        if (ds > 0) h->dist[r] = Ld;
        real *ddn = w->ddn + 3 * r;
        for (int c = 0; c < 3; c++) ddn[c] = len > 0 ? dlen * dn[c] / len : 0;
    }
    /* 2: the field's MLPs */
    const int rays = ray_grad && w->need_ray_grad; /* the forward kept d features / d x only then */
    hash_field_backward_local(f, P, &h->fw, n, h->rgb, h->dsigma, h->drgb, rays ? h->dsh_s : NULL, SD);
}

void hash_render_backward_finish(const RenderSetup *s, const real *P, real *G, RenderWork *w, int nr, const real *o,
                                 const real *d, real *d_o, real *d_d) {
    HashRenderWork *h = w->hw;
    const HashField *f = s->hash;
    const int SD = f->sh_dim, n = h->total;
    if (s->prop && w->prop_scale > 0) prop_field_backward_finish(s->prop, P, G, &h->pw, nr * h->P0);
    /* 2b: the field's gradients into G, d positions */
    const int rays = (d_o || d_d) && w->need_ray_grad;
    hash_field_backward_finish(f, P, G, &h->fw, n, rays ? h->dpts : NULL);
    if (!rays) {
        if (d_o) memset(d_o, 0, sizeof(real) * 3 * (size_t)nr);
        if (d_d) memset(d_d, 0, sizeof(real) * 3 * (size_t)nr);
        return;
    }
    /* 3: per ray: positions -> NDC origin/direction; SH -> view direction */
#pragma omp parallel for schedule(dynamic, 16)
    for (int r = 0; r < nr; r++) {
        real don[3] = {0, 0, 0}, *ddn = w->ddn + 3 * r;
        real dshr[64];
        for (int j = 0; j < SD; j++) dshr[j] = 0;
        for (int k = h->off[r]; k < h->off[r + 1]; k++) {
            for (int c = 0; c < 3; c++) {
                real gp = h->dpts[3 * (size_t)k + c];
                don[c] += gp;
                ddn[c] += h->t[k] * gp;
            }
            for (int j = 0; j < SD; j++) dshr[j] += h->dsh_s[(size_t)k * SD + j];
        }
        real go[3] = {0, 0, 0}, gd[3] = {0, 0, 0};
        if (s->ndc) {
            ndc_backward(s->H, s->W, s->focal, 1.0, o + 3 * r, d + 3 * r, don, ddn, go, gd);
        } else {
            for (int c = 0; c < 3; c++) {
                go[c] = don[c];
                gd[c] = ddn[c];
            }
        }
        real dv[3] = {0, 0, 0};
        sh_backward(w->v + 3 * r, 1, f->sh_degree, dshr, SD, dv);
        normalize3_backward(d + 3 * r, dv, gd);
        for (int c = 0; c < 3; c++) {
            if (d_o) d_o[3 * r + c] = go[c];
            if (d_d) d_d[3 * r + c] = gd[c];
        }
    }
}

void hash_render_backward(const RenderSetup *s, const real *P, real *G, RenderWork *w, int nr, const real *o,
                          const real *d, const real *drgb, real *d_o, real *d_d) {
    hash_render_backward_local(s, P, w, nr, drgb, d_o || d_d);
    hash_render_backward_finish(s, P, G, w, nr, o, d, d_o, d_d);
}
