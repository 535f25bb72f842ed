#include "experiment.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <cJSON.h>
#include "../eval/metrics.h"
#include "../io/image.h"
#include "../render/render_image.h"

int make_dirs(const char *path, DnErr *err) {
    char tmp[2048];
    snprintf(tmp, sizeof tmp, "%s", path);
    for (char *p = tmp + 1; *p; p++) {
        if (*p != '/') continue;
        *p = 0;
        if (mkdir(tmp, 0755) != 0 && errno != EEXIST) return dn_fail(err, "%s: cannot create directory: %s", tmp, strerror(errno));
        *p = '/';
    }
    if (mkdir(tmp, 0755) != 0 && errno != EEXIST) return dn_fail(err, "%s: cannot create directory: %s", tmp, strerror(errno));
    return 0;
}

int experiment_open(Experiment *e, const Config *c, int load_images, DnErr *err) {
    memset(e, 0, sizeof *e);
    e->cfg = *c;
    LlffOptions lo = {c->factor, c->llffhold, c->render_focuspoint_scale, c->render_radius_scale, load_images};
    if (llff_load(c->datadir, &lo, &e->scene, err) != 0) return -1;
    const Scene *s = &e->scene;
    double near = 0, far = 1;
    if (c->no_ndc) {
        double mn = INFINITY, mx = -INFINITY;
        for (int i = 0; i < 2 * s->n; i++) {
            if (s->bds[i] < mn) mn = s->bds[i];
            if (s->bds[i] > mx) mx = s->bds[i];
        }
        near = 0.9 * mn;
        far = mx;
    }
    ModelScene ms = {s->n, s->H, s->W, s->focal, near, far};
    if (model_build(&e->model, c, &ms, err) != 0) return -1;
    e->poses = malloc(sizeof(real) * 12 * s->n);
    if (!e->poses) return dn_fail(err, "out of memory");
    for (int i = 0; i < 12 * s->n; i++) e->poses[i] = (real)s->poses[i];
    double K[9] = {s->focal, 0, 0.5 * s->W, 0, s->focal, 0.5 * s->H, 0, 0, 1};
    memcpy(e->K, K, sizeof K);
    snprintf(e->dir, sizeof e->dir, "%s/%s", c->basedir, c->expname);
    return 0;
}

void experiment_close(Experiment *e) {
    model_free(&e->model);
    scene_free(&e->scene);
    free(e->poses);
    e->poses = NULL;
}

Cameras experiment_cameras(const Experiment *e) {
    Cameras c;
    c.poses = e->poses;
    c.H = e->scene.H;
    c.W = e->scene.W;
    memcpy(c.K, e->K, sizeof c.K);
    return c;
}

int experiment_render_views(Experiment *e, const double *poses, int n, const char *outdir, int save_depth,
                            float *rgb_out, int quiet, DnErr *err) {
    const int H = e->scene.H, W = e->scene.W;
    if (outdir && make_dirs(outdir, err) != 0) return -1;
    RenderSetup rs = model_test_setup(&e->model);
    RenderWork work;
    if (render_work_alloc(&work, &rs, 256, 0) != 0) return dn_fail(err, "out of memory for rendering");
    float *rgb = malloc(sizeof(float) * 3 * H * W), *depth = malloc(sizeof(float) * H * W);
    int rc = 0;
    if (!rgb || !depth) rc = dn_fail(err, "out of memory for rendering");
    for (int v = 0; v < n && rc == 0; v++) {
        real c2w[12];
        for (int i = 0; i < 12; i++) c2w[i] = (real)poses[12 * v + i];
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        render_image(&rs, &e->model.tm, e->model.ps.data, &work, c2w, e->K, H, W, rgb, depth);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        if (rgb_out) memcpy(rgb_out + (size_t)v * 3 * H * W, rgb, sizeof(float) * 3 * H * W);
        if (outdir) {
            char path[2600];
            snprintf(path, sizeof path, "%s/%03d.png", outdir, v);
            if (image_save_png(path, rgb, W, H, err) != 0) rc = -1;
            if (rc == 0 && save_depth) {
                /* NDC depth in [0,1]: near is bright */
                for (int i = 0; i < H * W; i++) depth[i] = 1.0f - depth[i];
                snprintf(path, sizeof path, "%s/%03d_depth.png", outdir, v);
                if (image_save_png_gray(path, depth, W, H, err) != 0) rc = -1;
            }
        }
        if (!quiet)
            fprintf(stderr, "  rendered view %d/%d in %.2f s\n", v + 1, n,
                    (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec));
    }
    free(rgb);
    free(depth);
    render_work_free(&work);
    return rc;
}

int experiment_eval_test(Experiment *e, long long iter, const char *outdir, double *mean_psnr, double *mean_ssim,
                         DnErr *err) {
    const Scene *s = &e->scene;
    const int H = s->H, W = s->W, nt = s->n_test;
    if (nt == 0) return dn_fail(err, "%s: no held-out views (llffhold = 0)", e->cfg.datadir);
    double *poses = calloc((size_t)12 * nt, sizeof(double)); /* calloc: quiets a false -Wmaybe-uninitialized */
    float *rgb = malloc(sizeof(float) * 3 * H * W * (size_t)nt);
    if (!poses || !rgb) {
        free(poses);
        free(rgb);
        return dn_fail(err, "out of memory");
    }
    for (int i = 0; i < nt; i++) memcpy(poses + 12 * i, s->poses + 12 * s->i_test[i], sizeof(double) * 12);
    int rc = experiment_render_views(e, poses, nt, outdir, 0, rgb, 1, err);
    if (rc == 0) {
        cJSON *root = cJSON_CreateObject(), *views = cJSON_CreateArray();
        cJSON_AddNumberToObject(root, "iter", (double)iter);
        double sp = 0, ss = 0, sm = 0;
        printf("  %-14s %9s %7s\n", "test view", "PSNR", "SSIM");
        for (int i = 0; i < nt; i++) {
            const float *ref = s->images + (size_t)s->i_test[i] * 3 * H * W;
            ImageMetrics m;
            /* published compute_img_metric(render, target): the render sets the PSNR range */
            image_metrics(rgb + (size_t)i * 3 * H * W, ref, W, H, &m);
            sp += m.psnr;
            ss += m.ssim;
            sm += m.mse;
            printf("  %-14s %9.3f %7.4f\n", s->names[s->i_test[i]], m.psnr, m.ssim);
            cJSON *v = cJSON_CreateObject();
            cJSON_AddStringToObject(v, "name", s->names[s->i_test[i]]);
            cJSON_AddNumberToObject(v, "view", s->i_test[i]);
            cJSON_AddNumberToObject(v, "psnr", m.psnr);
            cJSON_AddNumberToObject(v, "ssim", m.ssim);
            cJSON_AddNumberToObject(v, "mse", m.mse);
            cJSON_AddItemToArray(views, v);
        }
        sp /= nt;
        ss /= nt;
        sm /= nt;
        printf("  %-14s %9.3f %7.4f   (LPIPS: not computed, needs pretrained AlexNet weights)\n", "mean", sp, ss);
        cJSON_AddNumberToObject(root, "mean_psnr", sp);
        cJSON_AddNumberToObject(root, "mean_ssim", ss);
        cJSON_AddNumberToObject(root, "mean_mse", sm);
        cJSON_AddNullToObject(root, "lpips");
        cJSON_AddItemToObject(root, "views", views);
        char path[2600], tmp[2700];
        snprintf(path, sizeof path, "%s/test_metrics.txt", e->dir);
        FILE *f = fopen(path, "a");
        if (!f) {
            rc = dn_fail(err, "%s: cannot write: %s", path, strerror(errno));
        } else {
            fprintf(f, "iter%lld: MSE:%.8f PSNR:%.8f SSIM:%.8f LPIPS:n/a\n", iter, sm, sp, ss);
            fclose(f);
        }
        snprintf(path, sizeof path, "%s/test_metrics.json", e->dir);
        snprintf(tmp, sizeof tmp, "%s.tmp", path);
        char *js = cJSON_Print(root);
        f = fopen(tmp, "w");
        int bad = !f || !js;
        if (f) {
            bad |= js && fputs(js, f) < 0;
            bad |= fclose(f) != 0;
        }
        if (bad || rename(tmp, path) != 0) rc = dn_fail(err, "%s: cannot write: %s", path, strerror(errno));
        free(js);
        cJSON_Delete(root);
        if (mean_psnr) *mean_psnr = sp;
        if (mean_ssim) *mean_ssim = ss;
    }
    free(poses);
    free(rgb);
    return rc;
}
