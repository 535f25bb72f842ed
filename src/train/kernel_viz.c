#include "kernel_viz.h"
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "../core/mem.h"
#include "../io/image.h"
#include "../render/render_image.h"

static void blend_px(KvCanvas *c, int x, int y, const float col[3], double a) {
    if (x < 0 || y < 0 || x >= c->W || y >= c->H) return;
    float *p = c->rgb + ((size_t)y * c->W + x) * 3;
    for (int k = 0; k < 3; k++) p[k] = (float)((1 - a) * p[k] + a * col[k]);
}

/* [lo, hi] clipped to the canvas' pixels 0..n-1, in double first: a point far off the
 * canvas (or NaN) would overflow the int conversion. Returns 0 when nothing is left. */
static int clip_span(double lo, double hi, int n, int *a, int *b) {
    lo = floor(lo), hi = ceil(hi);
    if (!(lo <= hi) || hi < 0 || lo > n - 1) return 0;
    *a = lo < 0 ? 0 : (int)lo;
    *b = hi > n - 1 ? n - 1 : (int)hi;
    return 1;
}

void kv_fill_disc(KvCanvas *c, double cx, double cy, double r, const float col[3], double alpha) {
    if (!(r > 0)) return;
    int x0, x1, y0, y1;
    if (!clip_span(cx - r, cx + r, c->W, &x0, &x1) || !clip_span(cy - r, cy + r, c->H, &y0, &y1)) return;
    for (int y = y0; y <= y1; y++)
        for (int x = x0; x <= x1; x++) {
            double dx = x + 0.5 - cx, dy = y + 0.5 - cy;
            if (dx * dx + dy * dy <= r * r) blend_px(c, x, y, col, alpha);
        }
}

void kv_line(KvCanvas *c, double x0, double y0, double x1, double y1, const float col[3], double alpha) {
    /* clipped to the canvas first (Liang-Barsky): an end far off it (a diverged kernel)
     * would otherwise make billions of steps, or overflow the int conversions */
    double ta = 0, tb = 1;
    const double dx = x1 - x0, dy = y1 - y0, pq[4][2] = {{-dx, x0}, {dx, c->W - x0}, {-dy, y0}, {dy, c->H - y0}};
    if (!isfinite(dx) || !isfinite(dy)) return;
    for (int k = 0; k < 4; k++) {
        const double pk = pq[k][0], qk = pq[k][1];
        if (pk == 0) {
            if (qk < 0) return; /* parallel to this edge and outside it */
            continue;
        }
        const double r = qk / pk;
        if (pk < 0 && r > ta) ta = r;
        if (pk > 0 && r < tb) tb = r;
    }
    if (ta > tb) return;
    /* the whole line's samples (two a pixel, t = i / n), only those of the clipped part
     * visited: the same pixels as drawing it all. A line too long for exact steps of i
     * in double (2^52 samples) samples its clipped part instead. */
    double n = ceil(hypot(dx, dy) * 2) + 1, i0, i1, ox = x0, oy = y0, sx = dx, sy = dy;
    if (n < 4503599627370496.0) {
        i0 = floor(ta * n) - 1, i1 = ceil(tb * n) + 1;
        i0 = i0 < 0 ? 0 : i0, i1 = i1 > n ? n : i1;
    } else {
        ox = x0 + ta * dx, oy = y0 + ta * dy, sx = (tb - ta) * dx, sy = (tb - ta) * dy;
        n = ceil(hypot(sx, sy) * 2) + 1, i0 = 0, i1 = n;
    }
    int lx = INT_MIN, ly = INT_MIN;
    for (double i = i0; i <= i1; i++) {
        const double t = i / n;
        const double fx = floor(ox + t * sx), fy = floor(oy + t * sy);
        if (!(fx >= 0 && fx < c->W && fy >= 0 && fy < c->H)) continue; /* off the canvas: no int conversion */
        int x = (int)fx, y = (int)fy;
        if (x == lx && y == ly) continue; /* blend each pixel once */
        blend_px(c, x, y, col, alpha);
        lx = x;
        ly = y;
    }
}

void kv_upscale(const float *src, int W, int H, int s, float gain, float *dst) {
    const int W2 = W * s, H2 = H * s;
    for (int y = 0; y < H2; y++)
        for (int x = 0; x < W2; x++) {
            const float *p = src + ((size_t)(y / s) * W + x / s) * 3;
            float *q = dst + ((size_t)y * W2 + x) * 3;
            for (int k = 0; k < 3; k++) q[k] = p[k] * gain;
        }
}

double kv_dot_radius(double w, int np, int scale) {
    if (!(w > 0)) w = 0;
    /* one image pixel at small scales, capped when zoomed in so that points a pixel apart separate */
    double base = scale < 3 ? 3 : scale > 6 ? 6 : scale;
    return base * (0.3 + 0.7 * sqrt(w * np));
}

void kv_point_color(int k, float col[3]) {
    static const float pal[6][3] = {{1.0f, 0.12f, 0.12f}, {1.0f, 0.9f, 0.1f}, {0.1f, 0.9f, 1.0f},
                                    {0.35f, 1.0f, 0.3f},  {1.0f, 0.35f, 1.0f}, {1.0f, 0.6f, 0.2f}};
    const float *p = pal[k == 0 ? 0 : 1 + (k - 1) % 5];
    memcpy(col, p, sizeof(float) * 3);
}

int kv_default_scale(int W) {
    int s = (int)lround(1000.0 / (W > 0 ? W : 1));
    return s < 2 ? 2 : s > 8 ? 8 : s;
}

void kernel_grid(int W, int H, int n, real *px, real *py) {
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            px[j * n + i] = (real)(floor((i + 0.5) * W / n) + 0.5);
            py[j * n + i] = (real)(floor((j + 0.5) * H / n) + 0.5);
        }
}

/* inverse of the 3x3 rotation part of a 3x4 pose (general, not assumed orthonormal) */
static void inv3(const real *pose, double inv[9]) {
    double a[9];
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) a[r * 3 + c] = (double)pose[r * 4 + c];
    double c0 = a[4] * a[8] - a[5] * a[7], c1 = a[5] * a[6] - a[3] * a[8], c2 = a[3] * a[7] - a[4] * a[6];
    double det = a[0] * c0 + a[1] * c1 + a[2] * c2, id = 1.0 / det;
    inv[0] = c0 * id;
    inv[1] = (a[2] * a[7] - a[1] * a[8]) * id;
    inv[2] = (a[1] * a[5] - a[2] * a[4]) * id;
    inv[3] = c1 * id;
    inv[4] = (a[0] * a[8] - a[2] * a[6]) * id;
    inv[5] = (a[2] * a[3] - a[0] * a[5]) * id;
    inv[6] = c2 * id;
    inv[7] = (a[1] * a[6] - a[0] * a[7]) * id;
    inv[8] = (a[0] * a[4] - a[1] * a[3]) * id;
}

static DskBatch make_batch(const Cameras *cam, int B, const int *idx, const real *px, const real *py) {
    DskBatch db;
    db.B = B;
    db.img_idx = idx;
    db.rays_x = px;
    db.rays_y = py;
    db.H = cam->H;
    db.W = cam->W;
    memcpy(db.K, cam->K, sizeof db.K);
    db.poses = cam->poses;
    return db;
}

#define KV_CHUNK 256

int blur_kernel_eval(const BlurModel *b, const real *P, const Cameras *cam, int view, int npix, const real *px,
                     const real *py, double depth, double *ux, double *uy, double *w, DnErr *err) {
    const int NP = blur_rays_per_pixel(b), Bc = npix < KV_CHUNK ? (npix > 0 ? npix : 1) : KV_CHUNK;
    real *act = dn_alloc_real(blur_act_floats(b, Bc)), *rays = dn_alloc_real((size_t)Bc * NP * 6);
    real *kw = dn_alloc_real((size_t)Bc * NP);
    int *idx = malloc(sizeof(int) * Bc);
    if (!act || !rays || !kw || !idx) {
        free(act); free(rays); free(kw); free(idx);
        return dn_fail(err, "kernel_viz: out of memory");
    }
    for (int i = 0; i < Bc; i++) idx[i] = view;
    const real *pose = cam->poses + (size_t)view * 12;
    double Ri[9];
    inv3(pose, Ri);
    const double fx = cam->K[0], cx = cam->K[2], fy = cam->K[4], cy = cam->K[5];
    for (int p0 = 0; p0 < npix; p0 += Bc) {
        const int B = npix - p0 < Bc ? npix - p0 : Bc;
        DskBatch db = make_batch(cam, B, idx, px + p0, py + p0);
        real aux;
        blur_forward(b, P, &db, NULL, act, rays, kw, &aux);
        for (int r = 0; r < B * NP; r++) {
            /* depth <= 0 (the DSK): ray k passes through o + d at camera z = -1
             * (o_cam.z = 0, d_cam.z = -1), the image-plane point (x - cx + q.x) / fx,
             * -(y - cy + q.y) / fy. Otherwise the ray's point at that depth in the
             * view's own camera, projected: where a surface there is seen. */
            const real *ry = rays + (size_t)r * 6;
            double oc[3], dc[3], v[3], pc[3];
            for (int c = 0; c < 3; c++) v[c] = (double)ry[2 * c] - (double)pose[c * 4 + 3];
            for (int c = 0; c < 3; c++) {
                oc[c] = Ri[c * 3] * v[0] + Ri[c * 3 + 1] * v[1] + Ri[c * 3 + 2] * v[2];
                dc[c] = Ri[c * 3] * ry[1] + Ri[c * 3 + 1] * ry[3] + Ri[c * 3 + 2] * ry[5];
            }
            double t = depth > 0 && dc[2] != 0 ? (-depth - oc[2]) / dc[2] : 1.0;
            for (int c = 0; c < 3; c++) pc[c] = oc[c] + t * dc[c];
            size_t o = (size_t)p0 * NP + r;
            ux[o] = cx + fx * pc[0] / -pc[2];
            uy[o] = cy - fy * pc[1] / -pc[2];
            w[o] = (double)kw[r];
        }
    }
    free(act); free(rays); free(kw); free(idx);
    return 0;
}

int kernel_eval(const Dsk *d, const real *P, const Cameras *cam, int view, int npix, const real *px,
                const real *py, double *ux, double *uy, double *w, DnErr *err) {
    BlurModel b = blur_none;
    b.kind = BLUR_DSK;
    b.dsk = d;
    return blur_kernel_eval(&b, P, cam, view, npix, px, py, 0, ux, uy, w, err);
}

void kernel_draw(const float *img, int W, int H, int scale, int npix, const real *px, const real *py, int np,
                 const double *ux, const double *uy, const double *w, float *out) {
    /* dimmed so that the dots stand out */
    kv_upscale(img, W, H, scale, 0.7f, out);
    KvCanvas c = {W * scale, H * scale, out};
    const float white[3] = {1, 1, 1}, black[3] = {0, 0, 0};
    const double s = scale;
    for (int i = 0; i < npix; i++)
        for (int k = 0; k < np; k++)
            kv_line(&c, px[i] * s, py[i] * s, ux[i * np + k] * s, uy[i * np + k] * s, white, 0.5);
    for (int i = 0; i < npix; i++) {
        double x = px[i] * s, y = py[i] * s, a = 1.5 * s;
        kv_line(&c, x - a, y, x + a, y, white, 0.9);
        kv_line(&c, x, y - a, x, y + a, white, 0.9);
    }
    int order[64];
    for (int i = 0; i < npix; i++) {
        /* heaviest first, so that light points stay visible on top */
        int n = np < 64 ? np : 64;
        for (int k = 0; k < n; k++) order[k] = k;
        for (int a = 1; a < n; a++)
            for (int b = a; b > 0 && w[i * np + order[b]] > w[i * np + order[b - 1]]; b--) {
                int t = order[b]; order[b] = order[b - 1]; order[b - 1] = t;
            }
        for (int j = 0; j < n; j++) {
            int k = order[j];
            double r = kv_dot_radius(w[i * np + k], np, scale), x = ux[i * np + k] * s, y = uy[i * np + k] * s;
            float col[3];
            kv_point_color(k, col);
            kv_fill_disc(&c, x, y, r + (scale > 2 ? 1.5 : 1.0), black, 0.8);
            kv_fill_disc(&c, x, y, r, col, 1.0);
        }
    }
    /* point 0 (the one the alignment loss ties to the pixel) again as a red ring on top,
     * so that it stays visible when lighter points sit on it */
    float red[3];
    kv_point_color(0, red);
    for (int i = 0; i < npix && np > 0; i++) {
        double r = kv_dot_radius(w[i * np], np, scale), x = ux[i * np] * s, y = uy[i * np] * s;
        double r0 = r + (scale > 2 ? 1.5 : 1.0), t = scale > 4 ? 2.0 : 1.2;
        int ya, yb, xa, xb;
        if (!clip_span(y - r0 - t, y + r0 + t, c.H, &ya, &yb) || !clip_span(x - r0 - t, x + r0 + t, c.W, &xa, &xb))
            continue;
        for (int yy = ya; yy <= yb; yy++)
            for (int xx = xa; xx <= xb; xx++) {
                double d = hypot(xx + 0.5 - x, yy + 0.5 - y);
                if (d >= r0 && d <= r0 + t) blend_px(&c, xx, yy, red, 1.0);
            }
    }
}

static int write_csv(const char *path, int npix, const real *px, const real *py, int np, const double *ux,
                     const double *uy, const double *w, DnErr *err) {
    char tmp[4200];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "w");
    if (!f) return dn_fail(err, "%s: cannot write: %s", path, strerror(errno));
    fprintf(f, "pixel_x,pixel_y,point,x,y,weight\n");
    for (int i = 0; i < npix; i++)
        for (int k = 0; k < np; k++)
            fprintf(f, "%.1f,%.1f,%d,%.4f,%.4f,%.6f\n", (double)px[i], (double)py[i], k, ux[i * np + k],
                    uy[i * np + k], w[i * np + k]);
    int bad = ferror(f);
    bad |= fclose(f) != 0;
    if (bad || rename(tmp, path) != 0) {
        unlink(tmp);
        return dn_fail(err, "%s: cannot write: %s", path, strerror(errno));
    }
    return 0;
}

int kernel_picture(const Model *m, const Cameras *cam, const float *img, int view, int grid, int scale,
                   const char *png_path, const char *csv_path, DnErr *err) {
    if (!m->has_blur) return dn_fail(err, "kernel_viz: the model has no blur model (kernel_type none)");
    const int W = (int)cam->W, H = (int)cam->H, np = blur_rays_per_pixel(&m->blur), n = grid * grid;
    if (scale < 1) scale = kv_default_scale(W);
    real *px = dn_alloc_real((size_t)n), *py = dn_alloc_real((size_t)n);
    double *ux = malloc(sizeof(double) * n * np), *uy = malloc(sizeof(double) * n * np);
    double *w = malloc(sizeof(double) * n * np);
    float *out = malloc(sizeof(float) * 3 * (size_t)W * scale * H * scale);
    int rc = 0;
    if (!px || !py || !ux || !uy || !w || !out) rc = dn_fail(err, "kernel_viz: out of memory");
    if (rc == 0) {
        kernel_grid(W, H, grid, px, py);
        rc = m->has_dsk ? kernel_eval(&m->dsk, m->ps.data, cam, view, n, px, py, ux, uy, w, err)
                        : blur_kernel_eval(&m->blur, m->ps.data, cam, view, n, px, py, m->scene_depth, ux, uy, w, err);
    }
    if (rc == 0) {
        kernel_draw(img, W, H, scale, n, px, py, np, ux, uy, w, out);
        rc = image_save_png(png_path, out, W * scale, H * scale, err);
    }
    if (rc == 0 && csv_path) rc = write_csv(csv_path, n, px, py, np, ux, uy, w, err);
    free(px); free(py); free(ux); free(uy); free(w); free(out);
    return rc;
}

/* y = T(x) for n scalars, in pieces (the learnt tone mapping keeps activations per scalar) */
static int tonemap_apply(const Tonemap *tm, const real *P, const real *x, size_t n, real *y) {
    const int piece = 3 * 4096;
    real *act = dn_alloc_real(tonemap_act_floats(tm, piece) + 1);
    if (!act) return -1;
    for (size_t i = 0; i < n; i += piece) {
        int k = n - i < (size_t)piece ? (int)(n - i) : piece;
        tonemap_forward(tm, P, x + i, k, act, y + i);
    }
    free(act);
    return 0;
}

static int save_real(const char *dir, int view, const char *suffix, const real *v, int W, int H, int comp,
                     float *tmp, DnErr *err) {
    char path[4200];
    snprintf(path, sizeof path, "%s/view_%03d_%s.png", dir, view, suffix);
    for (size_t i = 0; i < (size_t)W * H * comp; i++) tmp[i] = (float)v[i];
    return comp == 3 ? image_save_png(path, tmp, W, H, err) : image_save_png_gray(path, tmp, W, H, err);
}

int kernel_multipoints(const Model *m, const Cameras *cam, const float *img, int view, const char *outdir, int (*stop)(void),
                       double *psnr_blend, DnErr *err) {
    if (psnr_blend) *psnr_blend = NAN;
    if (!m->has_dsk) return dn_fail(err, "kernel_viz: the model has no DSK (kernel_type none)");
    const Dsk *d = &m->dsk;
    const real *P = m->ps.data;
    const int W = (int)cam->W, H = (int)cam->H, NP = d->num_pt, Bc = KV_CHUNK;
    const size_t npx = (size_t)W * H;
    RenderSetup rs = model_test_setup(m);
    RenderWork rw;
    if (render_work_alloc(&rw, &rs, Bc * NP, 0) != 0) return dn_fail(err, "kernel_viz: out of memory for rendering");
    real *lin = dn_alloc_real(npx * 3 * NP), *wt = dn_alloc_real(npx * NP), *buf = dn_alloc_real(npx * 3);
    real *buf2 = dn_alloc_real(npx * 3), *act = dn_alloc_real(dsk_act_floats(d, Bc));
    real *rays = dn_alloc_real((size_t)Bc * NP * 6), *kw = dn_alloc_real((size_t)Bc * NP);
    real *o = dn_alloc_real((size_t)Bc * NP * 3), *dd = dn_alloc_real((size_t)Bc * NP * 3);
    real *px = dn_alloc_real(Bc), *py = dn_alloc_real(Bc);
    float *tmp = malloc(sizeof(float) * npx * 3), *sharp = malloc(sizeof(float) * npx * 3);
    int *idx = malloc(sizeof(int) * Bc);
    int rc = 0;
    if (!lin || !wt || !buf || !buf2 || !act || !rays || !kw || !o || !dd || !px || !py || !tmp || !sharp || !idx)
        rc = dn_fail(err, "kernel_viz: out of memory");
    for (int i = 0; rc == 0 && i < Bc; i++) idx[i] = view;
    for (size_t p0 = 0; rc == 0 && p0 < npx; p0 += Bc) {
        if (stop && stop()) {
            rc = KV_STOPPED;
            break;
        }
        const int B = npx - p0 < (size_t)Bc ? (int)(npx - p0) : Bc;
        for (int i = 0; i < B; i++) {
            px[i] = (real)((p0 + i) % W) + (real)0.5;
            py[i] = (real)((p0 + i) / W) + (real)0.5;
        }
        DskBatch db = make_batch(cam, B, idx, px, py);
        real align;
        dsk_forward(d, P, &db, NULL, act, rays, kw, &align);
        for (int r = 0; r < B * NP; r++)
            for (int c = 0; c < 3; c++) {
                o[3 * r + c] = rays[(size_t)r * 6 + 2 * c];
                dd[3 * r + c] = rays[(size_t)r * 6 + 2 * c + 1];
            }
        render_forward(&rs, P, &rw, B * NP, o, dd, NULL);
        const real *rgb = render_final_rgb(&rs, &rw);
        for (int i = 0; i < B; i++)
            for (int k = 0; k < NP; k++) {
                size_t q = p0 + i;
                wt[k * npx + q] = kw[i * NP + k];
                for (int c = 0; c < 3; c++) lin[(k * npx + q) * 3 + c] = rgb[(i * NP + k) * 3 + c];
            }
    }
    /* the sharp view too, before anything is written */
    if (rc == 0) {
        const int r = render_image_until(&rs, &m->tm, P, &rw, cam->poses + (size_t)view * 12, cam->K, H, W, sharp, NULL, stop);
        if (r < 0) rc = dn_fail(err, "kernel_viz: out of memory");
        else if (r) rc = KV_STOPPED;
    }
    for (int k = 0; rc == 0 && k < NP; k++) {
        char suf[64];
        if (tonemap_apply(&m->tm, P, lin + k * npx * 3, npx * 3, buf) != 0) rc = dn_fail(err, "kernel_viz: out of memory");
        snprintf(suf, sizeof suf, "pt%d", k);
        if (rc == 0) rc = save_real(outdir, view, suf, buf, W, H, 3, tmp, err);
        for (size_t q = 0; q < npx; q++) buf[q] = wt[k * npx + q] * 2; /* published: weights * 2 */
        snprintf(suf, sizeof suf, "pt%d_weight", k);
        if (rc == 0) rc = save_real(outdir, view, suf, buf, W, H, 1, tmp, err);
    }
    if (rc == 0) {
        /* the blur model: blend in linear space, then tone-map */
        for (size_t q = 0; q < npx; q++)
            for (int c = 0; c < 3; c++) {
                real s = 0;
                for (int k = 0; k < NP; k++) s += wt[k * npx + q] * lin[(k * npx + q) * 3 + c];
                buf2[q * 3 + c] = s;
            }
        if (tonemap_apply(&m->tm, P, buf2, npx * 3, buf) != 0) rc = dn_fail(err, "kernel_viz: out of memory");
        if (rc == 0) rc = save_real(outdir, view, "blend", buf, W, H, 3, tmp, err);
        if (rc == 0 && img) {
            double se = 0;
            for (size_t i = 0; i < npx * 3; i++) {
                double e = (double)buf[i] - img[i];
                se += e * e;
            }
            if (psnr_blend) *psnr_blend = -10.0 * log10(se / (double)(npx * 3));
            char path[4200];
            snprintf(path, sizeof path, "%s/view_%03d_blurry.png", outdir, view);
            rc = image_save_png(path, img, W, H, err);
        }
    }
    if (rc == 0) {
        char path[4200];
        snprintf(path, sizeof path, "%s/view_%03d_sharp.png", outdir, view);
        rc = image_save_png(path, sharp, W, H, err);
    }
    render_work_free(&rw);
    free(lin); free(wt); free(buf); free(buf2); free(act); free(rays); free(kw); free(o); free(dd);
    free(px); free(py); free(tmp); free(sharp); free(idx);
    return rc;
}
