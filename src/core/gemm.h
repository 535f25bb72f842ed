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
/* On: callers that can (linear.c) compute results that do not depend on the
 * thread count, in row blocks through dn_gemm_serial, and OpenBLAS runs on one
 * thread (its pthread build keeps a pool of its own; the OpenMP build ignores
 * that, which is what dn_gemm_serial is for). The trainer sets it for the hash
 * backbone; off (the published path, the tests), every GEMM is as before. */
void dn_gemm_set_thread_free(int on);
int dn_gemm_thread_free(void);

#endif
