#include "shake_step.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "../core/mem.h"
#include "../core/rng.h"
#include "../render/hash_render.h"
#include "../render/rays.h"
#include "mem_estimate.h"

/* a patch's sharp grid reaches at most this far beyond the patch (a path
 * longer than that is cut: its lookups stop at the grid's edge and give the
 * path no gradient) */
#define SHAKE_REACH 64
#define SHAKE_MAX_PATCHES 256

int shake_step_uses(const Model *m, long long step, double progress) {
    const long long iter = step + 1;
    return m->shake.patches > 0 && m->has_blur && iter >= m->kernel_start_iter && progress >= m->shake.start_at &&
           step % m->shake.every == m->shake.every - 1;
}

int shake_work_alloc(ShakeWork *w, const Model *m, int Rc) {
    memset(w, 0, sizeof *w);
    if (m->shake.patches <= 0) return 0;
    w->N = m->shake.patches;
    w->S = m->shake.size;
    w->T = m->shake.exposures;
    w->Rc = Rc;
    const size_t B3 = (size_t)w->N * w->S * w->S * 3, BT = (size_t)w->N * w->S * w->S * w->T;
#define A(f, n) if (!(w->f = dn_alloc_real(n))) goto fail
    A(lin, B3); A(y, B3); A(dy, B3); A(dlin, B3); A(z, B3); A(r, B3); A(p, B3); A(q, B3);
    A(tm_act, tonemap_act_floats(&m->tm, (int)B3)); A(cfx, BT); A(cfy, BT);
    A(tm_save, tonemap_param_floats(&m->tm));
    if (m->shake.edge > 0 && m->shake.edge_shape) A(gm, 4 * motion_param_count(&m->blur.motion));
#undef A
    w->edge = m->shake.edge;
    if (!(w->ci = malloc(sizeof(int) * BT)) || !(w->cut = malloc(BT))) goto fail;
    return 0;
fail:
    shake_work_free(w);
    return -1;
}

/* room for nr sharp rays: render works of Rc rays and the ray buffers */
static int shake_grow(ShakeWork *w, const Model *m, int nr) {
    if (nr <= w->maxr) return 0;
    const int nw = (nr + w->Rc - 1) / w->Rc;
    /* a longer path than the run started with: refuse what the machine cannot hold */
    const double more = (nw - w->nwk) * mem_render_work_bytes(m, w->Rc) +
                        (double)nr * (m->shake.edge > 0 ? 21 : 18) * sizeof(real),
                 avail = mem_available_bytes();
    if (avail >= 0 && more > avail) return -1;
    RenderWork *rw = realloc(w->rw, sizeof *rw * nw);
    if (!rw) return -1;
    w->rw = rw;
    for (; w->nwk < nw; w->nwk++) {
        memset(&w->rw[w->nwk], 0, sizeof w->rw[w->nwk]);
        if (render_work_alloc(&w->rw[w->nwk], &m->rs, w->Rc, 1) != 0) return -1;
    }
    real **f[] = {&w->o, &w->d, &w->rgb, &w->drgb, &w->drgb0, &w->ts, &w->sp};
    dn_free_reals(f, sizeof f / sizeof f[0]);
    w->maxr = 0;
    const size_t R3 = (size_t)nr * 3, nf = sizeof f / sizeof f[0] - (m->shake.edge > 0 ? 0 : 1); /* sp: edge only */
    for (size_t i = 0; i < nf; i++)
        if (!(*f[i] = dn_alloc_real(R3))) return -1;
    memset(w->drgb0, 0, R3 * sizeof(real)); /* no coarse pass: its gradient stays zero */
    w->maxr = nr;
    return 0;
}

void shake_set_progress(ShakeWork *w, const Model *m, double progress) {
    const double e = m->shake.edge, a = m->shake.start_at, b = m->shake.edge_end;
    if (!(b > a)) w->edge = e;
    else w->edge = progress <= a ? e : progress >= b ? 0 : e * (b - progress) / (b - a);
}

void shake_work_free(ShakeWork *w) {
    for (int j = 0; w->rw && j < w->nwk; j++) render_work_free(&w->rw[j]);
    free(w->rw);
    free(w->ci);
    free(w->cut);
    real **f[] = {&w->o, &w->d, &w->rgb, &w->drgb, &w->drgb0, &w->ts, &w->sp, &w->lin, &w->y, &w->dy, &w->dlin,
                  &w->tm_act, &w->z, &w->r, &w->p, &w->q, &w->cfx, &w->cfy, &w->tm_save, &w->gm};
    dn_free_reals(f, sizeof f / sizeof f[0]);
    memset(w, 0, sizeof *w);
}

void shake_warp_point(const real *c2w, const double *K, real x, real y, const real *xi, double *qx, double *qy) {
    real r6[6] = {xi[0], xi[1], xi[2], 0, 0, 0}, o[3], d[3], dc[3];
    motion_ray(c2w, K, x, y, r6, o, d);
    for (int c = 0; c < 3; c++) dc[c] = d[0] * c2w[c] + d[1] * c2w[4 + c] + d[2] * c2w[8 + c];
    /* the inverse of ray_for_pixel: dc ~ ((x - cx) / fx, -(y - cy) / fy, -1); NaN
     * for a ray turned to or behind the image plane */
    if (!(-dc[2] > 0)) {
        *qx = *qy = NAN;
        return;
    }
    *qx = K[2] + K[0] * dc[0] / -dc[2];
    *qy = K[5] - K[4] * dc[1] / -dc[2];
}

/* One patch: its view, place, exposure jitter, sub-pixel offset, sharp grid
 * (origin gx0 + sx, gy0 + sy in pixels, GW x GH, its rays from r0 on) and lookups. */
typedef struct {
    int v, X0, Y0, gx0, gy0, GW, GH, r0;
    double jit, sx, sy;
    const int *ci;
    const real *fx, *fy;
    const unsigned char *cut; /* 1: the lookup was clamped into the grid (no path gradient) */
} Patch;

static double exposure_tau(const Patch *a, int t, int T) { return (t + a->jit) / T; }

/* out (S x S x 3) = A in (the patch's sharp colours) */
static void apply_A(const Patch *a, int Nb, int T, const real *in, real *out) {
    const int GW = a->GW;
    const real inv = (real)1 / (real)T;
    for (int p = 0; p < Nb; p++) {
        real s[3] = {0, 0, 0};
        for (int t = 0; t < T; t++) {
            const size_t k = (size_t)p * T + t;
            const int i = a->ci[k];
            const real fx = a->fx[k], fy = a->fy[k];
            const real w00 = (1 - fx) * (1 - fy), w01 = fx * (1 - fy), w10 = (1 - fx) * fy, w11 = fx * fy;
            for (int c = 0; c < 3; c++)
                s[c] += w00 * in[3 * i + c] + w01 * in[3 * (i + 1) + c] + w10 * in[3 * (i + GW) + c] +
                        w11 * in[3 * (i + GW + 1) + c];
        }
        for (int c = 0; c < 3; c++) out[3 * p + c] = s[c] * inv;
    }
}

/* out (the patch's sharp colours) = A^T in (S x S x 3) */
static void apply_At(const Patch *a, int Nb, int T, const real *in, real *out) {
    const int GW = a->GW;
    const real inv = (real)1 / (real)T;
    memset(out, 0, sizeof(real) * 3 * (size_t)a->GW * a->GH);
    for (int p = 0; p < Nb; p++)
        for (int t = 0; t < T; t++) {
            const size_t k = (size_t)p * T + t;
            const int i = a->ci[k];
            const real fx = a->fx[k], fy = a->fy[k];
            const real w00 = (1 - fx) * (1 - fy), w01 = fx * (1 - fy), w10 = (1 - fx) * fy, w11 = fx * fy;
            for (int c = 0; c < 3; c++) {
                const real g = in[3 * p + c] * inv;
                out[3 * i + c] += w00 * g;
                out[3 * (i + 1) + c] += w01 * g;
                out[3 * (i + GW) + c] += w10 * g;
                out[3 * (i + GW + 1) + c] += w11 * g;
            }
        }
}

/* out (the patch's sharp grid) = in - alpha lap(in), clamped at 0. At the
 * grid's edge a missing neighbour counts as the pixel itself (a replicated
 * border): the extreme lookups of a path read the border, and a border left
 * unsharpened beside a sharpened inside would bias the path's ends. A NaN
 * render becomes 0 here; the field's own gradient still carries it. */
static void edge_predict(const Patch *a, double alpha, const real *in, real *out) {
    const int GW = a->GW, GH = a->GH;
    for (int j = 0; j < GH; j++)
        for (int i = 0; i < GW; i++) {
            const size_t k = (size_t)j * GW + i;
            const size_t kl = i > 0 ? k - 1 : k, kr = i < GW - 1 ? k + 1 : k;
            const size_t ku = j > 0 ? k - GW : k, kd = j < GH - 1 ? k + GW : k;
            for (int c = 0; c < 3; c++) {
                const double v = in[3 * k + c],
                             lap = (double)in[3 * kl + c] + in[3 * kr + c] + in[3 * ku + c] + in[3 * kd + c] - 4 * v,
                             e = v - alpha * lap;
                out[3 * k + c] = (real)(e > 0 ? e : 0);
            }
        }
}

static double dot(const real *a, const real *b, int n) {
    double s = 0;
    for (int i = 0; i < n; i++) s += (double)a[i] * b[i];
    return s;
}

/* out = A^T (A A^T + mu I)^-1 g by conjugate gradients from 0 (z, r, p, q: work) */
static void gn_direction(const Patch *a, int Nb, int T, double mu, int iters, const real *g, real *z, real *r,
                         real *p, real *q, real *ts, real *out) {
    const int n = Nb * 3;
    memset(z, 0, sizeof(real) * n);
    memcpy(r, g, sizeof(real) * n);
    memcpy(p, g, sizeof(real) * n);
    double rr = dot(r, r, n);
    const double rr0 = rr;
    for (int it = 0; it < iters && rr > 1e-24 * rr0 && rr > 0; it++) {
        apply_At(a, Nb, T, p, ts);
        apply_A(a, Nb, T, ts, q);
        for (int i = 0; i < n; i++) q[i] += (real)mu * p[i];
        const double pq = dot(p, q, n);
        if (!(pq > 0)) break;
        const double al = rr / pq;
        for (int i = 0; i < n; i++) {
            z[i] += (real)(al * p[i]);
            r[i] -= (real)(al * q[i]);
        }
        const double rn = dot(r, r, n);
        for (int i = 0; i < n; i++) p[i] = r[i] + (real)(rn / rr) * p[i];
        rr = rn;
    }
    apply_At(a, Nb, T, z, out);
}

/* Draws patch n, warps its pixels (positions into fx, fy), fixes its sharp grid
 * and turns the positions into lookups. */
static void place_patch(const Model *m, const Cameras *cam, const ShakeImages *im, long long step, uint64_t seed,
                        int n, int S, int T, int *ci, real *fx, real *fy, unsigned char *cut, Patch *a) {
    const real *P = m->ps.data;
    const MotionBlur *mb = &m->blur.motion;
    const uint64_t str = RNG_STREAM_SHAKE + (uint64_t)step, k0 = 6 * (uint64_t)n;
    a->v = im->i_train[(int)(rng_uniform(seed, str, k0) * im->n_train) % im->n_train];
    a->X0 = (int)(rng_uniform(seed, str, k0 + 1) * (im->W - S + 1));
    a->Y0 = (int)(rng_uniform(seed, str, k0 + 2) * (im->H - S + 1));
    a->jit = rng_uniform(seed, str, k0 + 3);
    a->sx = rng_uniform(seed, str, k0 + 4) - 0.5;
    a->sy = rng_uniform(seed, str, k0 + 5) - 0.5;
    const real *c2w = cam->poses + (size_t)a->v * 12;
    const int Nb = S * S;
    double xmin = 1e30, xmax = -1e30, ymin = 1e30, ymax = -1e30;
    for (int t = 0; t < T; t++) {
        real xi[6];
        motion_delta(mb, P, a->v, exposure_tau(a, t, T), xi);
        for (int p = 0; p < Nb; p++) {
            double x, y;
            shake_warp_point(c2w, cam->K, (real)(a->X0 + p % S) + (real)0.5, (real)(a->Y0 + p / S) + (real)0.5, xi, &x,
                             &y);
            const size_t k = (size_t)p * T + t;
            fx[k] = (real)x;
            fy[k] = (real)y;
            xmin = x < xmin ? x : xmin;
            xmax = x > xmax ? x : xmax;
            ymin = y < ymin ? y : ymin;
            ymax = y > ymax ? y : ymax;
        }
    }
    /* the grid within SHAKE_REACH of the patch (no finite lookup: a grid at the patch) */
    const double lox = a->X0 - SHAKE_REACH, hix = a->X0 + S + SHAKE_REACH, loy = a->Y0 - SHAKE_REACH,
                 hiy = a->Y0 + S + SHAKE_REACH;
    if (!(xmax >= xmin)) xmin = xmax = a->X0 + 0.5 * S;
    if (!(ymax >= ymin)) ymin = ymax = a->Y0 + 0.5 * S;
    xmin = xmin < lox ? lox : xmin > hix ? hix : xmin;
    xmax = xmax < lox ? lox : xmax > hix ? hix : xmax;
    ymin = ymin < loy ? loy : ymin > hiy ? hiy : ymin;
    ymax = ymax < loy ? loy : ymax > hiy ? hiy : ymax;
    /* sharp pixel i of the grid is centred at gx0 + sx + i + 0.5 */
    a->gx0 = (int)floor(xmin - 0.5 - a->sx);
    a->gy0 = (int)floor(ymin - 0.5 - a->sy);
    a->GW = (int)floor(xmax - 0.5 - a->sx) - a->gx0 + 2;
    a->GH = (int)floor(ymax - 0.5 - a->sy) - a->gy0 + 2;
    for (size_t k = 0; k < (size_t)Nb * T; k++) {
        double u = fx[k] - 0.5 - (a->gx0 + a->sx), w = fy[k] - 0.5 - (a->gy0 + a->sy);
        cut[k] = !(u >= 0 && u <= a->GW - 1 && w >= 0 && w <= a->GH - 1); /* also NaN */
        u = u >= 0 ? (u <= a->GW - 1 ? u : a->GW - 1) : 0;
        w = w >= 0 ? (w <= a->GH - 1 ? w : a->GH - 1) : 0;
        int i0 = (int)floor(u), j0 = (int)floor(w);
        if (i0 > a->GW - 2) i0 = a->GW - 2;
        if (j0 > a->GH - 2) j0 = a->GH - 2;
        ci[k] = j0 * a->GW + i0;
        fx[k] = (real)(u - i0);
        fy[k] = (real)(w - j0);
    }
    a->ci = ci;
    a->fx = fx;
    a->fy = fy;
    a->cut = cut;
}

/* Adds the control poses' gradient for patch a: d loss / d lookup position is
 * the bilinear gradient of the sharp colours Sg, through the warp to the
 * rotation of each exposure time. */
static void path_backward(const Model *m, const Cameras *cam, const Patch *a, int S, int T, const real *Sg,
                          const real *dl, real *G) {
    const real *P = m->ps.data;
    const MotionBlur *mb = &m->blur.motion;
    const real *c2w = cam->poses + (size_t)a->v * 12;
    const double *K = cam->K;
    const int GW = a->GW, Nb = S * S;
    for (int t = 0; t < T; t++) {
        const double tau = exposure_tau(a, t, T);
        real xi[6], dxi[6] = {0, 0, 0, 0, 0, 0};
        motion_delta(mb, P, a->v, tau, xi); /* rotation only (shake_patches sets motion_rotation_only) */
        for (int p = 0; p < Nb; p++) {
            const size_t k = (size_t)p * T + t;
            if (a->cut[k]) continue;
            const int i = a->ci[k];
            const real fx = a->fx[k], fy = a->fy[k];
            double gu = 0, gw = 0;
            for (int c = 0; c < 3; c++) {
                const double s00 = Sg[3 * i + c], s01 = Sg[3 * (i + 1) + c], s10 = Sg[3 * (i + GW) + c],
                             s11 = Sg[3 * (i + GW + 1) + c], g = (double)dl[3 * p + c] / T;
                gu += g * ((1 - fy) * (s01 - s00) + fy * (s11 - s10));
                gw += g * ((1 - fx) * (s10 - s00) + fx * (s11 - s01));
            }
            const real x = (real)(a->X0 + p % S) + (real)0.5, y = (real)(a->Y0 + p / S) + (real)0.5;
            real o[3], d[3], dc[3], gdc[3], gd[3], go[3] = {0, 0, 0};
            motion_ray(c2w, K, x, y, xi, o, d);
            for (int c = 0; c < 3; c++) dc[c] = d[0] * c2w[c] + d[1] * c2w[4 + c] + d[2] * c2w[8 + c];
            /* qx = cx - fx dc0 / dc2, qy = cy + fy dc1 / dc2 (dc2 < 0: the lookup was not cut) */
            const double b = dc[2];
            if (!(b < 0)) continue;
            gdc[0] = (real)(gu * -K[0] / b);
            gdc[1] = (real)(gw * K[4] / b);
            gdc[2] = (real)((gu * K[0] * dc[0] - gw * K[4] * dc[1]) / (b * b));
            for (int r = 0; r < 3; r++) gd[r] = c2w[r * 4] * gdc[0] + c2w[r * 4 + 1] * gdc[1] + c2w[r * 4 + 2] * gdc[2];
            motion_ray_backward(c2w, K, x, y, xi, go, gd, dxi);
        }
        for (int k = 3; k < 6; k++) dxi[k] = 0; /* the translation is not in the warp */
        motion_delta_backward(mb, P, G, a->v, tau, dxi);
    }
}

/* The patches' squared error against their blurry pixels: y (N x S x S x 3,
 * tone-mapped) against the training images; dy = gscale x the error. Returns
 * the sum of squares. */
static double patch_error(const Patch *pt, int N, int S, const ShakeImages *im, const real *y, double gscale,
                          real *dy) {
    const int Nb = S * S, b3 = Nb * 3;
    double sse = 0;
    for (int n = 0; n < N; n++) {
        const Patch *a = &pt[n];
        for (int p = 0; p < Nb; p++) {
            const float *src = im->images + (((size_t)a->v * im->H + a->Y0 + p / S) * im->W + a->X0 + p % S) * 3;
            for (int c = 0; c < 3; c++) {
                const size_t i = (size_t)n * b3 + 3 * p + c;
                const double e = y[i] - src[c];
                sse += e * e;
                dy[i] = (real)(gscale * e);
            }
        }
    }
    return sse;
}

int train_step_shake(Model *m, const Cameras *cam, const ShakeImages *im, long long step, uint64_t seed, ShakeWork *w,
                     StepStats *st) {
    const real *P = m->ps.data;
    real *G = m->ps.grad;
    params_zero_grad(&m->ps);
    memset(st, 0, sizeof *st);
    st->used_kernel = 1;
    const int S = w->S, T = w->T, Nb = S * S, N = w->N < SHAKE_MAX_PATCHES ? w->N : SHAKE_MAX_PATCHES;
    const int b3 = Nb * 3, n3 = N * b3;
    Patch pt[SHAKE_MAX_PATCHES];
#pragma omp parallel for schedule(dynamic, 1) if (N > 1)
    for (int n = 0; n < N; n++) {
        const size_t o = (size_t)n * Nb * T;
        place_patch(m, cam, im, step, seed, n, S, T, w->ci + o, w->cfx + o, w->cfy + o, w->cut + o, &pt[n]);
    }
    int Ns = 0;
    for (int n = 0; n < N; n++) {
        pt[n].r0 = Ns;
        Ns += pt[n].GW * pt[n].GH;
    }
    if (shake_grow(w, m, Ns) != 0) return -1;
    for (int n = 0; n < N; n++) {
        const Patch *a = &pt[n];
        const real *c2w = cam->poses + (size_t)a->v * 12;
        for (int j = 0; j < a->GH; j++)
            for (int i = 0; i < a->GW; i++) {
                const size_t r = (size_t)a->r0 + (size_t)j * a->GW + i;
                ray_for_pixel(c2w, cam->K, (real)(a->gx0 + a->sx + i + 0.5), (real)(a->gy0 + a->sy + j + 0.5),
                              w->o + 3 * r, w->d + 3 * r);
            }
    }
    /* the sharp renders, chunk by chunk, each in its own work */
    const int nch = (Ns + w->Rc - 1) / w->Rc;
#pragma omp parallel for schedule(dynamic, 1) if (nch > 1 && render_concurrent_chunks(&m->rs))
    for (int j = 0; j < nch; j++) {
        const int r0 = j * w->Rc, nr = Ns - r0 < w->Rc ? Ns - r0 : w->Rc;
        RenderRng rr = {seed, (uint64_t)step, r0};
        w->rw[j].need_ray_grad = 0;
        render_forward(&m->rs, P, &w->rw[j], nr, w->o + 3 * r0, w->d + 3 * r0, &rr);
        memcpy(w->rgb + 3 * (size_t)r0, render_final_rgb(&m->rs, &w->rw[j]), sizeof(real) * 3 * nr);
    }
    for (int j = 0; j < nch; j++) {
        const int nr = Ns - j * w->Rc < w->Rc ? Ns - j * w->Rc : w->Rc;
        st->samples += m->rs.hash ? (long long)w->rw[j].hw->total : (long long)nr * m->rs.N_samples;
        if (m->rs.hash)
            for (int r = 0; r < nr; r++) st->samples_used += w->rw[j].hw->used[r];
    }
    st->rays = Ns;
    /* blend, tone map, loss */
    for (int n = 0; n < N; n++) apply_A(&pt[n], Nb, T, w->rgb + 3 * (size_t)pt[n].r0, w->lin + (size_t)n * b3);
    tonemap_forward(&m->tm, P, w->lin, n3, w->tm_act, w->y);
    const double gscale = 2.0 / (double)n3;
    const double sse = patch_error(pt, N, S, im, w->y, gscale, w->dy);
    tonemap_backward(&m->tm, P, G, w->lin, n3, w->tm_act, w->dy, w->dlin);
    /* the sharp colours' direction: Gauss-Newton or the plain gradient */
    const double mu = m->shake.damping;
#pragma omp parallel for schedule(dynamic, 1) if (N > 1)
    for (int n = 0; n < N; n++) {
        const Patch *a = &pt[n];
        const size_t o = (size_t)n * b3;
        real *drgb = w->drgb + 3 * (size_t)a->r0;
        if (mu > 0)
            gn_direction(a, Nb, T, mu, m->shake.cg_iters, w->dlin + o, w->z + o, w->r + o, w->p + o, w->q + o,
                         w->ts + 3 * (size_t)a->r0, drgb);
        else
            apply_At(a, Nb, T, w->dlin + o, drgb);
    }
    /* the paths (serial: patches of one view share its control poses) and their own loss term */
    const double aux_w = blur_aux_weight(&m->blur, step + 1);
    real aux = 0;
    if (aux_w > 0) aux = (real)motion_aux(&m->blur.motion, P, G, (real)aux_w);
    const real *Spath = w->rgb, *dpath = w->dlin; /* what the paths' gradient goes through */
    w->path_loss = sse / (double)n3;
    const int edge_on = w->edge > 0, shape = edge_on && w->gm;
    if (edge_on) {
        /* the same loss through the edge-predicted render, for the paths only:
         * z, r and p (free once the directions are solved) hold its blurry
         * colours, their tone-mapped values and its gradient; the tone curve
         * keeps the gradient of the render itself */
        for (int n = 0; n < N; n++) {
            const size_t o = 3 * (size_t)pt[n].r0;
            edge_predict(&pt[n], w->edge, w->rgb + o, w->sp + o);
            apply_A(&pt[n], Nb, T, w->sp + o, w->z + (size_t)n * b3);
        }
        tonemap_forward(&m->tm, P, w->z, n3, w->tm_act, w->r);
        const double esse = patch_error(pt, N, S, im, w->r, gscale, w->p);
        tonemap_param_grads_save(&m->tm, G, w->tm_save);
        tonemap_backward(&m->tm, P, G, w->z, n3, w->tm_act, w->p, w->p);
        tonemap_param_grads_restore(&m->tm, G, w->tm_save);
        Spath = w->sp;
        dpath = w->p;
        w->path_loss = esse / (double)n3;
    }
    if (aux_w > 0) w->path_loss += aux_w * aux;
    const MotionBlur *mb = &m->blur.motion;
    const size_t nm = shape ? motion_param_count(mb) : 0;
    real *gkeep = NULL, *gplace = NULL, *gshape = NULL, *gzero = NULL;
    if (shape) { /* the render's own path gradient, for the paths' time averages */
        gkeep = w->gm, gplace = w->gm + nm, gshape = w->gm + 2 * nm, gzero = w->gm + 3 * nm;
        motion_grad_get(mb, G, gkeep);
        memset(gzero, 0, sizeof(real) * nm);
        motion_grad_put(mb, gzero, G);
        for (int n = 0; n < N; n++)
            path_backward(m, cam, &pt[n], S, T, w->rgb + 3 * (size_t)pt[n].r0, w->dlin + (size_t)n * b3, G);
        motion_grad_get(mb, G, gplace);
        motion_grad_put(mb, gzero, G);
    }
    for (int n = 0; n < N; n++)
        path_backward(m, cam, &pt[n], S, T, Spath + 3 * (size_t)pt[n].r0, dpath + (size_t)n * b3, G);
    if (shape) { /* the mask's gradient for the shapes only, on top of the aux term's */
        motion_grad_get(mb, G, gshape);
        motion_shape_mix(mb, P, gshape, gplace, gzero);
        for (size_t i = 0; i < nm; i++) gzero[i] += gkeep[i];
        motion_grad_put(mb, gzero, G);
    }
    /* the sharp renders' backward */
    for (int j = 0; j < nch; j++) {
        w->rw[j].dist_scale = (real)(m->distortion / (double)Ns);
        w->rw[j].prop_scale = (real)(m->interlevel / (double)Ns);
    }
#pragma omp parallel for schedule(dynamic, 1) if (nch > 1 && render_concurrent_chunks(&m->rs))
    for (int j = 0; j < nch; j++) {
        const int r0 = j * w->Rc, nr = Ns - r0 < w->Rc ? Ns - r0 : w->Rc;
        render_backward_local(&m->rs, P, G, &w->rw[j], nr, w->o + 3 * r0, w->d + 3 * r0, w->drgb + 3 * r0,
                              w->drgb0 + 3 * r0, NULL, NULL);
    }
    double dist = 0, il = 0;
    for (int j = 0; j < nch; j++) {
        const int r0 = j * w->Rc, nr = Ns - r0 < w->Rc ? Ns - r0 : w->Rc;
        RenderWork *rw = &w->rw[j];
        render_backward_finish(&m->rs, P, G, rw, nr, w->o + 3 * r0, w->d + 3 * r0, NULL, NULL);
        if (m->distortion > 0)
            for (int r = 0; r < nr; r++) dist += rw->hw->dist[r];
        if (m->has_prop)
            for (int r = 0; r < nr; r++) il += rw->hw->il[r];
    }
    st->mse = sse / (double)n3;
    st->align = aux;
    st->used_align = aux_w > 0;
    st->dist = dist / Ns;
    st->interlevel = il / Ns;
    st->loss = st->mse + (aux_w > 0 ? aux_w * aux : 0) + m->distortion * st->dist + m->interlevel * st->interlevel;
    st->psnr = -10.0 * log10(st->mse);
    return 0;
}
