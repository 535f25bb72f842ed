/* `deblur-nerf colmap`: photos (or an existing COLMAP model) -> LLFF scene
 * (poses_bounds.npy + images/ [+ images_<factor>/]) that src/data/llff.c loads.
 *
 *   colmap IMAGES_DIR SCENE_DIR [--factor N] [--camera SIMPLE_RADIAL|PINHOLE]
 *          [--matcher exhaustive|sequential] [--max_image_size N]
 *          [--max_features N] [--threads N]
 *   colmap --convert SPARSE_DIR SCENE_DIR [--images DIR] [--factor N]
 *   colmap --compare-poses A.npy B.npy [--tol_pos X] [--tol_deg D]
 */
#ifndef DN_CMD_COLMAP_H
#define DN_CMD_COLMAP_H

/* argv[1] == "colmap" (or argv[0] == "colmap"). Exit status: 0 ok, 2 bad
 * input (usage, malformed model, colmap not installed), 1 other failure
 * (colmap failed, I/O); --compare-poses: 1 when out of tolerance. */
int cmd_colmap(int argc, char **argv);

#endif
