/* `deblur-nerf colmap --compare-poses A B`: two sets of camera poses, each a
 * scene folder (poses_bounds.npy and the images it poses) or a bare .npy file
 * (with a list of its images' names, or none), paired by image name where
 * both sides have names, else row by row. */
#ifndef DN_POSES_COMPARE_H
#define DN_POSES_COMPARE_H
#include "../core/err.h"
#include "poses_bounds_file.h"

typedef struct {
    int n;          /* poses paired */
    double rel_rms; /* RMS centre error after the similarity, relative to B's scene size */
    double max_deg; /* largest rotation error */
    double scale;   /* of the similarity taking A onto B */
} PoseAgreement;

typedef struct {
    int by_name;              /* 1: paired by name; 0: in order */
    int n_a, n_b;             /* views on each side */
    char names_from[2][4200]; /* where each side's names came from ("" for none) */
    char **only_a, **only_b;  /* names of the views found on one side only */
    int n_only_a, n_only_b;
    PoseAgreement agree;      /* over the paired views */
} PoseComparison;

/* a, b: a scene folder or a .npy file; names_a, names_b: a text file with the
 * image names of a bare .npy's rows, one a line in row order (NULL: none; not
 * for a folder). In a folder the names are those of the images the LLFF
 * loader pairs with the rows (images_1/ or images/, else the images_K/ of the
 * smallest K), sorted. Names are compared without folder and extension
 * (IMG_1.JPG in images/ is IMG_1.png in images_4/). Returns 0; -1 with the
 * message (bad input: a missing or malformed file, counts that differ, fewer
 * than 3 views paired). */
int poses_compare(const char *a, const char *names_a, const char *b, const char *names_b, PoseComparison *out,
                  DnErr *err);
void poses_comparison_free(PoseComparison *c);

#endif
