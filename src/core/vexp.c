#include "vexp.h"
#include <math.h>

/* Arrays longer than this go in blocks of it over the threads. */
#define VEXP_BLOCK 4096
#if defined(__AVX512F__) && !defined(DN_REAL_IS_DOUBLE) && !defined(DN_SCALAR_KERNELS) && defined(__AVX512VL__) && defined(DN_HAVE_MVEC)
#include <immintrin.h>
#define DN_VEXP 1
__m512d _ZGVeN8v_exp(__m512d x); /* glibc libmvec */

static inline __mmask8 tail_mask(long left) { return (__mmask8)(left >= 8 ? 0xff : (1u << left) - 1); }
#endif

static void exp_real_block(const real *in, long n, long ldi, real *out) {
    long i = 0;
#ifdef DN_VEXP
    if (ldi == 1) {
        for (; i < n; i += 8) {
            const __mmask8 m = tail_mask(n - i);
            const __m512d x = _mm512_cvtps_pd(_mm256_maskz_loadu_ps(m, in + i));
            _mm256_mask_storeu_ps(out + i, m, _mm512_cvtpd_ps(_ZGVeN8v_exp(x)));
        }
        return;
    }
    if (ldi <= (1L << 27)) { /* strided (a column of rows): gathered, 8 at a time */
        const __m256i idx = _mm256_mullo_epi32(_mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), _mm256_set1_epi32((int)ldi));
        for (; i < n; i += 8) { /* the last ones masked: every value takes the same path */
            const __mmask8 m = tail_mask(n - i);
            const __m256 v = _mm256_mmask_i32gather_ps(_mm256_setzero_ps(), m, idx, in + i * ldi, 4);
            _mm256_mask_storeu_ps(out + i, m, _mm512_cvtpd_ps(_ZGVeN8v_exp(_mm512_cvtps_pd(v))));
        }
        return;
    }
#endif
    for (; i < n; i++) out[i] = (real)exp((double)in[i * ldi]);
}

void dn_exp_scaled(const real *in, int n, double scale, double *out) {
    int i = 0;
#ifdef DN_VEXP
    const __m512d s = _mm512_set1_pd(scale);
    for (; i < n; i += 8) {
        const __mmask8 m = tail_mask(n - i);
        const __m512d x = _mm512_mul_pd(s, _mm512_cvtps_pd(_mm256_maskz_loadu_ps(m, in + i)));
        _mm512_mask_storeu_pd(out + i, m, _ZGVeN8v_exp(x));
    }
    return;
#endif
    for (; i < n; i++) out[i] = exp(scale * (double)in[i]);
}

static void sigmoid_block(const real *in, long n, real *out) {
    long i = 0;
#ifdef DN_VEXP
    const __m512d one = _mm512_set1_pd(1.0), mone = _mm512_set1_pd(-1.0);
    for (; i < n; i += 8) {
        const __mmask8 m = tail_mask(n - i);
        const __m512d x = _mm512_mul_pd(mone, _mm512_cvtps_pd(_mm256_maskz_loadu_ps(m, in + i)));
        const __m512d y = _mm512_div_pd(one, _mm512_add_pd(one, _ZGVeN8v_exp(x)));
        _mm256_mask_storeu_ps(out + i, m, _mm512_cvtpd_ps(y));
    }
    return;
#endif
    for (; i < n; i++) out[i] = (real)(1.0 / (1.0 + exp(-(double)in[i])));
}

void dn_exp_real(const real *in, long n, long ldi, real *out) {
    const long nb = (n + VEXP_BLOCK - 1) / VEXP_BLOCK;
#pragma omp parallel for schedule(static) if (nb > 1)
    for (long b = 0; b < nb; b++) {
        const long i0 = b * VEXP_BLOCK, m = n - i0 < VEXP_BLOCK ? n - i0 : VEXP_BLOCK;
        exp_real_block(in + i0 * ldi, m, ldi, out + i0);
    }
}

void dn_sigmoid_real(const real *in, long n, real *out) {
    const long nb = (n + VEXP_BLOCK - 1) / VEXP_BLOCK;
#pragma omp parallel for schedule(static) if (nb > 1)
    for (long b = 0; b < nb; b++) {
        const long i0 = b * VEXP_BLOCK, m = n - i0 < VEXP_BLOCK ? n - i0 : VEXP_BLOCK;
        sigmoid_block(in + i0, m, out + i0);
    }
}
