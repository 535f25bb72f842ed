/* Config files in the format of configargparse's DefaultConfigFileParser, with
 * the keys, types and defaults of the published option_deblurnerf.py. */
#include "config.h"
#include "read_file.h"
#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

typedef enum { K_INT, K_LL, K_DBL, K_STR, K_FLAG } Kind;

typedef struct {
    const char *key;
    Kind kind;
    long off;                    /* offset in Config, -1: accepted but not stored */
    const char *def;             /* default, as config text */
    const char *const *choices;  /* NULL-terminated enum values, or NULL */
    const char *ignored;         /* if non-NULL: reason it has no effect here (printed as a note) */
} Key;

#define F(field) ((long)offsetof(Config, field))
#define NONE (-1L)

static const char *const E_KERNEL[] = {"deformablesparsekernel", "none", "motion", "defocus", NULL};
static const char *const E_TONE[] = {"none", "gamma", "learn", NULL};
static const char *const E_RGB[] = {"sigmoid", "exp", "none", NULL};
static const char *const E_SIGMA[] = {"relu", "exp", "softplus", NULL};
/* The published Deblur-NeRF train() knows only llff; blender is NeRF's loader
 * (transforms_{train,test}.json, or one instant-ngp transforms.json). */
static const char *const E_DATASET[] = {"llff", "blender", NULL};
static const char *const E_RANDMODE[] = {"input", "output", NULL};
static const char *const E_ANCHOR[] = {"learn", "start", "middle", "free", "mean", NULL};
static const char *const E_GAUGE[] = {"anchor", "centroid", NULL};
static const char *const E_JLOSS[] = {"single", "paired", NULL};
static const char *const E_DPARAM[] = {"lens", "linear", NULL};
static const char *const E_BACKBONE[] = {"mlp", "hash", NULL};
static const char *const E_SPARSITY[] = {"tv", "normalize", "robust", NULL}; /* argparse choices */

static const char PYTORCH[] = "is used only by the PyTorch code; ignored";
static const char OTHERDATA[] = "applies only to deepvoxels data in the PyTorch code; ignored";
static const char PRECROP[] = "(the centre crop of NeRF's first blender iterations) is not implemented; ignored";
static const char UNUSEDLOSS[] =
    "has no effect in the published code (only the align loss is ever produced); ignored";
static const char OTHERKERNEL[] = "is not used by the deformablesparsekernel model; ignored";
static const char RENDERMODE[] = "selects a PyTorch render-only mode; ignored (use the render command)";

static const Key KEYS[] = {
    {"expname", K_STR, F(expname), "", NULL, NULL},           /* published: None */
    {"basedir", K_STR, F(basedir), "./logs/", NULL, NULL},
    {"datadir", K_STR, F(datadir), "", NULL, NULL},           /* published: required */
    {"datadownsample", K_DBL, NONE, "-1", NULL, PYTORCH},     /* > 0 is rejected, see set_key */
    {"tbdir", K_STR, NONE, "", NULL, PYTORCH},
    {"num_gpu", K_INT, NONE, "1", NULL, PYTORCH},
    {"torch_hub_dir", K_STR, NONE, "", NULL, PYTORCH},
    {"netdepth", K_INT, F(netdepth), "8", NULL, NULL},
    {"netwidth", K_INT, F(netwidth), "256", NULL, NULL},
    {"netdepth_fine", K_INT, F(netdepth_fine), "8", NULL, NULL},
    {"netwidth_fine", K_INT, F(netwidth_fine), "256", NULL, NULL},
    {"N_rand", K_INT, F(N_rand), "4096", NULL, NULL},
    {"lrate", K_DBL, F(lrate), "5e-4", NULL, NULL},
    {"lrate_decay", K_INT, F(lrate_decay), "250", NULL, NULL},
    {"lrate_final", K_DBL, F(lrate_final), "1", NULL, NULL},
    {"chunk", K_INT, F(chunk), "32768", NULL, NULL},
    {"netchunk", K_INT, F(netchunk), "65536", NULL, NULL}, /* ours too: samples per rendering chunk */
    {"no_reload", K_FLAG, F(no_reload), "False", NULL, NULL},
    {"ft_path", K_STR, F(ft_path), "", NULL, NULL},           /* published: None */
    {"N_iters", K_INT, F(N_iters), "50000", NULL, NULL},
    {"N_samples", K_INT, F(N_samples), "64", NULL, NULL},
    {"N_importance", K_INT, F(N_importance), "0", NULL, NULL},
    {"perturb", K_DBL, F(perturb), "1.", NULL, NULL},
    {"use_viewdirs", K_FLAG, F(use_viewdirs), "False", NULL, NULL},
    {"i_embed", K_INT, F(i_embed), "0", NULL, NULL},
    {"multires", K_INT, F(multires), "10", NULL, NULL},
    {"multires_views", K_INT, F(multires_views), "4", NULL, NULL},
    {"raw_noise_std", K_DBL, F(raw_noise_std), "0.", NULL, NULL},
    {"rgb_activate", K_STR, F(rgb_activate), "sigmoid", E_RGB, NULL},
    {"sigma_activate", K_STR, F(sigma_activate), "relu", E_SIGMA, NULL},
    /* Deviation: the published default 'kernel' makes train() raise
     * "kernel_type kernel not recognized"; "none" is the plain NeRF it can run. */
    {"kernel_type", K_STR, F(kernel_type), "none", E_KERNEL, NULL},
    {"kernel_isglobal", K_FLAG, F(kernel_isglobal), "False", NULL, NULL},
    {"kernel_start_iter", K_INT, F(kernel_start_iter), "0", NULL, NULL},
    {"kernel_ptnum", K_INT, F(kernel_ptnum), "5", NULL, NULL},
    {"kernel_random_hwindow", K_DBL, F(kernel_random_hwindow), "0.25", NULL, NULL},
    {"kernel_img_embed", K_INT, F(kernel_img_embed), "32", NULL, NULL},
    {"kernel_rand_dim", K_INT, NONE, "2", NULL, OTHERKERNEL},
    {"kernel_rand_embed", K_INT, F(kernel_rand_embed), "3", NULL, NULL},
    {"kernel_rand_mode", K_STR, NONE, "float", NULL, OTHERKERNEL},
    {"kernel_random_mode", K_STR, F(kernel_random_mode), "input", E_RANDMODE, NULL},
    {"kernel_spatial_embed", K_INT, F(kernel_spatial_embed), "0", NULL, NULL},
    {"kernel_depth_embed", K_INT, F(kernel_depth_embed), "0", NULL, NULL},
    {"kernel_hwindow", K_INT, F(kernel_hwindow), "10", NULL, NULL},
    {"kernel_pattern_init_radius", K_DBL, F(kernel_pattern_init_radius), "0.1", NULL, NULL},
    {"kernel_num_hidden", K_INT, F(kernel_num_hidden), "3", NULL, NULL},
    {"kernel_num_wide", K_INT, F(kernel_num_wide), "64", NULL, NULL},
    {"kernel_shortcut", K_FLAG, F(kernel_shortcut), "False", NULL, NULL},
    /* Declared int with default 1e10 in the published code: long long, and
     * float notation is accepted when the value is integral. */
    {"align_start_iter", K_LL, F(align_start_iter), "0", NULL, NULL},
    {"align_end_iter", K_LL, F(align_end_iter), "10000000000", NULL, NULL},
    {"kernel_align_weight", K_DBL, F(kernel_align_weight), "0", NULL, NULL},
    {"kernel_anchor_weight", K_DBL, F(kernel_anchor_weight), "0", NULL, NULL},
    {"prior_start_iter", K_LL, NONE, "0", NULL, UNUSEDLOSS},
    {"prior_end_iter", K_LL, NONE, "10000000000", NULL, UNUSEDLOSS},
    {"kernel_prior_weight", K_DBL, NONE, "0", NULL, UNUSEDLOSS},
    {"sparsity_start_iter", K_LL, NONE, "0", NULL, UNUSEDLOSS},
    {"sparsity_end_iter", K_LL, NONE, "10000000000", NULL, UNUSEDLOSS},
    {"kernel_sparsity_type", K_STR, NONE, "tv", E_SPARSITY, UNUSEDLOSS},
    {"kernel_sparsity_weight", K_DBL, NONE, "0", NULL, UNUSEDLOSS},
    {"kernel_spatialvariant_trans", K_FLAG, F(kernel_spatialvariant_trans), "False", NULL, NULL},
    {"kernel_global_trans", K_FLAG, F(kernel_global_trans), "False", NULL, NULL},
    {"tone_mapping_type", K_STR, F(tone_mapping_type), "none", E_TONE, NULL},
    {"render_only", K_FLAG, NONE, "False", NULL, RENDERMODE},
    {"render_test", K_FLAG, NONE, "False", NULL, RENDERMODE},
    {"render_multipoints", K_FLAG, NONE, "False", NULL, RENDERMODE},
    {"render_rmnearplane", K_INT, F(render_rmnearplane), "0", NULL, NULL},
    {"render_focuspoint_scale", K_DBL, F(render_focuspoint_scale), "1.", NULL, NULL},
    {"render_radius_scale", K_DBL, F(render_radius_scale), "1.", NULL, NULL},
    {"render_factor", K_INT, F(render_factor), "0", NULL, NULL},
    {"render_epi", K_FLAG, NONE, "False", NULL, RENDERMODE},
    /* Deviation: published default None; 0 means "not given" (full-size images/). */
    {"factor", K_INT, F(factor), "0", NULL, NULL},
    {"no_ndc", K_FLAG, F(no_ndc), "False", NULL, NULL},
    {"lindisp", K_FLAG, F(lindisp), "False", NULL, NULL},
    {"spherify", K_FLAG, F(spherify), "False", NULL, NULL},
    {"llffhold", K_INT, F(llffhold), "8", NULL, NULL},
    {"precrop_iters", K_INT, NONE, "0", NULL, PRECROP},
    {"precrop_frac", K_DBL, NONE, ".5", NULL, PRECROP},
    {"dataset_type", K_STR, F(dataset_type), "llff", E_DATASET, NULL},
    {"testskip", K_INT, F(testskip), "8", NULL, NULL},        /* blender: every testskip-th test frame */
    {"shape", K_STR, NONE, "greek", NULL, OTHERDATA},
    {"white_bkgd", K_FLAG, F(white_bkgd), "False", NULL, NULL},
    {"half_res", K_FLAG, F(half_res), "False", NULL, NULL},   /* blender: images and focal halved */
    {"i_print", K_INT, F(i_print), "200", NULL, NULL},
    {"i_tensorboard", K_INT, NONE, "200", NULL, PYTORCH},
    {"i_weights", K_INT, F(i_weights), "20000", NULL, NULL},
    {"i_testset", K_INT, F(i_testset), "20000", NULL, NULL},
    {"i_video", K_INT, F(i_video), "20000", NULL, NULL},
    {"plenoxel", K_FLAG, NONE, "False", NULL, PYTORCH}, /* True is rejected, see set_key */
    /* Ours (not in the published code). */
    {"seed", K_LL, F(seed), "0", NULL, NULL},
    {"backbone", K_STR, F(backbone), "mlp", E_BACKBONE, NULL},
    {"threads", K_INT, F(threads), "0", NULL, NULL},
    {"adapt_threads", K_INT, F(adapt_threads), "1", NULL, NULL},
    /* The hash backbone (instant-ngp defaults). */
    {"hash_levels", K_INT, F(hash_levels), "16", NULL, NULL},
    {"hash_features", K_INT, F(hash_features), "2", NULL, NULL},
    {"hash_log2_size", K_INT, F(hash_log2_size), "19", NULL, NULL},
    {"hash_base_res", K_DBL, F(hash_base_res), "16", NULL, NULL},
    {"hash_finest_res", K_DBL, F(hash_finest_res), "2048", NULL, NULL},
    {"density_hidden", K_INT, F(density_hidden), "64", NULL, NULL},
    {"density_layers", K_INT, F(density_layers), "1", NULL, NULL},
    {"geo_features", K_INT, F(geo_features), "15", NULL, NULL},
    {"color_hidden", K_INT, F(color_hidden), "64", NULL, NULL},
    {"color_layers", K_INT, F(color_layers), "2", NULL, NULL},
    {"sh_degree", K_INT, F(sh_degree), "4", NULL, NULL},
    {"march_step", K_DBL, F(march_step), "0.00390625", NULL, NULL},
    {"train_early_stop", K_INT, F(train_early_stop), "1", NULL, NULL},
    {"hash_mlp_bf16", K_INT, F(hash_mlp_bf16), "1", NULL, NULL},
    /* The proposal sampler (nerfacto): 0 bins = march instead. */
    {"prop_samples", K_INT, F(prop_samples), "0", NULL, NULL},
    {"prop_fine", K_INT, F(prop_fine), "48", NULL, NULL},
    {"render_prop_samples", K_INT, F(render_prop_samples), "0", NULL, NULL},
    {"render_prop_fine", K_INT, F(render_prop_fine), "0", NULL, NULL},
    {"prop_levels", K_INT, F(prop_levels), "5", NULL, NULL},
    {"prop_log2_size", K_INT, F(prop_log2_size), "16", NULL, NULL},
    {"prop_finest_res", K_DBL, F(prop_finest_res), "128", NULL, NULL},
    {"prop_hidden", K_INT, F(prop_hidden), "16", NULL, NULL},
    {"prop_padding", K_DBL, F(prop_padding), "0.01", NULL, NULL},
    {"interlevel_loss", K_DBL, F(interlevel_loss), "1", NULL, NULL},
    {"occ_res", K_INT, F(occ_res), "128", NULL, NULL},
    {"occ_update_every", K_INT, F(occ_update_every), "16", NULL, NULL},
    {"occ_warmup", K_INT, F(occ_warmup), "256", NULL, NULL},
    {"occ_threshold", K_DBL, F(occ_threshold), "0.01", NULL, NULL},
    {"occ_decay", K_DBL, F(occ_decay), "0.95", NULL, NULL},
    {"lr_tables", K_DBL, F(lr_tables), "1e-2", NULL, NULL},
    {"eps_tables", K_DBL, F(eps_tables), "1e-15", NULL, NULL},
    {"lr_mlp", K_DBL, F(lr_mlp), "1e-2", NULL, NULL},
    {"eps_mlp", K_DBL, F(eps_mlp), "1e-15", NULL, NULL},
    {"weight_decay_mlp", K_DBL, F(weight_decay_mlp), "1e-6", NULL, NULL},
    /* Physical blur models (ours): kernel_type motion / defocus. */
    {"motion_ctrl", K_INT, F(motion_ctrl), "2", NULL, NULL},
    {"motion_samples", K_INT, F(motion_samples), "7", NULL, NULL},
    {"motion_jitter", K_FLAG, F(motion_jitter), "False", NULL, NULL},
    {"motion_anchor", K_STR, F(motion_anchor), "learn", E_ANCHOR, NULL},
    {"motion_anchor_lrate", K_DBL, F(motion_anchor_lrate), "3e-2", NULL, NULL},
    {"motion_refine_pose", K_INT, F(motion_refine_pose), "0", NULL, NULL},
    {"motion_pose_prior", K_DBL, F(motion_pose_prior), "1", NULL, NULL},
    {"motion_init", K_STR, F(motion_init), "", NULL, NULL},
    {"motion_path_prior", K_DBL, F(motion_path_prior), "0", NULL, NULL},
    {"motion_gauge", K_STR, F(motion_gauge), "anchor", E_GAUGE, NULL},
    {"motion_gauge_prior", K_DBL, F(motion_gauge_prior), "0", NULL, NULL},
    {"jitter_loss", K_STR, F(jitter_loss), "single", E_JLOSS, NULL},
    {"defocus_samples", K_INT, F(defocus_samples), "7", NULL, NULL},
    {"defocus_param", K_STR, F(defocus_param), "linear", E_DPARAM, NULL},
    {"defocus_aperture_init", K_DBL, F(defocus_aperture_init), "0.1", NULL, NULL},
    {"blur_lrate", K_DBL, F(blur_lrate), "1e-3", NULL, NULL},
    {"blur_samples_late", K_INT, F(blur_samples_late), "0", NULL, NULL},
    {"blur_samples_late_at", K_DBL, F(blur_samples_late_at), "0.5", NULL, NULL},
    {"hash_anneal_iters", K_INT, F(hash_anneal_iters), "0", NULL, NULL},
    {"distortion_loss", K_DBL, F(distortion_loss), "0", NULL, NULL},
    {"diff_loss", K_DBL, F(diff_loss), "0", NULL, NULL},
    {"motion_rotation_only", K_INT, F(motion_rotation_only), "0", NULL, NULL},
    {"shake_patches", K_INT, F(shake_patches), "0", NULL, NULL},
    {"shake_patch_size", K_INT, F(shake_patch_size), "16", NULL, NULL},
    {"shake_exposures", K_INT, F(shake_exposures), "32", NULL, NULL},
    {"shake_gn_damping", K_DBL, F(shake_gn_damping), "0.01", NULL, NULL},
    {"shake_cg_iters", K_INT, F(shake_cg_iters), "10", NULL, NULL},
    {"shake_every", K_INT, F(shake_every), "2", NULL, NULL},
    {"shake_start_at", K_DBL, F(shake_start_at), "0.2", NULL, NULL},
    {"shake_edge", K_DBL, F(shake_edge), "0", NULL, NULL},
    {"shake_edge_shape", K_INT, F(shake_edge_shape), "0", NULL, NULL},
    {"shake_edge_end", K_DBL, F(shake_edge_end), "0", NULL, NULL},
    {"box_min", K_DBL, F(box_min), "-1.5", NULL, NULL},
    {"box_max", K_DBL, F(box_max), "1.5", NULL, NULL},
    /* Sampling bounds when not in NDC; -1: the dataset's (blender 2, 6 as
     * run_nerf.py; LLFF 0.9 min bound, max bound; transforms.json: the box seen
     * from the cameras). */
    {"near", K_DBL, F(near), "-1", NULL, NULL},
    {"far", K_DBL, F(far), "-1", NULL, NULL},
};
#define NKEYS (sizeof KEYS / sizeof KEYS[0])

static const Key *find_key(const char *key) {
    for (size_t i = 0; i < NKEYS; i++)
        if (strcmp(KEYS[i].key, key) == 0) return &KEYS[i];
    return NULL;
}

int config_key_is_flag(const char *key) {
    if (key[0] == '-' && key[1] == '-') key += 2;
    const Key *k = find_key(key);
    return k && k->kind == K_FLAG;
}

static int set_key(Config *c, const Key *k, const char *value, const char *where, FILE *notes, DnErr *err);

int config_is_default(const Config *c, const char *key) {
    const Key *k = find_key(key);
    if (!k || k->off < 0) return 1;
    Config d;
    memset(&d, 0, sizeof d);
    set_key(&d, k, k->def, "default", NULL, NULL);
    const char *a = (const char *)c + k->off, *b = (const char *)&d + k->off;
    switch (k->kind) {
    case K_INT: case K_FLAG: return *(const int *)a == *(const int *)b;
    case K_LL: return *(const long long *)a == *(const long long *)b;
    case K_DBL: return *(const double *)a == *(const double *)b;
    case K_STR: return strcmp(a, b) == 0;
    }
    return 1;
}

/* ---- value parsing (Python int()/float() and configargparse's flag words) ---- */

static int parse_int_text(const char *s, long long *v) {
    const char *p = s;
    if (*p == '+' || *p == '-') p++;
    if (!isdigit((unsigned char)*p)) return -1;
    while (isdigit((unsigned char)*p)) p++;
    if (*p) return -1;
    errno = 0;
    *v = strtoll(s, NULL, 10);
    return errno == ERANGE ? -1 : 0;
}

static int parse_double_text(const char *s, double *v) {
    if (!*s || strpbrk(s, "xX")) return -1; /* strtod reads hex; Python float() does not */
    if (isspace((unsigned char)*s)) return -1;
    char *end;
    errno = 0;
    *v = strtod(s, &end);
    if (*end || end == s) return -1;
    if (errno == ERANGE && fabs(*v) > 1.0) return -1; /* overflow; Python gives inf, we refuse */
    return 0;
}

/* Integer, or float notation with an integral value (align_end_iter = 1e10). */
static int parse_ll_text(const char *s, long long *v) {
    if (parse_int_text(s, v) == 0) return 0;
    double d;
    if (parse_double_text(s, &d) != 0 || !isfinite(d) || d != floor(d) || fabs(d) > 9.2e18) return -1;
    *v = (long long)d;
    return 0;
}

static int ieq(const char *a, const char *b) {
    for (; *a && *b; a++, b++)
        if (tolower((unsigned char)*a) != tolower((unsigned char)*b)) return 0;
    return *a == *b;
}

static int parse_flag_text(const char *s, int *v) {
    static const char *const yes[] = {"true", "yes", "on", "1"}, *const no[] = {"false", "no", "off", "0"};
    for (int i = 0; i < 4; i++) {
        if (ieq(s, yes[i])) { *v = 1; return 0; }
        if (ieq(s, no[i])) { *v = 0; return 0; }
    }
    return -1;
}

static void choices_text(const char *const *ch, char *buf, size_t cap) {
    size_t n = 0;
    buf[0] = 0;
    for (int i = 0; ch[i]; i++) n += (size_t)snprintf(buf + n, n < cap ? cap - n : 0, "%s%s", i ? ", " : "", ch[i]);
}

static int in_choices(const char *const *ch, const char *s) {
    for (int i = 0; ch[i]; i++)
        if (strcmp(ch[i], s) == 0) return 1;
    return 0;
}

/* Sets k from text. Returns 0, or -1 with the error in err. */
static int str_written_form(const char *v, char *out, size_t cap);

static int set_key(Config *c, const Key *k, const char *value, const char *where, FILE *notes, DnErr *err) {
    char *base = (char *)c;
    long long ll = 0;
    double d = 0;
    int flag = 0;
    switch (k->kind) {
    case K_INT:
        if (parse_int_text(value, &ll) != 0 || ll < INT_MIN || ll > INT_MAX)
            return dn_fail(err, "%s: bad value '%s' for %s (expected an integer)", where, value, k->key);
        if (k->off >= 0) *(int *)(base + k->off) = (int)ll;
        break;
    case K_LL:
        if (parse_ll_text(value, &ll) != 0)
            return dn_fail(err, "%s: bad value '%s' for %s (expected an integer)", where, value, k->key);
        if (k->off >= 0) *(long long *)(base + k->off) = ll;
        break;
    case K_DBL:
        /* nan and inf: no key means anything by them (they would only turn the
         * training or the render poses to NaN) */
        if (parse_double_text(value, &d) != 0 || !isfinite(d))
            return dn_fail(err, "%s: bad value '%s' for %s (expected a finite number)", where, value, k->key);
        if (k->off >= 0) *(double *)(base + k->off) = d;
        break;
    case K_FLAG:
        if (parse_flag_text(value, &flag) != 0)
            return dn_fail(err, "%s: bad value '%s' for %s (expected true/false, yes/no, on/off or 1/0)", where,
                           value, k->key);
        if (k->off >= 0) *(int *)(base + k->off) = flag;
        break;
    case K_STR:
        if (k->choices && !in_choices(k->choices, value)) {
            char buf[256];
            choices_text(k->choices, buf, sizeof buf);
            return dn_fail(err, "%s: bad value '%s' for %s (expected one of: %s)", where, value, k->key, buf);
        }
        if (strlen(value) >= CFG_STR)
            return dn_fail(err, "%s: value for %s is too long (at most %d characters)", where, k->key, CFG_STR - 1);
        {
            char form[CFG_STR + 8];
            if (str_written_form(value, form, sizeof form) != 0)
                return dn_fail(err,
                               "%s: value for %s cannot be written back to a config file (a control character, "
                               "or both quote kinds before a comment)",
                               where, k->key);
        }
        if (k->off >= 0) strcpy(base + k->off, value);
        break;
    }
    /* Accepted keys that would change the published training if set: refuse
     * rather than silently train something else. */
    if (strcmp(k->key, "datadownsample") == 0 && d > 0)
        return dn_fail(err, "%s: datadownsample = %s is not supported (training-image resizing is not implemented; use factor)",
                       where, value);
    if (strcmp(k->key, "plenoxel") == 0 && flag)
        return dn_fail(err, "%s: plenoxel is not supported (the Plenoxel backbone is not implemented)", where);
    if (k->ignored && notes) fprintf(notes, "%s: note: '%s' %s\n", where, k->key, k->ignored);
    return 0;
}

int config_set(Config *c, const char *key, const char *value, const char *where, FILE *notes, DnErr *err) {
    if (key[0] == '-' && key[1] == '-') key += 2; /* configargparse accepts both spellings */
    if (strcmp(key, "config") == 0) {
        if (strlen(value) >= CFG_STR) return dn_fail(err, "%s: config path too long", where);
        strcpy(c->config, value);
        return 0;
    }
    const Key *k = find_key(key);
    if (!k) return dn_fail(err, "%s: unknown key '%s'", where, key);
    return set_key(c, k, value, where, notes, err);
}

void config_defaults(Config *c) {
    memset(c, 0, sizeof *c);
    for (size_t i = 0; i < NKEYS; i++) set_key(c, &KEYS[i], KEYS[i].def, "default", NULL, NULL);
}

/* ---- file parsing ---- */

static int is_ws(char ch) { return ch == ' ' || ch == '\t' || ch == '\r' || ch == '\n' || ch == '\f' || ch == '\v'; }

/* Splits one stripped, non-comment line into key and value, as configargparse's
 * DefaultConfigFileParser regex does: key up to whitespace or one of ":=;#";
 * separator '=', ':' or whitespace; value optionally quoted; an inline comment
 * starts at whitespace followed by '#' or ';'. A key with no separator and no
 * value is a bare flag ("true"); `key =` gives "". Returns -1 if there is no key. */
static int split_line(char *line, char **key, char **value, int *bare) {
    static char truestr[] = "true";
    char *p = line;
    *key = p;
    while (*p && !is_ws(*p) && !strchr(":=;#", *p)) p++;
    if (p == line) return -1;
    char *kend = p;
    while (is_ws(*p)) p++;
    int explicit_sep = 0;
    if (*p == '=' || *p == ':') {
        explicit_sep = 1;
        p++;
        while (is_ws(*p)) p++;
    } else if (*p && p == kend) {
        return -1; /* e.g. "key;x" or "key#x" */
    }
    *kend = 0;
    *bare = 0;
    /* A comment right where the value would start (e.g. "flag  # c" or "key = # c"). */
    if ((*p == '#' || *p == ';') && is_ws(p[-1])) *p = 0;
    if (!*p) {
        *bare = !explicit_sep;
        *value = explicit_sep ? p : truestr;
        return 0;
    }
    if (*p == '\'' || *p == '"') {
        /* Quoted: the first matching quote after which only blanks or a comment follow. */
        char q = *p;
        for (char *e = strchr(p + 1, q); e; e = strchr(e + 1, q)) {
            char *r = e + 1;
            while (is_ws(*r)) r++;
            if (!*r || ((*r == '#' || *r == ';') && r > e + 1)) {
                *e = 0;
                *value = p + 1;
                return 0;
            }
        }
    }
    char *v = p, *end = p;
    for (; *end; end++)
        if ((*end == '#' || *end == ';') && end > v && is_ws(end[-1])) break;
    *end = 0;
    while (end > v && is_ws(end[-1])) *--end = 0;
    *value = v;
    return 0;
}

int config_load_file(Config *c, const char *path, FILE *notes, DnErr *err) {
    FILE *f = dn_fopen_regular(path, "r");
    if (!f) return dn_fail(err, "%s: cannot open: %s", path, dn_open_reason(errno));
    char *line = NULL;
    size_t cap = 0;
    ssize_t len;
    int lineno = 0, rc = 0;
    while ((len = getline(&line, &cap, f)) >= 0) {
        lineno++;
        char where[CFG_STR + 32];
        snprintf(where, sizeof where, "%s:%d", path, lineno);
        if ((size_t)len != strlen(line)) {
            rc = dn_fail(err, "%s: NUL byte in line", where);
            break;
        }
        char *s = line;
        while (is_ws(*s)) s++;
        char *e = s + strlen(s);
        while (e > s && is_ws(e[-1])) *--e = 0;
        if (!*s || *s == '#' || *s == ';' || *s == '[' || strncmp(s, "---", 3) == 0) continue;
        char *key, *value;
        int bare;
        if (split_line(s, &key, &value, &bare) != 0) {
            rc = dn_fail(err, "%s: cannot parse line '%s'", where, s);
            break;
        }
        if (key[0] == '-' && key[1] == '-') key += 2;
        if (strcmp(key, "config") == 0) {
            rc = dn_fail(err, "%s: 'config' cannot be set inside a config file", where);
            break;
        }
        const Key *k = find_key(key);
        if (!k) {
            rc = dn_fail(err, "%s: unknown key '%s'", where, key);
            break;
        }
        if (bare && k->kind != K_FLAG) {
            rc = dn_fail(err, "%s: %s needs a value", where, key);
            break;
        }
        if (set_key(c, k, value, where, notes, err) != 0) {
            rc = -1;
            break;
        }
    }
    if (rc == 0 && ferror(f)) rc = dn_fail(err, "%s: read error", path);
    free(line);
    fclose(f);
    if (rc == 0) {
        if (strlen(path) >= CFG_STR) return dn_fail(err, "%s: config path too long", path);
        strcpy(c->config, path);
    }
    return rc;
}

/* ---- validation ---- */

int config_jitter_paired(const Config *c) { return strcmp(c->jitter_loss, "paired") == 0; }
int config_defocus_linear(const Config *c) { return strcmp(c->defocus_param, "linear") == 0; }

int config_validate(const Config *c, DnErr *err) {
    const char *src = c->config[0] ? c->config : "config";
    char buf[256];
    for (size_t i = 0; i < NKEYS; i++) {
        const Key *k = &KEYS[i];
        if (k->kind != K_STR || !k->choices || k->off < 0) continue;
        const char *v = (const char *)c + k->off;
        if (!in_choices(k->choices, v)) {
            choices_text(k->choices, buf, sizeof buf);
            return dn_fail(err, "%s: bad value '%s' for %s (expected one of: %s)", src, v, k->key, buf);
        }
    }
#define NEED(cond, ...) \
    do { if (!(cond)) return dn_fail(err, __VA_ARGS__); } while (0)
    NEED(c->datadir[0], "%s: datadir is not set", src);
    NEED(c->expname[0], "%s: expname is not set", src);
    NEED(c->basedir[0], "%s: basedir is empty", src);
    /* 2^24 pixels a step: far past any memory here, and the batch's ray counts (x kernel rays) stay in int */
    NEED(c->N_rand > 0 && c->N_rand <= 16777216, "%s: N_rand must be in [1, 16777216] (got %d)", src, c->N_rand);
    NEED(c->N_samples > 0, "%s: N_samples must be positive (got %d)", src, c->N_samples);
    NEED(c->N_importance >= 0, "%s: N_importance must be >= 0 (got %d)", src, c->N_importance);
    NEED(c->N_iters > 0, "%s: N_iters must be positive (got %d)", src, c->N_iters);
    NEED(c->netdepth >= 1 && c->netdepth <= 16, "%s: netdepth must be in [1, 16] (got %d)", src, c->netdepth);
    NEED(c->netdepth_fine >= 1 && c->netdepth_fine <= 16, "%s: netdepth_fine must be in [1, 16] (got %d)", src,
         c->netdepth_fine);
    NEED(c->netwidth > 0, "%s: netwidth must be positive (got %d)", src, c->netwidth);
    NEED(c->netwidth_fine > 0, "%s: netwidth_fine must be positive (got %d)", src, c->netwidth_fine);
    NEED(c->lrate > 0 && isfinite(c->lrate), "%s: lrate must be positive (got %g)", src, c->lrate);
    /* decay_steps = lrate_decay * 1000 divides the step in the published schedule. */
    NEED(c->lrate_decay > 0, "%s: lrate_decay must be positive (got %d)", src, c->lrate_decay);
    NEED(c->lrate_final > 0 && c->lrate_final <= 1, "%s: lrate_final must be in (0, 1] (got %g)", src, c->lrate_final);
    /* frequencies 2^0 .. 2^(L-1): beyond 2^31 a float's sin carries no information (and 2^128 is inf) */
    NEED(c->multires >= 0 && c->multires <= 32, "%s: multires must be in [0, 32] (got %d)", src, c->multires);
    NEED(c->multires_views >= 0 && c->multires_views <= 32, "%s: multires_views must be in [0, 32] (got %d)", src,
         c->multires_views);
    /* The published -1 (identity embedding) is not implemented by the model. */
    NEED(c->i_embed == 0, "%s: i_embed = %d is not supported (only 0, the positional encoding)", src, c->i_embed);
    NEED(c->perturb >= 0 && isfinite(c->perturb), "%s: perturb must be >= 0 (got %g)", src, c->perturb);
    NEED(c->raw_noise_std >= 0 && isfinite(c->raw_noise_std), "%s: raw_noise_std must be >= 0 (got %g)", src,
         c->raw_noise_std);
    NEED(c->chunk > 0, "%s: chunk must be positive (got %d)", src, c->chunk);
    NEED(c->netchunk > 0, "%s: netchunk must be positive (got %d)", src, c->netchunk);
    NEED(c->factor >= 0, "%s: factor must be >= 0 (0 = full size) (got %d)", src, c->factor);
    NEED(c->llffhold >= 0, "%s: llffhold must be >= 0 (got %d)", src, c->llffhold);
    NEED(c->render_factor >= 0, "%s: render_factor must be >= 0 (got %d)", src, c->render_factor);
    NEED(c->render_rmnearplane >= 0, "%s: render_rmnearplane must be >= 0 (got %d)", src, c->render_rmnearplane);
    NEED(c->i_print > 0 && c->i_weights > 0 && c->i_testset > 0 && c->i_video > 0,
         "%s: i_print, i_weights, i_testset and i_video must be positive", src);
    NEED(c->seed >= 0, "%s: seed must be >= 0 (got %lld)", src, c->seed);
    NEED(c->threads >= 0 && c->threads <= 1024, "%s: threads must be in [0, 1024] (0 = all cores) (got %d)", src,
         c->threads);
    NEED(c->adapt_threads == 0 || c->adapt_threads == 1, "%s: adapt_threads must be 0 or 1 (got %d)", src,
         c->adapt_threads);
    NEED(c->testskip >= 0, "%s: testskip must be >= 0 (got %d)", src, c->testskip);
    NEED(isfinite(c->near) && isfinite(c->far), "%s: near and far must be finite", src);
    NEED(c->near < 0 || c->far < 0 || c->far > c->near, "%s: far must exceed near (got near %g, far %g)", src, c->near,
         c->far);
    if (strcmp(c->backbone, "hash") == 0) {
        NEED(c->hash_levels >= 1 && c->hash_levels <= 32, "%s: hash_levels must be in [1, 32] (got %d)", src,
             c->hash_levels);
        NEED(c->hash_features >= 1 && c->hash_features <= 8, "%s: hash_features must be in [1, 8] (got %d)", src,
             c->hash_features);
        NEED(c->hash_log2_size >= 8 && c->hash_log2_size <= 24, "%s: hash_log2_size must be in [8, 24] (got %d)", src,
             c->hash_log2_size);
        /* 2^20 cells a side: the grid's coordinates stay far inside int (the encoding's cell index) */
        NEED(c->hash_base_res >= 2 && c->hash_finest_res >= c->hash_base_res && c->hash_finest_res <= 1048576,
             "%s: need 2 <= hash_base_res <= hash_finest_res <= 1048576 (got %g, %g)", src, c->hash_base_res,
             c->hash_finest_res);
        NEED(c->density_hidden > 0 && c->color_hidden > 0 && c->density_layers >= 1 && c->color_layers >= 1 &&
                 c->density_layers < 8 && c->color_layers < 8,
             "%s: density/colour MLP sizes must be positive (layers 1..7)", src);
        NEED(c->geo_features >= 0, "%s: geo_features must be >= 0 (got %d)", src, c->geo_features);
        NEED(c->sh_degree >= 1 && c->sh_degree <= 4, "%s: sh_degree must be in [1, 4] (got %d)", src, c->sh_degree);
        NEED(c->march_step > 0 && c->march_step <= 0.5, "%s: march_step must be in (0, 0.5] (got %g)", src,
             c->march_step);
        NEED(c->occ_res >= 8 && c->occ_res <= 512, "%s: occ_res must be in [8, 512] (got %d)", src, c->occ_res);
        NEED(c->train_early_stop == 0 || c->train_early_stop == 1, "%s: train_early_stop must be 0 or 1 (got %d)", src,
             c->train_early_stop);
        NEED(c->hash_mlp_bf16 == 0 || c->hash_mlp_bf16 == 1, "%s: hash_mlp_bf16 must be 0 or 1 (got %d)", src,
             c->hash_mlp_bf16);
        NEED(c->occ_update_every >= 1 && c->occ_warmup >= 0, "%s: occ_update_every must be >= 1, occ_warmup >= 0",
             src);
        NEED(c->occ_threshold >= 0 && c->occ_decay > 0 && c->occ_decay < 1,
             "%s: need occ_threshold >= 0 and 0 < occ_decay < 1", src);
        NEED(c->lr_tables > 0 && c->lr_mlp > 0 && c->eps_tables > 0 && c->eps_mlp > 0 && c->weight_decay_mlp >= 0,
             "%s: lr_tables, lr_mlp, eps_tables, eps_mlp must be positive, weight_decay_mlp >= 0", src);
        NEED(c->box_max > c->box_min, "%s: box_max must exceed box_min", src);
        NEED(c->hash_anneal_iters >= 0, "%s: hash_anneal_iters must be >= 0 (got %d)", src, c->hash_anneal_iters);
        NEED(c->distortion_loss >= 0, "%s: distortion_loss must be >= 0 (got %g)", src, c->distortion_loss);
        NEED(c->prop_samples == 0 || (c->prop_samples >= 4 && c->prop_samples <= 1024),
             "%s: prop_samples must be 0 (march) or in [4, 1024] (got %d)", src, c->prop_samples);
        if (c->prop_samples > 0) {
            NEED(c->prop_fine >= 2 && c->prop_fine <= 1024, "%s: prop_fine must be in [2, 1024] (got %d)", src,
                 c->prop_fine);
            NEED(c->render_prop_samples == 0 || (c->render_prop_samples >= 4 && c->render_prop_samples <= 1024),
                 "%s: render_prop_samples must be 0 (prop_samples) or in [4, 1024] (got %d)", src,
                 c->render_prop_samples);
            NEED(c->render_prop_fine == 0 || (c->render_prop_fine >= 2 && c->render_prop_fine <= 1024),
                 "%s: render_prop_fine must be 0 (prop_fine) or in [2, 1024] (got %d)", src, c->render_prop_fine);
            NEED(c->prop_levels >= 1 && c->prop_levels <= 16, "%s: prop_levels must be in [1, 16] (got %d)", src,
                 c->prop_levels);
            NEED(c->prop_log2_size >= 8 && c->prop_log2_size <= 24, "%s: prop_log2_size must be in [8, 24] (got %d)",
                 src, c->prop_log2_size);
            NEED(c->prop_finest_res >= c->hash_base_res && c->prop_finest_res <= 1048576,
                 "%s: prop_finest_res must be in [hash_base_res, 1048576] (got %g, %g)", src, c->prop_finest_res,
                 c->hash_base_res);
            NEED(c->prop_hidden >= 1 && c->prop_hidden <= 64, "%s: prop_hidden must be in [1, 64] (got %d)", src,
                 c->prop_hidden);
            NEED(c->prop_padding > 0 && c->prop_padding <= 1, "%s: prop_padding must be in (0, 1] (got %g)", src,
                 c->prop_padding);
            NEED(c->interlevel_loss > 0, "%s: interlevel_loss must be > 0 with a proposal sampler (got %g)", src,
                 c->interlevel_loss);
        }
    } else {
        NEED(c->distortion_loss == 0, "%s: distortion_loss needs backbone = hash (got %g)", src, c->distortion_loss);
        NEED(c->prop_samples == 0, "%s: prop_samples needs backbone = hash (got %d)", src, c->prop_samples);
    }
    NEED(c->diff_loss >= 0 && c->diff_loss <= 100, "%s: diff_loss must be in [0, 100] (got %g)", src, c->diff_loss);
    NEED(c->diff_loss == 0 || c->N_rand >= 2, "%s: diff_loss needs N_rand >= 2 (pairs of pixels; got %d)", src,
         c->N_rand);
    NEED(c->diff_loss == 0 || strcmp(c->jitter_loss, "paired") != 0,
         "%s: diff_loss cannot be combined with jitter_loss paired", src);
    NEED(c->motion_rotation_only == 0 || c->motion_rotation_only == 1, "%s: motion_rotation_only must be 0 or 1 (got %d)",
         src, c->motion_rotation_only);
    NEED(c->shake_patches >= 0 && c->shake_patches <= 256, "%s: shake_patches must be in [0, 256] (got %d)", src,
         c->shake_patches);
    if (c->shake_patches > 0) {
        NEED(strcmp(c->kernel_type, "motion") == 0, "%s: shake_patches needs kernel_type motion (got %s)", src,
             c->kernel_type);
        NEED(c->N_importance == 0 || strcmp(c->backbone, "hash") == 0,
             "%s: shake_patches renders one pass: N_importance must be 0 on the mlp backbone (got %d)", src,
             c->N_importance);
        NEED(c->shake_patch_size >= 2 && c->shake_patch_size <= 256, "%s: shake_patch_size must be in [2, 256] (got %d)",
             src, c->shake_patch_size);
        NEED(c->shake_exposures >= 1 && c->shake_exposures <= 256, "%s: shake_exposures must be in [1, 256] (got %d)",
             src, c->shake_exposures);
        NEED(c->shake_gn_damping >= 0 && c->shake_gn_damping <= 1e30,
             "%s: shake_gn_damping must be >= 0 (0: the plain gradient; got %g)", src, c->shake_gn_damping);
        NEED(c->shake_cg_iters >= 1 && c->shake_cg_iters <= 1000, "%s: shake_cg_iters must be in [1, 1000] (got %d)", src,
             c->shake_cg_iters);
        NEED(c->shake_every >= 1 && c->shake_every <= 1000, "%s: shake_every must be in [1, 1000] (got %d)", src,
             c->shake_every);
        NEED(c->shake_start_at >= 0 && c->shake_start_at <= 1, "%s: shake_start_at must be in [0, 1] (got %g)", src,
             c->shake_start_at);
        NEED(c->shake_edge >= 0 && c->shake_edge <= 10, "%s: shake_edge must be in [0, 10] (0: off; got %g)", src,
             c->shake_edge);
        NEED(c->shake_edge_shape == 0 || c->shake_edge_shape == 1, "%s: shake_edge_shape must be 0 or 1 (got %d)",
             src, c->shake_edge_shape);
        NEED(c->shake_edge_end == 0 || (c->shake_edge_end > c->shake_start_at && c->shake_edge_end <= 1),
             "%s: shake_edge_end must be 0 (a constant mask) or in (shake_start_at, 1] (got %g, shake_start_at %g)", src,
             c->shake_edge_end, c->shake_start_at);
    }
    if (c->prop_samples == 0) {
        NEED(c->render_prop_samples == 0 && c->render_prop_fine == 0,
             "%s: render_prop_samples / render_prop_fine need the proposal sampler (prop_samples > 0; got %d, %d)", src,
             c->render_prop_samples, c->render_prop_fine);
    }
    if (strcmp(c->kernel_type, "motion") == 0) {
        NEED(c->motion_samples >= 1, "%s: motion_samples must be >= 1 (got %d)", src, c->motion_samples);
        NEED(c->motion_ctrl == 2 || (c->motion_ctrl >= 4 && c->motion_ctrl <= CONFIG_MOTION_CTRL_MAX),
             "%s: motion_ctrl must be 2 (linear) or 4 to %d (cubic B-spline of motion_ctrl - 3 segments) (got %d)", src,
             CONFIG_MOTION_CTRL_MAX, c->motion_ctrl);
        NEED(!c->motion_jitter || !config_jitter_paired(c) || c->motion_samples >= 2,
             "%s: jitter_loss paired needs motion_samples >= 2 (got %d)", src, c->motion_samples);
    }
    if (strcmp(c->kernel_type, "defocus") == 0) {
        NEED(c->defocus_samples >= 1, "%s: defocus_samples must be >= 1 (got %d)", src, c->defocus_samples);
        NEED(c->defocus_aperture_init >= 0 && isfinite(c->defocus_aperture_init),
             "%s: defocus_aperture_init must be >= 0 (got %g)", src, c->defocus_aperture_init);
        NEED(!config_jitter_paired(c) || c->defocus_samples >= 2,
             "%s: jitter_loss paired needs defocus_samples >= 2 (got %d)", src, c->defocus_samples);
    }
    if (strcmp(c->kernel_type, "motion") == 0 || strcmp(c->kernel_type, "defocus") == 0) {
        NEED(c->blur_lrate > 0 && isfinite(c->blur_lrate), "%s: blur_lrate must be positive (got %g)", src,
             c->blur_lrate);
        NEED(c->motion_anchor_lrate > 0 && isfinite(c->motion_anchor_lrate),
             "%s: motion_anchor_lrate must be positive (got %g)", src, c->motion_anchor_lrate);
        NEED(c->motion_refine_pose == 0 || c->motion_refine_pose == 1, "%s: motion_refine_pose must be 0 or 1 (got %d)",
             src, c->motion_refine_pose);
        NEED(c->motion_path_prior >= 0 && isfinite(c->motion_path_prior),
             "%s: motion_path_prior must be >= 0 (got %g)", src, c->motion_path_prior);
        NEED(c->motion_gauge_prior >= 0 && isfinite(c->motion_gauge_prior),
             "%s: motion_gauge_prior must be >= 0 (got %g)", src, c->motion_gauge_prior);
        NEED(c->motion_pose_prior >= 0 && isfinite(c->motion_pose_prior),
             "%s: motion_pose_prior must be >= 0 (got %g)", src, c->motion_pose_prior);
        NEED(c->blur_samples_late >= 0, "%s: blur_samples_late must be >= 0 (got %d)", src, c->blur_samples_late);
        NEED(c->blur_samples_late != 1 || !config_jitter_paired(c),
             "%s: jitter_loss paired needs blur_samples_late >= 2 (got 1)", src);
        NEED(c->blur_samples_late_at >= 0 && c->blur_samples_late_at <= 1,
             "%s: blur_samples_late_at must be in [0, 1] (got %g)", src, c->blur_samples_late_at);
    }
    if (strcmp(c->kernel_type, "deformablesparsekernel") == 0) {
        NEED(c->kernel_ptnum >= 1, "%s: kernel_ptnum must be >= 1 (got %d)", src, c->kernel_ptnum);
        NEED(c->kernel_hwindow > 0, "%s: kernel_hwindow must be positive (got %d)", src, c->kernel_hwindow);
        NEED(c->kernel_anchor_weight >= 0 && c->kernel_anchor_weight < 1,
             "%s: kernel_anchor_weight must be in [0, 1) (got %g)", src, c->kernel_anchor_weight);
        NEED(c->kernel_num_hidden >= 1 && c->kernel_num_hidden <= 8, "%s: kernel_num_hidden must be in [1, 8] (got %d)",
             src, c->kernel_num_hidden);
        NEED(c->kernel_num_wide > 0, "%s: kernel_num_wide must be positive (got %d)", src, c->kernel_num_wide);
        NEED(c->kernel_img_embed >= 0 && c->kernel_rand_embed >= 0 && c->kernel_spatial_embed >= 0 &&
                 c->kernel_depth_embed >= 0,
             "%s: kernel_img_embed, kernel_rand_embed, kernel_spatial_embed and kernel_depth_embed must be >= 0", src);
        NEED(c->kernel_random_hwindow >= 0, "%s: kernel_random_hwindow must be >= 0 (got %g)", src,
             c->kernel_random_hwindow);
        NEED(c->kernel_pattern_init_radius >= 0, "%s: kernel_pattern_init_radius must be >= 0 (got %g)", src,
             c->kernel_pattern_init_radius);
        NEED(c->kernel_align_weight >= 0, "%s: kernel_align_weight must be >= 0 (got %g)", src, c->kernel_align_weight);
        /* DSKnet.forward raises NotImplementedError for this combination. */
        NEED(!(strcmp(c->kernel_random_mode, "output") == 0 && c->kernel_random_hwindow > 0),
             "%s: kernel_random_mode = output is not implemented in the published code (with kernel_random_hwindow > 0)",
             src);
    }
    if (strcmp(c->kernel_type, "none") != 0) /* every blur model */
        NEED(c->kernel_start_iter >= 0, "%s: kernel_start_iter must be >= 0 (got %d)", src, c->kernel_start_iter);
    /* asked of a blur model it does nothing for: refused rather than ignored (the DSK's
     * kernel_* keys, kernel_anchor_weight included, are ignored by the other kernels, as
     * published, so that a config can switch kernel_type on the command line) */
    const int is_motion = strcmp(c->kernel_type, "motion") == 0, is_defocus = strcmp(c->kernel_type, "defocus") == 0;
    NEED(!c->motion_refine_pose || is_motion, "%s: motion_refine_pose needs kernel_type motion (got kernel_type %s)", src,
         c->kernel_type);
    NEED(!(c->motion_path_prior > 0) || is_motion, "%s: motion_path_prior needs kernel_type motion (got kernel_type %s)",
         src, c->kernel_type);
    NEED(!strcmp(c->motion_gauge, "anchor") || is_motion, "%s: motion_gauge %s needs kernel_type motion (got kernel_type %s)",
         src, c->motion_gauge, c->kernel_type);
    NEED(!(c->motion_gauge_prior > 0) || is_motion,
         "%s: motion_gauge_prior needs kernel_type motion (got kernel_type %s)", src, c->kernel_type);
    NEED(!(c->motion_gauge_prior > 0) || strcmp(c->motion_gauge, "centroid"),
         "%s: motion_gauge_prior is the soft form of motion_gauge centroid: give one of them", src);
    NEED(!c->motion_init[0] || is_motion, "%s: motion_init needs kernel_type motion (got kernel_type %s)", src,
         c->kernel_type);
    NEED(!config_jitter_paired(c) || (is_motion && c->motion_jitter) || is_defocus,
         "%s: jitter_loss paired needs kernel_type motion with motion_jitter, or defocus (got kernel_type %s%s)", src,
         c->kernel_type, is_motion ? " without motion_jitter" : "");
#undef NEED
    return 0;
}

/* ---- writing ---- */

/* The written form of a string value: bare, "..." or '...', whichever the
 * reader gives back unchanged (checked by parsing it as load does). Returns 0
 * and fills out, or -1 when no form reads back (e.g. a newline in the value). */
static int str_written_form(const char *v, char *out, size_t cap) {
    static const char *const fmt[] = {"%s", "\"%s\"", "'%s'"};
    for (const char *p = v; *p; p++)
        if ((unsigned char)*p < 32 && *p != '\t') return -1;
    for (int i = 0; i < 3; i++) {
        char line[CFG_STR + 16];
        int n = snprintf(out, cap, fmt[i], v);
        if (n < 0 || (size_t)n >= cap) return -1;
        snprintf(line, sizeof line, "k = %s", out);
        /* load_file strips each line first */
        char *s = line, *e = s + strlen(s);
        while (e > s && is_ws(e[-1])) *--e = 0;
        char *key, *value;
        int bare;
        if (split_line(s, &key, &value, &bare) == 0 && !bare && strcmp(value, v) == 0) return 0;
    }
    return -1;
}

static void write_str(FILE *f, const char *key, const char *v) {
    char buf[CFG_STR + 8];
    /* set_key refuses values with no written form, so this always succeeds */
    if (str_written_form(v, buf, sizeof buf) != 0) snprintf(buf, sizeof buf, "%s", v);
    fprintf(f, "%s = %s\n", key, buf);
}

static void write_double(FILE *f, const char *key, double v) {
    char buf[64];
    for (int prec = 15; prec <= 17; prec++) {
        snprintf(buf, sizeof buf, "%.*g", prec, v);
        if (strtod(buf, NULL) == v) break;
    }
    fprintf(f, "%s = %s\n", key, buf);
}

void config_write(const Config *c, FILE *f) {
    const char *base = (const char *)c;
    for (size_t i = 0; i < NKEYS; i++) {
        const Key *k = &KEYS[i];
        if (k->off < 0) continue; /* not stored: nothing to write */
        const void *p = base + k->off;
        switch (k->kind) {
        case K_INT: fprintf(f, "%s = %d\n", k->key, *(const int *)p); break;
        case K_LL: fprintf(f, "%s = %lld\n", k->key, *(const long long *)p); break;
        case K_DBL: write_double(f, k->key, *(const double *)p); break;
        case K_FLAG: fprintf(f, "%s = %s\n", k->key, *(const int *)p ? "True" : "False"); break;
        case K_STR: write_str(f, k->key, (const char *)p); break;
        }
    }
}
