/* Zeroed, 64-byte aligned buffers of `real` (free with free()). */
#ifndef DN_MEM_H
#define DN_MEM_H
#include <stddef.h>
#include "real.h"

real *dn_alloc_real(size_t n);
/* Frees the n buffers *p[i] and sets each pointer to NULL (a work struct's free). */
void dn_free_reals(real **const *p, size_t n);

#endif
