/* NeRF MLP forward/backward over n rows.
 *
 * The two concatenations of the published forward ([input_pts, h] after the
 * skip layer, [feature, input_views] before views_linears[0]) are never
 * materialised: the consuming layer's weight (out, in) is split into column
 * blocks and each block multiplies its own source in place (the input rows are
 * read with their row stride). The heads write straight into raw (row stride 4).
 * linear_forward/linear_backward cannot do either (no output stride, no column
 * block of W), so the layers here go through dn_gemm directly (GEMM with beta = 0,
 * then one fused bias + ReLU pass), with the elementwise and bias-gradient passes
 * parallelised with OpenMP and the thin heads (<= 4 outputs) as row loops.
 *
 * Activation layout (act, each block row-major and contiguous):
 *   H[i]  = relu(pts_linears[i](.)), n x W, at act + i*n*W, i = 0..D-1
 *   use_viewdirs only:
 *   F     = feature_linear(H[D-1]), n x W,   at act + D*n*W
 *   V     = relu(views_linears[0]([F, input_views])), n x W/2, at act + (D+1)*n*W
 * alpha, rgb (and output_linear) are not kept: their backward needs only their
 * inputs. Backward scratch: two n x W gradient buffers used in ping-pong. */
#include "nerf_mlp.h"
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../core/gemm.h"
#include "../core/rng.h"

/* Rows per OpenMP work unit in the elementwise passes. */
#define ROW_BLOCK 256

static int skip_active(const NerfMlp *m) { return m->skip >= 0 && m->skip + 1 < m->D; }
static int in_total(const NerfMlp *m) { return m->in_ch + m->in_ch_views; }

void nerf_mlp_register(NerfMlp *m, ParamSet *ps, const char *prefix, int D, int W, int in_ch,
                       int in_ch_views, int use_viewdirs) {
    char name[PARAM_NAME_LEN];
    memset(m, 0, sizeof *m);
    if (D > NERF_MAX_DEPTH) D = NERF_MAX_DEPTH;
    m->D = D;
    m->W = W;
    m->in_ch = in_ch;
    m->in_ch_views = in_ch_views;
    m->use_viewdirs = use_viewdirs;
    m->skip = 4;
    /* Registration order = PyTorch state_dict order. */
    for (int i = 0; i < D; i++) {
        int in = i == 0 ? in_ch : (skip_active(m) && i == m->skip + 1 ? W + in_ch : W);
        snprintf(name, sizeof name, "%s.pts_linears.%d", prefix, i);
        linear_register(&m->pts[i], ps, name, in, W);
    }
    /* The published class builds views_linears even without viewdirs (then unused). */
    snprintf(name, sizeof name, "%s.views_linears.0", prefix);
    linear_register(&m->views, ps, name, W + in_ch_views, W / 2);
    if (use_viewdirs) {
        snprintf(name, sizeof name, "%s.feature_linear", prefix);
        linear_register(&m->feature, ps, name, W, W);
        snprintf(name, sizeof name, "%s.alpha_linear", prefix);
        linear_register(&m->alpha, ps, name, W, 1);
        snprintf(name, sizeof name, "%s.rgb_linear", prefix);
        linear_register(&m->rgb, ps, name, W / 2, 3);
    } else {
        snprintf(name, sizeof name, "%s.output_linear", prefix);
        linear_register(&m->output, ps, name, W, 4);
    }
}

void nerf_mlp_init(const NerfMlp *m, real *P, unsigned long long seed, unsigned long long stream) {
    /* One derived stream per layer, so layers get independent numbers. */
    unsigned long long k = 0;
    for (int i = 0; i < m->D; i++) linear_init_default(&m->pts[i], P, seed, rng_bits(seed, stream, k++));
    linear_init_default(&m->views, P, seed, rng_bits(seed, stream, k++));
    if (m->use_viewdirs) {
        linear_init_default(&m->feature, P, seed, rng_bits(seed, stream, k++));
        linear_init_default(&m->alpha, P, seed, rng_bits(seed, stream, k++));
        linear_init_default(&m->rgb, P, seed, rng_bits(seed, stream, k++));
    } else {
        linear_init_default(&m->output, P, seed, rng_bits(seed, stream, k++));
    }
}

size_t nerf_mlp_act_floats(const NerfMlp *m, int n) {
    size_t nW = (size_t)n * m->W;
    return (size_t)m->D * nW + (m->use_viewdirs ? nW + (size_t)n * (m->W / 2) : 0);
}

size_t nerf_mlp_scratch_floats(const NerfMlp *m, int n) { return 2 * (size_t)n * m->W; }

/* ---- layer pieces ---- */

/* Layers with at most THIN outputs (alpha 1, rgb 3, output 4) are memory-bound
 * matrix-vector work that OpenBLAS sgemm runs far below bandwidth (N = 1..4 path);
 * they use the row loops below instead. */
#define THIN 4

/* Dot product with 8 independent partial sums (vectorisable without -ffast-math). */
static real dot8(const real *a, const real *b, int k) {
    real p[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    int j = 0;
    for (; j + 8 <= k; j += 8)
        for (int l = 0; l < 8; l++) p[l] += a[j + l] * b[j + l];
    real s = ((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7]));
    for (; j < k; j++) s += a[j] * b[j];
    return s;
}

/* Y (stride ldy) = X W[:, col:col+k]^T (+ Y if acc): n x out. */
static void seg_forward(const Linear *L, const real *P, const real *X, int ldx, int k, int col, int n, real *Y,
                        int ldy, int acc) {
    const real *Wt = P + L->w + col;
    const int out = L->out, in = L->in;
    if (out > THIN) {
        dn_gemm(0, 1, n, out, k, 1, X, ldx, Wt, in, acc ? 1 : 0, Y, ldy);
        return;
    }
#pragma omp parallel for schedule(static) if (n >= 4 * ROW_BLOCK)
    for (int r = 0; r < n; r++) {
        const real *x = X + (size_t)r * ldx;
        real *y = Y + (size_t)r * ldy;
        for (int o = 0; o < out; o++) {
            real s = dot8(x, Wt + (size_t)o * in, k);
            y[o] = acc ? y[o] + s : s;
        }
    }
}

/* Y = act(Y + b): the bias and ReLU in one pass after the GEMM (beta = 0 there). */
static void bias_act(const Linear *L, const real *P, int n, real *Y, int ldy, int relu) {
    const real *b = P + L->b;
    const int out = L->out;
#pragma omp parallel for schedule(static) if (n >= 4 * ROW_BLOCK)
    for (int r = 0; r < n; r++) {
        real *y = Y + (size_t)r * ldy;
        if (relu)
            for (int o = 0; o < out; o++) {
                real v = y[o] + b[o];
                y[o] = v > 0 ? v : 0;
            }
        else
            for (int o = 0; o < out; o++) y[o] += b[o];
    }
}

/* dW[:, col:col+k] += dY^T X (n x out times n x k), for out <= THIN. Per-thread partial
 * sums in double, added in thread order, so the result does not depend on scheduling. */
static void thin_dw(const Linear *L, real *G, const real *X, int ldx, int k, int col, int n, const real *dY,
                    int ldy) {
    const int out = L->out;
    const int nt = n >= 4 * ROW_BLOCK ? omp_get_max_threads() : 1;
    double *part = calloc((size_t)nt * out * k, sizeof(double));
    if (!part) { /* tiny fallback: serial, no buffer */
        for (int r = 0; r < n; r++)
            for (int o = 0; o < out; o++)
                for (int j = 0; j < k; j++)
                    G[L->w + (size_t)o * L->in + col + j] += dY[(size_t)r * ldy + o] * X[(size_t)r * ldx + j];
        return;
    }
#pragma omp parallel num_threads(nt)
    {
        double *acc = part + (size_t)omp_get_thread_num() * out * k;
#pragma omp for schedule(static)
        for (int r = 0; r < n; r++) {
            const real *x = X + (size_t)r * ldx;
            for (int o = 0; o < out; o++) {
                double g = (double)dY[(size_t)r * ldy + o];
                double *a = acc + (size_t)o * k;
                for (int j = 0; j < k; j++) a[j] += g * (double)x[j];
            }
        }
    }
    for (int o = 0; o < out; o++)
        for (int j = 0; j < k; j++) {
            double s = 0;
            for (int t = 0; t < nt; t++) s += part[((size_t)t * out + o) * k + j];
            G[L->w + (size_t)o * L->in + col + j] += (real)s;
        }
    free(part);
}

/* dW[:, col:col+k] += dY^T X; dX (stride lddx) = dY W[:, col:col+k] (+= if acc) when dX. */
static void seg_backward(const Linear *L, const real *P, real *G, const real *X, int ldx, int k, int col, int n,
                         const real *dY, int ldy, real *dX, int lddx, int acc) {
    const real *Wt = P + L->w + col;
    const int out = L->out, in = L->in;
    if (out > THIN) {
        dn_gemm(1, 0, out, k, n, 1, dY, ldy, X, ldx, 1, G + L->w + col, in);
        if (dX) dn_gemm(0, 0, n, k, out, 1, dY, ldy, Wt, in, acc ? 1 : 0, dX, lddx);
        return;
    }
    thin_dw(L, G, X, ldx, k, col, n, dY, ldy);
    if (!dX) return;
#pragma omp parallel for schedule(static) if (n >= 4 * ROW_BLOCK)
    for (int r = 0; r < n; r++) {
        const real *g = dY + (size_t)r * ldy;
        real *d = dX + (size_t)r * lddx;
        if (!acc)
            for (int j = 0; j < k; j++) d[j] = 0;
        for (int o = 0; o < out; o++) {
            const real *w = Wt + (size_t)o * in;
            real go = g[o];
            for (int j = 0; j < k; j++) d[j] += go * w[j];
        }
    }
}

/* db += column sums of dY. Parallel over column groups, each summed over all rows in
 * order (in double), so the result does not depend on the thread count. */
static void bias_backward(const Linear *L, real *G, const real *dY, int ldy, int n) {
    enum { CG = 16 };
    int out = L->out, ngroups = (out + CG - 1) / CG;
    real *db = G + L->b;
#pragma omp parallel for schedule(static) if (ngroups > 1 && n >= 4 * ROW_BLOCK)
    for (int g = 0; g < ngroups; g++) {
        int c0 = g * CG, c1 = c0 + CG < out ? c0 + CG : out;
        double acc[CG] = {0};
        for (int r = 0; r < n; r++) {
            const real *y = dY + (size_t)r * ldy;
            for (int c = c0; c < c1; c++) acc[c - c0] += (double)y[c];
        }
        for (int c = c0; c < c1; c++) db[c] += (real)acc[c - c0];
    }
}

/* dY *= (Y > 0), Y the ReLU output. */
static void relu_mask(const real *Y, real *dY, size_t count) {
#pragma omp parallel for schedule(static) if (count >= 65536)
    for (size_t i = 0; i < count; i++) dY[i] = Y[i] > 0 ? dY[i] : 0;
}

/* ---- optional timing (benchmarks) ---- */

static NerfMlpTiming *g_timing;
static int g_ntiming;

void nerf_mlp_set_timing(NerfMlpTiming *slots, int nslots) {
    g_timing = slots;
    g_ntiming = slots ? nslots : 0;
}

static NerfMlpTiming *timing_slot(const NerfMlp *m) {
    for (int i = 0; i < g_ntiming; i++)
        if (g_timing[i].m == m) return &g_timing[i];
    return NULL;
}

static void forward_impl(const NerfMlp *m, const real *P, const real *input, int n, real *act, real *raw);
static void backward_impl(const NerfMlp *m, const real *P, real *G, const real *input, int n, const real *act,
                          const real *draw, real *dinput, real *scratch);

void nerf_mlp_forward(const NerfMlp *m, const real *P, const real *input, int n, real *act, real *raw) {
    NerfMlpTiming *t = timing_slot(m);
    double t0 = t ? omp_get_wtime() : 0;
    forward_impl(m, P, input, n, act, raw);
    if (t) t->fwd_s += omp_get_wtime() - t0, t->fwd_rows += n;
}

void nerf_mlp_backward(const NerfMlp *m, const real *P, real *G, const real *input, int n, const real *act,
                       const real *draw, real *dinput, real *scratch) {
    NerfMlpTiming *t = timing_slot(m);
    double t0 = t ? omp_get_wtime() : 0;
    backward_impl(m, P, G, input, n, act, draw, dinput, scratch);
    if (t) t->bwd_s += omp_get_wtime() - t0, t->bwd_rows += n;
}

/* ---- forward ---- */

static void forward_impl(const NerfMlp *m, const real *P, const real *input, int n, real *act, real *raw) {
    const int W = m->W, D = m->D, ldin = in_total(m);
    const size_t nW = (size_t)n * W;
    if (n <= 0) return;
    for (int i = 0; i < D; i++) {
        const Linear *L = &m->pts[i];
        real *H = act + (size_t)i * nW;
        if (i == 0) {
            seg_forward(L, P, input, ldin, m->in_ch, 0, n, H, W, 0);
        } else if (skip_active(m) && i == m->skip + 1) {
            seg_forward(L, P, input, ldin, m->in_ch, 0, n, H, W, 0);
            seg_forward(L, P, H - nW, W, W, m->in_ch, n, H, W, 1);
        } else {
            seg_forward(L, P, H - nW, W, W, 0, n, H, W, 0);
        }
        bias_act(L, P, n, H, W, 1);
    }
    const real *Hlast = act + (size_t)(D - 1) * nW;
    if (m->use_viewdirs) {
        real *F = act + (size_t)D * nW, *V = F + nW;
        const int W2 = W / 2;
        seg_forward(&m->alpha, P, Hlast, W, W, 0, n, raw + 3, 4, 0);
        bias_act(&m->alpha, P, n, raw + 3, 4, 0);
        seg_forward(&m->feature, P, Hlast, W, W, 0, n, F, W, 0);
        bias_act(&m->feature, P, n, F, W, 0);
        seg_forward(&m->views, P, F, W, W, 0, n, V, W2, 0);
        if (m->in_ch_views > 0) seg_forward(&m->views, P, input + m->in_ch, ldin, m->in_ch_views, W, n, V, W2, 1);
        bias_act(&m->views, P, n, V, W2, 1);
        seg_forward(&m->rgb, P, V, W2, W2, 0, n, raw, 4, 0);
        bias_act(&m->rgb, P, n, raw, 4, 0);
    } else {
        seg_forward(&m->output, P, Hlast, W, W, 0, n, raw, 4, 0);
        bias_act(&m->output, P, n, raw, 4, 0);
    }
}

/* ---- backward ---- */

static void backward_impl(const NerfMlp *m, const real *P, real *G, const real *input, int n, const real *act,
                          const real *draw, real *dinput, real *scratch) {
    const int W = m->W, D = m->D, ldin = in_total(m);
    const size_t nW = (size_t)n * W;
    if (n <= 0) return;
    real *A = scratch, *B = scratch + nW; /* ping-pong gradient buffers */
    const real *Hlast = act + (size_t)(D - 1) * nW;
    real *dviews = dinput ? dinput + m->in_ch : NULL;

    if (m->use_viewdirs) {
        const real *F = act + (size_t)D * nW, *V = F + nW;
        const int W2 = W / 2;
        /* rgb head -> dV in B */
        bias_backward(&m->rgb, G, draw, 4, n);
        seg_backward(&m->rgb, P, G, V, W2, W2, 0, n, draw, 4, B, W2, 0);
        relu_mask(V, B, (size_t)n * W2);
        /* views layer: dF in A, d input_views straight into dinput */
        bias_backward(&m->views, G, B, W2, n);
        seg_backward(&m->views, P, G, F, W, W, 0, n, B, W2, A, W, 0);
        if (m->in_ch_views > 0)
            seg_backward(&m->views, P, G, input + m->in_ch, ldin, m->in_ch_views, W, n, B, W2, dviews, ldin, 0);
        /* feature and alpha heads both read H[D-1]: dH in B */
        bias_backward(&m->feature, G, A, W, n);
        seg_backward(&m->feature, P, G, Hlast, W, W, 0, n, A, W, B, W, 0);
        bias_backward(&m->alpha, G, draw + 3, 4, n);
        seg_backward(&m->alpha, P, G, Hlast, W, W, 0, n, draw + 3, 4, B, W, 1);
    } else {
        bias_backward(&m->output, G, draw, 4, n);
        seg_backward(&m->output, P, G, Hlast, W, W, 0, n, draw, 4, B, W, 0);
        if (dinput && m->in_ch_views > 0)
            for (int r = 0; r < n; r++) memset(dviews + (size_t)r * ldin, 0, (size_t)m->in_ch_views * sizeof(real));
    }

    /* pts layers: dY of layer i in cur, d of its input into the other buffer */
    real *cur = B, *other = A;
    int dpts_written = 0;
    for (int i = D - 1; i >= 0; i--) {
        const Linear *L = &m->pts[i];
        const real *H = act + (size_t)i * nW;
        relu_mask(H, cur, nW);
        bias_backward(L, G, cur, W, n);
        if (i == 0) {
            seg_backward(L, P, G, input, ldin, m->in_ch, 0, n, cur, W, dinput, ldin, dpts_written);
        } else if (skip_active(m) && i == m->skip + 1) {
            seg_backward(L, P, G, input, ldin, m->in_ch, 0, n, cur, W, dinput, ldin, 0);
            dpts_written = 1;
            seg_backward(L, P, G, H - nW, W, W, m->in_ch, n, cur, W, other, W, 0);
        } else {
            seg_backward(L, P, G, H - nW, W, W, 0, n, cur, W, other, W, 0);
        }
        real *t = cur;
        cur = other;
        other = t;
    }
}
