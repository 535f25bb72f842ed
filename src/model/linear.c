#include "linear.h"
#include <math.h>
#include <stdio.h>
#include "../core/gemm.h"
#include "../core/rng.h"

void linear_register(Linear *L, ParamSet *ps, const char *prefix, int in, int out) {
    char name[PARAM_NAME_LEN];
    int wshape[2] = {out, in}, bshape[1] = {out};
    L->in = in;
    L->out = out;
    snprintf(name, sizeof name, "%s.weight", prefix);
    L->w = params_add(ps, name, 2, wshape);
    snprintf(name, sizeof name, "%s.bias", prefix);
    L->b = params_add(ps, name, 1, bshape);
}

void linear_init_default(const Linear *L, real *P, unsigned long long seed, unsigned long long stream) {
    double bound = 1.0 / sqrt((double)L->in);
    size_t nw = (size_t)L->in * L->out;
    for (size_t i = 0; i < nw; i++)
        P[L->w + i] = (real)((2.0 * rng_uniform(seed, stream, i) - 1.0) * bound);
    for (int i = 0; i < L->out; i++)
        P[L->b + i] = (real)((2.0 * rng_uniform(seed, stream, nw + i) - 1.0) * bound);
}

void linear_init_xavier_normal(const Linear *L, real *P, double gain, unsigned long long seed,
                               unsigned long long stream) {
    double std = gain * sqrt(2.0 / (double)(L->in + L->out));
    size_t nw = (size_t)L->in * L->out;
    for (size_t i = 0; i < nw; i++) P[L->w + i] = (real)(std * rng_normal(seed, stream, i));
    for (int i = 0; i < L->out; i++) P[L->b + i] = 0;
}

/* C (n rows) = A (n rows) op(B) + beta C. With dn_gemm_thread_free (the hash
 * backbone's trainer) in blocks of LIN_ROWS rows, one single-threaded GEMM each,
 * so every result is the same whatever the thread count (OpenBLAS's own
 * threading may change the rounding); otherwise one GEMM, as published. */
#define LIN_ROWS 256
static void gemm_rows(int transB, int n, int N, int K, const real *A, int lda, const real *B, int ldb, real beta,
                      real *C, int ldc) {
    if (!dn_gemm_thread_free()) {
        dn_gemm(0, transB, n, N, K, 1, A, lda, B, ldb, beta, C, ldc);
        return;
    }
    const int nb = (n + LIN_ROWS - 1) / LIN_ROWS;
#pragma omp parallel for schedule(dynamic, 1) if (nb > 1)
    for (int k = 0; k < nb; k++) {
        const int r0 = k * LIN_ROWS, m = n - r0 < LIN_ROWS ? n - r0 : LIN_ROWS;
        dn_gemm_serial(0, transB, m, N, K, 1, A + (size_t)r0 * lda, lda, B, ldb, beta, C + (size_t)r0 * ldc, ldc);
    }
}

void linear_forward(const Linear *L, const real *P, const real *X, int ldx, int n, real *Y) {
    const real *b = P + L->b;
    for (int r = 0; r < n; r++)
        for (int o = 0; o < L->out; o++) Y[(size_t)r * L->out + o] = b[o];
    gemm_rows(1, n, L->out, L->in, X, ldx, P + L->w, L->in, 1, Y, L->out);
}

void linear_backward(const Linear *L, const real *P, real *G, const real *X, int ldx, int n,
                     const real *dY, real *dX, int lddx, int accumulate_dx) {
    /* dW (out, in) += dY^T X: one sum over the rows, on one thread when thread-free */
    (dn_gemm_thread_free() ? dn_gemm_serial : dn_gemm)(1, 0, L->out, L->in, n, 1, dY, L->out, X, ldx, 1, G + L->w,
                                                        L->in);
    real *db = G + L->b;
    for (int r = 0; r < n; r++)
        for (int o = 0; o < L->out; o++) db[o] += dY[(size_t)r * L->out + o];
    if (dX) gemm_rows(0, n, L->in, L->out, dY, L->out, P + L->w, L->in, accumulate_dx ? 1 : 0, dX, lddx);
}

void relu_forward(real *Y, size_t n) {
    for (size_t i = 0; i < n; i++) Y[i] = Y[i] > 0 ? Y[i] : 0;
}

void relu_backward(const real *Y, real *dY, size_t n) {
    for (size_t i = 0; i < n; i++)
        if (!(Y[i] > 0)) dY[i] = 0;
}
