/* Coarse-to-fine targets (blur_pyramid), as blind deconvolution estimates a
 * blur kernel from coarse to fine scales: early in a run each training pixel's
 * target is its image blurred by a Gaussian of sigma pixels, and the model is
 * asked at that pixel moved by a Gaussian offset of the same sigma, so that in
 * expectation both sides are the same image blurred once more. The loss then
 * weighs the low frequencies, where a long blur path is not folded by phase
 * wrapping into many local minima; sigma halves in stages (sigma0, sigma0 / 2,
 * ... down to 1 px) over the first blur_pyramid_end of the run, then 0. */
#ifndef DN_PYRAMID_H
#define DN_PYRAMID_H
#include <stdint.h>
#include "../core/real.h"
#include "../data/scene.h"

typedef struct {
    double sigma;  /* the stage the blurred copy holds (0: none) */
    float *images; /* n x H x W x 3, blurred by sigma; NULL at sigma 0 */
} Pyramid;

/* The stage's sigma at this progress (share of the run in [0, 1]). */
double pyramid_sigma(double sigma0, double end, double progress);
/* Blurs the scene's images for sigma if the copy holds another stage.
 * Returns 1 when it changed stage, 0 when not, -1 out of memory. */
int pyramid_update(Pyramid *p, const Scene *s, double sigma);
/* The images the targets come from: the blurred copy, or the scene's. */
const float *pyramid_images(const Pyramid *p, const Scene *s);
/* Moves each pixel centre by a Gaussian offset of sigma px (drawn per step
 * and pixel slot: resumed runs draw the same), kept inside the image. */
void pyramid_jitter(double sigma, uint64_t seed, long long step, int B, int W, int H, real *px, real *py);
void pyramid_free(Pyramid *p);
/* Separable Gaussian (radius ceil(3 sigma), edges clamped) of an H x W x 3 image. */
void gauss_blur_image(const float *src, float *dst, int H, int W, double sigma);

#endif
