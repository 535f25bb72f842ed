#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../core/cmp.h"
#include "../data/blender.h"
#include "../data/scene_folder.h"
#include "../data/llff.h"
#include "../eval/blur.h"
#include "args.h"
#include "commands.h"

/* s as one shell word, for the commands it prints: as is when it holds only
 * safe characters, else in single quotes (a ' as '\'') */
static const char *shell_word(const char *s, char *out, size_t cap) {
    if (*s && strspn(s, "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_./-:+=,@%") == strlen(s))
        return s;
    size_t n = 0;
    if (n < cap) out[n++] = '\'';
    for (; *s && n + 5 < cap; s++) {
        if (*s == '\'') {
            memcpy(out + n, "'\\''", 4);
            n += 4;
        } else {
            out[n++] = *s;
        }
    }
    if (n + 1 < cap) out[n++] = '\'';
    out[n < cap ? n : cap - 1] = 0;
    return out;
}

static int is_dir(const char *dir, const char *sub) {
    char p[4200];
    snprintf(p, sizeof p, "%s/%s", dir, sub);
    return fs_is_dir(p);
}


/* Views whose estimate is below this fraction of a reference are marked. The
 * reference is the median of the sharp views (those within 2x of the sharpest)
 * when there are 2 or more of them and they are clearly sharper than the
 * scene's median (1.5x, as suggest_kernel's contrast): scenes of blurry photos
 * with a few sharp held-out ones (fern_shake: 3 sharp views 35x the median,
 * the median a blurry view) then mark their blurry views, as the median alone
 * marked none. Otherwise the reference is the scene's median, so a mostly
 * sharp scene marks its few blurry views. On room1/motion (images_2) the 5
 * sharp views score 500-580 and the blurry ones 45-320. */
#define BLUR_MARK_RATIO 0.5

/* Which kernel_type to try, from the blur estimates v (n) and their median:
 * the blurrier half of the views against the sharp ones, the views within 2x
 * of the sharpest (a "sharpest quarter" held blurry views where only every
 * 8th view is sharp: room1 at full size, fern_shake). Camera shake leaves the
 * blurry views' gradients more directional (dir) than the sharp views', defocus
 * less. Median dir, blurrier half against the sharp views: room1 images_1 motion
 * 0.37 / 0.29, defocus 0.13 / 0.29; images_2 motion 0.42 / 0.21, defocus
 * 0.18 / 0.21; fern with rotational shake (tools/shake_photos.py) 0.27 / 0.11;
 * fern (sharp photos) 0.14 / 0.14. */
/* scene_args: the datadir and factor to train on it (LLFF; NULL for Blender
 * scenes, which the LLFF configs do not fit: no settings line) */
static void suggest_kernel(const Scene *s, const double *v, double med, const char *scene_args) {
    double *dir_blur = malloc(sizeof(double) * s->n), *dir_sharp = malloc(sizeof(double) * s->n);
    double *lap_sharp = malloc(sizeof(double) * s->n);
    if (!dir_blur || !dir_sharp || !lap_sharp) {
        free(dir_blur), free(dir_sharp), free(lap_sharp);
        return;
    }
    const size_t npix = (size_t)s->W * (size_t)s->H;
    double vmax = 0;
    for (int i = 0; i < s->n; i++) vmax = v[i] > vmax ? v[i] : vmax;
    int nb = 0, ns = 0;
    for (int i = 0; i < s->n; i++) {
        double d = blur_directionality(s->images + (size_t)i * npix * 3, s->W, s->H);
        if (v[i] < med) dir_blur[nb++] = d;
        if (v[i] >= 0.5 * vmax) lap_sharp[ns] = v[i], dir_sharp[ns++] = d;
    }
    if (nb == 0 || ns == 0) {
        printf("suggest    too few views to tell\n");
    } else {
        const double contrast = med > 0 ? dn_percentile(lap_sharp, ns, 50) / med : 1;
        double db = dn_percentile(dir_blur, nb, 50), ds = dn_percentile(dir_sharp, ns, 50);
        const char *k, *why;
        if (contrast >= 1.5 && db > 1.1 * ds) {
            k = "motion";
            why = "the blurrier views' gradients are more directional than the sharp views' (camera shake)";
        } else if (contrast >= 1.5) {
            k = "defocus";
            why = "some views are much blurrier than others, alike in every direction";
        } else if (db > 0.35) {
            k = "motion";
            why = "the views are equally sharp, but their gradients are strongly directional";
        } else {
            k = "none";
            why = "the views are about equally sharp; if they are all blurry, try deformablesparsekernel";
        }
        printf("suggest    kernel_type = %s: %s (dir %.2f in the blurrier half, %.2f in the %d sharp views; "
               "those %.1fx the median lap_var)\n",
               k, why, db, ds, ns, contrast);
        /* the settings that README's "Which blur model to choose" gives for it */
        if (scene_args && !strcmp(k, "motion"))
            printf("settings   --config configs/room1_motion.txt %s --kernel_type motion --motion_samples 4 "
                   "--motion_jitter; hand-held photos (shake that mostly turns the camera): --config "
                   "configs/handheld_shake.txt %s\n",
                   scene_args, scene_args);
        else if (scene_args && !strcmp(k, "defocus"))
            printf("settings   --config configs/room1_defocus.txt %s --kernel_type defocus\n", scene_args);
    }
    free(dir_blur), free(dir_sharp), free(lap_sharp);
}

/* Per-view blur estimate (variance of the Laplacian), ranked against the median. */
static int print_blur(const Scene *s, const char *scene_args) {
    double *v = malloc(sizeof(double) * (size_t)s->n * 2);
    char *is_test = calloc((size_t)s->n, 1);
    if (!v || !is_test) {
        free(v);
        free(is_test);
        fprintf(stderr, "deblur-nerf info: out of memory\n");
        return 1;
    }
    for (int i = 0; i < s->n_test; i++) is_test[s->i_test[i]] = 1;
    size_t npix = (size_t)s->W * (size_t)s->H;
    for (int i = 0; i < s->n; i++) {
        v[i] = blur_laplacian_var(s->images + (size_t)i * npix * 3, s->W, s->H);
        if (v[i] < 0) {
            free(v);
            free(is_test);
            fprintf(stderr, "deblur-nerf info: out of memory\n");
            return 1;
        }
        v[s->n + i] = v[i];
    }
    double med = dn_percentile(v + s->n, s->n, 50);
    int sharpest = 0, blurriest = 0, marked = 0, ns = 0;
    for (int i = 1; i < s->n; i++) {
        if (v[i] > v[sharpest]) sharpest = i;
        if (v[i] < v[blurriest]) blurriest = i;
    }
    /* the sharp views' median: their values go into v's second half, free once the scene's median is taken */
    for (int i = 0; i < s->n; i++)
        if (v[i] >= 0.5 * v[sharpest]) v[s->n + ns++] = v[i];
    const double sharp_med = ns > 0 ? dn_percentile(v + s->n, ns, 50) : 0;
    const int by_sharp = ns >= 2 && med > 0 && sharp_med >= 1.5 * med;
    const double ref = by_sharp ? sharp_med : med;
    printf("blur       variance of the Laplacian of the gray image (higher = sharper), median %.2f\n", med);
    printf("  %-4s %-24s %-5s %12s %8s %6s\n", "view", "image", "split", "lap_var", "/median", "dir");
    for (int i = 0; i < s->n; i++) {
        double r = med > 0 ? v[i] / med : 1;
        int mark = ref > 0 && v[i] < BLUR_MARK_RATIO * ref;
        marked += mark;
        printf("  %-4d %-24s %-5s %12.2f %8.3f %6.3f%s\n", i, s->names[i], is_test[i] ? "test" : "train", v[i], r,
               blur_directionality(s->images + (size_t)i * npix * 3, s->W, s->H), mark ? "  likely blurry" : "");
    }
    char refs[96];
    if (by_sharp)
        snprintf(refs, sizeof refs, "the median of the %d sharp views, %.2f", ns, sharp_med);
    else
        snprintf(refs, sizeof refs, "median");
    printf("blur       %d of %d views marked likely blurry (< %.2f x %s); sharpest view %d (%.2f), blurriest view "
           "%d (%.2f)\n",
           marked, s->n, BLUR_MARK_RATIO, refs, sharpest, v[sharpest], blurriest, v[blurriest]);
    suggest_kernel(s, v, med, scene_args);
    free(v);
    free(is_test);
    return 0;
}

int cmd_info(int argc, char **argv) {
    Config c;
    DnErr err;
    int bare = argc >= 3 && strncmp(argv[2], "--", 2) != 0;
    int rc;
    if (bare) {
        /* info DATADIR [--key value ...]: as if --expname info --datadir DATADIR */
        char **av = malloc(sizeof(char *) * (size_t)(argc + 3));
        if (!av) return 1;
        av[0] = argv[0];
        av[1] = argv[1];
        av[2] = "--expname";
        av[3] = "info";
        av[4] = "--datadir";
        for (int i = 2; i < argc; i++) av[i + 3] = argv[i];
        rc = parse_config_args(argc + 3, av, 2, &c, NULL, NULL, NULL, NULL, &err);
        free(av);
    } else {
        rc = parse_config_args(argc, argv, 2, &c, NULL, NULL, NULL, NULL, &err);
    }
    if (rc != 0) {
        fprintf(stderr, "deblur-nerf info: %s\n", err.msg);
        return 2;
    }
    if (bare && c.factor == 0 && !is_dir(c.datadir, "images")) {
        /* no --factor and no images/: take the one images_<N>/ there is */
        int found = 0, n = 0;
        for (int f = 2; f <= 64; f++) {
            char sub[32];
            snprintf(sub, sizeof sub, "images_%d", f);
            if (is_dir(c.datadir, sub)) found = f, n++;
        }
        if (n == 1) c.factor = found;
    }
    Scene s;
    if (!strcmp(c.dataset_type, "blender") || blender_is_scene(c.datadir)) {
        BlenderOptions bo = {c.half_res, c.white_bkgd, c.testskip, c.llffhold > 0 ? c.llffhold : 8, 1};
        if (blender_load(c.datadir, &bo, &s, &err) != 0) {
            fprintf(stderr, "deblur-nerf info: %s\n", err.msg);
            return 2;
        }
        printf("scene      %s (%s, no NDC)\n", c.datadir, s.format);
        printf("views      %d, %dx%d, fx %.3f fy %.3f cx %.2f cy %.2f px\n", s.n, s.W, s.H, s.fx, s.fy, s.cx, s.cy);
        if (s.near >= 0) printf("near/far   %.4f .. %.4f\n", s.near, s.far);
        printf("test views %d, train %d views\n", s.n_test, s.n_train);
        int rcb = print_blur(&s, NULL);
        scene_free(&s);
        return rcb;
    }
    LlffOptions lo = {c.factor, c.llffhold > 0 ? c.llffhold : 8, c.render_focuspoint_scale, c.render_radius_scale, 1,
                      c.spherify};
    if (llff_load(c.datadir, &lo, &s, &err) != 0) {
        fprintf(stderr, "deblur-nerf info: %s\n", err.msg);
        return 2;
    }
    double bmin = INFINITY, bmax = -INFINITY;
    for (int i = 0; i < 2 * s.n; i++) {
        if (s.bds[i] < bmin) bmin = s.bds[i];
        if (s.bds[i] > bmax) bmax = s.bds[i];
    }
    printf("scene      %s (LLFF, factor %d)\n", c.datadir, c.factor);
    printf("views      %d, %dx%d, focal %.3f px\n", s.n, s.W, s.H, s.focal);
    printf("bounds     %.4f .. %.4f (after rescaling)\n", bmin, bmax);
    int nv;
    double nratio;
    char qd[4 * CFG_STR + 3]; /* the datadir as a shell word */
    if (llff_near_outlier(&s, &nv, &nratio))
        printf("bounds     view %d's near bound is %.2f x the median view's; the smallest sets the NDC scale, so the "
               "scene fills only the far end of its depth range (a stray 3-D point?). A COLMAP model converted by "
               "LLFF's imgs2poses.py or an older deblur-nerf: `deblur-nerf colmap --convert SPARSE_DIR %s` leaves out "
               "the 2-view points (in views that 20 or more 3-view points see)\n",
               nv, nratio, shell_word(c.datadir, qd, sizeof qd));
    printf("test views");
    for (int i = 0; i < s.n_test; i++) printf(" %d", s.i_test[i]);
    printf("  (llffhold %d)\ntrain      %d views\n", lo.llffhold, s.n_train);
    char scene_args[sizeof qd + 64];
    snprintf(scene_args, sizeof scene_args, "--datadir %s --factor %d", shell_word(c.datadir, qd, sizeof qd), c.factor);
    int rc2 = print_blur(&s, scene_args);
    scene_free(&s);
    return rc2;
}
