#include "mem.h"
#include <stdlib.h>
#include <string.h>

real *dn_alloc_real(size_t n) {
    size_t bytes = ((n ? n : 1) * sizeof(real) + 63) & ~(size_t)63;
    real *p = aligned_alloc(64, bytes);
    if (p) memset(p, 0, bytes);
    return p;
}

void dn_free_reals(real **const *p, size_t n) {
    for (size_t i = 0; i < n; i++) {
        free(*p[i]);
        *p[i] = NULL;
    }
}
