/* Occupancy grid for empty-space skipping (instant-ngp): res^3 cells over the
 * unit cube [0,1]^3 (the normalised NDC cube or scene box), each holding an EMA
 * of the density seen in it, and a bitfield of cells whose EMA exceeds the
 * threshold (dilated by one cell so that it is conservative between the
 * sampled positions). Not a trainable parameter; saved with checkpoints.
 *
 * Cell (x, y, z) = floor(p01 * res) per axis (p01 = 1 exactly falls in the last
 * cell); linear index x + res * (y + res * z); bit i of the bitfield is
 * bits[i >> 6] >> (i & 63). A cell whose EMA is negative is "excluded"
 * (instant-ngp's untrained mark): never sampled, never changed, never occupied. */
#ifndef DN_OCCGRID_H
#define DN_OCCGRID_H
#include <stddef.h>
#include <stdint.h>
#include "../core/err.h"
#include "../core/real.h"


typedef struct OccGrid {
    int res;            /* 128 */
    float *density;     /* res^3 EMA of density */
    uint64_t *bits;     /* res^3 bits: occupied */
    double threshold;   /* density above which a cell is occupied (0.01) */
    double decay;       /* EMA decay (0.95) */
    long long updates;  /* how many updates so far */
    int full_updates;   /* the first full_updates updates sample every cell (16) */
    double uniform_frac; /* afterwards: this fraction of cells at random, plus the occupied ones (0.25) */
    /* work buffers, allocated once */
    int batch;          /* points per density_fn call (65536; may be lowered, not raised) */
    int batch_cap;      /* allocated batch */
    real *pts, *sigma;  /* batch x 3, batch */
    uint32_t *cell;     /* batch: cell of each point */
    uint8_t *m0, *m1;   /* res^3: sample mask / dilation scratch */
} OccGrid;

/* A negative (or NaN) threshold or a decay outside (0, 1] take the defaults 0.01 / 0.95. The grid
 * starts with EMA 0 and every cell occupied (nothing is skipped before the first
 * update). */
int occgrid_alloc(OccGrid *g, int res, double threshold, double decay);
void occgrid_free(OccGrid *g);
/* Marks every cell occupied (before warm-up ends). Only the bits: the EMA is
 * kept, and the next update rebuilds the bits from it. */
void occgrid_fill(OccGrid *g);
/* One update: evaluates `density_fn` at one jittered point per cell (all cells, or
 * a random subset plus all occupied cells after the first updates, as instant-ngp),
 * updates the EMA (max(decay * old, new)), and rebuilds the bitfield.
 * density_fn(ctx, pts (n x 3 in [0,1]), n, out sigma (n)) is called in batches.
 * Cells not sampled decay (max(decay * old, 0)). The points and the random subset
 * are a pure function of (seed, step, updates), not of the thread count. */
typedef void (*OccDensityFn)(void *ctx, const real *pts, int n, real *sigma);
void occgrid_update(OccGrid *g, OccDensityFn fn, void *ctx, uint64_t seed, uint64_t step);
/* Rebuilds the bitfield from the EMA: EMA > threshold, dilated by one cell in
 * the 26-neighbourhood (done by occgrid_update; for a changed threshold/EMA). */
void occgrid_rebuild_bits(OccGrid *g);
/* Whether the cell containing p (in [0,1]^3; outside = not occupied) is occupied. */
int occgrid_occupied(const OccGrid *g, const real *p);
/* Fraction of occupied cells. */
double occgrid_occupancy(const OccGrid *g);

/* Marching: depths t = t0 + ((real)k + jitter) * dt for k = 0.. while t < t1, along
 * p(t) = o + t d mapped to the unit cube by p01 = (p - lo) / (hi - lo), computed in
 * `real` as p01[c] = oa[c] + t * db[c] with oa[c] = (o[c] - lo[c]) / (hi[c] - lo[c])
 * and db[c] = d[c] / (hi[c] - lo[c]); keeps the t whose cell is occupied (all when
 * g is NULL), in increasing order. Returns the count (<= max). The parts of the
 * ray outside the box are skipped without visiting each sample (with a margin,
 * so the result equals the sample-by-sample test). No allocation. */
int occgrid_march(const OccGrid *g, const real *o, const real *d, const real *lo, const real *hi, real t0, real t1,
                  real dt, real jitter, real *t_out, int max);

/* Sum of the EMA (the optical thickness of one march step, as the trainer
 * feeds it) over the cells of the n depths t along o + t d (box lo..hi):
 * the grid's estimate of a ray's optical depth (cells outside, excluded or
 * never seen add 0). */
double occgrid_thickness(const OccGrid *g, const real *o, const real *d, const real *lo, const real *hi, const real *t,
                         int n);

/* Checkpoint state as floats: [res, updates, EMA (res^3)]. The bits are rebuilt
 * on load (all occupied when no update was made yet). */
size_t occgrid_state_size(const OccGrid *g);
void occgrid_save(const OccGrid *g, float *buf);
int occgrid_load(OccGrid *g, const float *buf, size_t n, DnErr *err);

#endif
