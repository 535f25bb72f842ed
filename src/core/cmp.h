/* qsort comparators shared by the layers. */
#ifndef DN_CMP_H
#define DN_CMP_H

/* Ascending doubles (NaN-free input). */
int dn_cmp_double(const void *a, const void *b);

/* np.percentile(v, q) (q in [0, 100], default linear method, numpy's lerp from
 * the nearer end); sorts v in place; n >= 1. */
double dn_percentile(double *v, long n, double q);

#endif
