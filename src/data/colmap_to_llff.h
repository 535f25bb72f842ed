/* COLMAP model -> LLFF poses_bounds.npy rows, as LLFF's imgs2poses.py
 * (llff/poses/pose_utils.py: load_colmap_data + save_poses). */
#ifndef DN_COLMAP_TO_LLFF_H
#define DN_COLMAP_TO_LLFF_H
#include <stddef.h>
#include "../core/err.h"
#include "../io/colmap_model.h"

typedef struct {
    int n;                  /* registered images, sorted by name */
    double *rows;           /* n x 17: 3x5 pose row-major ([down, right, back, centre, hwf]), near, far */
    char **names;           /* n COLMAP image names, sorted (strcmp, as np.argsort of str) */
    int *image_index;       /* n: index into the model's images */
    long width, height;     /* of the camera of the first image (LLFF's one hwf) */
    double focal;
    char notes[4096];       /* what was not carried over (distortion, fx != fy, ...), one line per note */
} LlffPoses;

/* The single focal length LLFF keeps: params[0] (f or fx), as pose_utils.
 * Fails for camera models LLFF cannot represent (fisheye, FOV, FULL_OPENCV,
 * thin prism). Appends to note (may be NULL) a line when fx and fy differ by
 * more than 0.1% and a line with the non-zero distortion parameters. */
int colmap_camera_focal(const ColmapCamera *c, double *focal, char *note, size_t note_cap, DnErr *err);

/* w2c = [R(qvec) | tvec] -> c2w = inv(w2c), columns reordered to LLFF's
 * [down, right, back] (COLMAP's [y, x, -z]) + [centre] + [h, w, focal];
 * near/far of image i = 0.1 / 99.9 percentiles (numpy 'linear') of the
 * camera-space depths of the 3D points whose tracks contain image i and 2
 * other images, when image i has 20 or more such points (else of all its
 * points, as LLFF): sparse models of blurry photos have poorly triangulated
 * 2-view points far nearer than the scene. A note says when that moved a
 * near bound by 10% or more.
 * model_name names the model in messages. Fails (naming it) if an image is
 * observed by no 3D point, or if the images' cameras differ in size. */
int colmap_to_llff(const ColmapModel *m, const char *model_name, LlffPoses *out, DnErr *err);
void llff_poses_free(LlffPoses *p);

/* qvec (w, x, y, z; normalised here, as COLMAP does on reading) -> R row-major. */
void colmap_qvec_to_rotmat(const double *qvec, double *R);

/* Umeyama similarity aligning camera centres a (n x 3) onto b: b ~ s R a + t.
 * Fails for n < 3 or degenerate (coincident) centres. */
int similarity_umeyama(const double *a, const double *b, int n, double *s, double *R, double *t, DnErr *err);

/* Compares two poses_bounds row sets (n x 17 each, same order): centres of a
 * aligned onto b; *rel_rms = RMS centre error / RMS distance of b's centres
 * from their mean; *max_deg = largest rotation error after the alignment's
 * rotation; *scale the alignment's scale. */
int compare_poses_bounds(const double *a, const double *b, int n, double *rel_rms, double *max_deg, double *scale,
                         DnErr *err);

#endif
