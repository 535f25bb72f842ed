/* Training/rendering configuration in the configargparse format of the
 * published code. Field names are the config keys. */
#ifndef DN_CONFIG_H
#define DN_CONFIG_H

#include <stdio.h>
#include "../core/err.h"

#define CFG_STR 512

/* the most control poses per view of kernel_type motion (model/blur.h: MOTION_CTRL_MAX) */
#define CONFIG_MOTION_CTRL_MAX 16

typedef struct {
    char config[CFG_STR];      /* path of the config file read, "" if none */
    char expname[CFG_STR], basedir[CFG_STR], datadir[CFG_STR], dataset_type[CFG_STR];
    int factor;                /* 0 = none given */
    int llffhold;
    int N_rand, N_samples, N_importance, N_iters;
    double lrate; int lrate_decay;
    double lrate_final; /* every rate ends the run (N_iters or time budget) at this fraction (1: published) */
    int netdepth, netwidth, netdepth_fine, netwidth_fine;
    int multires, multires_views, i_embed;
    int use_viewdirs;
    double raw_noise_std, perturb;
    char rgb_activate[CFG_STR], sigma_activate[CFG_STR];
    int no_ndc, lindisp, spherify, white_bkgd;
    int chunk, netchunk;
    int no_reload; char ft_path[CFG_STR];
    char kernel_type[CFG_STR];            /* deformablesparsekernel | none | motion | defocus */
    int kernel_ptnum, kernel_hwindow;
    double kernel_anchor_weight; /* ours: the DSK's point 0 keeps this share of the weight (0: published) */
    double kernel_random_hwindow;
    char kernel_random_mode[CFG_STR];
    char motion_anchor[CFG_STR]; /* learn | start | middle | free: where the given pose lies on the path */
    char motion_gauge[CFG_STR];  /* anchor | centroid: what fixes the shift common to every view's path */
    char defocus_param[CFG_STR]; /* lens | linear: what kernel_type defocus learns per view (model/blur.h) */
    char jitter_loss[CFG_STR];   /* single | paired: the loss of the motion / defocus models' random samples */
    int kernel_img_embed, kernel_rand_embed, kernel_spatial_embed, kernel_depth_embed;
    int kernel_num_hidden, kernel_num_wide, kernel_shortcut;
    int kernel_spatialvariant_trans, kernel_global_trans, kernel_isglobal;
    double kernel_pattern_init_radius;
    int kernel_start_iter;
    double kernel_align_weight;
    long long align_start_iter, align_end_iter;
    char tone_mapping_type[CFG_STR];      /* none | gamma | learn */
    int render_rmnearplane;
    double render_focuspoint_scale, render_radius_scale;
    int render_factor;
    int i_print, i_weights, i_testset, i_video;
    long long seed;
    /* ours */
    char backbone[CFG_STR];               /* mlp (published) | hash (fast) */
    int threads;                          /* 0 = all cores */
    int adapt_threads;                    /* hash backbone: fewer threads while other processes run */
    /* hash backbone (issue 3) */
    int hash_levels, hash_features, hash_log2_size;
    double hash_base_res, hash_finest_res;
    int density_hidden, density_layers, geo_features, color_hidden, color_layers, sh_degree;
    double march_step;
    int hash_mlp_bf16;    /* hash: the tiny MLPs' products on bf16 operands (1) or float (0); needs AVX512-BF16 */
    int train_early_stop; /* hash: a density probe cuts every training ray where T < 1e-4 (1) or not (0) */
    /* hash: the proposal sampler (prop_samples bins of a small density field
     * place prop_fine samples; 0: march at march_step) */
    int prop_samples, prop_fine, prop_levels, prop_log2_size, prop_hidden;
    /* test-time renders (held-out views, paths, evaluations): bins and field
     * samples of the proposal sampler, 0: prop_samples / prop_fine */
    int render_prop_samples, render_prop_fine;
    double prop_finest_res, prop_padding, interlevel_loss;
    int occ_res, occ_update_every, occ_warmup;
    double occ_threshold, occ_decay;
    double lr_tables, eps_tables, lr_mlp, eps_mlp, weight_decay_mlp;
    int motion_ctrl, motion_samples, motion_jitter, defocus_samples; /* kernel_type motion / defocus */
    double defocus_aperture_init, blur_lrate, motion_anchor_lrate;
    int motion_refine_pose;   /* motion: learn a correction of each view's given pose (1) */
    double motion_pose_prior; /* its weight decay toward the given pose */
    double motion_path_prior; /* weight of the path energy (px^2 per view), 0 off */
    double motion_gauge_prior; /* weight of the squared px offset of the views' mean path centroid, 0 off */
    char motion_init[CFG_STR]; /* "" or a .npy of the control poses to start from (views x ctrl x 6) */
    int blur_samples_late;       /* motion / defocus: rays per pixel from blur_samples_late_at on (0: unchanged) */
    double blur_samples_late_at; /* the share of the run (as lrate_final's progress) */
    int hash_anneal_iters; /* hash: coarse-to-fine over this many iterations (0: off) */
    double distortion_loss; /* hash: weight of mip-NeRF 360's distortion loss per ray (0: off) */
    /* weight of the loss on the colour differences of neighbouring pixels (the
     * batch is drawn as pairs; 0: off, the published independent pixels) */
    double diff_loss;
    /* shake_*: patches of rotational camera shake supervised from shared sharp
     * renders (src/train/shake_step.h); shake_patches 0: off */
    int motion_rotation_only; /* the motion deltas' translations left out (on with shake_patches) */
    int shake_patches, shake_patch_size, shake_exposures, shake_cg_iters, shake_every;
    double shake_gn_damping, shake_start_at, shake_edge;
    double shake_edge_end; /* the mask fades to 0 from shake_start_at to here (0: constant) */
    int shake_edge_shape; /* 1: the edge prediction steers the paths' shapes only, not their time averages */
    double box_min, box_max;              /* scene box for no_ndc scenes (a cube) */
    /* blender / instant-ngp scenes (issue 4) */
    int half_res, testskip;
    double near, far;                     /* < 0: the dataset's default */
} Config;

/* The published defaults (option_deblurnerf.py), plus ours. */
void config_defaults(Config *c);
/* Reads a config file: `key = value`, `key: value`, `key value`, a bare `flag`
 * (true), `flag = True/False`, `#`/`;` comments (whole-line, or inline after
 * whitespace). Unknown keys and bad values fail naming file:line. Keys used only
 * by the PyTorch code are accepted; a note for each is printed to `notes` if non-NULL. */
int config_load_file(Config *c, const char *path, FILE *notes, DnErr *err);
/* Sets one key from text; `where` names the source for errors (e.g. "--N_iters"). */
int config_set(Config *c, const char *key, const char *value, const char *where, FILE *notes, DnErr *err);
/* Whether key is a boolean flag (so `--flag` needs no value on the command line). */
int config_key_is_flag(const char *key);
/* Whether key holds its default value (1 also for unknown or unstored keys). */
int config_is_default(const Config *c, const char *key);
/* Checks values against each other and their ranges (positive sizes, known enum strings, ...). */
int config_validate(const Config *c, DnErr *err);
/* jitter_loss = paired (validated: single or paired). */
int config_jitter_paired(const Config *c);
/* defocus_param = linear (validated: linear or lens). */
int config_defocus_linear(const Config *c);
/* Writes every key as `key = value`, loadable by config_load_file. */
void config_write(const Config *c, FILE *f);

#endif
