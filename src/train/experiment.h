/* An experiment: the config, its scene, its model and its output folder
 * basedir/expname, shared by `train` and `render`. */
#ifndef DN_EXPERIMENT_H
#define DN_EXPERIMENT_H
#include "../data/llff.h"
#include "../io/config.h"
#include "model.h"
#include "step.h"

typedef struct {
    Config cfg;
    Scene scene;
    Model model;
    real *poses;      /* n x 12, the scene's camera-to-world in `real` */
    double K[9];
    char dir[2048];   /* basedir/expname */
} Experiment;

/* Loads the scene (images too when load_images) and builds the model (params
 * zero; call model_init_params or load a checkpoint). */
int experiment_open(Experiment *e, const Config *c, int load_images, DnErr *err);
void experiment_close(Experiment *e);
Cameras experiment_cameras(const Experiment *e);

/* Renders n views (3x4 poses, double) with the test settings into outdir as
 * NNN.png (+ NNN_depth.png if depth); if rgb_out is non-NULL, keeps the colour
 * of each view (n x H x W x 3). Returns 0 or -1; or EXPERIMENT_INTERRUPTED when
 * a SIGINT / SIGTERM is pending (train_signals_pending, polled between chunks of
 * rays): then the views before the one in progress are on disk, that one is not
 * (PNGs are renamed into place when complete, a partial video is deleted), and
 * err says how far it got. */
#define EXPERIMENT_INTERRUPTED (-2)
int experiment_render_views(Experiment *e, const double *poses, int n, const char *outdir, int save_depth,
                            float *rgb_out, int quiet, DnErr *err);

/* Renders the held-out views, writes outdir/NNN.png and appends the metrics to
 * metrics_dir/test_metrics.txt and writes metrics_dir/test_metrics.json (NULL:
 * the experiment's folder, the training's own record); prints the table.
 * 0, -1, or EXPERIMENT_INTERRUPTED (as experiment_render_views; no metrics then). */
int experiment_eval_test(Experiment *e, long long iter, const char *outdir, const char *metrics_dir, double *mean_psnr,
                         double *mean_ssim, DnErr *err);

/* mkdir -p. */
/* 0 when the split leaves training views; else -1, err naming the datadir and llffhold */
int experiment_need_train_views(const Experiment *e, DnErr *err);
int make_dirs(const char *path, DnErr *err);

#endif
