/* Shake patches: a training step for rotational camera shake that shares its
 * sharp rays between blurry pixels. A camera that only turns about its centre
 * sees, at every instant of the exposure, the given view warped by the
 * homography K R K^-1, whatever the depths. So a square patch of S x S blurry
 * pixels of one training view is the mean over `exposures` times of bilinear
 * lookups, at each pixel's position under that time's rotation, into one
 * sharp render of the patch's neighbourhood at the given pose (a grid shifted
 * by a random sub-pixel offset per patch and step). With a path of a few
 * pixels that is 2-3 rays per supervised pixel where the ray model
 * (blur_motion.c) renders 4-12, and a continuous exposure. The rotations come
 * from the motion model's control poses (kernel_type motion; the translation
 * of its deltas is left out here, and gets no gradient in these steps), which
 * learn through the sharp render's image gradient.
 *
 * The sharp colours' gradient: with damping mu > 0, A^T (A A^T + mu I)^-1 g
 * (g the gradient of the loss at the patch's linear blurry colours, A the
 * lookups and the blend, the solve by cg_iters of conjugate gradients), a
 * damped Gauss-Newton direction in image space: detail that the blur leaves
 * faint gets a step of its size, where the plain gradient A^T g shrinks it by
 * the blur's response at that frequency (|H(f)|^2 against 1 / (|H(f)|^2 + mu)),
 * so that gradient descent through a long blur learns fine detail slowly.
 * mu 0: the plain gradient. The control poses and the tone curve always get
 * plain gradients (the poses' through the edge prediction below, if on).
 *
 * With edge alpha > 0 the control poses' gradient is that of the same loss
 * with the sharp render replaced by its unsharp mask S - alpha lap(S) (the
 * 4-neighbour Laplacian, the grid's border replicated; the mask clamped at 0):
 * an edge prediction, as blind deconvolution sharpens its latent image before
 * it estimates the kernel (Cho and Lee 2009). The field is softer than the
 * scene while it learns, and a path fitted to a soft render comes out short;
 * the mask undoes a Gaussian of variance about 2 alpha px^2. The field's and
 * the tone curve's gradients are those of the render itself. With edge_shape
 * the mask's path gradient keeps only its part that changes the paths'
 * shapes: the part that moves a path's time average, and the anchor logits'
 * and pose corrections' gradients, are the render's own (motion_shape_mix),
 * so the mask cannot pull a view out of register. With edge_end the mask's
 * strength fades to 0 by that share of the run (shake_set_progress).
 *
 * Every shake.every-th step from kernel_start_iter and shake.start_at of the
 * run on is one of these
 * (train_loop.c); the others are the ray model's steps on the pixel pool. */
#ifndef DN_SHAKE_STEP_H
#define DN_SHAKE_STEP_H
#include "step.h"

/* The training images the patches are cut from. */
typedef struct {
    const float *images; /* views x H x W x 3 in [0, 1] */
    int H, W;
    int n_train;
    const int *i_train;
} ShakeImages;

typedef struct {
    int N, S, T, Rc;
    int maxr, nwk; /* sharp rays there is room for; render works allocated */
    RenderWork *rw;
    real *o, *d, *rgb, *drgb, *drgb0, *ts, *sp;      /* maxr x 3 (sp: the edge-predicted render, edge > 0 only) */
    real *lin, *y, *dy, *dlin, *tm_act, *z, *r, *p, *q; /* N x S x S x 3 */
    int *ci;                                          /* N x S x S x T: a lookup's top-left sharp pixel */
    real *cfx, *cfy;                                  /* its fractions */
    unsigned char *cut;                               /* 1: clamped into the grid */
    real *tm_save;                                    /* the tone curve's gradients, kept across the edge pass */
    double edge;      /* the unsharp mask's strength this step (shake_set_progress; starts at shake.edge) */
    real *gm;         /* edge_shape: 4 x the motion model's parameters (motion_param_count) */
    double path_loss; /* the last step's loss whose gradient the paths got: the patches' mse (through the
                       * edge-predicted render when edge > 0) plus the motion model's aux term; the step's
                       * loss also has the distortion and interlevel terms, which do not see the paths */
} ShakeWork;

/* Whether step (0-based) is a shake-patch step; progress: the run's share done
 * (train_progress), against shake.start_at. */
int shake_step_uses(const Model *m, long long step, double progress);
/* The unsharp mask's strength at progress p: shake.edge, or with shake.edge_end
 * falling linearly from it at shake.start_at to 0 at edge_end. */
void shake_set_progress(ShakeWork *w, const Model *m, double progress);
/* Rc: rays per render work (the step work's). 0, or -1 when out of memory. */
int shake_work_alloc(ShakeWork *w, const Model *m, int Rc);
void shake_work_free(ShakeWork *w);
/* Zeroes the gradients and computes the step's loss (the mse of the patches'
 * tone-mapped blurry colours, plus the distortion and interlevel terms of the
 * sharp rays and the motion model's aux term) and gradients into m->ps.grad;
 * patches, times and sub-pixel offsets drawn from (seed, step). 0, or -1 when
 * out of memory for the sharp rays. */
int train_step_shake(Model *m, const Cameras *cam, const ShakeImages *im, long long step, uint64_t seed, ShakeWork *w,
                     StepStats *st);
/* Where pixel (x, y) of camera c2w looks, in that camera's own pixels, when
 * turned by the rotation of delta xi (its translation ignored); exposed for tests. */
void shake_warp_point(const real *c2w, const double *K, real x, real y, const real *xi, double *qx, double *qy);

#endif
