#include "poses_bounds_file.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "../io/npy.h"

int poses_bounds_save(const char *dir, const LlffPoses *lp, DnErr *err) {
    char p[4400];
    snprintf(p, sizeof p, "%s/poses_bounds.npy", dir);
    long shape[2] = {lp->n, 17};
    return npy_save(p, NPY_F64, 2, shape, lp->rows, err);
}

int poses_bounds_read(const char *path, double **rows, int *n, DnErr *err) {
    NpyArray a;
    if (npy_load(path, &a, err)) return -1;
    if (a.ndim != 2 || a.shape[1] != 17 || a.shape[0] < 1 || (a.dtype != NPY_F32 && a.dtype != NPY_F64)) {
        npy_free(&a);
        return dn_fail(err, "%s: expected a float (N, 17) poses_bounds array", path);
    }
    *n = (int)a.shape[0];
    *rows = malloc(a.count * sizeof **rows);
    if (!*rows) {
        npy_free(&a);
        return dn_fail(err, "%s: out of memory", path);
    }
    for (size_t i = 0; i < a.count; i++) {
        (*rows)[i] = npy_get(&a, i);
        if (!isfinite((*rows)[i])) {
            dn_fail(err, "%s: non-finite value in row %zu, column %zu", path, i / 17, i % 17);
            npy_free(&a);
            free(*rows);
            return -1;
        }
    }
    npy_free(&a);
    return 0;
}
