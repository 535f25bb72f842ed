#include "cmp.h"
#include <math.h>
#include <stdlib.h>

int dn_cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

double dn_percentile(double *v, long n, double q) {
    qsort(v, (size_t)n, sizeof *v, dn_cmp_double);
    double pos = (double)(n - 1) * (q / 100.0);
    long lo = (long)floor(pos);
    if (lo > n - 1) lo = n - 1;
    long hi = lo + 1 < n ? lo + 1 : n - 1;
    double g = pos - (double)lo, a = v[lo], b = v[hi], d = b - a;
    /* numpy's _lerp: from the nearer end, so g = 1 gives b exactly */
    return g >= 0.5 ? b - d * (1 - g) : a + d * g;
}
