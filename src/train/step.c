#include "../core/mem.h"
#include "step.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "../core/rng.h"
#include "../render/hash_render.h"
#ifdef _OPENMP
#include <omp.h>
#endif

void step_chunk_size(const Model *m, int Bmax, int netchunk, int *R, int *px_chunk) {
    /* a chunk holds at most R rays: px_chunk pixels of the model's first count
     * P0, fewer pixels once blur_samples_late raises it (train_step_grad) */
    const int P = blur_rays_per_pixel_max(&m->blur), P0 = blur_rays_per_pixel(&m->blur);
    const int spr = m->rs.N_samples + m->rs.N_importance;
    int rays = netchunk / (spr > 0 ? spr : 1);
    if (rays < P) rays = P;
    *R = (rays / P < Bmax ? rays / P : Bmax) * P;
    *px_chunk = *R / P0 < Bmax ? *R / P0 : Bmax;
}

/* Where chunks run concurrently the batch is cut into a multiple of this many
 * chunks of equal size, whatever the thread count: the chunks, and so the order
 * in which their gradients are added, and so the bits, do not depend on it. */
#define STEP_CHUNK_MULT 4

/* Pixels per chunk of a batch of B with Pk rays per pixel (train_step_grad's
 * rule): at most R / Pk and px_chunk, even for diff_loss's pairs; where chunks
 * run concurrently, a multiple of STEP_CHUNK_MULT chunks of equal size. */
static int chunk_pixels(int R, int px_chunk, int B, int Pk, int use_diff, int concurrent) {
    int chunk = R / Pk < px_chunk ? R / Pk : px_chunk;
    if (chunk < 1) chunk = 1;
    if (use_diff && chunk >= 2) chunk &= ~1;
    if (concurrent) {
        int nch = (B + chunk - 1) / chunk;
        nch = (nch + STEP_CHUNK_MULT - 1) / STEP_CHUNK_MULT * STEP_CHUNK_MULT;
        int c2 = (B + nch - 1) / nch;
        if (use_diff && c2 >= 2) c2 = (c2 + 1) & ~1; /* even, and still <= chunk (even) */
        chunk = c2 < chunk ? c2 : chunk;
    }
    return chunk;
}

int step_chunk_rays_max(const Model *m, int Bmax, int netchunk) {
    int R, px;
    step_chunk_size(m, Bmax, netchunk, &R, &px);
    const int P = blur_rays_per_pixel_max(&m->blur), conc = render_concurrent_chunks(&m->rs);
    int most = 1;
    for (int diff = 0; diff <= (m->diff_loss > 0); diff++)
        for (int Pk = 1; Pk <= P; Pk++)
            for (int B = 1; B <= Bmax; B++) {
                const int c = chunk_pixels(R, px, B, Pk, diff && B >= 2, conc), n = B < c ? B : c;
                if (n * Pk > most) most = n * Pk;
            }
    return most < R ? most : R;
}

int step_chunk_works(const Model *m, int Bmax, int netchunk, int threads) {
    if (!render_concurrent_chunks(&m->rs) || threads < 2) return 1;
    int R, px;
    step_chunk_size(m, Bmax, netchunk, &R, &px);
    /* chunks of a batch at most: the full batch at the most rays per pixel */
    const int c = chunk_pixels(R, px, Bmax, blur_rays_per_pixel_max(&m->blur), 0, 1), most = (Bmax + c - 1) / c;
    /* up to two per thread at once: a thread that has its core takes the next
     * chunk of one that was preempted instead of waiting for it */
    return most < 2 * threads ? most : 2 * threads;
}

int step_work_alloc(StepWork *w, const Model *m, int Bmax, int netchunk) {
    memset(w, 0, sizeof *w);
    const int P = blur_rays_per_pixel_max(&m->blur);
    w->Bmax = Bmax;
    w->P = P;
    step_chunk_size(m, Bmax, netchunk, &w->R, &w->px_chunk);
#ifdef _OPENMP
    const int threads = omp_get_max_threads();
#else
    const int threads = 1;
#endif
    w->nw = step_chunk_works(m, Bmax, netchunk, threads);
    w->Rc = step_chunk_rays_max(m, Bmax, netchunk); /* the works' capacity: the largest chunk */
    const int Rc = w->Rc;
    if (!(w->ch = calloc((size_t)w->nw, sizeof *w->ch))) return -1;
    size_t BP = (size_t)Bmax * P, C3 = (size_t)w->px_chunk * 3;
#define A(f, n) if (!(w->f = dn_alloc_real(n))) goto fail
    for (int j = 0; j < w->nw; j++) {
        StepChunk *c = &w->ch[j];
        if (render_work_alloc(&c->rw, &m->rs, Rc, 1) != 0) goto fail;
        A(ch[j].o, (size_t)Rc * 3); A(ch[j].d, (size_t)Rc * 3); A(ch[j].drgb_f, (size_t)Rc * 3);
        A(ch[j].drgb_c, (size_t)Rc * 3); A(ch[j].d_o, (size_t)Rc * 3); A(ch[j].d_d, (size_t)Rc * 3);
    }
    A(blur_act, blur_act_floats(&m->blur, Bmax)); /* >= the plain model's 1, used before kernel_start_iter */
    A(rays, BP * 6); A(kw, BP); A(drays, BP * 6); A(dkw, BP);
    A(lin, C3); A(lin0, C3); A(y, C3); A(y0, C3); A(dy, C3); A(dy0, C3); A(dlin, C3); A(dlin0, C3);
    A(tm_act, tonemap_act_floats(&m->tm, (int)C3)); A(tm_act0, tonemap_act_floats(&m->tm, (int)C3));
    A(rgb, (size_t)Bmax * 3); A(rgb0, (size_t)Bmax * 3);
    for (int h = 0; h < 2; h++) { /* paired estimates (blur_pair_split) */
        A(p_lin[h], C3); A(p_lin0[h], C3); A(p_y[h], C3); A(p_y0[h], C3); A(p_dy[h], C3); A(p_dy0[h], C3);
        A(p_dlin[h], C3); A(p_dlin0[h], C3); A(pw_inv[h], (size_t)w->px_chunk);
        A(p_act[h], tonemap_act_floats(&m->tm, (int)C3)); A(p_act0[h], tonemap_act_floats(&m->tm, (int)C3));
    }
#undef A
    return 0;
fail:
    step_work_free(w);
    return -1;
}

void step_work_free(StepWork *w) {
    for (int j = 0; w->ch && j < w->nw; j++) {
        StepChunk *c = &w->ch[j];
        render_work_free(&c->rw);
        real **f[] = {&c->o, &c->d, &c->drgb_f, &c->drgb_c, &c->d_o, &c->d_d};
        dn_free_reals(f, sizeof f / sizeof f[0]);
    }
    free(w->ch);
    w->ch = NULL;
    real **f[] = {&w->blur_act, &w->rays, &w->kw, &w->drays, &w->dkw,
                  &w->lin, &w->lin0, &w->y, &w->y0, &w->dy, &w->dy0, &w->dlin, &w->dlin0, &w->tm_act,
                  &w->tm_act0, &w->rgb, &w->rgb0};
    dn_free_reals(f, sizeof f / sizeof f[0]);
    for (int h = 0; h < 2; h++) {
        real **g[] = {&w->p_lin[h], &w->p_lin0[h], &w->p_y[h], &w->p_y0[h], &w->p_dy[h], &w->p_dy0[h],
                      &w->p_dlin[h], &w->p_dlin0[h], &w->p_act[h], &w->p_act0[h], &w->pw_inv[h]};
        dn_free_reals(g, sizeof g / sizeof g[0]);
    }
}

static BlurBatch blur_batch(const Cameras *cam, const PixelBatch *b) {
    BlurBatch db;
    db.B = b->B;
    db.img_idx = b->img_idx;
    db.rays_x = b->px;
    db.rays_y = b->py;
    db.H = cam->H;
    db.W = cam->W;
    memcpy(db.K, cam->K, sizeof db.K);
    db.poses = cam->poses;
    return db;
}

/* One chunk of paired estimates (blur_pair_split: rays [0, na) and [na, Pk)
 * of a pixel are two independent estimates a, b of its blurry colour): each
 * blended (weights renormalised within its set) and tone-mapped; the loss
 * (y_a - t)(y_b - t) is unbiased for the error of the exact blur, where
 * (y - t)^2 of one random estimate adds its variance. The blend of all rays
 * gives the step's outputs and its reported mse. */
static void paired_chunk(Model *m, real *G, StepWork *w, StepChunk *ck, const real *target, int p0, int np, int Pk,
                         int na, double gscale, double *sse, double *sse0, double *lpair, double *lpair0, int ray_grad) {
    const real *P = m->ps.data;
    const int has_fine = m->has_fine;
    const real *rgb_f = render_final_rgb(&m->rs, &ck->rw), *rgb_c = ck->rw.rgb_c;
    const real *kw = w->kw + (size_t)p0 * Pk;
    for (int q = 0; q < np; q++) {
        for (int h = 0; h < 2; h++) {
            double ws = 0;
            for (int k = h ? na : 0; k < (h ? Pk : na); k++) ws += kw[q * Pk + k];
            w->pw_inv[h][q] = (real)(1.0 / ws);
        }
        for (int c = 0; c < 3; c++) {
            real sh[2] = {0, 0}, sh0[2] = {0, 0};
            for (int k = 0; k < Pk; k++) {
                const real wk = kw[q * Pk + k];
                const int h = k >= na;
                sh[h] += wk * rgb_f[3 * (q * Pk + k) + c];
                if (has_fine) sh0[h] += wk * rgb_c[3 * (q * Pk + k) + c];
            }
            w->lin[3 * q + c] = sh[0] + sh[1];
            w->lin0[3 * q + c] = sh0[0] + sh0[1];
            for (int h = 0; h < 2; h++) {
                w->p_lin[h][3 * q + c] = sh[h] * w->pw_inv[h][q];
                w->p_lin0[h][3 * q + c] = sh0[h] * w->pw_inv[h][q];
            }
        }
    }
    const int n3 = np * 3;
    tonemap_forward(&m->tm, P, w->lin, n3, w->tm_act, w->y);
    if (has_fine) tonemap_forward(&m->tm, P, w->lin0, n3, w->tm_act0, w->y0);
    for (int h = 0; h < 2; h++) {
        tonemap_forward(&m->tm, P, w->p_lin[h], n3, w->p_act[h], w->p_y[h]);
        if (has_fine) tonemap_forward(&m->tm, P, w->p_lin0[h], n3, w->p_act0[h], w->p_y0[h]);
    }
    /* d/dy_a (y_a - t)(y_b - t) = y_b - t; gscale holds mse's factor 2 */
    for (int i = 0; i < n3; i++) {
        const double t = target[(size_t)p0 * 3 + i];
        const double e = w->y[i] - t, ea = w->p_y[0][i] - t, eb = w->p_y[1][i] - t;
        *sse += e * e;
        *lpair += ea * eb;
        w->p_dy[0][i] = (real)(0.5 * gscale * eb);
        w->p_dy[1][i] = (real)(0.5 * gscale * ea);
        w->rgb[(size_t)p0 * 3 + i] = w->y[i];
        if (has_fine) {
            const double e0 = w->y0[i] - t, ea0 = w->p_y0[0][i] - t, eb0 = w->p_y0[1][i] - t;
            *sse0 += e0 * e0;
            *lpair0 += ea0 * eb0;
            w->p_dy0[0][i] = (real)(0.5 * gscale * eb0);
            w->p_dy0[1][i] = (real)(0.5 * gscale * ea0);
            w->rgb0[(size_t)p0 * 3 + i] = w->y0[i];
        }
    }
    for (int h = 0; h < 2; h++) {
        tonemap_backward(&m->tm, P, G, w->p_lin[h], n3, w->p_act[h], w->p_dy[h], w->p_dlin[h]);
        if (has_fine) tonemap_backward(&m->tm, P, G, w->p_lin0[h], n3, w->p_act0[h], w->p_dy0[h], w->p_dlin0[h]);
    }
    /* d(ray colour) = weight / (its set's weight) * d(its set's blend) */
    for (int q = 0; q < np; q++)
        for (int k = 0; k < Pk; k++) {
            const int r = q * Pk + k, h = k >= na;
            const real a = kw[r] * w->pw_inv[h][q];
            for (int c = 0; c < 3; c++) {
                ck->drgb_f[3 * r + c] = a * w->p_dlin[h][3 * q + c];
                ck->drgb_c[3 * r + c] = has_fine ? a * w->p_dlin0[h][3 * q + c] : 0;
            }
            /* paired models' weights are fixed: no gradient to them */
            if (ray_grad) w->dkw[(size_t)p0 * Pk + r] = 0;
        }
}

/* diff_loss over the pairs (2j, 2j + 1) of np pixels: the sum of squared
 * errors of their colour differences, ((y_a - y_b) - (t_a - t_b))^2; adds
 * dscale x its gradient into dy. */
static double diff_pairs(const real *y, const real *t, int np, double dscale, real *dy) {
    double s = 0;
    for (int q = 0; q + 1 < np; q += 2)
        for (int c = 0; c < 3; c++) {
            const int a = 3 * q + c, bq = 3 * (q + 1) + c;
            const double e = ((double)y[a] - y[bq]) - ((double)t[a] - t[bq]);
            s += e * e;
            dy[a] += (real)(dscale * e);
            dy[bq] -= (real)(dscale * e);
        }
    return s;
}

void train_step_grad(Model *m, const Cameras *cam, const PixelBatch *b, long long step, uint64_t seed, int rng_on,
                     StepWork *w, StepStats *st) {
    const real *P = m->ps.data;
    real *G = m->ps.grad;
    const long long iter = step + 1; /* the published loop counts iterations from 1 */
    /* the published force_naive = i < kernel_start_iter: the plain model before */
    const BlurModel *bm = m->has_blur && iter >= m->kernel_start_iter ? &m->blur : &blur_none;
    const double aux_w = blur_aux_weight(bm, iter);
    const int use_kernel = bm != &blur_none, use_align = aux_w > 0, ray_grad = blur_needs_ray_grad(bm);
    const int Pk = blur_rays_per_pixel(bm);
    const int B = b->B;
    const int has_fine = m->has_fine;
    params_zero_grad(&m->ps);
    memset(st, 0, sizeof *st);
    st->used_kernel = use_kernel;
    st->used_align = use_align;

    BlurBatch db = blur_batch(cam, b);
    const BlurRng brng = {seed, (uint64_t)step, rng_on};
    real align = 0;
    blur_forward(bm, P, &db, &brng, w->blur_act, w->rays, w->kw, &align);
    if (ray_grad) {
        memset(w->drays, 0, (size_t)B * Pk * 6 * sizeof(real));
        memset(w->dkw, 0, (size_t)B * Pk * sizeof(real));
    }

    /* mse = mean over B x 3 values; its gradient is 2 (y - t) / (3B). */
    const double gscale = 2.0 / (3.0 * B);
    double sse = 0, sse0 = 0, lpair = 0, lpair0 = 0, dist = 0, interlevel = 0;
    const int na = blur_pair_split(bm, w->blur_act);
    /* diff_loss: the pairs (2j, 2j + 1) stay within a chunk */
    const int use_diff = m->diff_loss > 0 && !na && B >= 2;
    const double dscale = use_diff ? 2.0 * m->diff_loss / (3.0 * (B / 2)) : 0;
    /* Pixels per chunk (chunk_pixels). Where the renderer lets chunks run
     * concurrently: a multiple of STEP_CHUNK_MULT chunks of equal size (no thread
     * waits for a short last one), nw at a time, each in its own work, its forward
     * and the local half of its backward on one thread. Their gradients go into G
     * chunk after chunk, in order. */
    const int nw = w->nw;
    const int chunk = chunk_pixels(w->R, w->px_chunk, B, Pk, use_diff, render_concurrent_chunks(&m->rs));
    double sdiff = 0;
    for (int g0 = 0; g0 < B; g0 += chunk * nw) {
        int gn = 0;
        for (int j = 0; j < nw && g0 + j * chunk < B; j++) {
            StepChunk *ck = &w->ch[j];
            ck->p0 = g0 + j * chunk;
            ck->np = B - ck->p0 < chunk ? B - ck->p0 : chunk;
            ck->nr = ck->np * Pk;
            gn++;
        }
        /* 1: the chunks' renders */
#pragma omp parallel for schedule(dynamic, 1) if (gn > 1)
        for (int j = 0; j < gn; j++) {
            StepChunk *ck = &w->ch[j];
            const int p0 = ck->p0, np = ck->np;
            for (int q = 0; q < np; q++) {
                int bi = p0 + q;
                for (int k = 0; k < Pk; k++) {
                    real *o = ck->o + 3 * (q * Pk + k), *d = ck->d + 3 * (q * Pk + k);
                    const real *ry = w->rays + ((size_t)bi * Pk + k) * 6;
                    for (int c = 0; c < 3; c++) {
                        o[c] = ry[2 * c];
                        d[c] = ry[2 * c + 1];
                    }
                }
            }
            RenderRng rr = {seed, (uint64_t)step, (int64_t)p0 * Pk};
            ck->rw.need_ray_grad = ray_grad;
            render_forward(&m->rs, P, &ck->rw, ck->nr, ck->o, ck->d, rng_on ? &rr : NULL);
        }
        /* 2: blend, tone map, loss and their backward, chunk after chunk */
        for (int j = 0; j < gn; j++) {
            StepChunk *ck = &w->ch[j];
            const int p0 = ck->p0, np = ck->np, nr = ck->nr;
            st->rays += nr;
            st->samples += m->rs.hash ? (long long)ck->rw.hw->total
                                      : (long long)nr * (m->rs.N_samples + m->rs.N_importance);
            if (m->rs.hash) {
                for (int r = 0; r < nr; r++) st->samples_used += ck->rw.hw->used[r];
                st->samples_probe += ck->rw.hw->probe_total;
            }
            const real *rgb_f = render_final_rgb(&m->rs, &ck->rw);
            real *drgb_f = ck->drgb_f, *drgb_c = ck->drgb_c;
            if (na) {
                paired_chunk(m, G, w, ck, b->target, p0, np, Pk, na, gscale, &sse, &sse0, &lpair, &lpair0, ray_grad);
            } else {
                const real *rgb_c = ck->rw.rgb_c;
                /* blend the kernel rays in linear space */
                for (int q = 0; q < np; q++)
                    for (int c = 0; c < 3; c++) {
                        real s = 0, s0 = 0;
                        for (int k = 0; k < Pk; k++) {
                            real wk = w->kw[(size_t)(p0 + q) * Pk + k];
                            s += wk * rgb_f[3 * (q * Pk + k) + c];
                            if (has_fine) s0 += wk * rgb_c[3 * (q * Pk + k) + c];
                        }
                        w->lin[3 * q + c] = s;
                        w->lin0[3 * q + c] = s0;
                    }
                tonemap_forward(&m->tm, P, w->lin, np * 3, w->tm_act, w->y);
                if (has_fine) tonemap_forward(&m->tm, P, w->lin0, np * 3, w->tm_act0, w->y0);
                for (int i = 0; i < np * 3; i++) {
                    double t = b->target[(size_t)p0 * 3 + i];
                    double e = w->y[i] - t;
                    sse += e * e;
                    w->dy[i] = (real)(gscale * e);
                    w->rgb[(size_t)p0 * 3 + i] = w->y[i];
                    if (has_fine) {
                        double e0 = w->y0[i] - t;
                        sse0 += e0 * e0;
                        w->dy0[i] = (real)(gscale * e0);
                        w->rgb0[(size_t)p0 * 3 + i] = w->y0[i];
                    }
                }
                /* neighbour differences: lambda mean over pairs and channels of
                 * ((y_a - y_b) - (t_a - t_b))^2, a high-pass of the error that
                 * weighs the fine detail a long blur leaves faint */
                if (use_diff) {
                    sdiff += diff_pairs(w->y, b->target + (size_t)p0 * 3, np, dscale, w->dy);
                    if (has_fine) sdiff += diff_pairs(w->y0, b->target + (size_t)p0 * 3, np, dscale, w->dy0);
                }
                tonemap_backward(&m->tm, P, G, w->lin, np * 3, w->tm_act, w->dy, w->dlin);
                if (has_fine) tonemap_backward(&m->tm, P, G, w->lin0, np * 3, w->tm_act0, w->dy0, w->dlin0);

                /* d(ray colour) = kernel weight * d(blend); d(kernel weight) = <d blend, ray colour> */
                for (int q = 0; q < np; q++)
                    for (int k = 0; k < Pk; k++) {
                        int r = q * Pk + k;
                        real wk = w->kw[(size_t)(p0 + q) * Pk + k];
                        real gw = 0;
                        for (int c = 0; c < 3; c++) {
                            drgb_f[3 * r + c] = wk * w->dlin[3 * q + c];
                            drgb_c[3 * r + c] = has_fine ? wk * w->dlin0[3 * q + c] : 0;
                            gw += w->dlin[3 * q + c] * rgb_f[3 * r + c];
                            if (has_fine) gw += w->dlin0[3 * q + c] * rgb_c[3 * r + c];
                        }
                        if (ray_grad) w->dkw[(size_t)(p0 + q) * Pk + k] = gw;
                    }
            }
            ck->rw.dist_scale = (real)(m->distortion / ((double)B * Pk));
            ck->rw.prop_scale = (real)(m->interlevel / ((double)B * Pk));
        }
        /* 3: the renders' backward, the half that writes only the chunk's work */
#pragma omp parallel for schedule(dynamic, 1) if (gn > 1)
        for (int j = 0; j < gn; j++) {
            StepChunk *ck = &w->ch[j];
            render_backward_local(&m->rs, P, G, &ck->rw, ck->nr, ck->o, ck->d, ck->drgb_f, ck->drgb_c,
                                  ray_grad ? ck->d_o : NULL, ray_grad ? ck->d_d : NULL);
        }
        /* 4: their gradients into G and the rays' gradients, chunk after chunk */
        for (int j = 0; j < gn; j++) {
            StepChunk *ck = &w->ch[j];
            const int p0 = ck->p0, np = ck->np, nr = ck->nr;
            render_backward_finish(&m->rs, P, G, &ck->rw, nr, ck->o, ck->d, ray_grad ? ck->d_o : NULL,
                                   ray_grad ? ck->d_d : NULL);
            if (m->distortion > 0)
                for (int r = 0; r < nr; r++) dist += ck->rw.hw->dist[r];
            if (m->has_prop)
                for (int r = 0; r < nr; r++) interlevel += ck->rw.hw->il[r];
            if (ray_grad)
                for (int q = 0; q < np; q++)
                    for (int k = 0; k < Pk; k++) {
                        int r = q * Pk + k;
                        real *dr = w->drays + ((size_t)(p0 + q) * Pk + k) * 6;
                        for (int c = 0; c < 3; c++) {
                            dr[2 * c] = ck->d_o[3 * r + c];
                            dr[2 * c + 1] = ck->d_d[3 * r + c];
                        }
                    }
        }
    }
    if (ray_grad) blur_backward(bm, P, G, &db, w->blur_act, w->drays, w->dkw, (real)aux_w);

    st->mse = sse / (3.0 * B);
    st->mse0 = has_fine ? sse0 / (3.0 * B) : 0;
    st->align = align;
    /* paired estimates: the loss is their error product (blur_pair_split); the
     * reported mse and PSNR are those of the blend of all rays */
    const double data = na ? (lpair + lpair0) / (3.0 * B) : st->mse + st->mse0;
    st->dist = dist / ((double)B * Pk);
    st->interlevel = interlevel / ((double)B * Pk);
    st->diff = use_diff ? sdiff / (3.0 * (B / 2)) : 0;
    st->loss = data + (use_align ? aux_w * align : 0) + m->distortion * st->dist + m->interlevel * st->interlevel +
               m->diff_loss * st->diff;
    st->psnr = -10.0 * log10(st->mse);
}
