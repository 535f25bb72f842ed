/* deblur-nerf: Deblur-NeRF (Ma et al., CVPR 2022) in C. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "cmd_colmap.h"
#include "cmd_eval.h"
#include "cmd_report.h"
#include "commands.h"

static void usage(FILE *f) {
    fprintf(f,
            "usage: deblur-nerf <command> [options]\n"
            "\n"
            "commands:\n"
            "  train  --config FILE [--key value ...] [--time_budget MINUTES]\n"
            "         train on the scene of the config; resumes from the latest checkpoint\n"
            "  render --config FILE [--test | --path] [--key value ...]\n"
            "         render the held-out views (--test, default) or the spiral path (--path)\n"
            "         from the latest checkpoint\n"
            "  render --config FILE --kernels VIEW [--kernel_grid N] [--kernel_scale S] | --multipoints VIEW\n"
            "         the learned blur kernels of training view VIEW drawn over it (kernels_<step>/), or\n"
            "         the view rendered through each kernel point, its weights and their blend (multipoints_<step>/)\n"
            "  eval   REF_DIR TEST_DIR\n"
            "         PSNR and SSIM of each image of TEST_DIR against REF_DIR, and the mean\n"
            "  info   --config FILE | DATADIR\n"
            "         what the loader sees: views, size, focal, bounds, split, a blur estimate per view\n"
            "  report EXPDIR | --config FILE [--key value ...]\n"
            "         write EXPDIR/report.html: settings, curves, test metrics and views (train writes it too)\n"
            "  colmap IMAGES_DIR SCENE_DIR [--factor N] [--camera SIMPLE_RADIAL|PINHOLE] [--matcher exhaustive|sequential]\n"
            "         run COLMAP on photos and write an LLFF scene (poses_bounds.npy, images/, images_N/)\n"
            "  colmap --convert SPARSE_DIR SCENE_DIR [--images DIR] [--factor N]\n"
            "         convert an existing COLMAP model (.bin or .txt)\n"
            "  colmap --compare-poses A.npy B.npy [--tol_pos 0.05] [--tol_deg 2]\n"
            "         align A's cameras onto B's; RMS centre error / scene size, max rotation error\n"
            "\n"
            "Config keys are those of the published Deblur-NeRF (see README.md).\n");
}

/* Debian's OpenBLAS 0.3.21 runs its AVX2 kernels on AVX-512 CPUs it does not
 * recognise; its SkylakeX kernels are ~1.5x faster here (bench_mlp). OpenBLAS
 * reads OPENBLAS_CORETYPE when it loads, before main, so set it and re-execute
 * once. A user's own setting is kept; DN_NO_REEXEC=1 disables this. */
static void prefer_avx512_blas(char **argv) {
#if defined(__x86_64__) && defined(__GNUC__)
    if (getenv("OPENBLAS_CORETYPE") || getenv("DN_NO_REEXEC")) return;
    __builtin_cpu_init();
    if (!__builtin_cpu_supports("avx512f")) return;
    setenv("OPENBLAS_CORETYPE", "SkylakeX", 1);
    execv("/proc/self/exe", argv);
    unsetenv("OPENBLAS_CORETYPE"); /* exec failed: go on as we are */
#else
    (void)argv;
#endif
}

int main(int argc, char **argv) {
    prefer_avx512_blas(argv);
    if (argc < 2 || !strcmp(argv[1], "-h") || !strcmp(argv[1], "--help") || !strcmp(argv[1], "help")) {
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    const char *cmd = argv[1];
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
