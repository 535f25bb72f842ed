/* qsort comparators shared by the layers. */
#ifndef DN_CMP_H
#define DN_CMP_H

/* Ascending doubles (NaN-free input). */
int dn_cmp_double(const void *a, const void *b);

#endif
