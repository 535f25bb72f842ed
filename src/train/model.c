#include "model.h"
#include "../io/npy.h"
#include <stdio.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "../core/rng.h"
#include "../model/embed.h"

_Static_assert(CONFIG_MOTION_CTRL_MAX == MOTION_CTRL_MAX, "config and blur model agree on motion_ctrl's range");

static int parse_rgb_act(const char *s, RgbAct *a) {
    if (!strcmp(s, "sigmoid")) *a = RGB_ACT_SIGMOID;
    else if (!strcmp(s, "exp")) *a = RGB_ACT_EXP;
    else if (!strcmp(s, "none")) *a = RGB_ACT_NONE;
    else return -1;
    return 0;
}

static int parse_sigma_act(const char *s, SigmaAct *a) {
    if (!strcmp(s, "relu")) *a = SIGMA_ACT_RELU;
    else if (!strcmp(s, "exp")) *a = SIGMA_ACT_EXP;
    else if (!strcmp(s, "softplus")) *a = SIGMA_ACT_SOFTPLUS;
    else return -1;
    return 0;
}

static int read_motion_init(const char *path, int views, int ctrl, real *dst, DnErr *err);

int model_build(Model *m, const Config *c, const ModelScene *sc, DnErr *err) {
    memset(m, 0, sizeof *m);
    params_init(&m->ps);
    m->has_dsk = strcmp(c->kernel_type, "deformablesparsekernel") == 0;
    m->has_fine = c->N_importance > 0;
    if (m->has_dsk) {
        Dsk *d = &m->dsk;
        d->num_img = sc->num_img;
        d->num_pt = c->kernel_ptnum;
        d->hwindow = c->kernel_hwindow;
        d->random_hwindow = c->kernel_random_hwindow;
        d->init_radius = c->kernel_pattern_init_radius;
        d->in_embed = c->kernel_rand_embed;
        d->img_embed = c->kernel_img_embed;
        d->spatial_embed = c->kernel_spatial_embed;
        d->num_hidden = c->kernel_num_hidden;
        d->num_wide = c->kernel_num_wide;
        d->shortcut = c->kernel_shortcut;
        d->sv_trans = c->kernel_spatialvariant_trans;
        d->global_trans = c->kernel_global_trans;
        d->isglobal = c->kernel_isglobal;
        d->anchor_w = c->kernel_anchor_weight;
        if (c->kernel_depth_embed > 0)
            return dn_fail(err, "%s: kernel_depth_embed > 0 is not supported (deprecated in the published code)",
                           c->config[0] ? c->config : "config");
        m->blur_t0 = m->ps.ntensors;
        dsk_register(d, &m->ps, "kernelsnet");
        m->blur_t1 = m->ps.ntensors;
        m->blur.kind = BLUR_DSK;
        m->blur.dsk = d;
        m->blur.align_weight = c->kernel_align_weight;
        m->blur.align_start_iter = c->align_start_iter;
        m->blur.align_end_iter = c->align_end_iter;
    } else if (!strcmp(c->kernel_type, "motion") || !strcmp(c->kernel_type, "defocus")) {
        BlurModel *b = &m->blur;
        const int paired = config_jitter_paired(c);
        if (!strcmp(c->kernel_type, "motion")) {
            b->kind = BLUR_MOTION;
            MotionAnchor an = !strcmp(c->motion_anchor, "learn")    ? MOTION_ANCHOR_LEARN
                              : !strcmp(c->motion_anchor, "start")  ? MOTION_ANCHOR_START
                              : !strcmp(c->motion_anchor, "middle") ? MOTION_ANCHOR_MIDDLE
                              : !strcmp(c->motion_anchor, "mean")   ? MOTION_ANCHOR_MEAN
                                                                    : MOTION_ANCHOR_FREE;
            b->motion = (MotionBlur){sc->num_img, c->motion_ctrl, c->motion_samples, c->motion_jitter, paired, an, 0, 0,
                                     c->motion_refine_pose, 0, c->motion_path_prior, sc->focal,
                                     sc->focal / (sc->focus_depth > 0 ? sc->focus_depth : 1.0),
                                     !strcmp(c->motion_gauge, "centroid"), c->motion_gauge_prior, 0, NULL,
                                     c->motion_rotation_only || c->shake_patches > 0};
        } else {
            b->kind = BLUR_DEFOCUS;
            double fd = sc->focus_depth > 0 ? sc->focus_depth : 1.0;
            b->defocus = (DefocusBlur){sc->num_img, c->defocus_samples, c->defocus_aperture_init, fd, paired, 0,
                                       config_defocus_linear(c)};
        }
        b->samples_base = blur_rays_per_pixel(b);
        b->samples_late = c->blur_samples_late;
        b->late_at = c->blur_samples_late_at;
        m->blur_t0 = m->ps.ntensors;
        blur_register(b, &m->ps);
        m->blur_t1 = m->ps.ntensors;
        /* checked here, before the run makes its folder; read at the initialisation */
        if (b->kind == BLUR_MOTION && c->motion_init[0] &&
            read_motion_init(c->motion_init, b->motion.num_img, b->motion.ctrl, NULL, err) != 0)
            return -1;
    }
    m->has_blur = m->blur.kind != BLUR_NONE;
    m->scene_depth = sc->focus_depth;
    m->has_hash = strcmp(c->backbone, "hash") == 0;
    if (m->has_hash) {
        m->has_fine = 0;
        HashFieldOptions o = {c->hash_levels, c->hash_features, c->hash_log2_size, c->hash_base_res,
                              c->hash_finest_res, c->density_hidden, c->density_layers, c->geo_features,
                              c->color_hidden, c->color_layers, c->sh_degree, {0}, {0}, HASH_RGB_SIGMOID};
        o.rgb_act = !strcmp(c->rgb_activate, "exp") ? HASH_RGB_EXP
                    : !strcmp(c->rgb_activate, "none") ? HASH_RGB_NONE
                                                       : HASH_RGB_SIGMOID;
        for (int k = 0; k < 3; k++) {
            o.lo[k] = c->no_ndc ? c->box_min : -1.0;
            o.hi[k] = c->no_ndc ? c->box_max : 1.0;
        }
        hash_field_register(&m->field, &m->ps, &o);
        m->field.density.bf16 = m->field.color.bf16 = c->hash_mlp_bf16;
        m->has_prop = c->prop_samples > 0;
        if (m->has_prop) {
            PropFieldOptions po = {c->prop_levels, c->prop_log2_size, c->prop_hidden, c->hash_base_res,
                                   c->prop_finest_res, {0}, {0}};
            memcpy(po.lo, o.lo, sizeof po.lo);
            memcpy(po.hi, o.hi, sizeof po.hi);
            prop_field_register(&m->prop, &m->ps, &po);
            m->prop.mlp.bf16 = c->hash_mlp_bf16;
            m->interlevel = c->interlevel_loss;
        }
        if (occgrid_alloc(&m->occ, c->occ_res, c->occ_threshold, c->occ_decay) != 0)
            return dn_fail(err, "out of memory for the occupancy grid");
        occgrid_fill(&m->occ);
        m->occ_update_every = c->occ_update_every;
        m->occ_warmup = c->occ_warmup;
    } else {
        int in_ch = embed_dim(3, c->multires);
        int in_ch_views = c->use_viewdirs ? embed_dim(3, c->multires_views) : 0;
        nerf_mlp_register(&m->coarse, &m->ps, "mlp_coarse", c->netdepth, c->netwidth, in_ch, in_ch_views,
                          c->use_viewdirs);
        if (m->has_fine)
            nerf_mlp_register(&m->fine, &m->ps, "mlp_fine", c->netdepth_fine, c->netwidth_fine, in_ch, in_ch_views,
                              c->use_viewdirs);
    }
    TonemapType tt = !strcmp(c->tone_mapping_type, "gamma") ? TONEMAP_GAMMA
                     : !strcmp(c->tone_mapping_type, "learn") ? TONEMAP_LEARN
                                                              : TONEMAP_NONE;
    tonemap_register(&m->tm, &m->ps, tt);
    if (params_alloc(&m->ps) != 0) return dn_fail(err, "out of memory allocating %zu parameters", m->ps.total);

    RenderSetup *r = &m->rs;
    r->coarse = m->has_hash ? NULL : &m->coarse;
    r->fine = m->has_fine ? &m->fine : NULL;
    r->hash = m->has_hash ? &m->field : NULL;
    r->occ = m->has_hash ? &m->occ : NULL;
    r->march_step = c->march_step;
    r->prop = m->has_prop ? &m->prop : NULL;
    r->prop_samples = m->has_prop ? c->prop_samples : 0;
    r->prop_fine = m->has_prop ? c->prop_fine : 0;
    r->prop_padding = c->prop_padding;
    r->train_early_stop = c->train_early_stop;
    r->N_samples = c->N_samples;
    r->N_importance = m->has_fine ? c->N_importance : 0;
    r->multires = c->multires;
    r->multires_views = c->multires_views;
    r->use_viewdirs = c->use_viewdirs;
    r->ndc = !c->no_ndc;
    r->H = sc->H;
    r->W = sc->W;
    r->focal = sc->focal;
    r->near = r->ndc ? 0.0 : sc->near;
    r->far = r->ndc ? 1.0 : sc->far;
    /* run_nerf.py passes lindisp only without NDC (NDC depths are already
     * linear in disparity; with near 0, 1/near would be inf) */
    r->lindisp = c->no_ndc && c->lindisp;
    if (parse_rgb_act(c->rgb_activate, &r->vol.rgb_act) || parse_sigma_act(c->sigma_activate, &r->vol.sigma_act))
        return dn_fail(err, "bad rgb_activate/sigma_activate");
    r->vol.white_bkgd = c->white_bkgd;
    r->vol.rmnear = 0;
    r->perturb = c->perturb > 0;
    r->raw_noise_std = c->raw_noise_std;
    m->kernel_start_iter = c->kernel_start_iter;
    m->anneal_iters = m->has_hash ? c->hash_anneal_iters : 0;
    m->distortion = m->has_hash ? c->distortion_loss : 0;
    m->diff_loss = c->diff_loss;
    m->shake.patches = c->shake_patches;
    m->shake.size = c->shake_patch_size;
    m->shake.exposures = c->shake_exposures;
    m->shake.cg_iters = c->shake_cg_iters;
    m->shake.every = c->shake_every;
    m->shake.damping = c->shake_gn_damping;
    m->shake.start_at = c->shake_start_at;
    m->shake.edge = c->shake_edge;
    m->shake.edge_shape = c->shake_edge_shape;
    m->shake.edge_end = c->shake_edge_end;
    m->render_rmnearplane = c->render_rmnearplane;
    m->render_prop_samples = c->render_prop_samples;
    m->render_prop_fine = c->render_prop_fine;
    return 0;
}

void model_set_iteration(Model *m, long long iter) {
    if (m->anneal_iters > 0) hash_field_set_anneal(&m->field, (double)iter / m->anneal_iters);
}

void model_init_params(Model *m, uint64_t seed) {
    real *P = m->ps.data;
    if (m->has_dsk) dsk_init(&m->dsk, P, seed, RNG_STREAM_INIT * 1000 + 300);
    blur_init(&m->blur, P);
    if (m->has_prop) prop_field_init(&m->prop, P, seed, RNG_STREAM_INIT * 1000 + 600);
    if (m->has_hash) hash_field_init(&m->field, P, seed, RNG_STREAM_INIT * 1000 + 500);
    else nerf_mlp_init(&m->coarse, P, seed, RNG_STREAM_INIT * 1000 + 100);
    if (m->has_fine) nerf_mlp_init(&m->fine, P, seed, RNG_STREAM_INIT * 1000 + 200);
    tonemap_init(&m->tm, P, seed, RNG_STREAM_INIT * 1000 + 400);
}

/* motion_init's control poses (views x ctrl x 6) into dst, or only checked (dst NULL) */
static int read_motion_init(const char *path, int views, int ctrl, real *dst, DnErr *err) {
    NpyArray a;
    if (npy_load(path, &a, err) != 0) return -1;
    int rc = 0;
    if ((a.dtype != NPY_F32 && a.dtype != NPY_F64) || a.ndim != 3 || a.shape[0] != views || a.shape[1] != ctrl ||
        a.shape[2] != 6)
        rc = dn_fail(err, "%s: motion_init needs a float32 or float64 array of shape (%d, %d, 6) (views, motion_ctrl, 6)",
                     path, views, ctrl);
    for (size_t i = 0; rc == 0 && i < a.count; i++) {
        const double v = npy_get(&a, i);
        if (!isfinite(v)) rc = dn_fail(err, "%s: motion_init has a non-finite value (element %zu)", path, i);
        else if (dst) dst[i] = (real)v;
    }
    npy_free(&a);
    return rc;
}

int model_load_motion_init(Model *m, const Config *c, DnErr *err) {
    if (m->blur.kind != BLUR_MOTION || !c->motion_init[0]) return 0;
    const MotionBlur *mb = &m->blur.motion;
    return read_motion_init(c->motion_init, mb->num_img, mb->ctrl, m->ps.data + mb->off, err);
}

int model_set_train_views(Model *m, const int *views, int n) {
    MotionBlur *mb = &m->blur.motion;
    if (m->blur.kind != BLUR_MOTION || (!mb->gauge_centroid && !(mb->gauge_w > 0)) || n < 1) return 0;
    free(mb->mean_views);
    mb->mean_views = malloc(sizeof(int) * (size_t)n);
    if (!mb->mean_views) return -1;
    memcpy(mb->mean_views, views, sizeof(int) * (size_t)n);
    mb->n_mean = n;
    return 0;
}

void model_free(Model *m) {
    if (m->blur.kind == BLUR_MOTION) {
        free(m->blur.motion.mean_views);
        m->blur.motion.mean_views = NULL;
    }
    params_free(&m->ps);
    if (m->has_hash) {
        occgrid_free(&m->occ);
        hash_field_work_free(&m->occ_work);
    }
}

int model_param_groups(const Model *m, const Config *c, ParamGroup *g, int max) {
    int n = 0;
    for (int i = 0; i < m->ps.ntensors; i++) {
        const ParamTensor *t = &m->ps.t[i];
        double lr = c->lrate, eps = 1e-8, wd = 0;
        const char *name = "default";
        if (m->has_hash && (!strncmp(t->name, "field.encoding", 14) || !strncmp(t->name, "prop.encoding", 13))) {
            lr = c->lr_tables;
            eps = c->eps_tables;
            name = "tables";
        } else if (!strcmp(t->name, "blur.motion.anchor")) {
            /* a logit: from the middle (0) to the start or end (-+3) in about
             * a hundred steps, where blur_lrate would take thousands */
            lr = c->motion_anchor_lrate;
            name = "blur_anchor";
        } else if (!strcmp(t->name, "blur.motion.pose")) {
            /* the prior toward the given pose: directions the images do not
             * pin (a drift of every view together, or of one along its blur)
             * decay back instead of moving the view off its pose */
            lr = c->blur_lrate;
            wd = c->motion_pose_prior;
            name = "blur_pose";
        } else if (!strncmp(t->name, "blur.", 5)) {
            lr = c->blur_lrate;
            name = "blur";
        } else if (m->has_hash && (!strncmp(t->name, "field.", 6) || !strncmp(t->name, "prop.", 5))) {
            lr = c->lr_mlp;
            eps = c->eps_mlp;
            wd = c->weight_decay_mlp;
            name = "mlp";
        }
        if (n > 0 && strcmp(g[n - 1].name, name) == 0) {
            g[n - 1].end = t->offset + t->count;
        } else if (n < max) {
            g[n++] = (ParamGroup){t->offset, t->offset + t->count, lr, eps, wd, name};
        }
    }
    return n;
}

/* Prints "Note: <what>: k1, k2 have no effect (<why>)" for those of the keys
 * that the config sets to other than their defaults (nothing if none). */
static void note_unused(const Config *c, FILE *f, const char *const *keys, size_t nkeys, const char *what,
                        const char *why) {
    char list[512] = "";
    size_t n = 0;
    for (size_t i = 0; i < nkeys; i++)
        if (!config_is_default(c, keys[i]))
            n += (size_t)snprintf(list + n, n < sizeof list ? sizeof list - n : 0, "%s%s", n ? ", " : "", keys[i]);
    if (n) fprintf(f, "Note: %s: %s %s no effect (%s)\n", what, list, strchr(list, ',') ? "have" : "has", why);
}

void model_note_unused_keys(const Config *c, FILE *f) {
    /* the mask's refinements act only with the mask */
    static const char *const ekeys[] = {"shake_edge_shape", "shake_edge_end"};
    if (c->shake_patches > 0 && !(c->shake_edge > 0))
        note_unused(c, f, ekeys, sizeof ekeys / sizeof ekeys[0], "shake_edge 0", "settings of the unsharp mask, which is off");
    if (strcmp(c->backbone, "hash") != 0) return;
    /* what the hash backbone does instead: marches at march_step (no N_samples
     * strata, no lindisp), one field (no coarse network, loss or N_importance),
     * trunc_exp density, SH of the view direction always */
    static const char *const keys[] = {"N_samples", "N_importance", "netdepth", "netwidth", "netdepth_fine",
                                       "netwidth_fine", "multires", "multires_views", "i_embed", "use_viewdirs",
                                       "sigma_activate", "lindisp"};
    note_unused(c, f, keys, sizeof keys / sizeof keys[0], "backbone = hash",
                "the hash field marches at march_step with one network and no coarse loss, density trunc_exp, view "
                "directions always");
    /* the proposal sampler places the samples: no marching, no grid (train_early_stop
     * still probes, choosing rays by the proposal's optical depth) */
    static const char *const pkeys[] = {"march_step", "occ_res", "occ_threshold", "occ_decay", "occ_update_every",
                                        "occ_warmup"};
    if (c->prop_samples > 0) {
        char what[64];
        snprintf(what, sizeof what, "prop_samples %d", c->prop_samples);
        note_unused(c, f, pkeys, sizeof pkeys / sizeof pkeys[0], what, "the proposal field places the samples");
    }
}

RenderSetup model_test_setup(const Model *m) {
    RenderSetup r = m->rs;
    r.perturb = 0;
    r.raw_noise_std = 0;
    r.vol.rmnear = m->render_rmnearplane > 0 ? (real)(m->render_rmnearplane / 128.0) : 0;
    /* fewer samples at test time trade a little PSNR for speed (README) */
    if (r.prop && m->render_prop_samples > 0) r.prop_samples = m->render_prop_samples;
    if (r.prop && m->render_prop_fine > 0) r.prop_fine = m->render_prop_fine;
    return r;
}

double model_flops_per_ray(const Config *c, int hash) {
    if (hash) {
        double E = (double)c->hash_levels * c->hash_features, dh = c->density_hidden, ch = c->color_hidden;
        double sh = (double)c->sh_degree * c->sh_degree, g = c->geo_features;
        double mac = E * dh + dh * dh * (c->density_layers - 1) + dh * (1 + g) + (sh + g) * ch +
                     ch * ch * (c->color_layers - 1) + ch * 3;
        mac += 8.0 * E * 3; /* trilinear gathers and the spatial derivative */
        return 6.0 * mac * 64;
    }
    double in = 3 * (1 + 2.0 * c->multires), inv = c->use_viewdirs ? 3 * (1 + 2.0 * c->multires_views) : 0;
    double flops = 0;
    for (int net = 0; net < (c->N_importance > 0 ? 2 : 1); net++) {
        double W = net ? c->netwidth_fine : c->netwidth, D = net ? c->netdepth_fine : c->netdepth;
        double mac = in * W + (D - 1) * W * W + (D > 5 ? in * W : 0) +
                     (c->use_viewdirs ? W * W + W + (W + inv) * (W / 2) + (W / 2) * 3 : W * 4);
        double samples = net ? c->N_samples + c->N_importance : c->N_samples;
        flops += 6.0 * mac * samples;
    }
    return flops;
}

OccGrid *model_saved_grid(Model *m) { return m->has_hash && !m->has_prop ? &m->occ : NULL; }
