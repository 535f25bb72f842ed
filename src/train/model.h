/* The whole trainable model of a run: NeRF MLPs (coarse, fine), the DSK, the
 * tone mapping, all in one ParamSet, built from a Config. */
#ifndef DN_MODEL_H
#define DN_MODEL_H
#include <stdint.h>
#include <stdio.h>
#include "../core/err.h"
#include "../core/params.h"
#include "../io/config.h"
#include "../model/blur.h"
#include "../model/dsk.h"
#include "../model/hash_field.h"
#include "../model/nerf_mlp.h"
#include "../model/prop_field.h"
#include "../model/tonemap.h"
#include "../render/occgrid.h"
#include "../render/render_rays.h"

typedef struct {
    ParamSet ps;
    NerfMlp coarse, fine;
    int has_fine;
    Dsk dsk;
    int has_dsk;           /* kernel_type deformablesparsekernel (blur.dsk points here) */
    BlurModel blur;        /* the training blur model (kind BLUR_NONE for kernel_type none) */
    int has_blur;
    double scene_depth;    /* ModelScene.focus_depth: a typical depth (kernel pictures) */
    /* ParamSet tensors [blur_t0, blur_t1) belong to the blur model: they get no
     * gradient in steps that do not use it (torch: .grad None) */
    int blur_t0, blur_t1;
    Tonemap tm;
    int has_hash;          /* backbone = hash */
    HashField field;
    PropField prop;        /* the proposal sampler's field (has_prop) */
    int has_prop;
    double interlevel;     /* its loss weight (mean over the step's rays) */
    OccGrid occ;
    int occ_update_every, occ_warmup;
    HashFieldWork occ_work; /* density evaluations of grid updates (allocated on first use) */
    RenderSetup rs;        /* training settings; rs.coarse/fine point into this struct: do not copy */
    int kernel_start_iter; /* iteration (1-based, as published) from which the DSK is used */
    int anneal_iters;      /* hash: coarse-to-fine levels over this many iterations (0: off) */
    double distortion;     /* hash: weight of the distortion loss (mean over the step's rays; 0: off) */
    double diff_loss;      /* weight of the neighbour-difference loss (pixel pairs 2j, 2j + 1; 0: off) */
    /* shake_*: every `every`-th step from kernel_start_iter and from `start_at`
     * of the run on is a shake-patch step (shake_step.h): `patches` patches of
     * size x size pixels, `exposures` times per exposure, damping and CG
     * iterations of its Gauss-Newton direction, the unsharp mask of the
     * paths' sharp render (edge; edge_shape: through the mask only the part
     * of the paths' gradient that keeps each path's time average; edge_end: the
     * mask fades to 0 from start_at to this share of the run, 0: constant);
     * patches 0: off */
    struct {
        int patches, size, exposures, cg_iters, every, edge_shape;
        double damping, start_at, edge, edge_end;
    } shake;
    int render_rmnearplane;
    int render_prop_samples, render_prop_fine; /* 0: as in training */
} Model;

/* Scene facts the model needs: views, image size, focal, sampling bounds. */
typedef struct {
    int num_img;
    double H, W, focal;
    double near, far; /* used when no_ndc */
    double focus_depth; /* a typical scene depth (world units; the defocus model's initial focus) */
} ModelScene;

int model_build(Model *m, const Config *c, const ModelScene *sc, DnErr *err);
/* The occupancy grid that a checkpoint's .occ restores, or NULL: only the marcher
 * (hash backbone without the proposal sampler) uses it, so a run with the proposal
 * sampler neither needs the file nor cares about its occ_res. */
OccGrid *model_saved_grid(Model *m);
/* The training views (motion_gauge centroid takes its mean over them; other
 * models ignore it). Copied; 0, or -1 when out of memory. */
int model_set_train_views(Model *m, const int *views, int n);
/* Optimiser settings of a contiguous range of the parameter buffer. */
typedef struct {
    size_t begin, end;
    double lr, eps, weight_decay;
    const char *name;
} ParamGroup;
/* The Adam groups of the model: one (lrate, 1e-8) for the mlp backbone; for the
 * hash backbone the tables and the MLPs get their own rates; the motion and
 * defocus models blur_lrate. Returns the count. */
int model_param_groups(const Model *m, const Config *c, ParamGroup *g, int max);

/* Estimated floating-point operations (forward + backward) of the field per
 * training ray for backbone mlp (hash = 0) or hash (hash = 1, with a typical
 * 64 samples kept per ray after empty-space skipping). */
double model_flops_per_ray(const Config *c, int hash);

/* Backbone hash: one line on f naming the config keys set away from their
 * defaults that this backbone does not use (nothing for mlp). */
void model_note_unused_keys(const Config *c, FILE *f);

/* State that follows the iteration (the hash levels' coarse-to-fine weights):
 * the training loop sets it at its start and after each step (so the next
 * step and any render between steps see it), render after loading a
 * checkpoint of `iter` steps. train_step_grad does not change it. */
void model_set_iteration(Model *m, long long iter);

/* Initialises every parameter from the seed (PyTorch's init rules, our RNG). */
void model_init_params(Model *m, uint64_t seed);
/* kernel_type motion with motion_init: the control poses from that .npy (views x
 * motion_ctrl x 6, the layout of "blur.motion.ctrl"; tools/blender/true_paths.py
 * writes a scene's true paths so) instead of no motion. A fresh run only. */
int model_load_motion_init(Model *m, const Config *c, DnErr *err);
void model_free(Model *m);
/* The settings for rendering test views: no jitter, no noise, rmnearplane. */
RenderSetup model_test_setup(const Model *m);

#endif
