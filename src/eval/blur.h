/* Blur estimate: variance of the Laplacian, as the common OpenCV recipe
 *   gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)     (uint8)
 *   cv2.Laplacian(gray, cv2.CV_64F).var()           (ksize 1: [0 1 0; 1 -4 1; 0 1 0])
 * Lower means blurrier; it only ranks views of one scene (it grows with texture). */
#ifndef DN_BLUR_H
#define DN_BLUR_H
#include <stdint.h>

/* OpenCV's 8-bit RGB -> gray: fixed-point 0.299 R + 0.587 G + 0.114 B, rounded. */
void blur_gray_u8(const float *rgb, int W, int H, uint8_t *gray);
/* Population variance of the 3x3 Laplacian of an 8-bit gray image (values 0..255),
 * borders reflected as OpenCV's BORDER_REFLECT_101. 0 for an empty image. */
double blur_laplacian_var_gray(const uint8_t *gray, int W, int H);
/* The same for an H x W x 3 RGB image in [0, 1] (byte / 255, e.g. from image_load).
 * Returns -1 if out of memory. */
double blur_laplacian_var(const float *rgb, int W, int H);

/* How directional the image's gradients are, in [0, 1]: the coherence of
 * the structure tensor summed over the image (0: the same energy in every
 * direction, 1: all gradients along one). Camera shake removes the gradients
 * along the motion, defocus removes all alike, so blurry views that are more
 * directional than the sharp ones point to motion blur. */
double blur_directionality(const float *rgb, int W, int H);

#endif
