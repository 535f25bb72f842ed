/* Defocus blur (kernel_type defocus): a thin lens per view. Rays leave points
 * of the aperture disc and meet at the pixel's ray at the focus distance, so
 * what is at that depth stays sharp and the rest spreads into a disc. */
#include <math.h>
#include <string.h>
#include "../core/rng.h"
#include "../render/rays.h"
#include "blur.h"

void defocus_register(DefocusBlur *db, ParamSet *ps) {
    int shp[2] = {db->num_img, 2};
    db->off = params_add(ps, db->linear ? "blur.defocus.coc" : "blur.defocus.lens", 2, shp);
}

void defocus_init(const DefocusBlur *db, real *P) {
    for (int v = 0; v < db->num_img; v++) {
        P[db->off + 2 * (size_t)v] = (real)db->aperture_init;
        P[db->off + 2 * (size_t)v + 1] = (real)((db->linear ? db->aperture_init : 1.0) / db->focus_init);
    }
}

/* view v's ray offsets: o = o0 + a e, d = d0 - b e (a: aperture radius, b: a
 * over the focus distance); lens: (rho, kappa) with a = rho, b = kappa rho */
static void coc_of(const DefocusBlur *db, const real *P, int v, real *a, real *b) {
    const real p0 = P[db->off + 2 * (size_t)v], p1 = P[db->off + 2 * (size_t)v + 1];
    *a = p0;
    *b = db->linear ? p1 : p1 * p0;
}

/* point k of a sunflower pattern of n, turned by phi, with squared radius
 * (k + t) / n: even area per point, no two on one radius; stratified over
 * the disc's area for t uniform in [0, 1) */
static void stratified_point(int k, int n, double t, double phi, double *u, double *v) {
    const double golden = 2.399963229728653; /* pi (3 - sqrt 5) */
    double r = sqrt((k + t) / n), a = k * golden + phi;
    *u = r * cos(a);
    *v = r * sin(a);
}

void defocus_lens_point(int k, int n, double phi, double *u, double *v) { stratified_point(k, n, 0.5, phi, u, v); }

static double angle_of(const BlurRng *rng, uint64_t stream, int i) {
    return rng && rng->on ? 6.283185307179586 * rng_uniform(rng->seed, stream + rng->step, (uint64_t)i) : 0;
}

/* lens point j of pixel i; act per pixel: two angles, two radial jitters.
 * Paired (act[0] = na > 0), the first na points and the other n - na are two
 * independent patterns over the whole lens, each turned by its own angle and
 * with its own radial jitter, so that each is an unbiased estimate of the
 * disc (turning alone keeps the points on fixed rings, whose set would
 * differ between the two patterns) */
static void lens_point(const DefocusBlur *db, const real *act, int i, int j, double *u, double *v) {
    const int n = db->samples, na = (int)act[0];
    const real *a = act + 1 + 4 * (size_t)i;
    if (!na) defocus_lens_point(j, n, a[0], u, v);
    else if (j < na) stratified_point(j, na, a[2], a[0], u, v);
    else stratified_point(j - na, n - na, a[3], a[1], u, v);
}

/* camera-frame lens direction (u, v, 0) in world axes */
static void lens_dir(const real *c2w, double u, double v, real *e) {
    for (int r = 0; r < 3; r++) e[r] = (real)(u * c2w[r * 4] + v * c2w[r * 4 + 1]);
}

void defocus_forward(const DefocusBlur *db, const real *P, const BlurBatch *b, const BlurRng *rng, real *act,
                     real *rays, real *weight) {
    const int n = db->samples;
    const int jit = rng && rng->on;
    act[0] = (real)(jit && db->paired && n >= 2 ? n / 2 : 0);
    for (int i = 0; i < b->B; i++) {
        real *a = act + 1 + 4 * (size_t)i;
        a[0] = (real)angle_of(rng, RNG_STREAM_LENS, i);
        a[1] = (real)angle_of(rng, RNG_STREAM_LENS_B, i);
        a[2] = jit ? (real)rng_uniform(rng->seed, RNG_STREAM_LENS_R + rng->step, (uint64_t)i) : (real)0.5;
        a[3] = jit ? (real)rng_uniform(rng->seed, RNG_STREAM_LENS_R_B + rng->step, (uint64_t)i) : (real)0.5;
    }
#pragma omp parallel for schedule(static) if (b->B > 256)
    for (int i = 0; i < b->B; i++) {
        const int v = b->img_idx[i];
        const real *c2w = b->poses + (size_t)v * 12;
        real rho, krho;
        coc_of(db, P, v, &rho, &krho);
        real o0[3], d0[3];
        ray_for_pixel(c2w, b->K, b->rays_x[i], b->rays_y[i], o0, d0);
        for (int j = 0; j < n; j++) {
            double u, w;
            lens_point(db, act, i, j, &u, &w);
            real e[3];
            lens_dir(c2w, u, w, e);
            real *ry = rays + ((size_t)i * n + j) * 6;
            for (int c = 0; c < 3; c++) {
                ry[2 * c] = o0[c] + rho * e[c];
                ry[2 * c + 1] = d0[c] - krho * e[c];
            }
            weight[(size_t)i * n + j] = (real)1 / (real)n;
        }
    }
}

/* o = o0 + rho e, d = d0 - kappa rho e: dL/drho = e.(go - kappa gd), dL/dkappa = -rho e.gd;
 * linear, o = o0 + a e, d = d0 - b e: dL/da = e.go, dL/db = -e.gd */
void defocus_backward(const DefocusBlur *db, const real *P, real *G, const BlurBatch *b, const real *act,
                      const real *drays) {
    const int n = db->samples;
    for (int i = 0; i < b->B; i++) {
        const int v = b->img_idx[i];
        const real *c2w = b->poses + (size_t)v * 12;
        const real rho = P[db->off + 2 * (size_t)v], kappa = db->linear ? 0 : P[db->off + 2 * (size_t)v + 1];
        const real kscale = db->linear ? 1 : rho;
        double grho = 0, gkappa = 0;
        for (int j = 0; j < n; j++) {
            double u, w;
            lens_point(db, act, i, j, &u, &w);
            real e[3];
            lens_dir(c2w, u, w, e);
            const real *dr = drays + ((size_t)i * n + j) * 6;
            for (int c = 0; c < 3; c++) {
                grho += (double)e[c] * (dr[2 * c] - kappa * dr[2 * c + 1]);
                gkappa -= (double)kscale * e[c] * dr[2 * c + 1];
            }
        }
        G[db->off + 2 * (size_t)v] += (real)grho;
        G[db->off + 2 * (size_t)v + 1] += (real)gkappa;
    }
}
