/* The blur-model interface: dispatch by kind, the plain model and the
 * published DSK behind it. The motion and defocus models are in
 * blur_motion.c and blur_defocus.c. */
#include "blur.h"
#include <string.h>
#include "../core/rng.h"
#include "../render/rays.h"

const BlurModel blur_none = {BLUR_NONE, NULL, {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, NULL, 0}, {0, 0, 0, 0, 0, 0, 0}, 0, 0, 0, 0, 0, 0};

/* in blur_motion.c / blur_defocus.c */
void motion_register(MotionBlur *mb, ParamSet *ps);
void motion_forward(const MotionBlur *mb, const real *P, const BlurBatch *b, const BlurRng *rng, real *act,
                    real *rays, real *weight);
void motion_backward(const MotionBlur *mb, const real *P, real *G, const BlurBatch *b, const real *act,
                     const real *drays, real aux_weight);
double motion_path_prior(const MotionBlur *mb, const real *P, real *G, real weight);
double motion_aux(const MotionBlur *mb, const real *P, real *G, real weight);
void defocus_register(DefocusBlur *db, ParamSet *ps);
void defocus_init(const DefocusBlur *db, real *P);
void defocus_forward(const DefocusBlur *db, const real *P, const BlurBatch *b, const BlurRng *rng, real *act,
                     real *rays, real *weight);
void defocus_backward(const DefocusBlur *db, const real *P, real *G, const BlurBatch *b, const real *act,
                      const real *drays);

void blur_register(BlurModel *b, ParamSet *ps) {
    if (b->kind == BLUR_MOTION) motion_register(&b->motion, ps);
    if (b->kind == BLUR_DEFOCUS) defocus_register(&b->defocus, ps);
}

void blur_init(const BlurModel *b, real *P) {
    if (b->kind == BLUR_MOTION) {
        const MotionBlur *mb = &b->motion;
        memset(P + mb->off, 0, sizeof(real) * (size_t)mb->num_img * mb->ctrl * 6); /* no motion */
        if (mb->anchor == MOTION_ANCHOR_LEARN) /* logit 0: the given pose in the middle of the exposure */
            memset(P + mb->off_anchor, 0, sizeof(real) * (size_t)mb->num_img);
        if (mb->refine) memset(P + mb->off_pose, 0, sizeof(real) * (size_t)mb->num_img * 6); /* the given pose */
    }
    if (b->kind == BLUR_DEFOCUS) defocus_init(&b->defocus, P);
}

int blur_rays_per_pixel(const BlurModel *b) {
    switch (b->kind) {
    case BLUR_DSK: return b->dsk->num_pt;
    case BLUR_MOTION: return b->motion.samples;
    case BLUR_DEFOCUS: return b->defocus.samples;
    default: return 1;
    }
}

int blur_rays_per_pixel_max(const BlurModel *b) {
    const int n = blur_rays_per_pixel(b);
    if (b->kind != BLUR_MOTION && b->kind != BLUR_DEFOCUS) return n;
    const int lo = b->samples_base > 0 ? b->samples_base : n, hi = b->samples_late > lo ? b->samples_late : lo;
    return n > hi ? n : hi;
}

int blur_set_progress(BlurModel *b, double p) {
    if ((b->kind != BLUR_MOTION && b->kind != BLUR_DEFOCUS) || b->samples_late <= 0 || b->samples_base <= 0) return 0;
    const int want = p >= b->late_at ? b->samples_late : b->samples_base;
    int *n = b->kind == BLUR_MOTION ? &b->motion.samples : &b->defocus.samples;
    if (*n == want) return 0;
    *n = want;
    return 1;
}

size_t blur_act_floats(const BlurModel *b, int B) {
    switch (b->kind) {
    case BLUR_DSK: return dsk_act_floats(b->dsk, B) + (size_t)B * b->dsk->num_pt * 2; /* + the jitter */
    case BLUR_DEFOCUS: return 1 + 4 * (size_t)B; /* the pair split; per pixel two pattern angles, two radial jitters */
    case BLUR_MOTION: return 1 + 2 * (size_t)B;  /* the pair split, two exposure-time jitters per pixel */
    default: return 1;
    }
}

int blur_pair_split(const BlurModel *b, const real *act) {
    return b->kind == BLUR_MOTION || b->kind == BLUR_DEFOCUS ? (int)act[0] : 0;
}

int blur_needs_ray_grad(const BlurModel *b) { return b->kind != BLUR_NONE; }

static void none_forward(const BlurBatch *b, real *rays, real *weight) {
    for (int i = 0; i < b->B; i++) {
        real o[3], d[3];
        ray_for_pixel(b->poses + (size_t)b->img_idx[i] * 12, b->K, b->rays_x[i], b->rays_y[i], o, d);
        for (int c = 0; c < 3; c++) {
            rays[6 * i + 2 * c] = o[c];
            rays[6 * i + 2 * c + 1] = d[c];
        }
        weight[i] = 1;
    }
}

void blur_forward(const BlurModel *b, const real *P, const BlurBatch *batch, const BlurRng *rng, real *act,
                  real *rays, real *weight, real *aux) {
    *aux = 0;
    switch (b->kind) {
    case BLUR_NONE: none_forward(batch, rays, weight); break;
    case BLUR_DSK: {
        const Dsk *d = b->dsk;
        real *jit = NULL;
        if (rng && rng->on && d->random_hwindow > 0) {
            /* the published input jitter (kernel_random_hwindow), drawn per step */
            jit = act + dsk_act_floats(d, batch->B);
            for (size_t i = 0; i < (size_t)batch->B * d->num_pt * 2; i++)
                jit[i] = (real)rng_normal(rng->seed, RNG_STREAM_JITTER + rng->step, i);
        }
        dsk_forward(d, P, batch, jit, act, rays, weight, aux);
        break;
    }
    case BLUR_MOTION:
        motion_forward(&b->motion, P, batch, rng, act, rays, weight);
        *aux = (real)motion_aux(&b->motion, P, NULL, 0);
        break;
    case BLUR_DEFOCUS: defocus_forward(&b->defocus, P, batch, rng, act, rays, weight); break;
    }
}

double blur_aux_weight(const BlurModel *b, long long iter) {
    if (b->kind == BLUR_MOTION) return b->motion.prior_w > 0 || b->motion.gauge_w > 0 ? 1 : 0; /* weighted in motion_aux */
    if (b->kind != BLUR_DSK || !(b->align_weight > 0)) return 0;
    return b->align_start_iter <= iter && iter <= b->align_end_iter ? b->align_weight : 0;
}

void blur_backward(const BlurModel *b, const real *P, real *G, const BlurBatch *batch, const real *act,
                   const real *drays, const real *dweight, real aux_weight) {
    switch (b->kind) {
    case BLUR_DSK: dsk_backward(b->dsk, P, G, batch, act, drays, dweight, aux_weight); break;
    case BLUR_MOTION: motion_backward(&b->motion, P, G, batch, act, drays, aux_weight); break;
    case BLUR_DEFOCUS: defocus_backward(&b->defocus, P, G, batch, act, drays); break;
    default: break;
    }
}
