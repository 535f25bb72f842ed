/* DSK (published DSKnet): golden float64 case (forward and every parameter gradient),
 * finite-difference checks of the backward over config variants, init statistics. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/rng.h"
#include "../src/model/dsk.h"
#include "testutil.h"

#define GC "dsk"

static void golden_config(Dsk *d) {
    memset(d, 0, sizeof *d);
    d->num_img = 6;
    d->num_pt = 5;
    d->hwindow = 10;
    d->random_hwindow = 0;
    d->init_radius = 0.1;
    d->in_embed = 2;
    d->img_embed = 32;
    d->spatial_embed = 2;
    d->num_hidden = 4;
    d->num_wide = 64;
    d->shortcut = 1;
    d->sv_trans = 1;
}

/* The golden case names parameters without the "kernelsnet." prefix. */
static const char *golden_name(const char *name) {
    const char *pre = "kernelsnet.";
    return strncmp(name, pre, strlen(pre)) == 0 ? name + strlen(pre) : name;
}

/* The published pattern_pos / img_embed are float32, so the golden MLP input columns
 * 0..9 (p * pi / h and its sin/cos) are float32 values. dsk_emulate_f32_params rounds our
 * double results to float, which agrees with torch's float32 tanh and scaling everywhere
 * but with its float32 sin/cos only up to one ulp (torch's vectorised float sin/cos are not
 * correctly rounded; about a third of the (view, point) pairs have one or two such values).
 * Each such value shifts the rays by ~1e-9..1e-8 and the weights by ~1e-7, far above 1e-9.
 * So, per (view, point) pair whose rays miss, the test searches one or two +-1 ulp changes
 * of its 8 float32 sin/cos inputs that make the rays exact (the rays of a row depend on that
 * row's input only), then checks everything (rays, weights, align, all gradients, which the
 * search never looks at) at 1e-9 on these recovered inputs. */
#define NFLIP 64
typedef struct {
    int n;
    int v[NFLIP], k[NFLIP], col[NFLIP], dir[NFLIP];
    const int *img_idx;
    int np;
} Flips;

static void flip_hook(real *x, int ldx, int rows, void *ctx) {
    const Flips *f = ctx;
    for (int r = 0; r < rows; r++)
        for (int q = 0; q < f->n; q++)
            if (f->img_idx[r / f->np] == f->v[q] && r % f->np == f->k[q]) {
                real *e = x + (size_t)r * ldx + f->col[q];
                *e = (real)nextafterf((float)*e, f->dir[q] > 0 ? INFINITY : -INFINITY);
            }
}

/* Largest |rays - golden| over the rows of pair (v, k). */
static double pair_err(const Dsk *d, const real *P, const DskBatch *b, real *act, real *rays, real *w,
                       const double *grays, int v, int k) {
    real align;
    double e = 0;
    dsk_forward(d, P, b, NULL, act, rays, w, &align);
    for (int i = 0; i < b->B; i++)
        if (b->img_idx[i] == v)
            for (int c = 0; c < 6; c++) {
                size_t j = ((size_t)i * d->num_pt + k) * 6 + c;
                e = fmax(e, fabs(rays[j] - grays[j]));
            }
    return e;
}

static void test_golden(void) {
    Dsk d;
    ParamSet ps;
    golden_config(&d);
    params_init(&ps);
    dsk_register(&d, &ps, "kernelsnet");
    CHECK(d.in_cnl == 52 && d.out_cnl == 5);
    CHECK(params_alloc(&ps) == 0);
    CHECK(ps.ntensors == 2 + 2 * 6);
    for (int i = 0; i < ps.ntensors; i++) {
        char g[128];
        size_t n;
        snprintf(g, sizeof g, "param.%s", golden_name(ps.t[i].name));
        real *v = tu_load(GC, g, &n);
        CHECK(n == ps.t[i].count);
        if (n == ps.t[i].count) memcpy(ps.data + ps.t[i].offset, v, n * sizeof(real));
        free(v);
    }
    CHECK(params_find(&ps, "kernelsnet.linears.6.weight") && params_find(&ps, "kernelsnet.linears1.2.bias"));

    size_t B, np;
    double *idx = tu_load_f64(GC, "images_idx", &B);
    real *rx = tu_load(GC, "rays_x", NULL), *ry = tu_load(GC, "rays_y", NULL);
    real *poses = tu_load(GC, "param.poses", &np);
    double *K = tu_load_f64(GC, "K", NULL), *HW = tu_load_f64(GC, "HW", NULL);
    CHECK(np == 6 * 12);
    int *ii = malloc(B * sizeof(int));
    for (size_t i = 0; i < B; i++) ii[i] = (int)idx[i];
    DskBatch b = {.B = (int)B, .img_idx = ii, .rays_x = rx, .rays_y = ry, .H = HW[0], .W = HW[1], .poses = poses};
    memcpy(b.K, K, sizeof b.K);

    size_t R = B * d.num_pt;
    real *act = malloc(dsk_act_floats(&d, (int)B) * sizeof(real));
    real *rays = malloc(R * 6 * sizeof(real)), *w = malloc(R * sizeof(real)), align;
    double *grays = tu_load_f64(GC, "rays", NULL), *gw = tu_load_f64(GC, "weight", NULL);
    double *galign = tu_load_f64(GC, "align", NULL);

    dsk_emulate_f32_params(1);
    /* Plain forward (no recovered inputs): bounded by the float32 sin/cos ulp effect. */
    dsk_forward(&d, ps.data, &b, NULL, act, rays, w, &align);
    tu_close("dsk rays (plain, f32-ulp bound 3e-8)", rays, grays, R * 6, 1e-9, 3e-8);
    tu_close("dsk weight (plain, f32-ulp bound 3e-7)", w, gw, R, 1e-9, 3e-7);

    Flips f = {.n = 0, .img_idx = ii, .np = d.num_pt};
    dsk_set_input_hook(flip_hook, &f);
    const double exact = 1e-12; /* rays are O(1): exact up to double round-off */
    int pairs = 0, fixed = 0, nbad = 0;
    for (int v = 0; v < d.num_img; v++)
        for (int k = 0; k < d.num_pt; k++) {
            int used = 0;
            for (size_t i = 0; i < B; i++) used |= ii[i] == v;
            if (!used) continue;
            pairs++;
            if (pair_err(&d, ps.data, &b, act, rays, w, grays, v, k) <= exact) continue;
            int found = 0, n0 = f.n;
            /* one change, then two; columns 2..9 are the float32 sin/cos of the in_embed PE */
            for (int c1 = 2; c1 < 10 && !found; c1++)
                for (int s1 = -1; s1 <= 1 && !found; s1 += 2)
                    for (int c2 = c1; c2 < 10 && !found; c2++)
                        for (int s2 = (c2 == c1 ? 0 : -1); s2 <= 1 && !found; s2 += 2) {
                            if (f.n + 2 > NFLIP) break;
                            f.n = n0;
                            f.v[f.n] = v; f.k[f.n] = k; f.col[f.n] = c1; f.dir[f.n] = s1; f.n++;
                            if (c2 != c1) { f.v[f.n] = v; f.k[f.n] = k; f.col[f.n] = c2; f.dir[f.n] = s2; f.n++; }
                            found = pair_err(&d, ps.data, &b, act, rays, w, grays, v, k) <= exact;
                        }
            if (found) fixed++;
            else { f.n = n0; nbad++; }
        }
    printf("float32 sin/cos: %d of %d (view, point) pairs needed 1-2 ulp changes (%d values), %d unresolved\n",
           fixed, pairs, f.n, nbad);
    CHECK(nbad == 0);
    CHECK(fixed <= pairs / 2); /* a semantic error would break every pair, not a few */

    dsk_forward(&d, ps.data, &b, NULL, act, rays, w, &align);
    /* float64 reference, same formulas: 1e-9 relative; atol 1e-12 for entries near 0 */
    tu_close("dsk rays", rays, grays, R * 6, 1e-9, 1e-12);
    tu_close("dsk weight", w, gw, R, 1e-9, 0);
    tu_close("dsk align", &align, galign, 1, 1e-9, 0);

    real *Gr = tu_load(GC, "G_rays", NULL), *Gw = tu_load(GC, "G_weight", NULL);
    params_zero_grad(&ps);
    dsk_backward(&d, ps.data, ps.grad, &b, act, Gr, Gw, 1);
    for (int i = 0; i < ps.ntensors; i++) {
        char g[128];
        size_t n;
        snprintf(g, sizeof g, "grad.%s", golden_name(ps.t[i].name));
        double *ref = tu_load_f64(GC, g, &n);
        /* float64 tensors: 1e-9 relative, plus 1e-11 of the tensor's max as atol for entries
         * that are sums of cancelling terms (e.g. linears1.2.bias[4] is exactly 0 by the
         * softmax, ours is 1e-16). pattern_pos and img_embed gradients were computed by
         * torch in float32 (their parameters are float32): relative 1e-6, atol 1e-6 of max. */
        int f32 = strstr(g, "pattern_pos") || strstr(g, "img_embed");
        double mx = 0;
        for (size_t j = 0; j < n; j++) mx = fmax(mx, fabs(ref[j]));
        CHECK(n == ps.t[i].count);
        tu_close(g, ps.grad + ps.t[i].offset, ref, n, f32 ? 1e-6 : 1e-9, (f32 ? 1e-6 : 1e-11) * mx);
        if (!f32) tu_close_norm(g, ps.grad + ps.t[i].offset, ref, n, 1e-9);
        free(ref);
    }
    dsk_set_input_hook(NULL, NULL);
    dsk_emulate_f32_params(0);
    free(idx); free(rx); free(ry); free(poses); free(K); free(HW); free(ii); free(act); free(rays); free(w);
    free(grays); free(gw); free(galign); free(Gr); free(Gw);
    params_free(&ps);
}

/* ---- finite differences ---- */

typedef struct {
    const Dsk *d;
    const DskBatch *b;
    const real *jit, *Gr, *Gw;
    real dalign;
    real *act, *rays, *w;
} FdCtx;

static double fd_loss(FdCtx *c, const real *P) {
    real align;
    size_t R = (size_t)c->b->B * c->d->num_pt;
    dsk_forward(c->d, P, c->b, c->jit, c->act, c->rays, c->w, &align);
    double s = (double)c->dalign * align;
    for (size_t j = 0; j < R * 6; j++) s += (double)c->rays[j] * c->Gr[j];
    for (size_t j = 0; j < R; j++) s += (double)c->w[j] * c->Gw[j];
    return s;
}

static void fd_variant(const char *label, Dsk d, int use_jitter) {
    enum { B = 7 };
    const int nimg = d.num_img;
    ParamSet ps;
    params_init(&ps);
    dsk_register(&d, &ps, "kernelsnet");
    if (params_alloc(&ps) != 0) { CHECK(0); return; }
    /* random parameters, larger than the init so every path carries gradient */
    unsigned long long s = 1000 + (unsigned long long)label[0] * 7 + (unsigned long long)strlen(label);
    for (size_t j = 0; j < ps.total; j++) ps.data[j] = (real)(0.3 * rng_normal(s, 1, j));
    for (int l = 0; l < d.num_hidden; l++)
        linear_init_xavier_normal(&d.lin[l], ps.data, 1.5, s, 10 + l);
    linear_init_xavier_normal(&d.lin1[0], ps.data, 1.5, s, 30);
    linear_init_xavier_normal(&d.lin1[1], ps.data, 3.0, s, 31);
    for (int l = 0; l < d.num_hidden; l++)
        for (int o = 0; o < d.num_wide; o++) ps.data[d.lin[l].b + o] = (real)(0.1 * rng_normal(s, 40 + l, o));
    int npat = d.isglobal ? 1 : nimg;
    for (int j = 0; j < npat * d.num_pt * 2; j++) ps.data[d.pattern_pos + j] = (real)(0.8 * rng_normal(s, 2, j));
    if (d.global_trans)
        for (int j = 0; j < npat * d.num_pt * 2; j++) ps.data[d.pattern_trans + j] = (real)(2 * rng_normal(s, 3, j));

    int ii[B];
    real rx[B], ry[B], poses[12 * 4], jit[B * 5 * 2], Gr[B * 5 * 6], Gw[B * 5];
    for (int i = 0; i < B; i++) {
        ii[i] = i % nimg;
        rx[i] = (real)(floor(60 * rng_uniform(s, 4, i)) + 0.5);
        ry[i] = (real)(floor(40 * rng_uniform(s, 5, i)) + 0.5);
    }
    for (int v = 0; v < nimg; v++)
        for (int j = 0; j < 12; j++) poses[v * 12 + j] = (real)rng_normal(s, 6, v * 12 + j);
    for (int j = 0; j < B * d.num_pt * 2; j++) jit[j] = (real)rng_normal(s, 7, j);
    for (int j = 0; j < B * d.num_pt * 6; j++) Gr[j] = (real)rng_normal(s, 8, j);
    for (int j = 0; j < B * d.num_pt; j++) Gw[j] = (real)rng_normal(s, 9, j);
    DskBatch b = {.B = B, .img_idx = ii, .rays_x = rx, .rays_y = ry, .H = 40, .W = 60, .poses = poses,
                  .K = {50, 0, 30, 0, 55, 20, 0, 0, 1}};
    size_t R = (size_t)B * d.num_pt;
    FdCtx c = {&d, &b, use_jitter ? jit : NULL, Gr, Gw, (real)0.7, malloc(dsk_act_floats(&d, B) * sizeof(real)),
               malloc(R * 6 * sizeof(real)), malloc(R * sizeof(real))};
    fd_loss(&c, ps.data);
    params_zero_grad(&ps);
    dsk_backward(&d, ps.data, ps.grad, &b, c.act, Gr, Gw, c.dalign);

    /* Central differences in double (eps 1e-6: truncation ~1e-12, round-off ~1e-10 of the
     * loss); compared per tensor to 1e-6 of the tensor's largest gradient. */
    const double eps = 1e-6;
    real *g = ps.grad;
    for (int t = 0; t < ps.ntensors; t++) {
        const ParamTensor *T = &ps.t[t];
        double maxe = 0, maxg = 0;
        /* at most ~48 entries per tensor (a fixed stride) keeps the test fast */
        size_t stride = T->count > 48 ? T->count / 48 : 1;
        for (size_t j = T->offset; j < T->offset + T->count; j += stride) {
            real keep = ps.data[j];
            ps.data[j] = keep + eps;
            double lp = fd_loss(&c, ps.data);
            ps.data[j] = keep - eps;
            double lm = fd_loss(&c, ps.data);
            ps.data[j] = keep;
            double fd = (lp - lm) / (2 * eps);
            maxe = fmax(maxe, fabs(fd - g[j]));
            maxg = fmax(maxg, fabs(g[j]));
        }
        double rel = maxg > 0 ? maxe / maxg : maxe;
        /* with sv_trans and global_trans, linears1.2's rows 0-1 get zero gradient, but not the whole tensor */
        int ok = rel < 1e-6 && maxg > 0;
        char lab[160];
        snprintf(lab, sizeof lab, "FD %s %s", label, T->name);
        printf("%-56s %s  n=%zu rel %.3g (max|g| %.3g)\n", lab, ok ? "ok  " : "FAIL", T->count, rel, maxg);
        if (!ok) tu_failures++;
    }
    if (d.sv_trans && d.global_trans) { /* MLP's delta_trans outputs are overridden: no gradient */
        double z = 0;
        for (int j = 0; j < 2 * d.num_wide; j++) z += fabs(g[d.lin1[1].w + j]);
        z += fabs(g[d.lin1[1].b]) + fabs(g[d.lin1[1].b + 1]);
        CHECK(z == 0);
    }
    free(c.act); free(c.rays); free(c.w);
    params_free(&ps);
}

static Dsk small_config(void) {
    Dsk d;
    memset(&d, 0, sizeof d);
    d.num_img = 3;
    d.num_pt = 5;
    d.hwindow = 10;
    d.random_hwindow = 0.15;
    d.init_radius = 0.1;
    d.in_embed = 2;
    d.img_embed = 4;
    d.spatial_embed = 2;
    d.num_hidden = 3;
    d.num_wide = 12;
    d.shortcut = 1;
    d.sv_trans = 1;
    return d;
}

static void test_fd(void) {
    Dsk d = small_config();
    fd_variant("base", d, 0);
    fd_variant("jitter", d, 1);
    d = small_config(); d.sv_trans = 0;
    fd_variant("no-sv_trans", d, 1);
    d = small_config(); d.global_trans = 1;
    fd_variant("global_trans+sv", d, 1);
    d = small_config(); d.global_trans = 1; d.sv_trans = 0;
    fd_variant("global_trans", d, 1);
    d = small_config(); d.isglobal = 1; d.global_trans = 1;
    fd_variant("isglobal", d, 1);
    d = small_config(); d.shortcut = 0;
    fd_variant("no-shortcut", d, 1);
    d = small_config(); d.in_embed = 0; d.spatial_embed = 0; d.num_hidden = 1;
    fd_variant("raw-input", d, 1);
    d = small_config(); d.anchor_w = 0.2;
    fd_variant("anchor_weight", d, 1);
}

/* kernel_anchor_weight a: weight = (1 - a) softmax + a on point 0; the weights
 * still sum to 1, point 0 keeps at least a, and a = 0 is the published output. */
static void test_anchor_weight(void) {
    Dsk d = small_config();
    ParamSet ps;
    params_init(&ps);
    dsk_register(&d, &ps, "kernelsnet");
    CHECK(params_alloc(&ps) == 0);
    for (size_t j = 0; j < ps.total; j++) ps.data[j] = (real)(0.3 * rng_normal(77, 1, j));
    enum { B = 4 };
    int ii[B] = {0, 1, 2, 1};
    real rx[B] = {3.5, 20.5, 41.5, 59.5}, ry[B] = {1.5, 11.5, 30.5, 39.5}, poses[36];
    for (int j = 0; j < 36; j++) poses[j] = (real)rng_normal(77, 2, j);
    DskBatch b = {.B = B, .img_idx = ii, .rays_x = rx, .rays_y = ry, .H = 40, .W = 60, .poses = poses,
                  .K = {50, 0, 30, 0, 55, 20, 0, 0, 1}};
    const size_t R = (size_t)B * d.num_pt;
    real *act = malloc(dsk_act_floats(&d, B) * sizeof(real)), rays0[B * 5 * 6], rays1[B * 5 * 6], w0[B * 5],
         w1[B * 5], al0, al1;
    dsk_forward(&d, ps.data, &b, NULL, act, rays0, w0, &al0);
    d.anchor_w = 0.25;
    dsk_forward(&d, ps.data, &b, NULL, act, rays1, w1, &al1);
    int ok = memcmp(rays0, rays1, sizeof rays0) == 0 && al0 == al1;
    for (int i = 0; i < B; i++) {
        double s = 0;
        for (int k = 0; k < d.num_pt; k++) {
            size_t r = (size_t)i * d.num_pt + k;
            double want = 0.75 * w0[r] + (k == 0 ? 0.25 : 0);
            ok &= fabs(w1[r] - want) <= 1e-15;
            s += w1[r];
        }
        ok &= fabs(s - 1) <= 1e-14 && w1[(size_t)i * d.num_pt] >= 0.25;
    }
    (void)R;
    printf("%-56s %s\n", "kernel_anchor_weight 0.25: rays unchanged, weights", ok ? "ok  " : "FAIL");
    if (!ok) tu_failures++;
    free(act);
    params_free(&ps);
}

/* Semantics not covered by the golden case: jitter scaling, global_trans origins. */
static void test_semantics(void) {
    Dsk d = small_config();
    d.global_trans = 1;
    d.num_pt = 2;
    ParamSet ps;
    params_init(&ps);
    dsk_register(&d, &ps, "kernelsnet");
    CHECK(params_alloc(&ps) == 0);
    CHECK(params_find(&ps, "kernelsnet.pattern_trans") != NULL);
    /* all-zero MLP: delta_pos = 0, weights uniform */
    for (int j = 0; j < 3 * 2 * 2; j++) {
        ps.data[d.pattern_pos + j] = (real)(0.1 * (j + 1));
        ps.data[d.pattern_trans + j] = (real)(j - 5);
    }
    int ii[1] = {2};
    real rx[1] = {10.5}, ry[1] = {7.5}, jit[4] = {1, -2, 0.5, 3}, poses[36];
    for (int j = 0; j < 36; j++) poses[j] = (real)(0.1 * j - 1);
    DskBatch b = {.B = 1, .img_idx = ii, .rays_x = rx, .rays_y = ry, .H = 40, .W = 60, .poses = poses,
                  .K = {50, 0, 30, 0, 55, 20, 0, 0, 1}};
    real *act = malloc(dsk_act_floats(&d, 1) * sizeof(real)), rays[12], w[2], align;
    dsk_forward(&d, ps.data, &b, jit, act, rays, w, &align);
    CHECK(fabs(w[0] - 0.5) < 1e-15 && fabs(w[1] - 0.5) < 1e-15);
    const real *pose = poses + 24;
    double al = 0;
    for (int k = 0; k < 2; k++) {
        double p[2], t[2];
        for (int c = 0; c < 2; c++) {
            p[c] = tanh(0.1 * (8 + 2 * k + c + 1)) * 10 + jit[k * 2 + c] * 0.15;
            t[c] = 0.01 * (8 + 2 * k + c - 5);
        }
        double dir[3] = {(10.5 - 30 + p[0]) / 50 - t[0], -(7.5 - 20 + p[1]) / 55 - t[1], -1};
        for (int c = 0; c < 3; c++) {
            double o = pose[c * 4] * t[0] + pose[c * 4 + 1] * t[1] + pose[c * 4 + 3];
            double dd = pose[c * 4] * dir[0] + pose[c * 4 + 1] * dir[1] + pose[c * 4 + 2] * dir[2];
            CHECK(fabs(rays[k * 6 + c * 2] - o) < 1e-12);
            CHECK(fabs(rays[k * 6 + c * 2 + 1] - dd) < 1e-12);
        }
        if (k == 0) al = (fabs(p[0]) + fabs(p[1])) / 2 + 10 * (fabs(t[0]) + fabs(t[1])) / 2;
    }
    CHECK(fabs(align - al) < 1e-12);
    free(act);
    params_free(&ps);
}

static void test_init(void) {
    Dsk d;
    golden_config(&d);
    d.num_img = 40;
    ParamSet ps;
    params_init(&ps);
    dsk_register(&d, &ps, "kernelsnet");
    CHECK(params_alloc(&ps) == 0);
    dsk_init(&d, ps.data, 5, RNG_STREAM_INIT);
    /* empirical std within 10% of the target (n >= 400 samples per tensor) */
    double s2 = 0;
    size_t n = (size_t)d.num_img * d.num_pt * 2;
    for (size_t j = 0; j < n; j++) s2 += ps.data[d.pattern_pos + j] * ps.data[d.pattern_pos + j];
    CHECK(fabs(sqrt(s2 / n) / 0.1 - 1) < 0.1);
    for (int j = 0; j < d.num_img * d.img_embed; j++) CHECK(ps.data[d.img_embed_off + j] == 0);
    const Linear *Ls[3] = {&d.lin[0], &d.lin1[0], &d.lin1[1]};
    for (int l = 0; l < 3; l++) {
        const Linear *L = Ls[l];
        double want = sqrt(2.0 / (L->in + L->out)); /* linears1.2 has 5 outputs: gain 1 */
        s2 = 0;
        for (int j = 0; j < L->in * L->out; j++) s2 += ps.data[L->w + j] * ps.data[L->w + j];
        CHECK(fabs(sqrt(s2 / (L->in * L->out)) / want - 1) < 0.1);
        for (int j = 0; j < L->out; j++) CHECK(ps.data[L->b + j] == 0);
    }
    params_free(&ps);
    /* without sv_trans the last layer has 3 outputs: gain 0.1 */
    golden_config(&d);
    d.sv_trans = 0;
    params_init(&ps);
    dsk_register(&d, &ps, "kernelsnet");
    CHECK(d.out_cnl == 3 && params_alloc(&ps) == 0);
    dsk_init(&d, ps.data, 5, RNG_STREAM_INIT);
    s2 = 0;
    for (int j = 0; j < 64 * 3; j++) s2 += ps.data[d.lin1[1].w + j] * ps.data[d.lin1[1].w + j];
    CHECK(fabs(sqrt(s2 / 192) / (0.1 * sqrt(2.0 / 67)) - 1) < 0.15);
    params_free(&ps);
}

int main(void) {
    test_golden();
    test_fd();
    test_anchor_weight();
    test_semantics();
    test_init();
    return tu_finish("test64_dsk");
}
