/* Small fully connected networks (width 64) over many rows, fused per row block.
 *
 * Rows are processed in blocks of TINY_RB; a block goes through every layer while
 * its activations are still in cache. Every layer is one register-tiled kernel
 *   C[i][:] (=|+=) sum_j A(i, j) M[j][:]      (A(i, j) at A[i*sai + j*saj])
 * with vectors along the columns of C: RI rows x NV vectors of accumulators, one
 * broadcast of A and NV loads of M per j, FMA. Its three uses:
 *   forward      Y = X W^T + b     A = X (rows),    M = W^T (K x Npad)
 *   d input      dX = dY W         A = dY (rows),   M = W   (N x K)
 *   d weight     dW^T += X^T dY    A = X^T,         M = dY  (rows x Npad)
 *     or, for a layer narrower than its input (the last), dW += dY^T X with
 *     A = dY^T, M = X: vectors along the 64 inputs instead of the padded outputs.
 * Output widths that are not a multiple of the vector (3, 31) are padded with zero
 * columns in the copied weights/gradients, and the last vector is stored masked.
 *
 * Parameter gradients: the rows are cut into min(TINY_NPART, blocks) partitions
 * that depend only on n; each partition accumulates its own dW, db in scratch,
 * and the partitions are summed in index order into G. So gradients are
 * bit-identical across runs AND across thread counts.
 *
 * The vector path exists for AVX-512F and AVX2+FMA (intrinsics); otherwise, with
 * -DDN_SCALAR_KERNELS, or for shapes outside its limits (width not a multiple of
 * the vector or > 64, in/out > 64, too many layers) the plain-loop path runs.
 *
 * Against OpenBLAS sgemm per layer (+ ReLU passes) at these shapes (n = 262144,
 * 2 threads) the fused kernels are 4-7x faster (bench/bench_tiny_mlp.c): a 64-wide
 * GEMM is too thin for BLAS packing, and fusion avoids re-reading activations.
 *
 * act layout: hidden layer h (post-ReLU) is n x width, at act + h*n*width. */
#include "tiny_mlp.h"
#include <omp.h>
#include <stdio.h>
#include <string.h>
#include "../core/rng.h"

#if !defined(DN_SCALAR_KERNELS) && (defined(__AVX512F__) || (defined(__AVX2__) && defined(__FMA__)))
#define TINY_VEC 1
#include <immintrin.h>
#endif

#define TINY_RB 48     /* rows per block (multiple of every row tile below) */
#define TINY_NPART 32  /* gradient partitions (upper bound) */
#define TINY_FAST_W 64 /* widest layer the vector path keeps on the stack */
#define TINY_FWD_MAX (4 * 64 * 64 + 4 * 64) /* transposed weights + biases on the stack */
#ifndef TINY_BWD_PREFETCH
#define TINY_BWD_PREFETCH 1
#endif
#define PAD_UNIT ((int)(64 / sizeof(real)))  /* column padding: one 64-byte line */

static int pad_cols(int n) { return (n + PAD_UNIT - 1) / PAD_UNIT * PAD_UNIT; }

void tiny_mlp_register(TinyMlp *m, ParamSet *ps, const char *prefix, int in, int width, int n_hidden, int out) {
    char name[PARAM_NAME_LEN];
    memset(m, 0, sizeof *m);
    if (n_hidden < 0) n_hidden = 0;
    if (n_hidden > TINY_MAX_LAYERS - 1) n_hidden = TINY_MAX_LAYERS - 1;
    m->in = in, m->width = width, m->n_hidden = n_hidden, m->out = out, m->nl = n_hidden + 1;
    for (int i = 0; i < m->nl; i++) {
        snprintf(name, sizeof name, "%s.layers.%d", prefix, i);
        linear_register(&m->l[i], ps, name, i == 0 ? in : width, i == m->nl - 1 ? out : width);
    }
}

void tiny_mlp_init(const TinyMlp *m, real *P, uint64_t seed, uint64_t stream) {
    for (int i = 0; i < m->nl; i++) linear_init_default(&m->l[i], P, seed, rng_bits(seed, stream, (uint64_t)i));
}

size_t tiny_mlp_act_floats(const TinyMlp *m, int n) { return (size_t)(n > 0 ? n : 0) * m->width * m->n_hidden; }

/* One partition's gradients: per layer dW^T (in x pad(out)), or dW (out x in, see
 * dw_rows) in the same space, then db (pad(out)). */
static size_t part_floats(const TinyMlp *m) {
    size_t s = 0;
    for (int l = 0; l < m->nl; l++) s += (size_t)(m->l[l].in + 1) * pad_cols(m->l[l].out);
    return s;
}

/* Scratch: [W0 with padded rows: width x pad(in)] [TINY_NPART partitions]. */
size_t tiny_mlp_scratch_floats(const TinyMlp *m, int n) {
    (void)n;
    return (size_t)m->width * pad_cols(m->in) + (size_t)TINY_NPART * part_floats(m) + PAD_UNIT;
}

static int nblocks_of(int n) { return (n + TINY_RB - 1) / TINY_RB; }
static int nparts_of(int n) {
    int nb = nblocks_of(n);
    return nb < TINY_NPART ? nb : TINY_NPART;
}

/* Layer l's partition dW is stored (out x in) instead of (in x pad(out)) when the
 * vector path runs and the output is narrower than the input (the last layer): the
 * product then runs with vectors along the 64 inputs, without padded columns. */
static int dw_rows(const TinyMlp *m, int l, int vec) { return vec && l > 0 && pad_cols(m->l[l].out) < m->l[l].in; }

/* Partition sums into G: partitions are first added into partition 0 elementwise,
 * in index order (the same order for every element and thread count). */
static void reduce_parts(const TinyMlp *m, real *G, real *part, int np, int vec) {
    const size_t pf = part_floats(m);
    const int nchunk = (int)((pf + 1023) / 1024);
#pragma omp parallel for schedule(static) if (pf * np >= 65536)
    for (int c = 0; c < nchunk; c++) {
        real *dst = part + (size_t)c * 1024;
        const size_t len = pf - (size_t)c * 1024 < 1024 ? pf - (size_t)c * 1024 : 1024;
        for (int p = 1; p < np; p++) {
            const real *src = dst + p * pf;
#pragma omp simd
            for (size_t i = 0; i < len; i++) dst[i] += src[i];
        }
    }
    size_t off = 0;
    for (int l = 0; l < m->nl; l++) {
        const Linear *L = &m->l[l];
        const int K = L->in, N = L->out, Np = pad_cols(N), rows = dw_rows(m, l, vec);
        for (int o = 0; o < N; o++) {
            for (int k = 0; k < K; k++)
                G[L->w + (size_t)o * K + k] += part[off + (rows ? (size_t)o * K + k : (size_t)k * Np + o)];
            G[L->b + o] += part[off + (size_t)K * Np + o];
        }
        off += (size_t)(K + 1) * Np;
    }
}

/* ------------------------------------------------------------------ scalar path */

void tiny_mlp_forward_scalar(const TinyMlp *m, const real *P, const real *in, int ldi, int n, real *act, real *out,
                             int ldo) {
    const int W = m->width;
#pragma omp parallel for schedule(static) if (n >= 4 * TINY_RB)
    for (int r = 0; r < n; r++) {
        const real *x = in + (size_t)r * ldi;
        for (int l = 0; l < m->nl; l++) {
            const Linear *L = &m->l[l];
            const int last = l == m->nl - 1;
            real *y = last ? out + (size_t)r * ldo : act + (size_t)l * n * W + (size_t)r * W;
            for (int o = 0; o < L->out; o++) {
                const real *w = P + L->w + (size_t)o * L->in;
                real s = P[L->b + o];
                for (int k = 0; k < L->in; k++) s += w[k] * x[k];
                y[o] = last || s > 0 ? s : 0;
            }
            x = y;
        }
    }
}

void tiny_mlp_backward_scalar(const TinyMlp *m, const real *P, real *G, const real *in, int ldi, int n,
                              const real *act, const real *dout, int ldo, real *din, int lddin, real *scratch) {
    if (n <= 0) return;
    const int W = m->width, nb = nblocks_of(n), np = nparts_of(n);
    const size_t pf = part_floats(m);
    real *part = scratch + (size_t)W * pad_cols(m->in);
#pragma omp parallel for schedule(static) if (np > 1 && n >= 4 * TINY_RB)
    for (int p = 0; p < np; p++) {
        real *acc = part + p * pf;
        real dz[2][TINY_MAX_WIDTH];
        memset(acc, 0, sizeof(real) * pf);
        const int r0 = (int)((long long)p * nb / np) * TINY_RB;
        int r1 = (int)((long long)(p + 1) * nb / np) * TINY_RB;
        if (r1 > n) r1 = n;
        for (int r = r0; r < r1; r++) {
            const real *g = dout + (size_t)r * ldo;
            int cur = 0;
            size_t off = pf;
            for (int l = m->nl - 1; l >= 0; l--) {
                const Linear *L = &m->l[l];
                const int K = L->in, N = L->out, Np = pad_cols(N);
                const real *x = l == 0 ? in + (size_t)r * ldi : act + (size_t)(l - 1) * n * W + (size_t)r * W;
                off -= (size_t)(K + 1) * Np;
                real *dwt = acc + off, *db = dwt + (size_t)K * Np;
                for (int k = 0; k < K; k++)
                    for (int o = 0; o < N; o++) dwt[(size_t)k * Np + o] += x[k] * g[o];
                for (int o = 0; o < N; o++) db[o] += g[o];
                if (l == 0 && !din) break;
                real *dx = l == 0 ? din + (size_t)r * lddin : dz[cur];
                for (int k = 0; k < K; k++) {
                    real s = 0;
                    for (int o = 0; o < N; o++) s += g[o] * P[L->w + (size_t)o * K + k];
                    dx[k] = l == 0 || x[k] > 0 ? s : 0;
                }
                g = dx;
                cur ^= 1;
            }
        }
    }
    if (G) reduce_parts(m, G, part, np, 0);
}

/* ------------------------------------------------------------------ vector path */
#ifdef TINY_VEC

#if defined(__AVX512F__)
#if defined(DN_REAL_IS_DOUBLE)
typedef __m512d vr;
#define VL 8
#define VLOAD _mm512_loadu_pd
#define VSTORE _mm512_storeu_pd
#define VSET1 _mm512_set1_pd
#define VFMA _mm512_fmadd_pd
#define VADD _mm512_add_pd
#define VSTOREN(p, x, k) _mm512_mask_storeu_pd(p, (__mmask8)((1u << (k)) - 1), x)
#define VZERO _mm512_setzero_pd
#define VRELU(x) _mm512_max_pd(x, _mm512_setzero_pd())
#define VMASKPOS(x, a) _mm512_maskz_mov_pd(_mm512_cmp_pd_mask(a, _mm512_setzero_pd(), _CMP_GT_OQ), x)
#else
typedef __m512 vr;
#define VL 16
#define VLOAD _mm512_loadu_ps
#define VSTORE _mm512_storeu_ps
#define VSET1 _mm512_set1_ps
#define VFMA _mm512_fmadd_ps
#define VADD _mm512_add_ps
#define VSTOREN(p, x, k) _mm512_mask_storeu_ps(p, (__mmask16)((1u << (k)) - 1), x)
#define VZERO _mm512_setzero_ps
#define VRELU(x) _mm512_max_ps(x, _mm512_setzero_ps())
#define VMASKPOS(x, a) _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(a, _mm512_setzero_ps(), _CMP_GT_OQ), x)
#endif
#define NVT 4 /* column vectors per tile (32 registers: 6 x 4 accumulators) */
#define RI_BIG(nv) ((nv) == 1 ? 12 : (nv) == 2 ? 8 : 6)
#else /* AVX2 + FMA: 16 registers */
#if defined(DN_REAL_IS_DOUBLE)
typedef __m256d vr;
#define VL 4
#define VLOAD _mm256_loadu_pd
#define VSTORE _mm256_storeu_pd
#define VSET1 _mm256_set1_pd
#define VFMA _mm256_fmadd_pd
#define VADD _mm256_add_pd
#define VSTOREN(p, x, k) \
    _mm256_maskstore_pd(p, _mm256_cmpgt_epi64(_mm256_set1_epi64x(k), _mm256_setr_epi64x(0, 1, 2, 3)), x)
#define VZERO _mm256_setzero_pd
#define VRELU(x) _mm256_max_pd(x, _mm256_setzero_pd())
#define VMASKPOS(x, a) _mm256_and_pd(x, _mm256_cmp_pd(a, _mm256_setzero_pd(), _CMP_GT_OQ))
#else
typedef __m256 vr;
#define VL 8
#define VLOAD _mm256_loadu_ps
#define VSTORE _mm256_storeu_ps
#define VSET1 _mm256_set1_ps
#define VFMA _mm256_fmadd_ps
#define VADD _mm256_add_ps
#define VSTOREN(p, x, k) \
    _mm256_maskstore_ps(p, _mm256_cmpgt_epi32(_mm256_set1_epi32(k), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7)), x)
#define VZERO _mm256_setzero_ps
#define VRELU(x) _mm256_max_ps(x, _mm256_setzero_ps())
#define VMASKPOS(x, a) _mm256_and_ps(x, _mm256_cmp_ps(a, _mm256_setzero_ps(), _CMP_GT_OQ))
#endif
#define NVT 2
#define RI_BIG(nv) ((nv) == 1 ? 6 : 4)
#endif

enum { K_ZERO = 0, K_BIAS = 1, K_LOAD = 2, K_RELU = 4, K_MASK = 8 };

typedef struct {
    const void *A; /* real, or with bf bf16 pairs (bfp, below); strides in those elements */
    ptrdiff_t sai, saj;
    const void *M;
    ptrdiff_t ldm;
    real *C;
    ptrdiff_t ldc;
    const real *bias;
    const real *mask;
    ptrdiff_t ldmask;
    int J, mode; /* J: terms of the sum (with bf: pairs of them) */
    int ncols; /* columns of C actually stored (the rest of the last vector is masked off) */
    int bf;    /* A and M hold bf16 pairs: one VDPBF16PS per pair instead of one FMA per term */
    /* with bf: C's rows also as bf16 pairs (row stride ldcb pairs), the next layer's
     * operand, converted in registers instead of read back from C (bf_rows) */
    void *cb;
    ptrdiff_t ldcb;
} KArgs;

#if defined(__AVX512BF16__) && !defined(DN_REAL_IS_DOUBLE)
#define TINY_BF16 1
typedef uint32_t bfp; /* two bf16 of consecutive summed indices */
#endif

/* RI x NV register tile; the compiler unrolls the constant loops and keeps acc in registers. */
static inline __attribute__((always_inline)) void ktile(const int RI, const int NV, const int BF, const KArgs *a,
                                                        const void *Av, const void *Mv, real *C, const real *bias,
                                                        const real *mask, const int cvalid) {
    vr acc[12][NVT];
    const ptrdiff_t sai = a->sai, saj = a->saj, ldm = a->ldm;
#pragma GCC unroll 12
    for (int i = 0; i < RI; i++)
#pragma GCC unroll 4
        for (int v = 0; v < NV; v++)
            acc[i][v] = (a->mode & K_LOAD)   ? VLOAD(C + i * a->ldc + v * VL)
                        : (a->mode & K_BIAS) ? VLOAD(bias + v * VL)
                                             : VZERO();
    if (!BF) {
        const real *A = Av, *M = Mv;
        for (int j = 0; j < a->J; j++) {
            vr mv[NVT];
            const real *Mj = M + j * ldm, *Aj = A + j * saj;
#pragma GCC unroll 4
            for (int v = 0; v < NV; v++) mv[v] = VLOAD(Mj + v * VL);
#pragma GCC unroll 12
            for (int i = 0; i < RI; i++) {
                vr b = VSET1(Aj[i * sai]);
#pragma GCC unroll 4
                for (int v = 0; v < NV; v++) acc[i][v] = VFMA(b, mv[v], acc[i][v]);
            }
        }
    }
#ifdef TINY_BF16
    else {
        const bfp *A = Av, *M = Mv;
        for (int j = 0; j < a->J; j++) {
            __m512bh mv[NVT];
            const bfp *Mj = M + j * ldm, *Aj = A + j * saj;
#pragma GCC unroll 4
            for (int v = 0; v < NV; v++) mv[v] = (__m512bh)_mm512_loadu_si512(Mj + v * VL);
#pragma GCC unroll 12
            for (int i = 0; i < RI; i++) {
                const __m512bh b = (__m512bh)_mm512_set1_epi32((int)Aj[i * sai]);
#pragma GCC unroll 4
                for (int v = 0; v < NV; v++) acc[i][v] = _mm512_dpbf16_ps(acc[i][v], b, mv[v]);
            }
        }
    }
#endif
#ifdef TINY_BF16
    bfp *cb = NULL;
    if (BF && a->cb) { /* this tile's place in cb, from its place in C */
        const ptrdiff_t off = C - a->C, r = off / a->ldc, c = off % a->ldc;
        cb = (bfp *)a->cb + r * a->ldcb + c / 2;
    }
#endif
#pragma GCC unroll 12
    for (int i = 0; i < RI; i++)
#pragma GCC unroll 4
        for (int v = 0; v < NV; v++) {
            vr x = acc[i][v];
            if (a->mode & K_RELU) x = VRELU(x);
            if (a->mode & K_MASK) x = VMASKPOS(x, VLOAD(mask + i * a->ldmask + v * VL));
            if (cvalid >= (v + 1) * VL)
                VSTORE(C + i * a->ldc + v * VL, x);
            else
                VSTOREN(C + i * a->ldc + v * VL, x, cvalid - v * VL);
#ifdef TINY_BF16
            if (BF && cb) /* whole vectors only (the callers' widths are multiples of VL) */
                _mm256_storeu_si256((__m256i *)(cb + i * a->ldcb + v * (VL / 2)), (__m256i)_mm512_cvtneps_pbh(x));
#endif
        }
}

/* One function per register tile: P_RI_NV calls ktile with BF a constant (0:
 * float operands, 1: bf16 pairs), so the inner loop does not branch. */
#define KTILE_FN(P, RI, NV, BF)                                                                             \
    static void P##_##RI##_##NV(const KArgs *a, const void *A, const void *M, real *C, const real *bias,  \
                                const real *mask, int cvalid) {                                            \
        ktile(RI, NV, BF, a, A, M, C, bias, mask, cvalid);                                                 \
    }
#define KT(RI, NV) KTILE_FN(kt, RI, NV, 0)
typedef void (*KtFn)(const KArgs *, const void *, const void *, real *, const real *, const real *, int);
#if NVT == 4
/* the tiles and the tables kgemm picks them from, for prefix P */
#define KTILES4(P, BF)                                                                       \
    KTILE_FN(P, 12, 1, BF) KTILE_FN(P, 8, 2, BF) KTILE_FN(P, 6, 3, BF) KTILE_FN(P, 6, 4, BF) \
    KTILE_FN(P, 4, 1, BF) KTILE_FN(P, 4, 2, BF) KTILE_FN(P, 4, 3, BF) KTILE_FN(P, 4, 4, BF)  \
    KTILE_FN(P, 2, 1, BF) KTILE_FN(P, 2, 2, BF) KTILE_FN(P, 2, 3, BF) KTILE_FN(P, 2, 4, BF)  \
    KTILE_FN(P, 1, 1, BF) KTILE_FN(P, 1, 2, BF) KTILE_FN(P, 1, 3, BF) KTILE_FN(P, 1, 4, BF)  \
    static const KtFn P##_big[NVT + 1] = {0, P##_12_1, P##_8_2, P##_6_3, P##_6_4};           \
    static const KtFn P##_4[NVT + 1] = {0, P##_4_1, P##_4_2, P##_4_3, P##_4_4};              \
    static const KtFn P##_2[NVT + 1] = {0, P##_2_1, P##_2_2, P##_2_3, P##_2_4};              \
    static const KtFn P##_1[NVT + 1] = {0, P##_1_1, P##_1_2, P##_1_3, P##_1_4};
KTILES4(kt, 0)
#ifdef TINY_BF16
KTILES4(ktb, 1)
#endif
#else
KT(6, 1) KT(4, 2) KT(4, 1) KT(2, 1) KT(2, 2) KT(1, 1) KT(1, 2)
static const KtFn kt_big[NVT + 1] = {0, kt_6_1, kt_4_2};
static const KtFn kt_4[NVT + 1] = {0, kt_4_1, kt_4_2};
static const KtFn kt_2[NVT + 1] = {0, kt_2_1, kt_2_2};
static const KtFn kt_1[NVT + 1] = {0, kt_1_1, kt_1_2};
#endif

/* C (I x N, N a multiple of VL; only a->ncols <= N columns stored) over all row tiles
 * and column chunks; leftover rows go through smaller tiles (4, 2, 1). */
static void kgemm(const KArgs *a, int I, int N) {
    const KtFn *tb = kt_big, *t4 = kt_4, *t2 = kt_2, *t1 = kt_1;
    size_t es = sizeof(real); /* operand element size */
#ifdef TINY_BF16
    if (a->bf) tb = ktb_big, t4 = ktb_4, t2 = ktb_2, t1 = ktb_1, es = sizeof(bfp);
#endif
    const char *A = a->A, *M0 = a->M;
    for (int c0 = 0; c0 < N; c0 += NVT * VL) {
        const int nv = (N - c0) / VL < NVT ? (N - c0) / VL : NVT, big = RI_BIG(nv);
        const char *M = M0 + c0 * es;
        const real *bias = a->bias ? a->bias + c0 : NULL;
        for (int i = 0; i < I;) {
            const int left = I - i, ri = left >= big ? big : left >= 4 ? 4 : left >= 2 ? 2 : 1;
            const KtFn f = ri == big ? tb[nv] : ri == 4 ? t4[nv] : ri == 2 ? t2[nv] : t1[nv];
            f(a, A + i * a->sai * es, M, a->C + i * a->ldc + c0, bias, a->mask ? a->mask + i * a->ldmask + c0 : NULL,
              a->ncols - c0);
            i += ri;
        }
    }
}

/* Brings a block's rows towards L2 one block ahead: the kernels walk them column-wise
 * (the d weight products), which the hardware prefetcher serves poorly from DRAM. */
static inline void prefetch_rows(const real *p, size_t nfloats) {
    const char *c = (const char *)p, *e = c + nfloats * sizeof(real);
    for (; c < e; c += 64) __builtin_prefetch(c, 0, 2);
}

static int fast_ok(const TinyMlp *m) {
    if (m->width % VL || m->width > TINY_FAST_W || m->in > TINY_FAST_W || m->out > TINY_FAST_W) return 0;
    size_t s = 0;
    for (int l = 0; l < m->nl; l++) s += (size_t)(m->l[l].in + 1) * pad_cols(m->l[l].out);
    return s <= TINY_FWD_MAX;
}

static void forward_vec(const TinyMlp *m, const real *P, const real *in, int ldi, int n, real *act, real *out,
                        int ldo) {
    const int W = m->width, nl = m->nl;
    /* W^T with zero-padded columns, then the padded bias, per layer */
    real wt[TINY_FWD_MAX];
    size_t off[TINY_MAX_LAYERS], o = 0;
    for (int l = 0; l < nl; l++) {
        const Linear *L = &m->l[l];
        const int K = L->in, N = L->out, Np = pad_cols(N);
        off[l] = o;
        for (int k = 0; k < K; k++)
            for (int c = 0; c < Np; c++) wt[o + (size_t)k * Np + c] = c < N ? P[L->w + (size_t)c * K + k] : 0;
        for (int c = 0; c < Np; c++) wt[o + (size_t)K * Np + c] = c < N ? P[L->b + c] : 0;
        o += (size_t)(K + 1) * Np;
    }
    const int nb = nblocks_of(n);
    /* dynamic: a preempted thread's blocks go to the one running (busy machines) */
#pragma omp parallel for schedule(dynamic, 4) if (nb >= 4)
    for (int blk = 0; blk < nb; blk++) {
        const int r0 = blk * TINY_RB, R = n - r0 < TINY_RB ? n - r0 : TINY_RB;
        const real *x = in + (size_t)r0 * ldi;
        ptrdiff_t ldx = ldi;
        for (int l = 0; l < nl; l++) {
            const Linear *L = &m->l[l];
            const int Np = pad_cols(L->out), last = l == nl - 1;
            real *y = !last ? act + (size_t)l * n * W + (size_t)r0 * W : out + (size_t)r0 * ldo;
            KArgs a = {x,    ldx, 1, wt + off[l], Np, y, !last ? W : ldo, wt + off[l] + (size_t)L->in * Np, NULL, 0,
                       L->in, K_BIAS | (last ? 0 : K_RELU), L->out, 0, NULL, 0};
            kgemm(&a, R, Np);
            x = y, ldx = W;
        }
    }
}

static void backward_vec(const TinyMlp *m, const real *P, real *G, const real *in, int ldi, int n, const real *act,
                         const real *dout, int ldo, real *din, int lddin, real *scratch) {
    const int W = m->width, nl = m->nl, nb = nblocks_of(n), np = nparts_of(n);
    const int K0 = m->in, K0p = pad_cols(K0), No = m->out, Npo = pad_cols(No);
    const size_t pf = part_floats(m);
    real *w0 = scratch, *part = scratch + (size_t)W * K0p;
    /* layer 0's W (W x K0) with rows padded to K0p: d input tiles are whole vectors */
    if (din)
        for (int o = 0; o < W; o++)
            for (int k = 0; k < K0p; k++) w0[(size_t)o * K0p + k] = k < K0 ? P[m->l[0].w + (size_t)o * K0 + k] : 0;
    /* partitions are independent (own accumulators): any thread may take any */
#pragma omp parallel for schedule(dynamic, 1) if (np > 1 && nb >= 4)
    for (int p = 0; p < np; p++) {
        real dz[2][TINY_RB * TINY_FAST_W], dl[TINY_RB * TINY_FAST_W];
        real *acc = part + p * pf;
        memset(acc, 0, sizeof(real) * pf);
        const int b0 = (int)((long long)p * nb / np), b1 = (int)((long long)(p + 1) * nb / np);
        for (int blk = b0; blk < b1; blk++) {
            const int r0 = blk * TINY_RB, R = n - r0 < TINY_RB ? n - r0 : TINY_RB;
            if (TINY_BWD_PREFETCH && blk + 1 < b1) {
                const int rn = r0 + TINY_RB, Rn = n - rn < TINY_RB ? n - rn : TINY_RB;
                prefetch_rows(in + (size_t)rn * ldi, (size_t)Rn * ldi);
                prefetch_rows(dout + (size_t)rn * ldo, (size_t)Rn * ldo);
                for (int h = 0; h < nl - 1; h++)
                    prefetch_rows(act + (size_t)h * n * W + (size_t)rn * W, (size_t)Rn * W);
            }
            /* d out block with zero-padded columns */
            for (int r = 0; r < R; r++) {
                const real *g = dout + (size_t)(r0 + r) * ldo;
                for (int c = 0; c < Npo; c++) dl[(size_t)r * Npo + c] = c < No ? g[c] : 0;
            }
            const real *g = dl;
            ptrdiff_t ldg = Npo;
            int cur = 0;
            size_t off = pf;
            for (int l = nl - 1; l >= 0; l--) {
                const Linear *L = &m->l[l];
                const int K = L->in, N = L->out, Np = pad_cols(N);
                const real *x = l == 0 ? in + (size_t)r0 * ldi : act + (size_t)(l - 1) * n * W + (size_t)r0 * W;
                const ptrdiff_t ldx = l == 0 ? ldi : W;
                off -= (size_t)(K + 1) * Np;
                real *dwt = acc + off, *db = dwt + (size_t)K * Np;
                if (dw_rows(m, l, 1)) { /* dW (N x K) += dZ^T X */
                    KArgs aw = {g, 1, ldg, x, ldx, dwt, K, NULL, NULL, 0, R, K_LOAD, K, 0, NULL, 0};
                    kgemm(&aw, N, K);
                } else { /* dW^T (K x Np) += X^T dZ */
                    KArgs aw = {x, 1, ldx, g, ldg, dwt, Np, NULL, NULL, 0, R, K_LOAD, Np, 0, NULL, 0};
                    kgemm(&aw, K, Np);
                }
                for (int c = 0; c < Np; c += VL) { /* column sums in a register, rows in order */
                    vr sum = VLOAD(db + c);
                    for (int r = 0; r < R; r++) sum = VADD(sum, VLOAD(g + (size_t)r * ldg + c));
                    VSTORE(db + c, sum);
                }
                if (l > 0) {
                    KArgs ad = {g, ldg, 1, P + L->w, K, dz[cur], W, NULL, x, W, N, K_ZERO | K_MASK, W, 0, NULL, 0};
                    kgemm(&ad, R, W);
                    g = dz[cur], ldg = W, cur ^= 1;
                } else if (din) {
                    KArgs ad = {g, ldg, 1, w0, K0p, din + (size_t)r0 * lddin, lddin, NULL, NULL, 0, N, K_ZERO, K0, 0, NULL, 0};
                    kgemm(&ad, R, K0p);
                }
            }
        }
    }
    if (G) reduce_parts(m, G, part, np, 1);
}

/* ------------------------------------------------------------ bf16 products */
/* With AVX512-BF16 (m->bf16 set: the hash backbone's key hash_mlp_bf16), every
 * product of the three kinds above runs on bf16 inputs with float accumulators:
 * one VDPBF16PS does two multiply-adds per lane, along the summed index, so both
 * operands hold pairs (j, j+1) of it in one 32-bit element (low half first).
 * Activations, gradients, biases and the ReLU masks stay float; only the
 * operands of the products are rounded (to nearest even, 8 bits of mantissa).
 * Per block the float rows are converted once per layer: the conversions are
 * about 1% of the multiply-adds. The register tiles and their driver are the
 * float ones (ktile with BF = 1, kgemm with KArgs.bf). */
#ifdef TINY_BF16
static inline uint32_t bf16_bits(float f) {
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    if ((u & 0x7fffffffu) > 0x7f800000u) return (u >> 16) | 0x40u; /* NaN stays NaN */
    return (u + 0x7fffu + ((u >> 16) & 1u)) >> 16;
}

/* rows x cols floats (row stride ld) -> rows x ceil(cols/2) pairs along each row
 * (a missing last column is zero), row stride ldo pairs. */
static void bf_rows(const float *x, ptrdiff_t ld, int rows, int cols, bfp *o, int ldo) {
    const int np = (cols + 1) / 2;
    for (int r = 0; r < rows; r++) {
        const float *xr = x + (size_t)r * ld;
        bfp *orow = o + (size_t)r * ldo;
        for (int c = 0; c < cols; c += 32) {
            const int n = cols - c < 32 ? cols - c : 32;
            const __mmask16 ml = (__mmask16)(n >= 16 ? 0xffffu : (1u << n) - 1);
            const __mmask16 mh = (__mmask16)(n >= 32 ? 0xffffu : n > 16 ? (1u << (n - 16)) - 1 : 0);
            const __m512 lo = _mm512_maskz_loadu_ps(ml, xr + c), hi = _mm512_maskz_loadu_ps(mh, xr + c + 16);
            const __m512i v = (__m512i)_mm512_cvtne2ps_pbh(hi, lo);
            const int p = np - c / 2 < 16 ? np - c / 2 : 16;
            _mm512_mask_storeu_epi32(orow + c / 2, (__mmask16)(p >= 16 ? 0xffffu : (1u << p) - 1), v);
        }
    }
}

/* rows x cols floats (row stride ld) -> ceil(rows/2) x cols pairs of rows (row 2p
 * low, 2p + 1 high; a missing last row is zero), row stride ldo; cols a multiple of 16. */
static void bf_pair_rows(const float *x, ptrdiff_t ld, int rows, int cols, bfp *o, int ldo) {
    for (int p = 0; 2 * p < rows; p++) {
        const float *a = x + (size_t)(2 * p) * ld, *b = 2 * p + 1 < rows ? a + ld : NULL;
        for (int c = 0; c < cols; c += 16) {
            const __m512 va = _mm512_loadu_ps(a + c), vb = b ? _mm512_loadu_ps(b + c) : _mm512_setzero_ps();
            const __m512i lo = _mm512_cvtepu16_epi32((__m256i)_mm512_cvtneps_pbh(va));
            const __m512i hi = _mm512_cvtepu16_epi32((__m256i)_mm512_cvtneps_pbh(vb));
            _mm512_storeu_si512(o + (size_t)p * ldo + c, _mm512_or_si512(lo, _mm512_slli_epi32(hi, 16)));
        }
    }
}

/* W (N x K, PyTorch layout) as the pairs the products need: transposed = 0, pairs of
 * rows (N2 x Kc: the d input's M); transposed = 1, pairs of W^T's rows (K2 x Nc: the
 * forward's M). Columns beyond the matrix are zero. */
static void bf_weights(const real *W, int N, int K, int transposed, int cols, bfp *o) {
    const int R = transposed ? K : N, C = transposed ? N : K;
    for (int p = 0; 2 * p < R; p++)
        for (int c = 0; c < cols; c++) {
            uint32_t v[2] = {0, 0};
            for (int h = 0; h < 2; h++) {
                const int r = 2 * p + h;
                if (r < R && c < C) v[h] = bf16_bits(transposed ? W[(size_t)c * K + r] : W[(size_t)r * K + c]);
            }
            o[(size_t)p * cols + c] = v[0] | v[1] << 16;
        }
}

#define BF_HALF (TINY_FAST_W / 2 + 1) /* pairs of a row of at most 64 (+1: odd widths) */
#define BF_WMAX (TINY_FWD_MAX + TINY_MAX_LAYERS * TINY_FAST_W) /* pair matrices of all layers */

static void forward_bf(const TinyMlp *m, const real *P, const real *in, int ldi, int n, real *act, real *out,
                       int ldo) {
    const int W = m->width, nl = m->nl;
    bfp wb[BF_WMAX];
    real bias[TINY_MAX_LAYERS][TINY_FAST_W];
    size_t off[TINY_MAX_LAYERS], o = 0;
    for (int l = 0; l < nl; l++) {
        const Linear *L = &m->l[l];
        const int Np = pad_cols(L->out);
        off[l] = o;
        bf_weights(P + L->w, L->out, L->in, 1, Np, wb + o);
        for (int c = 0; c < Np; c++) bias[l][c] = c < L->out ? P[L->b + c] : 0;
        o += (size_t)((L->in + 1) / 2) * Np;
    }
    const int nb = nblocks_of(n);
#pragma omp parallel for schedule(dynamic, 4) if (nb >= 4)
    for (int blk = 0; blk < nb; blk++) {
        const int r0 = blk * TINY_RB, R = n - r0 < TINY_RB ? n - r0 : TINY_RB;
        bfp xbuf[2][TINY_RB * BF_HALF], *xb = xbuf[0];
        /* the input rows come from memory: the conversion would wait for them,
         * where the float kernels' broadcasts overlap the misses with their FMAs */
        if (blk + 1 < nb) {
            const int rn = r0 + TINY_RB, Rn = n - rn < TINY_RB ? n - rn : TINY_RB;
            prefetch_rows(in + (size_t)rn * ldi, (size_t)Rn * ldi);
        }
        bf_rows(in + (size_t)r0 * ldi, ldi, R, m->in, xb, BF_HALF);
        for (int l = 0; l < nl; l++) {
            const Linear *L = &m->l[l];
            const int Np = pad_cols(L->out), last = l == nl - 1;
            real *y = !last ? act + (size_t)l * n * W + (size_t)r0 * W : out + (size_t)r0 * ldo;
            bfp *next = xb == xbuf[0] ? xbuf[1] : xbuf[0];
            /* a hidden layer's output (W columns) also goes to the next layer's pairs */
            KArgs a = {xb, BF_HALF, 1, wb + off[l], Np, y, !last ? W : ldo, bias[l], NULL, 0,
                        (L->in + 1) / 2, K_BIAS | (last ? 0 : K_RELU), L->out, 1, last ? NULL : next, BF_HALF};
            kgemm(&a, R, Np);
            if (!last) xb = next;
        }
    }
}

static void backward_bf(const TinyMlp *m, const real *P, real *G, const real *in, int ldi, int n, const real *act,
                        const real *dout, int ldo, real *din, int lddin, real *scratch) {
    const int W = m->width, nl = m->nl, nb = nblocks_of(n), np = nparts_of(n);
    const int K0 = m->in, K0p = pad_cols(K0), No = m->out, Npo = pad_cols(No);
    const size_t pf = part_floats(m);
    real *part = scratch + (size_t)W * K0p;
    /* d input's M per layer: pairs of W's rows (outputs), columns padded */
    bfp wp[BF_WMAX];
    size_t off[TINY_MAX_LAYERS], o = 0;
    for (int l = 0; l < nl; l++) {
        const Linear *L = &m->l[l];
        const int cols = l == 0 ? K0p : W;
        off[l] = o;
        if (l > 0 || din) bf_weights(P + L->w, L->out, L->in, 0, cols, wp + o);
        o += (size_t)((L->out + 1) / 2) * cols;
    }
#pragma omp parallel for schedule(dynamic, 1) if (np > 1 && nb >= 4)
    for (int p = 0; p < np; p++) {
        real dz[2][TINY_RB * TINY_FAST_W], dl[TINY_RB * TINY_FAST_W];
        bfp gp[TINY_RB / 2 * TINY_FAST_W], xp[TINY_RB / 2 * TINY_FAST_W], gr[TINY_RB * BF_HALF];
        real *acc = part + p * pf;
        memset(acc, 0, sizeof(real) * pf);
        const int b0 = (int)((long long)p * nb / np), b1 = (int)((long long)(p + 1) * nb / np);
        for (int blk = b0; blk < b1; blk++) {
            const int r0 = blk * TINY_RB, R = n - r0 < TINY_RB ? n - r0 : TINY_RB, R2 = (R + 1) / 2;
            if (TINY_BWD_PREFETCH && blk + 1 < b1) {
                const int rn = r0 + TINY_RB, Rn = n - rn < TINY_RB ? n - rn : TINY_RB;
                prefetch_rows(in + (size_t)rn * ldi, (size_t)Rn * ldi);
                prefetch_rows(dout + (size_t)rn * ldo, (size_t)Rn * ldo);
                for (int h = 0; h < nl - 1; h++)
                    prefetch_rows(act + (size_t)h * n * W + (size_t)rn * W, (size_t)Rn * W);
            }
            for (int r = 0; r < R; r++) {
                const real *g = dout + (size_t)(r0 + r) * ldo;
                for (int c = 0; c < Npo; c++) dl[(size_t)r * Npo + c] = c < No ? g[c] : 0;
            }
            const real *g = dl;
            ptrdiff_t ldg = Npo;
            int cur = 0;
            size_t offp = pf;
            for (int l = nl - 1; l >= 0; l--) {
                const Linear *L = &m->l[l];
                const int K = L->in, N = L->out, Np = pad_cols(N), Kp = pad_cols(K);
                const real *x = l == 0 ? in + (size_t)r0 * ldi : act + (size_t)(l - 1) * n * W + (size_t)r0 * W;
                const ptrdiff_t ldx = l == 0 ? ldi : W;
                offp -= (size_t)(K + 1) * Np;
                real *dwt = acc + offp, *db = dwt + (size_t)K * Np;
                /* pairs of rows (the summed index of the weight products) */
                bf_pair_rows(g, ldg, R, Np, gp, Np);
                if (l == 0 && K % VL) { /* the input's rows are not whole vectors: copy them padded */
                    for (int r = 0; r < R; r++)
                        for (int c = 0; c < Kp; c++) dz[cur][(size_t)r * Kp + c] = c < K ? x[(size_t)r * ldx + c] : 0;
                    bf_pair_rows(dz[cur], Kp, R, Kp, xp, Kp);
                } else {
                    bf_pair_rows(x, ldx, R, Kp, xp, Kp);
                }
                if (dw_rows(m, l, 1)) { /* dW (N x K) += dZ^T X */
                    KArgs aw = {gp, 1, Np, xp, Kp, dwt, K, NULL, NULL, 0, R2, K_LOAD, K, 1, NULL, 0};
                    kgemm(&aw, N, Kp);
                } else { /* dW^T (K x Np) += X^T dZ */
                    KArgs aw = {xp, 1, Kp, gp, Np, dwt, Np, NULL, NULL, 0, R2, K_LOAD, Np, 1, NULL, 0};
                    kgemm(&aw, K, Np);
                }
                for (int c = 0; c < Np; c += VL) {
                    vr sum = VLOAD(db + c);
                    for (int r = 0; r < R; r++) sum = VADD(sum, VLOAD(g + (size_t)r * ldg + c));
                    VSTORE(db + c, sum);
                }
                if (l > 0 || din) bf_rows(g, ldg, R, N, gr, BF_HALF); /* pairs along the outputs */
                if (l > 0) {
                    KArgs ad = {gr, BF_HALF, 1, wp + off[l], W, dz[cur], W, NULL, x, W, (N + 1) / 2, K_ZERO | K_MASK, W, 1, NULL, 0};
                    kgemm(&ad, R, W);
                    g = dz[cur], ldg = W, cur ^= 1;
                } else if (din) {
                    KArgs ad = {gr, BF_HALF, 1, wp + off[0], K0p, din + (size_t)r0 * lddin, lddin, NULL, NULL, 0,
                                 (N + 1) / 2, K_ZERO, K0, 1, NULL, 0};
                    kgemm(&ad, R, K0p);
                }
            }
        }
    }
    if (G) reduce_parts(m, G, part, np, 1);
}
#endif /* TINY_BF16 */
#endif /* TINY_VEC */

int tiny_mlp_bf16_available(void) {
#ifdef TINY_BF16
    return 1;
#else
    return 0;
#endif
}

void tiny_mlp_forward(const TinyMlp *m, const real *P, const real *in, int ldi, int n, real *act, real *out,
                      int ldo) {
    if (n <= 0) return;
#ifdef TINY_VEC
    if (fast_ok(m)) {
#ifdef TINY_BF16
        if (m->bf16) {
            forward_bf(m, P, in, ldi, n, act, out, ldo);
            return;
        }
#endif
        forward_vec(m, P, in, ldi, n, act, out, ldo);
        return;
    }
#endif
    tiny_mlp_forward_scalar(m, P, in, ldi, n, act, out, ldo);
}

void tiny_mlp_backward(const TinyMlp *m, const real *P, real *G, const real *in, int ldi, int n, const real *act,
                       const real *dout, int ldo, real *din, int lddin, real *scratch) {
    if (n <= 0) return;
#ifdef TINY_VEC
    if (fast_ok(m)) {
#ifdef TINY_BF16
        if (m->bf16) {
            backward_bf(m, P, G, in, ldi, n, act, dout, ldo, din, lddin, scratch);
            return;
        }
#endif
        backward_vec(m, P, G, in, ldi, n, act, dout, ldo, din, lddin, scratch);
        return;
    }
#endif
    tiny_mlp_backward_scalar(m, P, G, in, ldi, n, act, dout, ldo, din, lddin, scratch);
}

void tiny_mlp_backward_reduce(const TinyMlp *m, real *G, int n, real *scratch) {
    if (n <= 0) return;
    int vec = 0;
#ifdef TINY_VEC
    vec = fast_ok(m);
#endif
    reduce_parts(m, G, scratch + (size_t)m->width * pad_cols(m->in), nparts_of(n), vec);
}
