/* COLMAP sparse models (cameras, images, points3D) in the binary (.bin) and
 * the text (.txt) formats that COLMAP writes. Everything read is checked:
 * truncation, trailing bytes, non-finite numbers, counts that disagree and
 * ids that point nowhere are errors naming the file and the record or line. */
#ifndef DN_COLMAP_MODEL_H
#define DN_COLMAP_MODEL_H
#include <stdint.h>
#include "../core/err.h"

/* COLMAP's model ids (the numbers in cameras.bin). */
enum {
    COLMAP_SIMPLE_PINHOLE = 0,
    COLMAP_PINHOLE = 1,
    COLMAP_SIMPLE_RADIAL = 2,
    COLMAP_RADIAL = 3,
    COLMAP_OPENCV = 4,
    COLMAP_OPENCV_FISHEYE = 5,
    COLMAP_FULL_OPENCV = 6,
    COLMAP_FOV = 7,
    COLMAP_SIMPLE_RADIAL_FISHEYE = 8,
    COLMAP_RADIAL_FISHEYE = 9,
    COLMAP_THIN_PRISM_FISHEYE = 10,
    COLMAP_N_MODELS = 11
};
#define COLMAP_MAX_PARAMS 12

typedef struct {
    int id;
    int model;          /* COLMAP_* */
    long width, height;
    int num_params;
    double params[COLMAP_MAX_PARAMS];
} ColmapCamera;

typedef struct {
    int id;
    double qvec[4];     /* w, x, y, z: world-to-camera rotation */
    double tvec[3];     /* world-to-camera translation */
    int camera_id;
    char *name;
    long num_points2d;
    double *xy;         /* num_points2d x 2 */
    int64_t *point3d_ids; /* num_points2d, -1 where none */
} ColmapImage;

typedef struct {
    int64_t id;
    double xyz[3];
    unsigned char rgb[3];
    double error;
    long track_len;
    int32_t *track;     /* track_len x (image_id, point2d_idx) */
} ColmapPoint;

typedef struct {
    int n_cameras, n_images;
    long n_points;
    ColmapCamera *cameras;
    ColmapImage *images;
    ColmapPoint *points;
    int is_binary;      /* which format was read */
} ColmapModel;

/* Reads dir/{cameras,images,points3D}.bin, or the .txt files when the .bin
 * are absent (an error if neither set, or only part of one, is there). */
int colmap_model_read(const char *dir, ColmapModel *m, DnErr *err);
int colmap_model_read_bin(const char *dir, ColmapModel *m, DnErr *err);
int colmap_model_read_txt(const char *dir, ColmapModel *m, DnErr *err);
void colmap_model_free(ColmapModel *m);

/* "SIMPLE_RADIAL" etc., NULL for an unknown id; -1 for an unknown name. */
const char *colmap_camera_model_name(int model);
int colmap_camera_model_id(const char *name);
/* Parameter count of a model, -1 for an unknown id. */
int colmap_camera_model_num_params(int model);

/* Index of the camera / image with that id, -1 if none. */
int colmap_find_camera(const ColmapModel *m, int id);
int colmap_find_image(const ColmapModel *m, int id);

#endif
