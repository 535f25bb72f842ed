/* deblur-nerf: Deblur-NeRF (Ma et al., CVPR 2022) in C. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "../core/runtime.h"
#include "cmd_colmap.h"
#include "cmd_eval.h"
#include "cmd_report.h"
#include "commands.h"

/* Each command: its one-line synopsis and description (the summary of
 * `deblur-nerf --help`), then the options of `deblur-nerf CMD --help`. */
typedef struct {
    const char *name, *summary, *details;
} CommandHelp;

static const CommandHelp COMMANDS[] = {
    {"train",
     "  train  --config FILE [--key value ...] [--time_budget MINUTES]\n"
     "         train on the scene of the config; resumes from the latest checkpoint\n",
     "options:\n"
     "  --config FILE          a config file in the published format (key = value, bare flags)\n"
     "  --KEY VALUE            any config key, overriding the file (--FLAG alone means True)\n"
     "  --time_budget MINUTES  train for this much training time, then save and render the test views\n"
     "                         (in total across resumes: a resumed run counts on from its checkpoint's time)\n"
     "  --eval_minutes M       score the test views every M minutes of training into quality.csv\n"
     "  --budget_clock cpu|wall  what the two above count (default wall)\n"
     "Ctrl-C / SIGTERM: the step in progress finishes, a checkpoint is saved; run again to resume.\n"},
    {"render",
     "  render --config FILE [--test | --path] [--key value ...]\n"
     "         render the held-out views (--test, default) or the spiral path (--path)\n"
     "         from the latest checkpoint\n"
     "  render --config FILE --train [--gt DIR] [--key value ...]\n"
     "         the training views rendered sharp (no DSK); with --gt, every view scored against\n"
     "         DIR's sharp images, marked train / test, and the two means\n"
     "  render --config FILE --kernels VIEW [--kernel_grid N] [--kernel_scale S] | --multipoints VIEW\n"
     "         the learned blur kernels of training view VIEW drawn over it (kernels_<step>/), or\n"
     "         the view rendered through each kernel point, its weights and their blend (multipoints_<step>/)\n",
     "options:\n"
     "  --test                 the held-out views and their PSNR/SSIM -> renderonly_test_<step>/ (default)\n"
     "  --path                 the spiral path with depth maps (and video.mp4 with ffmpeg)\n"
     "                         -> renderonly_path_<step>/\n"
     "  --train                the training views without the blur model, as the test views -> trainset_<step>/\n"
     "  --gt DIR               with --train: DIR holds a sharp image per view (paired by sorted name, the\n"
     "                         views' size, e.g. sharp_all/images_2 for factor 2): all views are rendered,\n"
     "                         PSNR/SSIM per view and the train and test means; metrics.csv\n"
     "  --kernels VIEW         the DSK kernels of training view VIEW; --kernel_grid N (1..64, default 8)\n"
     "                         pixels per side, --kernel_scale S (1..16) drawing scale\n"
     "  --multipoints VIEW     training view VIEW through each kernel point\n"
     "  --ft_path CKPT         render this checkpoint instead of the newest one\n"
     "  --KEY VALUE            any config key (render_factor N: a downscaled --path)\n"
     "Ctrl-C / SIGTERM stops between rays; the views finished so far are kept, none half-written\n"
     "(--train: nothing is kept, the folder is written only when complete).\n"},
    {"eval",
     "  eval   REF_DIR TEST_DIR\n"
     "         PSNR and SSIM of each image of TEST_DIR against REF_DIR, and the mean\n",
     "The png/jpg images of the two folders are paired by sorted name; REF_DIR is the ground truth.\n"},
    {"info",
     "  info   --config FILE | DATADIR\n"
     "         what the loader sees: views, size, focal, bounds, split, a blur estimate per view\n",
     "options:\n"
     "  --config FILE          the scene of a config (with its factor, llffhold, ...)\n"
     "  DATADIR [--KEY VALUE ...]  an LLFF or Blender scene folder directly\n"},
    {"report",
     "  report EXPDIR | --config FILE [--key value ...]\n"
     "         write EXPDIR/report.html: settings, curves, test metrics and views (train writes it too)\n",
     "EXPDIR is basedir/expname of a run; --config FILE finds it from the config's basedir and expname.\n"},
    {"colmap",
     "  colmap IMAGES_DIR SCENE_DIR [--factor N] [--camera SIMPLE_RADIAL|SIMPLE_PINHOLE|PINHOLE]\n"
     "         [--matcher exhaustive|sequential]\n"
     "         run COLMAP on photos and write an LLFF scene (poses_bounds.npy, images/, images_N/)\n"
     "  colmap VIDEO SCENE_DIR [--frames 40 | --fps F] [--factor N] [...]\n"
     "         the same on frames spread evenly over a video (ffmpeg), frame_0001.png ... in time order\n"
     "  colmap --convert SPARSE_DIR SCENE_DIR [--images DIR] [--factor N]\n"
     "         convert an existing COLMAP model (.bin or .txt)\n"
     "  colmap --compare-poses A B [--names LIST] [--tol_pos 0.05] [--tol_deg 2]\n"
     "         align A's cameras onto B's; RMS centre error / scene size, max rotation error\n",
     "options:\n"
     "  --factor N             also write images_N/ downscaled by N (default 1)\n"
     "  --camera MODEL         SIMPLE_RADIAL (default), SIMPLE_PINHOLE (one focal, no distortion) or PINHOLE\n"
     "  --matcher M            exhaustive (default) or sequential\n"
     "  --max_image_size N, --max_features N   COLMAP's SIFT extraction limits\n"
     "  --threads N            COLMAP's threads (default: all)\n"
     "  --images DIR           with --convert: the photos (needed for --factor)\n"
     "  --frames N             a video: N frames spread evenly over it (default 40)\n"
     "  --fps F                a video: instead, one frame each 1/F seconds\n"
     "  --tol_pos X, --tol_deg D   with --compare-poses: the limits for exit status 0\n"
     "  --names LIST           with --compare-poses: the image names of a bare .npy's rows, one a line (given\n"
     "                         twice when both sides are .npy files: A's, then B's)\n"
     "--compare-poses A B: each a scene folder (poses_bounds.npy and its images) or a .npy file; views are paired\n"
     "by image name (without extension) when both sides have names, else row by row.\n"
     "Needs the colmap program on PATH (sudo apt-get install colmap), except --convert and --compare-poses;\n"
     "a video needs ffmpeg (sudo apt-get install ffmpeg).\n"},
};
#define N_COMMANDS ((int)(sizeof COMMANDS / sizeof COMMANDS[0]))

static void usage(FILE *f) {
    fprintf(f, "usage: deblur-nerf <command> [options]\n\ncommands:\n");
    for (int i = 0; i < N_COMMANDS; i++) fputs(COMMANDS[i].summary, f);
    fprintf(f, "\nConfig keys are those of the published Deblur-NeRF (see README.md).\n"
               "deblur-nerf <command> --help: the options of one command.\n");
}

static const CommandHelp *find_command(const char *name) {
    for (int i = 0; i < N_COMMANDS; i++)
        if (!strcmp(COMMANDS[i].name, name)) return &COMMANDS[i];
    return NULL;
}

static int command_usage(const CommandHelp *c) {
    /* the summary's lines "  NAME ARGS" become "  deblur-nerf NAME ARGS" */
    printf("usage:\n");
    const size_t nl = strlen(c->name);
    for (const char *l = c->summary; *l;) {
        const char *e = strchr(l, '\n');
        int len = e ? (int)(e - l) : (int)strlen(l);
        if (!strncmp(l + 2, c->name, nl) && l[2 + nl] == ' ') printf("  deblur-nerf %.*s\n", len - 2, l + 2);
        else printf("      %.*s\n", len, l);
        l += len + (e != NULL);
    }
    printf("\n%s", c->details);
    if (strcmp(c->name, "eval") && strcmp(c->name, "colmap"))
        printf("Config keys are those of the published Deblur-NeRF (see README.md).\n");
    return 0;
}

/* -h / --help anywhere after the command: the command's usage on stdout, exit
 * 0, whatever else is there (it is never a config key, so never a value either). */
static int wants_help(int argc, char **argv) {
    for (int i = 2; i < argc; i++)
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) return 1;
    return 0;
}

int main(int argc, char **argv) {
    dn_runtime_env(argv);
    dn_heap_keep();
    if (argc < 2 || !strcmp(argv[1], "-h") || !strcmp(argv[1], "--help") || !strcmp(argv[1], "help")) {
        /* help COMMAND: that command's usage */
        const CommandHelp *h = argc >= 3 && !strcmp(argv[1], "help") ? find_command(argv[2]) : NULL;
        if (h) return command_usage(h);
        if (argc >= 3 && !strcmp(argv[1], "help")) {
            fprintf(stderr, "deblur-nerf: unknown command '%s' (commands: train, render, eval, info, report, colmap)\n",
                    argv[2]);
            return 2;
        }
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    const char *cmd = argv[1];
    const CommandHelp *help = find_command(cmd);
    if (help && wants_help(argc, argv)) return command_usage(help);
    if (!strcmp(cmd, "train")) return cmd_train(argc, argv);
    if (!strcmp(cmd, "render")) return cmd_render(argc, argv);
    if (!strcmp(cmd, "eval")) return cmd_eval(argc, argv);
    if (!strcmp(cmd, "info")) return cmd_info(argc, argv);
    if (!strcmp(cmd, "colmap")) return cmd_colmap(argc, argv);
    if (!strcmp(cmd, "report")) return cmd_report(argc, argv);
    /* one line, like every other bad-input message */
    fprintf(stderr, "deblur-nerf: unknown command '%s' (commands: train, render, eval, info, report, colmap; see --help)\n", cmd);
    return 2;
}
