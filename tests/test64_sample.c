/* Depth sampling: golden sample_pdf (float64, det), stratified depths against
 * hand values, inverse-CDF identities with given uniforms, and the sorted union. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "../src/render/sample.h"
#include "testutil.h"

static int cmp_real(const void *a, const void *b) {
    real x = *(const real *)a, y = *(const real *)b;
    return (x > y) - (x < y);
}

static void test_golden_pdf(void) {
    size_t nbins, nw, ns;
    real *bins = tu_load("sample_pdf", "bins", &nbins);
    real *w = tu_load("sample_pdf", "weights", &nw);
    double *want = tu_load_f64("sample_pdf", "samples", &ns);
    const int R = 8, nb = 63, N = 64;
    CHECK(nbins == (size_t)R * nb && nw == (size_t)R * (nb - 1) && ns == (size_t)R * N);
    real out[8 * 64];
    for (int r = 0; r < R; r++) sample_pdf(bins + r * nb, w + r * (nb - 1), nb, N, NULL, out + r * N);
    /* float64 golden: only summation order differs from torch, so 1e-9 relative
     * (the atol covers samples that sit at 0). */
    tu_close("sample_pdf golden (det)", out, want, ns, 1e-9, 1e-14);
    free(bins);
    free(w);
    free(want);
}

static void test_stratified(void) {
    real z[64];
    double want[64];
    sample_stratified(5, 0, 1, 0, NULL, z);
    double w5[5] = {0, 0.25, 0.5, 0.75, 1};
    tu_close("stratified grid [0,1] S=5", z, w5, 5, 0, 1e-15);

    /* lower = [0, .125, .375, .625, .875], upper = [.125, .375, .625, .875, 1] */
    real u[5] = {0, 0.5, 1, 0.25, 0.5};
    sample_stratified(5, 0, 1, 0, u, z);
    double wj[5] = {0, 0.25, 0.625, 0.6875, 0.9375};
    tu_close("stratified jitter S=5", z, wj, 5, 0, 1e-15);

    sample_stratified(3, 2, 6, 0, NULL, z);
    double wl[3] = {2, 4, 6};
    tu_close("stratified grid [2,6] S=3", z, wl, 3, 0, 1e-15);

    /* lindisp: 1 / (1/near (1-t) + 1/far t) */
    sample_stratified(3, 1, 2, 1, NULL, z);
    double wd[3] = {1, 4.0 / 3.0, 2};
    tu_close("stratified lindisp [1,2] S=3", z, wd, 3, 0, 1e-15);

    real ud[3] = {1, 0, 0.5}; /* [1, 7/6], [7/6, 5/3], [5/3, 2] */
    sample_stratified(3, 1, 2, 1, ud, z);
    double wdj[3] = {7.0 / 6.0, 7.0 / 6.0, 11.0 / 6.0};
    tu_close("stratified lindisp jitter", z, wdj, 3, 0, 1e-15);

    sample_stratified(64, 0, 1, 0, NULL, z);
    for (int i = 0; i < 64; i++) want[i] = i / 63.0;
    tu_close("stratified grid S=64 (ends exact)", z, want, 64, 0, 1e-15);
    CHECK(z[0] == 0 && z[63] == 1);
}

static void test_pdf_identities(void) {
    /* Uniform weights on uniform bins: the inverse CDF is the identity. */
    real bins[11], w[10], u[7] = {0, 0.03, 0.25, 0.5, 0.61, 0.999, 1}, s[7];
    for (int i = 0; i < 11; i++) bins[i] = (real)(i / 10.0);
    for (int i = 0; i < 10; i++) w[i] = 0.3;
    sample_pdf(bins, w, 11, 7, u, s);
    double want[7];
    for (int i = 0; i < 7; i++) want[i] = u[i];
    tu_close("sample_pdf uniform = identity", s, want, 7, 0, 1e-12);

    /* All mass in bin 4 ([0.4, 0.5]): every interior u maps inside it, and the
     * det samples are nondecreasing. */
    for (int i = 0; i < 10; i++) w[i] = i == 4 ? 1 : 0;
    real sd[32];
    sample_pdf(bins, w, 11, 32, NULL, sd);
    int inside = 1, mono = 1;
    for (int j = 1; j < 31; j++) inside &= sd[j] >= 0.4 - 1e-12 && sd[j] <= 0.5 + 1e-12;
    for (int j = 1; j < 32; j++) mono &= sd[j] >= sd[j - 1];
    CHECK(inside);
    CHECK(mono);
    /* det: u = 0 gives the first bin edge. u = 1 lands past the mass (at the last
     * edge, or 1e-5 into the last bin, depending on how the cdf's last entry rounds). */
    CHECK(fabs(sd[0] - 0.0) < 1e-12);
    CHECK(sd[31] >= 0.9 && sd[31] <= 1.0);

    /* Explicit value: weights w + 1e-5 = {1, 3} on bins {0, 1, 3}: cdf {0, .25, 1}
     * (up to the 1e-5), u = 0.625 -> 1 + (0.375/0.75) * 2 = 2. */
    real b3[3] = {0, 1, 3}, w3[2] = {1 - 1e-5, 3 - 1e-5}, u3[2] = {0.625, 0.125}, s3[2];
    sample_pdf(b3, w3, 3, 2, u3, s3);
    double want3[2] = {2.0, 0.5};
    tu_close("sample_pdf two bins", s3, want3, 2, 1e-12, 0);

    /* searchsorted(right=True) at a knot after a near-empty bin: weights + 1e-5 =
     * {1, 1e-5, 1} on bins {0, 1, 2, 3}; u = cdf[2] exactly must give bins[2] = 2
     * (right=False would pick the near-empty bin, whose denom is replaced by 1,
     * and give 1 + 5e-6). The cdf is rebuilt here in the same arithmetic. */
    real b4[4] = {0, 1, 2, 3}, w4[3] = {1, 0, 1}, s4[1];
    double sum4 = (w4[0] + 1e-5) + (w4[1] + 1e-5) + (w4[2] + 1e-5);
    real u4[1] = {(real)(0.0 + (w4[0] + 1e-5) / sum4 + (w4[1] + 1e-5) / sum4)};
    sample_pdf(b4, w4, 4, 1, u4, s4);
    double want4 = 2.0;
    tu_close("sample_pdf searchsorted right at a knot", s4, &want4, 1, 1e-12, 0);
}

static void test_merge(void) {
    real a[6] = {0.0, 0.1, 0.2, 0.5, 0.7, 1.0};
    real b[5] = {0.65, 0.05, 0.5, 1.2, -0.1}; /* unsorted, with a tie */
    real out[11], ref[11];
    merge_sorted_union(a, 6, b, 5, out);
    for (int i = 0; i < 6; i++) ref[i] = a[i];
    for (int i = 0; i < 5; i++) ref[6 + i] = b[i];
    qsort(ref, 11, sizeof(real), cmp_real);
    double want[11];
    for (int i = 0; i < 11; i++) want[i] = ref[i];
    tu_close("merge_sorted_union (unsorted b)", out, want, 11, 0, 0);

    real bs[4] = {0.05, 0.3, 0.3, 2.0};
    real out2[10];
    merge_sorted_union(a, 6, bs, 4, out2);
    double want2[10] = {0.0, 0.05, 0.1, 0.2, 0.3, 0.3, 0.5, 0.7, 1.0, 2.0};
    tu_close("merge_sorted_union (sorted b)", out2, want2, 10, 0, 0);
}

int main(void) {
    test_golden_pdf();
    test_stratified();
    test_pdf_identities();
    test_merge();
    return tu_finish("test64_sample");
}
