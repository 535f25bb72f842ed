/* Published image metrics (Deblur-NeRF metrics.compute_img_metric, scikit-image 0.19):
 * both images clamped to [0,1] and mapped to [-1,1] by 2x - 1. */
#ifndef DN_METRICS_H
#define DN_METRICS_H

typedef struct {
    double mse;   /* in the [-1,1] space */
    double psnr;  /* skimage peak_signal_noise_ratio(ref, test), data range inferred from ref */
    double ssim;  /* structural_similarity(multichannel, 7x7 uniform, sample covariance, range 2) */
} ImageMetrics;

/* ref, test: H x W x 3 float in [0,1]. */
void image_metrics(const float *ref, const float *test, int W, int H, ImageMetrics *m);
double metric_psnr(const float *ref, const float *test, int W, int H);
double metric_ssim(const float *ref, const float *test, int W, int H);

/* LPIPS needs pretrained AlexNet weights that are not available offline: not computed. */
#define METRICS_LPIPS_AVAILABLE 0

#endif
