#include "dsk.h"
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../core/rng.h"
#include "embed.h"

/* Activation layout (rows r = b * num_pt + k, R = B * num_pt rows):
 *   th    R x 2       tanh(pattern_pos) (for the tanh derivative)
 *   pin   R x 2       input_pos * pi / hwindow (the in_embed input)
 *   Z     R x (in_cnl + W)  [x, h_last]: x is the MLP input, read with row stride in_cnl + W
 *   H     num_hidden x R x W  hidden outputs after ReLU
 *   H1    R x W       linears1.0 output after ReLU
 *   O     R x out_cnl raw outputs
 *   wsm   R           softmax weights
 *   nxy   R x 2       new_xy = delta_pos + input_pos
 *   dt    R x 2       delta_trans * 0.01 */
typedef struct {
    real *th, *pin, *Z, *H, *H1, *O, *wsm, *nxy, *dt;
} DskAct;

static int zw(const Dsk *d) { return d->in_cnl + d->num_wide; }

static DskAct act_split(const Dsk *d, int B, real *a) {
    size_t R = (size_t)B * d->num_pt, W = (size_t)d->num_wide;
    DskAct s;
    s.th = a; a += R * 2;
    s.pin = a; a += R * 2;
    s.Z = a; a += R * (size_t)zw(d);
    s.H = a; a += (size_t)d->num_hidden * R * W;
    s.H1 = a; a += R * W;
    s.O = a; a += R * (size_t)d->out_cnl;
    s.wsm = a; a += R;
    s.nxy = a; a += R * 2;
    s.dt = a;
    return s;
}

size_t dsk_act_floats(const Dsk *d, int B) {
    size_t R = (size_t)B * d->num_pt, W = (size_t)d->num_wide;
    return R * (2 + 2 + (size_t)zw(d) + (size_t)d->num_hidden * W + W + (size_t)d->out_cnl + 1 + 2 + 2);
}

static int in_embed_cnl(const Dsk *d) { return d->in_embed > 0 ? embed_dim(2, d->in_embed) : 2; }
static int spatial_cnl(const Dsk *d) { return d->spatial_embed > 0 ? embed_dim(2, d->spatial_embed) : 0; }

void dsk_register(Dsk *d, ParamSet *ps, const char *prefix) {
    char name[PARAM_NAME_LEN];
    int npat = d->isglobal ? 1 : d->num_img;
    int shp[3] = {npat, d->num_pt, 2};
    const char *sep = (prefix && prefix[0]) ? "." : "";
    if (!prefix) prefix = "";
    if (d->num_hidden < 1) d->num_hidden = 1;
    if (d->num_hidden > DSK_MAX_HIDDEN) d->num_hidden = DSK_MAX_HIDDEN;
    d->in_cnl = in_embed_cnl(d) + d->img_embed + spatial_cnl(d);
    d->out_cnl = d->sv_trans ? 5 : 3;

    /* Registration order follows PyTorch's named_parameters(): the module's own
     * parameters (pattern_pos, pattern_trans, img_embed), then linears, linears1. */
    snprintf(name, sizeof name, "%s%spattern_pos", prefix, sep);
    d->pattern_pos = params_add(ps, name, 3, shp);
    d->pattern_trans = 0;
    if (d->global_trans) {
        snprintf(name, sizeof name, "%s%spattern_trans", prefix, sep);
        d->pattern_trans = params_add(ps, name, 3, shp);
    }
    d->img_embed_off = 0;
    if (d->img_embed > 0) {
        int es[2] = {d->num_img, d->img_embed};
        snprintf(name, sizeof name, "%s%simg_embed", prefix, sep);
        d->img_embed_off = params_add(ps, name, 2, es);
    }
    for (int i = 0; i < d->num_hidden; i++) {
        snprintf(name, sizeof name, "%s%slinears.%d", prefix, sep, 2 * i);
        linear_register(&d->lin[i], ps, name, i == 0 ? d->in_cnl : d->num_wide, d->num_wide);
    }
    snprintf(name, sizeof name, "%s%slinears1.0", prefix, sep);
    linear_register(&d->lin1[0], ps, name, d->shortcut ? zw(d) : d->num_wide, d->num_wide);
    snprintf(name, sizeof name, "%s%slinears1.2", prefix, sep);
    linear_register(&d->lin1[1], ps, name, d->num_wide, d->out_cnl);
}

/* Sub-streams in the high bits so that the tensors of one module draw distinct numbers. */
static uint64_t sub(unsigned long long stream, int i) { return (uint64_t)stream ^ ((uint64_t)(i + 1) << 48); }

static double xavier_gain(const Linear *L) { return (L->out == 2 || L->out == 3) ? 0.1 : 1.0; }

void dsk_init(const Dsk *d, real *P, unsigned long long seed, unsigned long long stream) {
    size_t npp = (size_t)(d->isglobal ? 1 : d->num_img) * d->num_pt * 2;
    for (size_t i = 0; i < npp; i++)
        P[d->pattern_pos + i] = (real)(rng_normal(seed, stream, i) * d->init_radius);
    if (d->global_trans)
        for (size_t i = 0; i < npp; i++) P[d->pattern_trans + i] = 0;
    for (int i = 0; i < d->num_hidden; i++)
        linear_init_xavier_normal(&d->lin[i], P, xavier_gain(&d->lin[i]), seed, sub(stream, i));
    for (int i = 0; i < 2; i++)
        linear_init_xavier_normal(&d->lin1[i], P, xavier_gain(&d->lin1[i]), seed, sub(stream, DSK_MAX_HIDDEN + i));
    if (d->img_embed > 0)
        memset(P + d->img_embed_off, 0, sizeof(real) * (size_t)d->num_img * d->img_embed);
}

static int pat_view(const Dsk *d, int v) { return d->isglobal ? 0 : v; }

/* The published pattern_pos / pattern_trans / img_embed are float32 even when the model is
 * float64, so tanh, the scaling and the in_embed PE run in float32 there. With emulation on,
 * the double build rounds those intermediates to float to reproduce float64 golden values. */
static int g_emulate_f32 = 0;
void dsk_emulate_f32_params(int on) { g_emulate_f32 = on; }
static DskInputHook g_hook = NULL;
static void *g_hook_ctx = NULL;
void dsk_set_input_hook(DskInputHook fn, void *ctx) { g_hook = fn; g_hook_ctx = ctx; }
static real f32(double x) {
#ifdef DN_REAL_IS_DOUBLE
    if (g_emulate_f32) return (real)(float)x;
#endif
    return (real)x;
}

void dsk_forward(const Dsk *d, const real *P, const DskBatch *b, const real *jitter, real *act,
                 real *rays, real *weight, real *align) {
    const int B = b->B, NP = d->num_pt, W = d->num_wide, ld = zw(d);
    const size_t R = (size_t)B * NP;
    const int ie = in_embed_cnl(d), se = spatial_cnl(d);
    const double h = d->hwindow;
    DskAct a = act_split(d, B, act);

    /* MLP input rows: [PE(input_pos * pi / h), img_embed[v], PE(s)] */
    real *spat = se > 0 ? malloc(sizeof(real) * (size_t)B * 2) : NULL;
    for (int i = 0; i < B; i++) {
        int v = b->img_idx[i];
        const real *pp = P + d->pattern_pos + (size_t)pat_view(d, v) * NP * 2;
        for (int k = 0; k < NP; k++) {
            size_t r = (size_t)i * NP + k;
            for (int c = 0; c < 2; c++) {
                real t = f32(tanh((double)pp[k * 2 + c]));
                real pos = f32(t * h);
                if (jitter) pos = f32(pos + f32(jitter[r * 2 + c] * (double)f32(d->random_hwindow)));
                a.th[r * 2 + c] = t;
                a.nxy[r * 2 + c] = pos; /* input_pos for now; delta_pos is added below */
                a.pin[r * 2 + c] = d->in_embed > 0 ? f32(pos * (double)f32(DN_PI / h)) : pos;
            }
            if (d->img_embed > 0)
                memcpy(a.Z + r * ld + ie, P + d->img_embed_off + (size_t)v * d->img_embed,
                       sizeof(real) * (size_t)d->img_embed);
        }
        if (spat) {
            spat[i * 2 + 0] = (real)(b->rays_x[i] / (b->W / 2 / DN_PI) - DN_PI);
            spat[i * 2 + 1] = (real)(b->rays_y[i] / (b->H / 2 / DN_PI) - DN_PI);
        }
    }
    if (d->in_embed > 0) {
        embed_forward(a.pin, 2, (int)R, 2, d->in_embed, a.Z, ld);
#ifdef DN_REAL_IS_DOUBLE
        if (g_emulate_f32)
            for (size_t r = 0; r < R; r++)
                for (int c = 0; c < ie; c++) a.Z[r * ld + c] = f32(a.Z[r * ld + c]);
#endif
    }
    else
        for (size_t r = 0; r < R; r++) { a.Z[r * ld] = a.pin[r * 2]; a.Z[r * ld + 1] = a.pin[r * 2 + 1]; }
    if (spat) {
        real *sp = malloc(sizeof(real) * (size_t)B * se);
        embed_forward(spat, 2, B, 2, d->spatial_embed, sp, se);
        for (size_t r = 0; r < R; r++)
            memcpy(a.Z + r * ld + ie + d->img_embed, sp + (r / NP) * se, sizeof(real) * se);
        free(sp);
        free(spat);
    }

    if (g_hook) g_hook(a.Z, ld, (int)R, g_hook_ctx);

    /* MLP */
    const real *x = a.Z;
    int ldx = ld;
    for (int l = 0; l < d->num_hidden; l++) {
        real *Hl = a.H + (size_t)l * R * W;
        linear_forward(&d->lin[l], P, x, ldx, (int)R, Hl);
        relu_forward(Hl, R * W);
        x = Hl;
        ldx = W;
    }
    if (d->shortcut) {
        for (size_t r = 0; r < R; r++) memcpy(a.Z + r * ld + d->in_cnl, x + r * W, sizeof(real) * W);
        x = a.Z;
        ldx = ld;
    }
    linear_forward(&d->lin1[0], P, x, ldx, (int)R, a.H1);
    relu_forward(a.H1, R * W);
    linear_forward(&d->lin1[1], P, a.H1, W, (int)R, a.O);

    /* Heads, rays, alignment */
    const int oc = d->out_cnl, op = d->sv_trans ? 2 : 0;
    const double fx = b->K[0], cx = b->K[2], fy = b->K[4], cy = b->K[5];
    double al_pos = 0, al_trans = 0;
    for (int i = 0; i < B; i++) {
        int v = b->img_idx[i];
        const real *pose = b->poses + (size_t)v * 12;
        double mx = -INFINITY, s = 0;
        for (int k = 0; k < NP; k++) {
            double wk = (double)a.O[((size_t)i * NP + k) * oc + op + 2];
            if (wk > mx) mx = wk;
        }
        for (int k = 0; k < NP; k++) {
            size_t r = (size_t)i * NP + k;
            double e = exp((double)a.O[r * oc + op + 2] - mx);
            a.wsm[r] = (real)e;
            s += e;
        }
        for (int k = 0; k < NP; k++) {
            size_t r = (size_t)i * NP + k;
            a.wsm[r] = (real)(a.wsm[r] / s);
            weight[r] = d->anchor_w > 0 ? (real)((1 - d->anchor_w) * a.wsm[r] + (k == 0 ? d->anchor_w : 0)) : a.wsm[r];
            real t0 = 0, t1 = 0;
            if (d->global_trans) {
                const real *pt = P + d->pattern_trans + ((size_t)pat_view(d, v) * NP + k) * 2;
                t0 = pt[0]; t1 = pt[1];
            } else if (d->sv_trans) {
                t0 = a.O[r * oc]; t1 = a.O[r * oc + 1];
            }
            t0 = (real)(t0 * 0.01);
            t1 = (real)(t1 * 0.01);
            a.dt[r * 2] = t0;
            a.dt[r * 2 + 1] = t1;
            a.nxy[r * 2] += a.O[r * oc + op];
            a.nxy[r * 2 + 1] += a.O[r * oc + op + 1];
            real rx = (real)((b->rays_x[i] - cx + a.nxy[r * 2]) / fx);
            real ry = (real)(-(b->rays_y[i] - cy + a.nxy[r * 2 + 1]) / fy);
            real dir[3] = {rx - t0, ry - t1, -1};
            real *ro = rays + r * 6;
            for (int c = 0; c < 3; c++) {
                const real *Rw = pose + c * 4;
                ro[c * 2 + 1] = Rw[0] * dir[0] + Rw[1] * dir[1] + Rw[2] * dir[2];
                ro[c * 2 + 0] = Rw[0] * t0 + Rw[1] * t1 + Rw[3];
            }
            if (k == 0) {
                al_pos += fabs((double)a.nxy[r * 2]) + fabs((double)a.nxy[r * 2 + 1]);
                al_trans += fabs((double)t0) + fabs((double)t1);
            }
        }
    }
    *align = (real)(al_pos / (2.0 * B) + 10.0 * (al_trans / (2.0 * B)));
}

static real sgn(real x) { return (real)((x > 0) - (x < 0)); }

void dsk_backward(const Dsk *d, const real *P, real *G, const DskBatch *b, const real *act,
                  const real *drays, const real *dweight, real dalign) {
    const int B = b->B, NP = d->num_pt, W = d->num_wide, ld = zw(d), oc = d->out_cnl;
    const int op = d->sv_trans ? 2 : 0, ie = in_embed_cnl(d);
    const size_t R = (size_t)B * NP;
    const double h = d->hwindow, fx = b->K[0], fy = b->K[4];
    DskAct a = act_split(d, B, (real *)act);

    real *dO = calloc(R * oc, sizeof(real));
    real *dpos = malloc(sizeof(real) * R * 2); /* d input_pos */
    real *dZ = calloc(R * (size_t)ld, sizeof(real));
    real *dH = malloc(sizeof(real) * R * W);
    real *dH2 = malloc(sizeof(real) * R * W);
    if (!dO || !dpos || !dZ || !dH || !dH2) {
        /* Backward has no error channel; out of memory leaves G untouched. */
        fprintf(stderr, "dsk.c: out of memory in dsk_backward\n");
        free(dO); free(dpos); free(dZ); free(dH); free(dH2);
        return;
    }

    const double ga = (double)dalign / (2.0 * B);
    for (int i = 0; i < B; i++) {
        int v = b->img_idx[i];
        const real *pose = b->poses + (size_t)v * 12;
        /* d softmax = (1 - anchor_w) d weight */
        const double ks = d->anchor_w > 0 ? 1 - d->anchor_w : 1;
        double sw = 0;
        for (int k = 0; k < NP; k++) sw += (double)a.wsm[i * NP + k] * dweight[i * NP + k];
        sw *= ks;
        for (int k = 0; k < NP; k++) {
            size_t r = (size_t)i * NP + k;
            const real *dr = drays + r * 6;
            real ddir[3], dto[2];
            for (int c = 0; c < 3; c++)  /* R^T applied to d direction and d origin */
                ddir[c] = pose[c] * dr[1] + pose[4 + c] * dr[3] + pose[8 + c] * dr[5];
            for (int c = 0; c < 2; c++)
                dto[c] = pose[c] * dr[0] + pose[4 + c] * dr[2] + pose[8 + c] * dr[4];
            real dnx = (real)(ddir[0] / fx), dny = (real)(-ddir[1] / fy);
            real ddt0 = dto[0] - ddir[0], ddt1 = dto[1] - ddir[1];
            if (k == 0) {
                dnx += (real)(ga * sgn(a.nxy[r * 2]));
                dny += (real)(ga * sgn(a.nxy[r * 2 + 1]));
                ddt0 += (real)(10.0 * ga * sgn(a.dt[r * 2]));
                ddt1 += (real)(10.0 * ga * sgn(a.dt[r * 2 + 1]));
            }
            ddt0 = (real)(ddt0 * 0.01);
            ddt1 = (real)(ddt1 * 0.01);
            if (d->global_trans) {
                real *gt = G + d->pattern_trans + ((size_t)pat_view(d, v) * NP + k) * 2;
                gt[0] += ddt0;
                gt[1] += ddt1;
            } else if (d->sv_trans) {
                dO[r * oc] = ddt0;
                dO[r * oc + 1] = ddt1;
            }
            dO[r * oc + op] = dnx;
            dO[r * oc + op + 1] = dny;
            dpos[r * 2] = dnx;
            dpos[r * 2 + 1] = dny;
            dO[r * oc + op + 2] = (real)(a.wsm[r] * (ks * dweight[r] - sw));
        }
    }

    /* MLP backward; dZ collects d x (first in_cnl columns) and, with the shortcut, d h_last. */
    const real *hl = a.H + (size_t)(d->num_hidden - 1) * R * W;
    linear_backward(&d->lin1[1], P, G, a.H1, W, (int)R, dO, dH, W, 0);
    relu_backward(a.H1, dH, R * W);
    if (d->shortcut) {
        linear_backward(&d->lin1[0], P, G, a.Z, ld, (int)R, dH, dZ, ld, 0);
        for (size_t r = 0; r < R; r++) memcpy(dH2 + r * W, dZ + r * ld + d->in_cnl, sizeof(real) * W);
    } else {
        linear_backward(&d->lin1[0], P, G, hl, W, (int)R, dH, dH2, W, 0);
    }
    /* dH2 = d h_last */
    for (int l = d->num_hidden - 1; l >= 0; l--) {
        const real *Hl = a.H + (size_t)l * R * W;
        relu_backward(Hl, dH2, R * W);
        if (l > 0) {
            linear_backward(&d->lin[l], P, G, Hl - R * W, W, (int)R, dH2, dH, W, 0);
            real *t = dH; dH = dH2; dH2 = t;
        } else {
            linear_backward(&d->lin[0], P, G, a.Z, ld, (int)R, dH2, dZ, ld, d->shortcut);
        }
    }

    /* d x -> input_pos (through PE), img_embed */
    if (d->in_embed > 0) {
        real *dpin = calloc(R * 2, sizeof(real));
        if (dpin) {
            embed_backward(a.pin, 2, (int)R, 2, d->in_embed, dZ, ld, dpin, 2);
            for (size_t j = 0; j < R * 2; j++) dpos[j] += (real)(dpin[j] * (DN_PI / h));
            free(dpin);
        }
    } else {
        for (size_t r = 0; r < R; r++) { dpos[r * 2] += dZ[r * ld]; dpos[r * 2 + 1] += dZ[r * ld + 1]; }
    }
    for (int i = 0; i < B; i++) {
        int v = b->img_idx[i];
        real *gp = G + d->pattern_pos + (size_t)pat_view(d, v) * NP * 2;
        for (int k = 0; k < NP; k++) {
            size_t r = (size_t)i * NP + k;
            for (int c = 0; c < 2; c++) {
                real t = a.th[r * 2 + c];
                gp[k * 2 + c] += (real)(dpos[r * 2 + c] * h * (1 - t * t));
            }
            if (d->img_embed > 0) {
                real *ge = G + d->img_embed_off + (size_t)v * d->img_embed;
                const real *dz = dZ + r * ld + ie;
                for (int c = 0; c < d->img_embed; c++) ge[c] += dz[c];
            }
        }
    }
    free(dO); free(dpos); free(dZ); free(dH); free(dH2);
}
