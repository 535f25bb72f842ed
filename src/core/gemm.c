#include "gemm.h"
#include <cblas.h>
#ifdef _OPENMP
#include <omp.h>
#endif

void dn_gemm(int transA, int transB, int M, int N, int K, real alpha,
             const real *A, int lda, const real *B, int ldb, real beta, real *C, int ldc) {
    if (M <= 0 || N <= 0) return;
    enum CBLAS_TRANSPOSE ta = transA ? CblasTrans : CblasNoTrans;
    enum CBLAS_TRANSPOSE tb = transB ? CblasTrans : CblasNoTrans;
#if defined(DN_REAL_IS_DOUBLE)
    cblas_dgemm(CblasRowMajor, ta, tb, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
#else
    cblas_sgemm(CblasRowMajor, ta, tb, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
#endif
}

void openblas_set_num_threads(int n); /* OpenBLAS's own API (not in every cblas.h) */

static int gemm_thread_free;

void dn_gemm_set_thread_free(int on) {
    gemm_thread_free = on;
    if (!on) return;
#ifdef _OPENMP
    const int t = omp_get_max_threads();
    openblas_set_num_threads(1);
    omp_set_num_threads(t); /* OpenBLAS's OpenMP build sets the program's count too */
#else
    openblas_set_num_threads(1);
#endif
}

int dn_gemm_thread_free(void) { return gemm_thread_free; }

void dn_gemm_serial(int transA, int transB, int M, int N, int K, real alpha, const real *A, int lda, const real *B,
                    int ldb, real beta, real *C, int ldc) {
#ifdef _OPENMP
    if (!omp_in_parallel()) { /* OpenBLAS's OpenMP build takes the caller's thread count */
        const int t = omp_get_max_threads();
        omp_set_num_threads(1);
        dn_gemm(transA, transB, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
        omp_set_num_threads(t);
        return;
    }
#endif
    dn_gemm(transA, transB, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
}
