#include "render_image.h"
#include <stdlib.h>
#include "rays.h"

int render_image_until(const RenderSetup *s, const Tonemap *tm, const real *P, RenderWork *work, const real *c2w,
                       const double *K, int H, int W, float *rgb, float *depth, int (*stop)(void)) {
    const int R = work->R;
    const long npix = (long)H * W;
    real o[3 * RENDER_CHUNK_MAX], d[3 * RENDER_CHUNK_MAX];
    const int R2 = R < RENDER_CHUNK_MAX ? R : RENDER_CHUNK_MAX;
    real *tm_act = malloc(sizeof(real) * (tonemap_act_floats(tm, 3 * RENDER_CHUNK_MAX) + 1));
    int stopped = 0;
    for (long p0 = 0; p0 < npix; p0 += R2) {
        if (stop && stop()) {
            stopped = 1;
            break;
        }
        int nr = npix - p0 < R2 ? (int)(npix - p0) : R2;
        for (int i = 0; i < nr; i++) {
            long p = p0 + i;
            ray_for_pixel(c2w, K, (real)(p % W) + (real)0.5, (real)(p / W) + (real)0.5, o + 3 * i, d + 3 * i);
        }
        render_forward(s, P, work, nr, o, d, NULL);
        const real *lin = render_final_rgb(s, work);
        real y[3 * RENDER_CHUNK_MAX];
        tonemap_forward(tm, P, lin, nr * 3, tm_act, y);
        for (int i = 0; i < nr * 3; i++) rgb[p0 * 3 + i] = (float)y[i];
        if (depth) {
            const real *dp = render_final_depth(s, work);
            for (int i = 0; i < nr; i++) depth[p0 + i] = (float)dp[i];
        }
    }
    free(tm_act);
    return stopped;
}

int render_chunk_rays(const RenderSetup *s) {
    /* the hash backbone's work per ray is small and each chunk costs a few
     * dozen parallel regions: 4096 rays take a tenth of them; the NeRF MLP's
     * activations per ray are large (192 samples x 256 wide) */
    return s->hash ? RENDER_CHUNK_MAX : 256;
}

void render_image(const RenderSetup *s, const Tonemap *tm, const real *P, RenderWork *work, const real *c2w,
                  const double *K, int H, int W, float *rgb, float *depth) {
    render_image_until(s, tm, P, work, c2w, K, H, W, rgb, depth, NULL);
}
