/* Blur models: how a blurry training pixel is formed from sharp rays.
 * Every model (none, the published DSK, the physical motion and defocus
 * models) turns a batch of pixels into P rays per pixel (world origin and
 * unnormalised direction) and blend weights, plus optional loss terms of its
 * own; its backward takes the gradients of those rays and weights. The
 * training step blends the rays' linear colours with the weights, so it does
 * not need to know which model it has. Chosen by kernel_type. */
#ifndef DN_BLUR_H
#define DN_BLUR_H
#include <stdint.h>
#include "../core/params.h"
#include "dsk.h"

typedef DskBatch BlurBatch; /* pixels, their views, intrinsics and poses */

/* Randomness of a training step (counter-based: seed, step); on = 0: none. */
typedef struct {
    uint64_t seed;
    uint64_t step;
    int on;
} BlurRng;

/* Where in the exposure the given pose lies: the path is shifted so that it
 * passes through the given pose at exposure time s (learned per view from
 * s = 0.5, or fixed at the start / middle), or so that its time average is
 * the given pose (mean: where COLMAP puts a blurry photo, each blurred point's
 * centroid); free: no such constraint (every control pose moves freely, so
 * the views can drift apart). */
typedef enum {
    MOTION_ANCHOR_FREE = 0,
    MOTION_ANCHOR_LEARN,
    MOTION_ANCHOR_START,
    MOTION_ANCHOR_MIDDLE,
    MOTION_ANCHOR_MEAN
} MotionAnchor;

/* Camera motion during the exposure: per view, ctrl control poses (6-vectors:
 * rotation w, translation v, applied to the given camera-to-world as
 * R' = Rq(w) R, t' = t + v with Rq the rotation of the quaternion (1, w/2)),
 * interpolated linearly (ctrl 2) or by a uniform cubic B-spline (ctrl 4 to
 * MOTION_CTRL_MAX: ctrl - 3 segments, for paths that turn more than once) at
 * `samples` times spread evenly over the exposure (with `jitter`, stratified
 * at random in training); equal weights. */
#define MOTION_CTRL_MAX 16

typedef struct {
    int num_img, ctrl, samples;
    int jitter;        /* training: stratified random exposure times instead of fixed ones */
    int paired;        /* with jitter: two independent sets of times (blur_pair_split) */
    MotionAnchor anchor;
    size_t off;        /* "blur.motion.ctrl": num_img x ctrl x 6 */
    size_t off_anchor; /* "blur.motion.anchor": num_img logits of s (anchor learn) */
    int refine;        /* motion_refine_pose: the whole path moves by a learned correction of the given pose */
    size_t off_pose;   /* "blur.motion.pose": num_img x 6 (w, v as the control poses), added to every delta */
    /* motion_path_prior: the weight of the path energy, the mean over views of the sum of
     * squared steps between successive control poses in pixels (rotation x px_rot,
     * translation x px_trans); the model's aux loss term */
    double prior_w, px_rot, px_trans;
    /* motion_gauge centroid: the mean over views of the paths' time averages
     * (with refine, the pose corrections in) is subtracted from every delta,
     * so that the views' paths cannot shift together: a shift common to all
     * views and the scene's own shift explain the blurry images alike, and
     * the anchor pins it only weakly (garden, session 15) */
    int gauge_centroid;
    /* motion_gauge_prior: the weight of the soft version, the squared offset of
     * that mean in pixels (rotation x px_rot, translation x px_trans); with
     * motion_path_prior the model's aux loss term */
    double gauge_w;
    /* the views that mean is over (the training views: held-out views keep
     * their start and would dilute it); NULL: all num_img */
    int n_mean;
    int *mean_views;
    /* the deltas' translations left out (and given no gradient): rotational
     * shake, as the shake patches (shake_patches > 0) model it */
    int rotation_only;
} MotionBlur;

/* A thin lens per view: aperture radius rho and inverse focus distance kappa
 * ("blur.defocus.lens": num_img x 2); `samples` points on the lens disc
 * (a sunflower pattern, rotated at random per pixel in training); a ray
 * leaves the lens point L = rho (u, v, 0) (camera frame) towards the point of
 * the pixel's ray at depth 1/kappa: d = d_pixel - kappa L; equal weights. */
typedef struct {
    int num_img, samples;
    double aperture_init, focus_init; /* focus_init: distance (world units) */
    int paired;                       /* training: two independent patterns (blur_pair_split) */
    size_t off;
    /* linear (defocus_param): learned as (a, b) = (rho, rho kappa)
     * ("blur.defocus.coc"), the rays' offsets o + a e, d - b e, linear in both;
     * else (rho, kappa) ("blur.defocus.lens"), a product whose kappa gradient
     * vanishes with rho: a view whose aperture shrank early cannot move its
     * focus any more (garden: far-focused views stuck near the start) */
    int linear;
} DefocusBlur;

typedef enum { BLUR_NONE = 0, BLUR_DSK, BLUR_MOTION, BLUR_DEFOCUS } BlurKind;

typedef struct BlurModel {
    BlurKind kind;
    const Dsk *dsk; /* BLUR_DSK: the model's DSK (owned by the Model) */
    MotionBlur motion;
    DefocusBlur defocus;
    /* DSK: the align loss weight and its window (published iterations, 1-based) */
    double align_weight;
    long long align_start_iter, align_end_iter;
    /* motion / defocus: the rays per pixel they start with, and from the share
     * late_at of the run on, samples_late (0: unchanged); blur_set_progress */
    int samples_base, samples_late;
    double late_at;
} BlurModel;

/* The plain model: each pixel's own ray, weight 1, no parameters. */
extern const BlurModel blur_none;

/* Registers the parameters of the motion / defocus models (BLUR_DSK and
 * BLUR_NONE register nothing here; the DSK registers itself). */
void blur_register(BlurModel *b, ParamSet *ps);
/* Initial values (no motion, the initial lens). */
void blur_init(const BlurModel *b, real *P);

int blur_rays_per_pixel(const BlurModel *b);
/* The most rays per pixel over a run (buffers are sized for it). */
int blur_rays_per_pixel_max(const BlurModel *b);
/* Sets the rays per pixel of the motion / defocus model for training progress
 * p in [0, 1] (the share of the run, as lrate_final's): samples_base before
 * late_at, samples_late from it on. More random samples per exposure late in
 * a run: the squared error of one random estimate adds its variance, which
 * favours a field smooth along the path; fewer samples early buy iterations
 * while the path is still far off. Returns 1 when the count changed. */
int blur_set_progress(BlurModel *b, double p);
/* Floats of activations kept between forward and backward for B pixels. */
size_t blur_act_floats(const BlurModel *b, int B);
/* Whether the backward needs the gradients of the rays (none: no). */
int blur_needs_ray_grad(const BlurModel *b);

/* rays: B x P x 3 x 2 ([..., c, 0] origin, [..., c, 1] direction), weight:
 * B x P; *aux: the model's own loss term (DSK: align; others 0). */
void blur_forward(const BlurModel *b, const real *P, const BlurBatch *batch, const BlurRng *rng, real *act,
                  real *rays, real *weight, real *aux);
/* The weight of the aux term in the loss at 1-based iteration iter. */
double blur_aux_weight(const BlurModel *b, long long iter);
/* After blur_forward: 0 when the rays of a pixel are one estimate of its
 * blurry colour; else n > 0: rays [0, n) and [n, P) are two independent
 * random estimates (the motion / defocus models in training with
 * jitter_loss = paired), and the step's loss is the product of their
 * errors, (y_a - t)(y_b - t). Its expectation is the squared error of the
 * exact blur, where the squared error of one random estimate adds the
 * estimate's variance: a penalty on colour changes along the path or over
 * the lens that favours too short a blur and a smooth field. Blend weights
 * of paired models are fixed (no gradient to them). */
int blur_pair_split(const BlurModel *b, const real *act);
/* Accumulates parameter gradients into G from d rays and d weight (same
 * layouts) and the aux term's weight in the loss. */
void blur_backward(const BlurModel *b, const real *P, real *G, const BlurBatch *batch, const real *act,
                   const real *drays, const real *dweight, real aux_weight);

/* The ray of pixel (x, y) through the camera-to-world c2w moved by the motion
 * delta xi (6: w, v); and its backward: ADDS into dxi the gradient given
 * d o, d d. Exposed for tests and the kernel pictures. */
void motion_ray(const real *c2w, const double *K, real x, real y, const real *xi, real *o, real *d);
void motion_ray_backward(const real *c2w, const double *K, real x, real y, const real *xi, const real *go,
                         const real *gd, real *dxi);
/* The interpolation weights of the ctrl control poses at exposure time tau in [0, 1]
 * (ctrl entries, at most four non-zero). */
void motion_basis(int ctrl, double tau, double *wts);
/* the basis averaged over the exposure (tau uniform in [0, 1]): motion_anchor mean */
void motion_basis_mean(int ctrl, double *wts);
/* motion_path_prior's energy of the control poses in P (see MotionBlur); with G,
 * adds weight x its gradient. Exposed for tests. */
double motion_path_prior(const MotionBlur *mb, const real *P, real *G, real weight);
/* The motion model's aux term: prior_w x the path energy + gauge_w x the squared
 * pixel offset of the views' mean time average; with G, adds weight x its gradient. */
double motion_aux(const MotionBlur *mb, const real *P, real *G, real weight);
/* view v's motion delta (w, v) at exposure time tau in [0, 1] */
void motion_delta(const MotionBlur *mb, const real *P, int v, double tau, real *xi);
/* adds into G the gradient of view v's control poses given d delta at tau */
void motion_delta_backward(const MotionBlur *mb, const real *P, real *G, int v, double tau, const real *dxi);
/* The motion model's parameters as one compact vector: the control poses,
 * then the anchor logits (anchor learn), then the pose corrections (refine). */
size_t motion_param_count(const MotionBlur *mb);
/* out (compact) = those entries of G; motion_grad_put: those entries of G = in */
void motion_grad_get(const MotionBlur *mb, const real *G, real *out);
void motion_grad_put(const MotionBlur *mb, const real *in, real *G);
/* Two gradients of the compact parameters, gshape and gplace: out = gshape, but
 * for each view the part that moves its path's time average (the centroid, per
 * axis: the direction of the control poses' weights in it) is gplace's, and
 * the anchor logits and pose corrections (which move the whole path) take
 * gplace's: out's component along each centroid is gplace's (a plain gradient
 * step along out moves the centroids as one along gplace, to first order;
 * Adam rescales each entry). */
void motion_shape_mix(const MotionBlur *mb, const real *P, const real *gshape, const real *gplace, real *out);
/* Lens point k of n (unit disc), rotated by angle phi. */
void defocus_lens_point(int k, int n, double phi, double *u, double *v);

#endif
