/* `render --train`: the training views rendered sharp, the way the held-out views
 * are (one plain ray per pixel, no DSK: experiment_render_views), and, given a
 * folder of sharp ground truth for every view, their PSNR/SSIM beside the test
 * views': how much of the blur the model took out where it was trained. */
#ifndef DN_RENDER_TRAIN_H
#define DN_RENDER_TRAIN_H
#include <stddef.h>
#include "experiment.h"

typedef struct {
    int n_train, n_test;          /* views scored */
    double train_psnr, train_ssim; /* means over the training views */
    double test_psnr, test_ssim;   /* means over the held-out views */
} TrainViewMeans;

/* Bad input (gt_dir): returned before anything is rendered or written. */
#define RENDER_TRAIN_BAD_INPUT 2

/* Renders into e->dir/trainset_<iter>/VVV.png (VVV: the scene's view number) the
 * training views, or with gt_dir every view. With gt_dir, the png/jpg images of
 * gt_dir are paired with the scene's views by sorted name (as `eval` pairs two
 * folders), each render is scored against its image (published metrics, as the
 * test views), a table is printed (per view, marked train / test, then the two
 * means) and metrics.csv (view,name,split,psnr,ssim) is written. Everything goes
 * into trainset_<iter>.tmp/ first and is renamed into place when complete (an
 * older trainset_<iter>/ is replaced then). outdir (cap bytes, may be NULL) gets
 * the folder's path; means (may be NULL) the means.
 * Returns 0; RENDER_TRAIN_BAD_INPUT (no training views and no gt_dir, gt_dir not a folder, not one image per
 * view, an image unreadable or of another size than the views: err names the
 * file and the problem; nothing written); -1 on failure to render or write; or
 * EXPERIMENT_INTERRUPTED (SIGINT / SIGTERM, polled between chunks of rays).
 * On failure or interruption the temporary folder is removed: nothing is kept. */
int experiment_render_train(Experiment *e, long long iter, const char *gt_dir, char *outdir, size_t cap,
                            TrainViewMeans *means, DnErr *err);

#endif
