/* Multiresolution hash encoding (instant-ngp, Mueller et al. 2022): L levels of
 * F features; level l has resolution N_l = floor(base * b^l), b = exp((ln finest
 * - ln base) / (L - 1)); a level whose (N_l + 1)^3 grid fits the table is stored
 * densely, otherwise corners are hashed (x * 1 ^ y * 2654435761 ^ z * 805459861)
 * mod T. Features are trilinearly interpolated. The spatial derivative of the
 * encoding is available: the DSK learns through d colour / d sample position.
 * Parameters: "<prefix>.table", levels stored one after another. */
#ifndef DN_HASHGRID_H
#define DN_HASHGRID_H
#include <stddef.h>
#include <stdint.h>
#include "../core/params.h"

#define HASH_MAX_LEVELS 32

typedef struct {
    int L, F, log2T;
    double base_res, finest_res;
    /* derived */
    int res[HASH_MAX_LEVELS];          /* N_l */
    uint32_t size[HASH_MAX_LEVELS];    /* entries of level l (<= 2^log2T) */
    int dense[HASH_MAX_LEVELS];        /* 1: (N_l+1)^3 <= 2^log2T, indexed densely */
    size_t level_off[HASH_MAX_LEVELS]; /* float offset of level l inside the table */
    size_t table;                      /* offset of the table in the ParamSet */
    size_t table_floats;
    int out_dim;                       /* L * F */
} HashGrid;

/* Set L, F, log2T, base_res, finest_res first. */
void hashgrid_register(HashGrid *g, ParamSet *ps, const char *prefix);
/* Uniform in [-1e-4, 1e-4] (instant-ngp). */
void hashgrid_init(const HashGrid *g, real *P, uint64_t seed, uint64_t stream);

/* x: n points in [0,1]^3 (row stride 3; points outside are clamped);
 * out: n rows of out_dim features (row stride ldo). If dfdx is non-NULL it
 * receives d out / d x: n x out_dim x 3, for the backward to positions. */
void hashgrid_forward(const HashGrid *g, const real *P, const real *x, int n, real *out, int ldo, real *dfdx);
/* Accumulates d table into G from dout (n x out_dim, stride ldo). If dx is
 * non-NULL, ADDS d loss / d x (n x 3) using dfdx from the forward.
 * Deterministic for a given thread count and bit-identical across runs. */
void hashgrid_backward(const HashGrid *g, const real *P, real *G, const real *x, int n, const real *dout, int ldo,
                       const real *dfdx, real *dx);

#endif
