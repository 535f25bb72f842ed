#include "sample.h"
#include <stdlib.h>
#include <string.h>

/* torch.linspace (CPU kernel): the first half counts up from start, the second
 * half down from end, so both ends are exact. */
static real linspace01(int i, int n) {
    if (n <= 1) return 0;
    real step = (real)1 / (real)(n - 1);
    if (i < n / 2) return step * (real)i;
    return (real)1 - step * (real)(n - 1 - i);
}

void sample_stratified(int S, real near, real far, int lindisp, const real *u, real *z) {
    for (int i = 0; i < S; i++) {
        real t = linspace01(i, S);
        if (!lindisp)
            z[i] = near * ((real)1 - t) + far * t;
        else
            z[i] = (real)1 / ((real)1 / near * ((real)1 - t) + (real)1 / far * t);
    }
    if (!u) return;
    /* In place, left to right: the mid below sample i is carried over from the
     * previous step, computed from unjittered values. */
    real mid_below = S > 0 ? z[0] : 0;
    for (int i = 0; i < S; i++) {
        real zi = z[i];
        real upper = i + 1 < S ? (real)0.5 * (z[i + 1] + zi) : zi;
        real lower = i > 0 ? mid_below : zi;
        z[i] = lower + (upper - lower) * u[i];
        mid_below = upper;
    }
}

/* Number of cdf entries <= x (torch.searchsorted(..., right=True)). */
static int upper_bound(const real *cdf, int n, real x) {
    int lo = 0, hi = n;
    while (lo < hi) {
        int m = (lo + hi) >> 1;
        if (cdf[m] <= x) lo = m + 1;
        else hi = m;
    }
    return lo;
}

/* Published sample_pdf for one ray. The cdf (nb entries) lives on the stack for
 * the usual sizes; bigger ones fall back to the heap. */
void sample_pdf(const real *bins, const real *weights, int nb, int N, const real *u, real *samples) {
    real stackbuf[512];
    real *cdf = nb <= 512 ? stackbuf : malloc((size_t)nb * sizeof(real));
    if (!cdf) {
        for (int j = 0; j < N; j++) samples[j] = bins[0];
        return;
    }
    int nw = nb - 1;
    real sum = 0;
    for (int i = 0; i < nw; i++) sum += weights[i] + (real)1e-5;
    /* torch.cumsum: a sequential running sum of the normalised pdf, accumulated
     * in double as torch's CPU kernel does (acc_type) */
    double acc = 0;
    cdf[0] = 0;
    for (int i = 0; i < nw; i++) {
        acc += (double)((weights[i] + (real)1e-5) / sum);
        cdf[i + 1] = (real)acc;
    }
    for (int j = 0; j < N; j++) {
        real uj = u ? u[j] : linspace01(j, N);
        int ind = upper_bound(cdf, nb, uj);
        int below = ind - 1 > 0 ? ind - 1 : 0;
        int above = ind < nb - 1 ? ind : nb - 1;
        real denom = cdf[above] - cdf[below];
        if (denom < (real)1e-5) denom = 1;
        real t = (uj - cdf[below]) / denom;
        samples[j] = bins[below] + t * (bins[above] - bins[below]);
    }
    if (cdf != stackbuf) free(cdf);
}

static int is_sorted_real(const real *x, int n) {
    for (int i = 1; i < n; i++)
        if (!(x[i - 1] <= x[i])) return 0;
    return 1;
}

static void insertion_sort(real *x, int n) {
    for (int i = 1; i < n; i++) {
        real v = x[i];
        int k = i - 1;
        while (k >= 0 && x[k] > v) { x[k + 1] = x[k]; k--; }
        x[k + 1] = v;
    }
}

void merge_sorted_union(const real *a, int na, const real *b, int nb, real *out) {
    /* Deterministic inverse-CDF samples come sorted; random ones (training) do
     * not, so unsorted inputs are sorted into scratch first, then merged (O(n)). */
    real sa_buf[256], sb_buf[256];
    real *ha = NULL, *hb = NULL;
    if (!is_sorted_real(a, na)) {
        ha = na <= 256 ? sa_buf : malloc((size_t)na * sizeof(real));
        if (!ha) return;
        memcpy(ha, a, (size_t)na * sizeof(real));
        insertion_sort(ha, na);
        a = ha;
    }
    if (!is_sorted_real(b, nb)) {
        hb = nb <= 256 ? sb_buf : malloc((size_t)nb * sizeof(real));
        if (!hb) { if (ha && ha != sa_buf) free(ha); return; }
        memcpy(hb, b, (size_t)nb * sizeof(real));
        insertion_sort(hb, nb);
        b = hb;
    }
    int i = 0, j = 0, k = 0;
    while (i < na && j < nb) out[k++] = b[j] < a[i] ? b[j++] : a[i++];
    while (i < na) out[k++] = a[i++];
    while (j < nb) out[k++] = b[j++];
    if (ha && ha != sa_buf) free(ha);
    if (hb && hb != sb_buf) free(hb);
}
