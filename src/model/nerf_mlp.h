/* The NeRF MLP of the published code (use_viewdirs layout):
 * h = input_pts; for i in 0..D-1: h = relu(pts_linears[i](h)); if i == skip: h = [input_pts, h]
 * alpha = alpha_linear(h); feature = feature_linear(h);
 * h = relu(views_linears[0]([feature, input_views])); rgb = rgb_linear(h); raw = [rgb, alpha].
 * Without viewdirs: raw = output_linear(h) (4 outputs).
 * Input rows are [PE(x) (in_ch), PE(d) (in_ch_views)]. */
#ifndef DN_NERF_MLP_H
#define DN_NERF_MLP_H
#include <stddef.h>
#include "../core/params.h"
#include "linear.h"

#define NERF_MAX_DEPTH 16

typedef struct {
    int D, W, in_ch, in_ch_views, use_viewdirs, skip; /* skip = 4 as published */
    Linear pts[NERF_MAX_DEPTH];
    Linear views, feature, alpha, rgb; /* use_viewdirs */
    Linear output;                     /* !use_viewdirs */
} NerfMlp;

/* Registers "<prefix>.pts_linears.<i>.weight", ... with PyTorch names. */
void nerf_mlp_register(NerfMlp *m, ParamSet *ps, const char *prefix, int D, int W, int in_ch,
                       int in_ch_views, int use_viewdirs);
void nerf_mlp_init(const NerfMlp *m, real *P, unsigned long long seed, unsigned long long stream);
/* Floats of activation storage that forward needs to keep for backward, for n rows. */
size_t nerf_mlp_act_floats(const NerfMlp *m, int n);
/* Floats of scratch that backward needs, for n rows. */
size_t nerf_mlp_scratch_floats(const NerfMlp *m, int n);
/* raw: n x 4. act: nerf_mlp_act_floats(m, n) floats. */
void nerf_mlp_forward(const NerfMlp *m, const real *P, const real *input, int n, real *act, real *raw);
/* Accumulates parameter gradients into G; writes d input (n x (in_ch + in_ch_views))
 * when dinput is non-NULL (overwrites). scratch: nerf_mlp_scratch_floats floats. */
void nerf_mlp_backward(const NerfMlp *m, const real *P, real *G, const real *input, int n,
                       const real *act, const real *draw, real *dinput, real *scratch);

/* Benchmarking: while slots is set, each forward/backward of an MLP listed in
 * slots[i].m adds its wall time and rows there (calls from one thread at a time).
 * NULL (the default) turns it off. */
typedef struct {
    const NerfMlp *m;
    double fwd_s, bwd_s;
    long long fwd_rows, bwd_rows;
} NerfMlpTiming;
void nerf_mlp_set_timing(NerfMlpTiming *slots, int nslots);

#endif
