#include "render_train.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include "../core/clock.h"
#include "../data/scene_folder.h"
#include "../eval/image_list.h"
#include "../eval/metrics.h"
#include "../eval/shift.h"
#include "../io/image.h"
#include "signals.h"

#define SHIFT_MAX_PX 3.0 /* the drift seen so far is up to 2 px */

/* The ground truth of every view, checked before anything is rendered: one
 * image per view (sorted names), each readable and of the views' size. gt: n x
 * H x W x 3; names: the gt file names (owned by list). */
static int load_ground_truth(const Experiment *e, const char *gt_dir, ImageList *list, float **gt, DnErr *err) {
    const Scene *s = &e->scene;
    const int H = s->H, W = s->W;
    const size_t np = (size_t)H * W;
    *gt = NULL;
    struct stat st;
    if (stat(gt_dir, &st) != 0) return dn_fail(err, "--gt %s: %s", gt_dir, strerror(errno)), RENDER_TRAIN_BAD_INPUT;
    if (!S_ISDIR(st.st_mode)) return dn_fail(err, "--gt %s: not a directory", gt_dir), RENDER_TRAIN_BAD_INPUT;
    if (image_list(gt_dir, list, err) != 0) return RENDER_TRAIN_BAD_INPUT;
    if (list->n != s->n) {
        dn_fail(err, "--gt %s: %d png/jpg images, but the scene (%s) has %d views: one sharp image per view is needed, "
                "paired by sorted name", gt_dir, list->n, e->cfg.datadir, s->n);
        image_list_free(list);
        return RENDER_TRAIN_BAD_INPUT;
    }
    if (W < 7 || H < 7) {
        image_list_free(list);
        return dn_fail(err, "the views are %dx%d, smaller than the 7x7 SSIM window", W, H), RENDER_TRAIN_BAD_INPUT;
    }
    float *all = malloc(sizeof(float) * 3 * np * (size_t)s->n);
    if (!all) {
        image_list_free(list);
        return dn_fail(err, "out of memory for %d ground-truth images", s->n);
    }
    for (int v = 0; v < s->n; v++) {
        char path[4200];
        snprintf(path, sizeof path, "%s/%s", gt_dir, list->names[v]);
        float *img = NULL;
        int w = 0, h = 0;
        int bad = image_load(path, 0, &img, &w, &h, err) != 0;
        if (!bad && (w != W || h != H)) {
            dn_fail(err, "%s is %dx%d but the views are %dx%d (factor %d: the ground truth of the same size, "
                    "e.g. images_%d)", path, w, h, W, H, e->cfg.factor, e->cfg.factor > 0 ? e->cfg.factor : 1);
            bad = 1;
        }
        if (bad) {
            free(img);
            free(all);
            image_list_free(list);
            return RENDER_TRAIN_BAD_INPUT;
        }
        memcpy(all + (size_t)v * 3 * np, img, sizeof(float) * 3 * np);
        free(img);
    }
    *gt = all;
    return 0;
}

static int is_test_view(const Scene *s, int v) {
    for (int i = 0; i < s->n_test; i++)
        if (s->i_test[i] == v) return 1;
    return 0;
}

/* A csv field: quoted when it holds a comma, quote or newline. */
static void csv_field(FILE *f, const char *s) {
    if (!strpbrk(s, ",\"\n\r")) {
        fputs(s, f);
        return;
    }
    fputc('"', f);
    for (; *s; s++) {
        if (*s == '"') fputc('"', f);
        fputc(*s, f);
    }
    fputc('"', f);
}

int experiment_render_train(Experiment *e, long long iter, const char *gt_dir, char *outdir, size_t cap,
                            TrainViewMeans *means, DnErr *err) {
    const Scene *s = &e->scene;
    const int H = s->H, W = s->W;
    const size_t np = (size_t)H * W;
    ImageList list = {NULL, 0};
    float *gt = NULL;
    if (gt_dir) {
        int rc = load_ground_truth(e, gt_dir, &list, &gt, err);
        if (rc != 0) return rc;
    }
    char dir[2600], tmp[2700], old[2700], path[2800];
    snprintf(dir, sizeof dir, "%s/trainset_%06lld", e->dir, iter);
    snprintf(tmp, sizeof tmp, "%s.tmp", dir);
    snprintf(old, sizeof old, "%s.old", dir);
    if (outdir && cap) snprintf(outdir, cap, "%s", dir);
    /* the views: training ones, or all with ground truth */
    int *views = malloc(sizeof(int) * (size_t)(s->n > 0 ? s->n : 1));
    float *rgb = malloc(sizeof(float) * 3 * np);
    double *psnr = malloc(sizeof(double) * (size_t)(s->n > 0 ? s->n : 1)), *ssim = malloc(sizeof(double) * (size_t)(s->n > 0 ? s->n : 1));
    ShiftFit *sh = malloc(sizeof(ShiftFit) * (size_t)(s->n > 0 ? s->n : 1));
    int rc = 0, nv = 0;
    if (!views || !rgb || !psnr || !ssim || !sh) rc = dn_fail(err, "out of memory for rendering");
    for (int v = 0; rc == 0 && v < s->n; v++)
        if (gt || !is_test_view(s, v)) views[nv++] = v;
    if (rc == 0 && nv == 0 && experiment_need_train_views(e, err) != 0) rc = RENDER_TRAIN_BAD_INPUT;
    if (rc == 0) {
        fs_rm_rf(tmp); /* left by a run that was killed */
        if (make_dirs(tmp, err) != 0) rc = RENDER_TRAIN_BAD_INPUT; /* exit 2, as every render's output folder */
    }
    if (rc == 0) {
        if (gt)
            printf("  %4s  %-20s %-5s %9s %7s %15s %9s\n", "view", "name", "split", "PSNR", "SSIM", "best shift px",
                   "gain dB");
        fflush(stdout);
    }
    const double t0 = dn_wall_s();
    for (int k = 0; rc == 0 && k < nv; k++) {
        const int v = views[k];
        int r = experiment_render_views(e, s->poses + 12 * (size_t)v, 1, NULL, 0, rgb, 1, err);
        if (r == EXPERIMENT_INTERRUPTED) {
            int sig = train_signals_pending();
            dn_fail(err, "interrupted by %s after %d of %d views: nothing kept (%s not written)",
                    train_signals_name(sig), k, nv, dir);
            rc = EXPERIMENT_INTERRUPTED;
            break;
        }
        if (r != 0) {
            rc = -1;
            break;
        }
        snprintf(path, sizeof path, "%s/%03d.png", tmp, v);
        if (image_save_png(path, rgb, W, H, err) != 0) {
            rc = -1;
            break;
        }
        if (gt) {
            ImageMetrics m;
            /* as the test views: compute_img_metric(render, target), the render sets the PSNR range */
            image_metrics(rgb, gt + (size_t)v * 3 * np, W, H, &m);
            psnr[k] = m.psnr;
            ssim[k] = m.ssim;
            /* a view whose field sits shifted (a blur model that drifted with it) */
            image_best_shift(gt + (size_t)v * 3 * np, rgb, W, H, SHIFT_MAX_PX, &sh[k]);
            char sbuf[32];
            snprintf(sbuf, sizeof sbuf, "%+.2f %+.2f", sh[k].dx, sh[k].dy);
            printf("  %4d  %-20s %-5s %9.3f %7.4f %15s %9.3f", v, s->names[v], is_test_view(s, v) ? "test" : "train",
                   m.psnr, m.ssim, sbuf, sh[k].psnr - sh[k].psnr0);
            if (strcmp(s->names[v], list.names[v])) printf("   (gt %s)", list.names[v]);
            printf("\n");
            fflush(stdout);
        } else {
            fprintf(stderr, "  rendered view %d (%d/%d)\n", v, k + 1, nv);
        }
    }
    const double t1 = dn_wall_s();
    TrainViewMeans mv = {0, 0, 0, 0, 0, 0};
    if (rc == 0 && gt) {
        double gain[2] = {0, 0}, slen[2] = {0, 0};
        for (int k = 0; k < nv; k++) {
            const int te = is_test_view(s, views[k]);
            gain[te] += sh[k].psnr - sh[k].psnr0;
            slen[te] += hypot(sh[k].dx, sh[k].dy);
            if (te) {
                mv.n_test++;
                mv.test_psnr += psnr[k];
                mv.test_ssim += ssim[k];
            } else {
                mv.n_train++;
                mv.train_psnr += psnr[k];
                mv.train_ssim += ssim[k];
            }
        }
        if (mv.n_train) mv.train_psnr /= mv.n_train, mv.train_ssim /= mv.n_train;
        if (mv.n_test) mv.test_psnr /= mv.n_test, mv.test_ssim /= mv.n_test;
        char lab[64];
        snprintf(lab, sizeof lab, "train mean (%d views)", mv.n_train);
        printf("  %-32s %9.3f %7.4f\n", lab, mv.train_psnr, mv.train_ssim);
        if (mv.n_test) {
            snprintf(lab, sizeof lab, "test mean (%d views)", mv.n_test);
            printf("  %-32s %9.3f %7.4f\n", lab, mv.test_psnr, mv.test_ssim);
        } else {
            printf("  %-32s %9s %7s   (llffhold 0: no held-out views)\n", "test mean (0 views)", "n/a", "n/a");
        }
        printf("  (ground truth: %s, paired by sorted name; LPIPS: not computed, needs pretrained AlexNet weights)\n",
               gt_dir);
        /* the shift columns: the translation (within SHIFT_MAX_PX) that registers the
         * render best with its ground truth, and the PSNR it adds (on the interior) */
        printf("  best shift: mean %.2f px (train), %.2f px (test); it would add %.2f dB (train), %.2f dB (test)\n",
               mv.n_train ? slen[0] / mv.n_train : 0, mv.n_test ? slen[1] / mv.n_test : 0,
               mv.n_train ? gain[0] / mv.n_train : 0, mv.n_test ? gain[1] / mv.n_test : 0);
        snprintf(path, sizeof path, "%s/metrics.csv", tmp);
        FILE *f = fopen(path, "w");
        if (!f) {
            rc = dn_fail(err, "%s: cannot write: %s", path, strerror(errno));
        } else {
            int bad = fprintf(f, "view,name,split,psnr,ssim,shift_x,shift_y,shift_gain_db\n") < 0;
            for (int k = 0; k < nv; k++) {
                fprintf(f, "%d,", views[k]);
                csv_field(f, s->names[views[k]]);
                bad |= fprintf(f, ",%s,%.6f,%.6f,%.3f,%.3f,%.6f\n", is_test_view(s, views[k]) ? "test" : "train",
                               psnr[k], ssim[k], sh[k].dx, sh[k].dy, sh[k].psnr - sh[k].psnr0) < 0;
            }
            bad |= ferror(f);
            if (fclose(f) != 0 || bad) rc = dn_fail(err, "%s: cannot write: %s", path, strerror(errno));
        }
    }
    /* into place: an older folder of the same iteration is moved aside first */
    if (rc == 0) {
        fs_rm_rf(old);
        int had = fs_exists(dir);
        if (had && rename(dir, old) != 0)
            rc = dn_fail(err, "%s: cannot replace the older folder: %s", dir, strerror(errno));
        else if (rename(tmp, dir) != 0) {
            rc = dn_fail(err, "%s: cannot rename %s into place: %s", dir, tmp, strerror(errno));
            if (had) rename(old, dir);
        } else if (had) {
            fs_rm_rf(old);
        }
    }
    if (rc != 0) fs_rm_rf(tmp);
    else if (!gt)
        printf("  %d training views in %.1f s (no --gt: no metrics)\n", nv, t1 - t0);
    if (rc == 0 && means) *means = mv;
    free(views);
    free(rgb);
    free(psnr);
    free(ssim);
    free(sh);
    free(gt);
    image_list_free(&list);
    return rc;
}
