/* Row-major GEMM over `real`: C = alpha * op(A) op(B) + beta * C,
 * dispatched to OpenBLAS sgemm or dgemm. */
#ifndef DN_GEMM_H
#define DN_GEMM_H
#include "real.h"

void dn_gemm(int transA, int transB, int M, int N, int K, real alpha,
             const real *A, int lda, const real *B, int ldb, real beta, real *C, int ldc);

/* dn_gemm on one thread (OpenBLAS's OpenMP build follows the caller's thread
 * count, and its threaded GEMMs may round differently with it): the same bits
 * whatever the thread count. Callers that want threads split rows themselves. */
void dn_gemm_serial(int transA, int transB, int M, int N, int K, real alpha, const real *A, int lda, const real *B,
                    int ldb, real beta, real *C, int ldc);
/* OpenBLAS on one thread from now on (its pthread build keeps a pool of its own;
 * the OpenMP build ignores this and is what dn_gemm_serial is for). */
void dn_gemm_one_thread(void);

#endif
