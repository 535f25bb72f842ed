/* Pictures of the learned deformable sparse kernels (DSK).
 *
 * Kernel picture: at a grid of pixels of a training view, the DSK's points
 * drawn over the (upscaled, dimmed) blurry training image as filled dots at
 * the positions where their rays cross the image plane (pixel + learned
 * offset q_k, in pixels), radius growing with the point's weight, point 0 red
 * (and ringed in red on top of everything), thin lines from the pixel centre.
 *
 * Multipoints (published render_multipoints): for each point k, the view
 * rendered with ray k of every pixel, tone-mapped, and its weight map; and the
 * weighted blend of the linear colours, tone-mapped: what the DSK predicts the
 * blurry image to be. Both run the DSK deterministically (no training jitter;
 * the published eval path still adds its random_hwindow jitter) and render
 * with the test settings (no perturbation, no noise, rmnearplane). */
#ifndef DN_KERNEL_VIZ_H
#define DN_KERNEL_VIZ_H
#include "../core/err.h"
#include "model.h"
#include "step.h"

/* An RGB float canvas, H x W x 3 row-major; pixel (x, y) covers [x, x+1) x [y, y+1). */
typedef struct {
    int W, H;
    float *rgb;
} KvCanvas;

/* Fills every pixel whose centre lies within r of (cx, cy), blended with alpha. */
void kv_fill_disc(KvCanvas *c, double cx, double cy, double r, const float col[3], double alpha);
/* A line of about one pixel from (x0, y0) to (x1, y1), blended with alpha. */
void kv_line(KvCanvas *c, double x0, double y0, double x1, double y1, const float col[3], double alpha);
/* dst (W*s x H*s x 3) = src (W x H x 3) upscaled by s (nearest), times gain. */
void kv_upscale(const float *src, int W, int H, int s, float gain, float *dst);

/* Radius (canvas pixels) of the dot of a point of weight w of an np-point
 * kernel at the given scale: area grows with w; uniform weights give the scale
 * (one image pixel) clamped to 3..6. */
double kv_dot_radius(double w, int np, int scale);
/* Colour of point k (point 0 red). */
void kv_point_color(int k, float col[3]);
/* Canvas scale for a W-wide image: about 1000 px wide, 2 to 8. */
int kv_default_scale(int W);

/* n x n pixel centres (column + 0.5, row + 0.5) at the centres of an n x n
 * partition of the W x H image, row by row. */
void kernel_grid(int W, int H, int n, real *px, real *py);

/* Evaluates the DSK of view `view` at npix pixel centres: for pixel i and point k
 * (r = i * num_pt + k) ux[r], uy[r] is where ray k crosses the image plane
 * (pixels; = pixel + q_k) and w[r] its weight. Returns 0 or -1. */
int kernel_eval(const Dsk *d, const real *P, const Cameras *cam, int view, int npix, const real *px,
                const real *py, double *ux, double *uy, double *w, DnErr *err);

/* The same for any blur model: where ray k of pixel i meets a surface at
 * `depth` (world units along the view's own axis) as seen by the view's
 * camera (depth <= 0: where the ray crosses the image plane, as kernel_eval). */
int blur_kernel_eval(const BlurModel *b, const real *P, const Cameras *cam, int view, int npix, const real *px,
                     const real *py, double depth, double *ux, double *uy, double *w, DnErr *err);

/* Draws npix kernels of np points (as from kernel_eval) over img (W x H x 3)
 * upscaled by scale into out (W*scale x H*scale x 3). */
void kernel_draw(const float *img, int W, int H, int scale, int npix, const real *px, const real *py, int np,
                 const double *ux, const double *uy, const double *w, float *out);

/* The kernel picture of view `view` (blurry image img, W x H x 3 with the
 * camera's size) on a grid x grid lattice (the DSK's points; for the motion
 * and defocus models the rays' points at the scene's typical depth,
 * Model.scene_depth: the blur path of a surface there): png_path (the picture) and csv_path
 * (pixel_x,pixel_y,point,x,y,weight; NULL: none). Returns 0 or -1. */
int kernel_picture(const Model *m, const Cameras *cam, const float *img, int view, int grid, int scale,
                   const char *png_path, const char *csv_path, DnErr *err);

/* Multipoints of view `view` into outdir (existing): view_<V>_pt<k>.png,
 * view_<V>_pt<k>_weight.png (grey = min(1, 2 w), as the published code saves
 * weights * 2), view_<V>_blend.png, view_<V>_sharp.png (one plain ray per
 * pixel, as test renders) and view_<V>_blurry.png (img, if non-NULL; then
 * *psnr_blend is the blend's PSNR against it, else NAN). stop (NULL: none) is
 * called before each chunk of rays; everything is rendered before the first
 * file is written, so a stop writes nothing. Returns 0, -1 (error) or
 * KV_STOPPED. */
#define KV_STOPPED 1
int kernel_multipoints(const Model *m, const Cameras *cam, const float *img, int view, const char *outdir, int (*stop)(void),
                       double *psnr_blend, DnErr *err);

#endif
