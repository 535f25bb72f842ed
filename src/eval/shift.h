/* The sub-pixel translation that best registers a render with its ground truth,
 * as a diagnostic: a blur model that drifts with its view leaves the field
 * shifted by a pixel or so in that view, which costs PSNR that no sharpening
 * recovers. Compared on the interior (a border of ceil(max_px) + 1 pixels left
 * out, the same pixels for every shift), the test image resampled bilinearly. */
#ifndef DN_SHIFT_H
#define DN_SHIFT_H

typedef struct {
    double dx, dy;       /* test(x - dx, y - dy) matches ref(x, y) best (pixels) */
    double psnr0;        /* interior PSNR unshifted ([0,1] images: 10 log10(1 / mse)) */
    double psnr;         /* interior PSNR at (dx, dy) */
} ShiftFit;

/* ref, test: H x W x 3 in [0,1]. Searches |dx|, |dy| <= max_px on a 0.5 px grid,
 * then 0.125 px around the best. Images smaller than the border: a zero fit. */
void image_best_shift(const float *ref, const float *test, int W, int H, double max_px, ShiftFit *out);

#endif
