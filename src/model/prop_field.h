/* The proposal sampler's density field (mip-NeRF 360 / nerfacto): a small hash
 * encoding and a one-output MLP, density = trunc_exp(out). It only says where
 * along a ray the main field is worth evaluating; trained by the interlevel
 * loss alone (render/proposal.h), never by the colour loss. Positions are
 * mapped from the box [lo, hi] to [0,1]^3 as the main field's.
 * Parameters "prop.encoding.table", "prop.density.layers.*". */
#ifndef DN_PROP_FIELD_H
#define DN_PROP_FIELD_H
#include "hashgrid.h"
#include "tiny_mlp.h"

typedef struct PropField {
    HashGrid grid;
    TinyMlp mlp;
    double lo[3], hi[3];
} PropField;

typedef struct {
    int levels, log2_size, hidden;
    double base_res, finest_res;
    double lo[3], hi[3];
} PropFieldOptions;

void prop_field_register(PropField *f, ParamSet *ps, const PropFieldOptions *o);
void prop_field_init(const PropField *f, real *P, uint64_t seed, uint64_t stream);

typedef struct {
    int cap;
    real *x01, *enc, *act, *raw, *draw, *denc, *scratch;
} PropFieldWork;
int prop_field_work_alloc(PropFieldWork *w, const PropField *f, int cap, int for_training);
void prop_field_work_free(PropFieldWork *w);

/* n points (box coordinates, n x 3) -> sigma (n); keeps what the backward needs. */
void prop_field_forward(const PropField *f, const real *P, PropFieldWork *w, const real *pts, int n, real *sigma);
/* Accumulates parameter gradients into G from d sigma (n) of the last forward. */
void prop_field_backward(const PropField *f, const real *P, real *G, PropFieldWork *w, int n, const real *dsigma);
/* The same in two halves, as hash_field_backward_local / _finish: _local writes
 * only w, _finish adds into G (the MLP's gradients, then the table's). */
void prop_field_backward_local(const PropField *f, const real *P, PropFieldWork *w, int n, const real *dsigma);
void prop_field_backward_finish(const PropField *f, const real *P, real *G, PropFieldWork *w, int n);

#endif
