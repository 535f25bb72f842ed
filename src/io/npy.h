/* NumPy .npy reader and writer (format versions 1.0-3.0, little-endian,
 * C order). Anything else is an error naming the file. */
#ifndef DN_NPY_H
#define DN_NPY_H
#include <stddef.h>
#include "../core/err.h"

typedef enum { NPY_F32 = 0, NPY_F64, NPY_I64, NPY_I32, NPY_U8, NPY_BOOL } NpyDtype;

#define NPY_MAX_DIMS 8

typedef struct {
    NpyDtype dtype;
    int ndim;
    long shape[NPY_MAX_DIMS];
    size_t count;   /* product of shape */
    void *data;     /* count elements of dtype */
} NpyArray;

int npy_load(const char *path, NpyArray *out, DnErr *err);
void npy_free(NpyArray *a);
/* Element i converted to double. */
double npy_get(const NpyArray *a, size_t i);
/* Writes atomically (temporary file + rename). */
int npy_save(const char *path, NpyDtype dtype, int ndim, const long *shape, const void *data, DnErr *err);

#endif
