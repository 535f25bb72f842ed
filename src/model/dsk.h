/* Deformable Sparse Kernel (published DSKnet). For each pixel of a batch it
 * outputs num_pt rays (origin, unnormalised direction, world frame), their
 * softmax weights, and the alignment loss. Parameter names as in PyTorch:
 * "kernelsnet.pattern_pos" (num_img or 1, num_pt, 2), "kernelsnet.pattern_trans"
 * (if global_trans), "kernelsnet.img_embed" (num_img, img_embed),
 * "kernelsnet.linears.{0,2,4,..}.*", "kernelsnet.linears1.{0,2}.*".
 * The camera poses are data, not parameters. Not supported (unused by every published
 * config): depth_embed, random_mode 'output'. global_trans (optim_trans) overrides the MLP's
 * delta_trans outputs even when sv_trans is set. */
#ifndef DN_DSK_H
#define DN_DSK_H
#include <stddef.h>
#include "../core/params.h"
#include "linear.h"

#define DSK_MAX_HIDDEN 8

typedef struct {
    int num_img, num_pt;
    double hwindow;          /* kernel_hwindow */
    double random_hwindow;   /* kernel_random_hwindow (training jitter, px) */
    double init_radius;      /* kernel_pattern_init_radius */
    int in_embed, img_embed, spatial_embed, num_hidden, num_wide;
    int shortcut, sv_trans, global_trans, isglobal;
    /* ours (kernel_anchor_weight; 0 = published): weight_k = (1 - a) softmax_k + a [k = 0],
     * so the pixel's own ray (point 0, held on the pixel by the align loss) stays a
     * real sample of the exposure and pins each view's registration to its pose */
    double anchor_w;
    int in_cnl, out_cnl;     /* derived */
    size_t pattern_pos, pattern_trans, img_embed_off; /* offsets */
    Linear lin[DSK_MAX_HIDDEN]; /* linears.{0,2,...}: in_cnl->W, then W->W */
    Linear lin1[2];             /* linears1.0: (W + in_cnl or W)->W, linears1.2: W->out_cnl */
} Dsk;

typedef struct {
    int B;                  /* pixels */
    const int *img_idx;     /* B */
    const real *rays_x;     /* B, pixel x (column + 0.5) */
    const real *rays_y;     /* B */
    double H, W;
    double K[9];            /* row-major 3x3 intrinsics */
    const real *poses;      /* num_img x 3 x 4 camera-to-world */
} DskBatch;

/* Fills the config fields first (num_img ... isglobal), then registers. */
void dsk_register(Dsk *d, ParamSet *ps, const char *prefix); /* prefix "kernelsnet" */
/* pattern_pos ~ N(0,1) * init_radius, img_embed = 0, pattern_trans = 0,
 * linears Xavier-normal (gain 0.1 if out in {2,3}), bias 0. */
void dsk_init(const Dsk *d, real *P, unsigned long long seed, unsigned long long stream);
size_t dsk_act_floats(const Dsk *d, int B);
/* jitter: B x num_pt x 2 standard normals (scaled by random_hwindow inside), or NULL
 * for none. rays: B x num_pt x 3 x 2 ([..., c, 0] origin, [..., c, 1] direction);
 * weight: B x num_pt; *align: scalar. */
void dsk_forward(const Dsk *d, const real *P, const DskBatch *b, const real *jitter, real *act,
                 real *rays, real *weight, real *align);
/* Accumulates parameter gradients into G from d rays, d weight and d align. */
void dsk_backward(const Dsk *d, const real *P, real *G, const DskBatch *b, const real *act,
                  const real *drays, const real *dweight, real dalign);

/* Tests only (double build): round the float32-parameter path (tanh(pattern_pos), scaling,
 * in_embed PE) to float as the published float64 model does; off by default. No effect in
 * the float build. */
void dsk_emulate_f32_params(int on);
/* Tests only: called by dsk_forward on the MLP input (rows x in_cnl, row stride ldx) before
 * the MLP, e.g. to substitute the reference's float32 sin/cos values. NULL to remove. */
typedef void (*DskInputHook)(real *x, int ldx, int rows, void *ctx);
void dsk_set_input_hook(DskInputHook fn, void *ctx);

#endif
