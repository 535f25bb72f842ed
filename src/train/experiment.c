#include "experiment.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <dirent.h>
#include <unistd.h>
#include <cJSON.h>
#include "../core/clock.h"
#include "../data/blender.h"
#include "../core/cmp.h"
#include "../eval/metrics.h"
#include "../io/image.h"
#include "../render/render_image.h"
#include "signals.h"

int make_dirs(const char *path, DnErr *err) {
    char tmp[2048];
    if (snprintf(tmp, sizeof tmp, "%s", path) >= (int)sizeof tmp)
        return dn_fail(err, "%.80s...: path too long (%zu characters)", path, strlen(path));
    for (char *p = tmp + 1; *p; p++) {
        if (*p != '/') continue;
        *p = 0;
        if (mkdir(tmp, 0755) != 0 && errno != EEXIST) return dn_fail(err, "%s: cannot create directory: %s", tmp, strerror(errno));
        *p = '/';
    }
    if (mkdir(tmp, 0755) != 0 && errno != EEXIST) return dn_fail(err, "%s: cannot create directory: %s", tmp, strerror(errno));
    /* an existing file of that name is no folder: say so here, not at the first write into it */
    struct stat st;
    if (stat(tmp, &st) != 0) return dn_fail(err, "%s: cannot create directory: %s", tmp, strerror(errno)); /* a dangling link */
    if (!S_ISDIR(st.st_mode)) return dn_fail(err, "%s: exists and is not a directory", tmp);
    return 0;
}

/* A typical depth of the scene in world units (the defocus model's initial
 * focus): the median over views of the harmonic mean of the view's depth
 * bounds (LLFF), or of the sampling bounds. */
static double scene_focus_depth(const Scene *s, double near, double far) {
    if (!s->bds) return near > 0 && far > near ? 2.0 / (1.0 / near + 1.0 / far) : (near + far) / 2;
    double *h = malloc(sizeof(double) * s->n);
    if (!h) return 1.0;
    for (int i = 0; i < s->n; i++) h[i] = 2.0 / (1.0 / s->bds[2 * i] + 1.0 / s->bds[2 * i + 1]);
    qsort(h, (size_t)s->n, sizeof(double), dn_cmp_double);
    double med = h[s->n / 2]; /* the upper middle for an even count */
    free(h);
    return med;
}

int experiment_open(Experiment *e, const Config *c, int load_images, DnErr *err) {
    memset(e, 0, sizeof *e);
    e->cfg = *c;
    if (!strcmp(c->dataset_type, "blender")) {
        BlenderOptions bo = {c->half_res, c->white_bkgd, c->testskip, c->llffhold, load_images};
        if (blender_load(c->datadir, &bo, &e->scene, err) != 0) return -1;
    } else {
        LlffOptions lo = {c->factor, c->llffhold, c->render_focuspoint_scale, c->render_radius_scale, load_images,
                          c->spherify};
        if (llff_load(c->datadir, &lo, &e->scene, err) != 0) return -1;
    }
    const Scene *s = &e->scene;
    /* NeRF sets no_ndc for every scene but LLFF's forward-facing ones; the
     * model (and the hash box) is built from e->cfg, so force it there. */
    if (!s->ndc_ok) e->cfg.no_ndc = 1;
    double near = 0, far = 1;
    if (e->cfg.no_ndc) {
        near = s->near; /* LLFF: 0.9 min bound, max bound; blender: 2, 6 (run_nerf.py) */
        far = s->far;
        if (near < 0 || far < 0) {
            /* unknown (transforms.json): the span of the box as the cameras see it */
            double rb = 0.5 * (c->box_max - c->box_min) * sqrt(3.0), mid = 0.5 * (c->box_min + c->box_max);
            double dmin = INFINITY, dmax = 0;
            for (int i = 0; i < s->n; i++) {
                const double *p = s->poses + 12 * i;
                double dx = p[3] - mid, dy = p[7] - mid, dz = p[11] - mid, d = sqrt(dx * dx + dy * dy + dz * dz);
                dmin = d < dmin ? d : dmin;
                dmax = d > dmax ? d : dmax;
            }
            if (near < 0) near = dmin > rb ? dmin - rb : 0.0;
            if (far < 0) far = dmax + rb;
        }
        if (c->near >= 0) near = c->near;
        if (c->far >= 0) far = c->far;
        if (!(far > near)) {
            scene_free(&e->scene);
            return dn_fail(err, "%s: far (%g) must exceed near (%g)", c->config[0] ? c->config : c->datadir, far,
                           near);
        }
    }
    ModelScene ms = {s->n, s->H, s->W, s->focal, near, far, scene_focus_depth(s, near, far)};
    if (model_build(&e->model, &e->cfg, &ms, err) != 0 || model_set_train_views(&e->model, s->i_train, s->n_train) != 0) {
        if (!err->msg[0]) dn_fail(err, "out of memory");
        model_free(&e->model); /* e.g. a bad motion_init file */
        scene_free(&e->scene);
        return -1;
    }
    e->poses = malloc(sizeof(real) * 12 * s->n);
    if (!e->poses) return dn_fail(err, "out of memory");
    for (int i = 0; i < 12 * s->n; i++) e->poses[i] = (real)s->poses[i];
    double K[9] = {s->fx, 0, s->cx, 0, s->fy, s->cy, 0, 0, 1};
    memcpy(e->K, K, sizeof K);
    snprintf(e->dir, sizeof e->dir, "%s/%s", c->basedir, c->expname);
    return 0;
}

int experiment_need_train_views(const Experiment *e, DnErr *err) {
    const Scene *s = &e->scene;
    if (s->n_train > 0) return 0;
    return dn_fail(err, "%s: no training views: llffhold %d holds out all %d view%s", e->cfg.datadir, e->cfg.llffhold,
                   s->n, s->n == 1 ? "" : "s");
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

/* (Used by experiment_render_views only; may move to the top of the file.) */
#include "../io/colormap.h"
#include "../io/video.h"

#define RENDER_VIDEO_FPS 30 /* as the published imageio.mimwrite(..., fps=30) */

/* A video that is extra to the PNG frames: its failure is a note, not an error. */
static VideoWriter *views_video_open(const char *outdir, const char *name, int W, int H, int *no_ffmpeg) {
    char path[2600];
    snprintf(path, sizeof path, "%s/%s", outdir, name);
    VideoWriter *vw = NULL;
    DnErr verr;
    int rc = video_open(&vw, path, W, H, RENDER_VIDEO_FPS, &verr);
    if (rc == VIDEO_NO_FFMPEG) *no_ffmpeg = 1;
    else if (rc != 0) fprintf(stderr, "Note: no %s: %s\n", name, verr.msg);
    return rc == 0 ? vw : NULL;
}

static void views_video_frame(VideoWriter **vw, const float *rgb, const char *name) {
    DnErr verr;
    if (*vw && video_write_frame_f(*vw, rgb, &verr) != 0) {
        fprintf(stderr, "Note: no %s: %s\n", name, verr.msg);
        video_abort(*vw);
        *vw = NULL;
    }
}

/* 1 when the video was written */
static int views_video_close(VideoWriter *vw, const char *name) {
    DnErr verr;
    if (!vw) return 0;
    if (video_close(vw, &verr) == 0) return 1;
    fprintf(stderr, "Note: no %s: %s\n", name, verr.msg);
    return 0;
}

/* a user's link or folder of that name stays */
static void unlink_regular(const char *path) {
    struct stat st;
    if (lstat(path, &st) == 0 && S_ISREG(st.st_mode)) unlink(path);
}

/* A finished render replaces what an earlier render left in its folder: frames
 * numbered from n on (a render of more views) and a video that this one did not
 * write (fewer than 2 frames, or no ffmpeg now), which the report would show
 * beside the new frames. Only our own names: NNN.png, NNN_depth.png, the two videos. */
static void remove_stale_outputs(const char *outdir, int n, int sequence, int wrote, int wrote_depth) {
    DIR *dir = opendir(outdir);
    if (!dir) return;
    struct dirent *de;
    char path[2600];
    while ((de = readdir(dir))) {
        const char *s = de->d_name;
        size_t k = 0;
        while (s[k] >= '0' && s[k] <= '9') k++;
        if (k < 3 || k > 9 || (strcmp(s + k, ".png") != 0 && strcmp(s + k, "_depth.png") != 0)) continue;
        if (atol(s) < n) continue;
        snprintf(path, sizeof path, "%s/%s", outdir, s);
        unlink_regular(path);
    }
    closedir(dir);
    if (!sequence) return; /* only the sequence renders write videos */
    /* and the temporaries of a render killed with SIGKILL (video_close renames or removes its own) */
    const char *vids[4] = {"video.mp4", "video_depth.mp4", "video.mp4.tmp.mp4", "video_depth.mp4.tmp.mp4"};
    const int kept[4] = {wrote, wrote_depth, 0, 0};
    for (int i = 0; i < 4; i++) {
        if (kept[i]) continue;
        snprintf(path, sizeof path, "%s/%s", outdir, vids[i]);
        unlink_regular(path);
    }
}

int experiment_render_views(Experiment *e, const double *poses, int n, const char *outdir, int save_depth,
                            float *rgb_out, int quiet, DnErr *err) {
    /* save_depth marks the sequence renders (the spiral path): they also get
     * colour-mapped depth NNN_depth.png (turbo, near warm) and, from 2 frames
     * on, video.mp4 and video_depth.mp4. The depth colours keep the range of the
     * first frame (its 1st..99th percentile) for the whole sequence, so that a
     * colour is one depth in every frame and the video does not flicker. */
    const int H = e->scene.H, W = e->scene.W;
    const size_t np = (size_t)W * H;
    fflush(stdout); /* the caller's heading, before a render that may take minutes */
    if (outdir && make_dirs(outdir, err) != 0) return -1;
    RenderSetup rs = model_test_setup(&e->model);
    RenderWork work;
    if (render_work_alloc(&work, &rs, render_chunk_rays(&rs), 0) != 0) return dn_fail(err, "out of memory for rendering");
    const int depth_on = outdir && save_depth, video = depth_on && n >= 2;
    float *rgb = malloc(sizeof(float) * 3 * np), *depth = malloc(sizeof(float) * np);
    float *drgb = depth_on ? malloc(sizeof(float) * 3 * np) : NULL;
    int rc = 0, no_ffmpeg = 0;
    if (!rgb || !depth || (depth_on && !drgb)) rc = dn_fail(err, "out of memory for rendering");
    VideoWriter *vw = rc == 0 && video ? views_video_open(outdir, "video.mp4", W, H, &no_ffmpeg) : NULL;
    VideoWriter *vd = rc == 0 && video && vw ? views_video_open(outdir, "video_depth.mp4", W, H, &no_ffmpeg) : NULL;
    double dlo = 0, dhi = 1;
    for (int v = 0; v < n && rc == 0; v++) {
        real c2w[12];
        for (int i = 0; i < 12; i++) c2w[i] = (real)poses[12 * v + i];
        const double t0 = dn_wall_s();
        /* SIGINT / SIGTERM: stop between chunks of rays, keep nothing of this view */
        const int r = render_image_until(&rs, &e->model.tm, e->model.ps.data, &work, c2w, e->K, H, W, rgb, depth,
                                         train_signals_pending);
        if (r < 0) {
            rc = dn_fail(err, "out of memory for rendering");
            break;
        }
        if (r) {
            int sig = train_signals_pending();
            dn_fail(err, "interrupted by %s after %d of %d views%s%s", train_signals_name(sig), v, n,
                    outdir ? " in " : "", outdir ? outdir : "");
            rc = EXPERIMENT_INTERRUPTED;
            break;
        }
        const double t1 = dn_wall_s();
        if (rgb_out) memcpy(rgb_out + (size_t)v * 3 * np, rgb, sizeof(float) * 3 * np);
        if (outdir) {
            char path[2600];
            snprintf(path, sizeof path, "%s/%03d.png", outdir, v);
            if (image_save_png(path, rgb, W, H, err) != 0) rc = -1;
            views_video_frame(&vw, rgb, "video.mp4");
            if (rc == 0 && depth_on) {
                if (v == 0) colormap_range(depth, np, 0.01, 0.99, &dlo, &dhi);
                colormap_depth(depth, np, dlo, dhi, drgb);
                snprintf(path, sizeof path, "%s/%03d_depth.png", outdir, v);
                if (image_save_png(path, drgb, W, H, err) != 0) rc = -1;
                views_video_frame(&vd, drgb, "video_depth.mp4");
            }
        }
        if (!quiet)
            fprintf(stderr, "  rendered view %d/%d in %.2f s\n", v + 1, n, t1 - t0);
    }
    if (rc != 0) {
        video_abort(vw);
        video_abort(vd);
    } else {
        const int wrote = views_video_close(vw, "video.mp4");
        const int wrote_d = views_video_close(vd, "video_depth.mp4");
        if (outdir) remove_stale_outputs(outdir, n, depth_on, wrote, wrote_d);
        if (no_ffmpeg) printf("Note: ffmpeg not found: kept the PNG frames in %s, no video.mp4\n", outdir);
    }
    free(rgb);
    free(depth);
    free(drgb);
    render_work_free(&work);
    return rc;
}

int experiment_eval_test(Experiment *e, long long iter, const char *outdir, const char *metrics_dir, double *mean_psnr,
                         double *mean_ssim, DnErr *err) {
    const Scene *s = &e->scene;
    const int H = s->H, W = s->W, nt = s->n_test;
    if (nt == 0) return dn_fail(err, "%s: the scene has no held-out views", e->cfg.datadir);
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
        const char *md = metrics_dir ? metrics_dir : e->dir;
        snprintf(path, sizeof path, "%s/test_metrics.txt", md);
        FILE *f = fopen(path, "a");
        if (!f) {
            rc = dn_fail(err, "%s: cannot write: %s", path, strerror(errno));
        } else {
            fprintf(f, "iter%lld: MSE:%.8f PSNR:%.8f SSIM:%.8f LPIPS:n/a\n", iter, sm, sp, ss);
            fclose(f);
        }
        snprintf(path, sizeof path, "%s/test_metrics.json", md);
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
