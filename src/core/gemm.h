/* Row-major GEMM over `real`: C = alpha * op(A) op(B) + beta * C,
 * dispatched to OpenBLAS sgemm or dgemm. */
#ifndef DN_GEMM_H
#define DN_GEMM_H
#include "real.h"

void dn_gemm(int transA, int transB, int M, int N, int K, real alpha,
             const real *A, int lda, const real *B, int ldb, real beta, real *C, int ldc);

#endif
