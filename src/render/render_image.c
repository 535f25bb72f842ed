#include "render_image.h"
#include <stdlib.h>
#ifdef _OPENMP
#include <omp.h>
#endif
#include "rays.h"

/* One chunk of pixels [p0, p0 + nr) of a view through the given work. */
static void render_chunk(const RenderSetup *s, const Tonemap *tm, const real *P, RenderWork *work, real *tm_act,
                         const real *c2w, const double *K, int W, long p0, int nr, float *rgb, float *depth) {
    real o[3 * RENDER_CHUNK_MAX], d[3 * RENDER_CHUNK_MAX], y[3 * RENDER_CHUNK_MAX];
    if (nr <= 0) return;
    for (int i = 0; i < nr; i++) {
        long p = p0 + i;
        ray_for_pixel(c2w, K, (real)(p % W) + (real)0.5, (real)(p / W) + (real)0.5, o + 3 * i, d + 3 * i);
    }
    render_forward(s, P, work, nr, o, d, NULL);
    const real *lin = render_final_rgb(s, work);
    tonemap_forward(tm, P, lin, nr * 3, tm_act, y);
    for (int i = 0; i < nr * 3; i++) rgb[p0 * 3 + i] = (float)y[i];
    if (depth) {
        const real *dp = render_final_depth(s, work);
        for (int i = 0; i < nr; i++) depth[p0 + i] = (float)dp[i];
    }
}

/* Threads for a view: on the hash backbone every thread renders whole chunks
 * through a work of its own (the parallel loops inside then run on one
 * thread). A chunk's work is a few dozen short parallel regions, each ending
 * in a barrier: with two threads that scaled 1.4x, and on a busy machine a
 * preempted thread held up every region. Chunks are handed out one at a time,
 * so a thread that has its core takes the next. Each ray's result depends on
 * the ray alone, so the bits are those of the one-thread render. The mlp
 * backbone keeps one chunk at a time (its GEMMs are threaded and its
 * activations per chunk large). */
static int view_threads(const RenderSetup *s, long nchunks) {
#ifdef _OPENMP
    if (!s->hash || omp_in_parallel()) return 1;
    int T = omp_get_max_threads();
    return T > nchunks ? (int)(nchunks > 0 ? nchunks : 1) : T;
#else
    (void)s, (void)nchunks;
    return 1;
#endif
}

int render_image_until(const RenderSetup *s, const Tonemap *tm, const real *P, RenderWork *work, const real *c2w,
                       const double *K, int H, int W, float *rgb, float *depth, int (*stop)(void)) {
    const int R = work->R;
    const long npix = (long)H * W;
    const int R2 = R < RENDER_CHUNK_MAX ? R : RENDER_CHUNK_MAX;
    const long nchunks = (npix + R2 - 1) / R2;
    const size_t act_floats = tonemap_act_floats(tm, 3 * RENDER_CHUNK_MAX) + 1;
    int T = view_threads(s, nchunks);
    /* thread 0 renders through the caller's work, the others through this view's
     * (works[1..T-1]; fewer threads if memory is short) */
    RenderWork *works = T > 1 ? calloc((size_t)T, sizeof *works) : NULL;
    if (!works) T = 1;
    for (int t = 1; t < T; t++)
        if (render_work_alloc(&works[t], s, R2, 0) != 0) {
            T = t;
            break;
        }
    real *tm_act = malloc(sizeof(real) * act_floats * (size_t)T);
    if (!tm_act && T > 1) { /* short of memory: one thread, the caller's work */
        for (int t = 1; t < T; t++) render_work_free(&works[t]);
        T = 1;
        tm_act = malloc(sizeof(real) * act_floats);
    }
    if (!tm_act) { /* not even one thread's tone-curve work: nothing rendered */
        free(works);
        return -1;
    }
    int stopped = 0;
    long next = 0;
    /* one thread (T = 1): an inactive region, so the loops inside keep every thread */
#pragma omp parallel num_threads(T) if (T > 1)
    {
#ifdef _OPENMP
        const int t = omp_get_thread_num();
#else
        const int t = 0;
#endif
        RenderWork *wk = t ? &works[t] : work;
        for (;;) {
            long c;
            int halt;
#pragma omp atomic capture
            c = next++;
#pragma omp atomic read
            halt = stopped;
            if (c >= nchunks || halt) break;
            if (stop && stop()) {
#pragma omp atomic write
                stopped = 1;
                break;
            }
            const long p0 = c * R2;
            const int nr = npix - p0 < R2 ? (int)(npix - p0) : R2;
            render_chunk(s, tm, P, wk, tm_act + act_floats * (size_t)t, c2w, K, W, p0, nr, rgb, depth);
        }
    }
    if (works)
        for (int t = 1; t < T; t++) render_work_free(&works[t]);
    free(works);
    free(tm_act);
    return stopped;
}

int render_chunk_rays(const RenderSetup *s) {
    /* Hash backbone: a chunk per thread at a time (view_threads). 512 rays keep
     * a chunk's samples (32 + 64 proposal per ray) near the core's cache: two
     * threads on chunks of 4096 took 0.81 s for a 420x280 room1 view, on 512
     * 0.55 s (one thread: 1.11 and 1.07 s). The NeRF MLP's activations per
     * ray are large (192 samples x 256 wide). */
    return s->hash ? 512 : 256;
}

int render_image(const RenderSetup *s, const Tonemap *tm, const real *P, RenderWork *work, const real *c2w,
                 const double *K, int H, int W, float *rgb, float *depth) {
    return render_image_until(s, tm, P, work, c2w, K, H, W, rgb, depth, NULL);
}
