#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include "../data/llff.h"
#include "args.h"
#include "commands.h"

static int is_dir(const char *dir, const char *sub) {
    char p[4200];
    snprintf(p, sizeof p, "%s/%s", dir, sub);
    struct stat st;
    return stat(p, &st) == 0 && S_ISDIR(st.st_mode);
}

int cmd_info(int argc, char **argv) {
    Config c;
    DnErr err;
    int bare = argc >= 3 && strncmp(argv[2], "--", 2) != 0;
    int rc;
    if (bare) {
        /* info DATADIR [--key value ...]: as if --expname info --datadir DATADIR */
        char **av = malloc(sizeof(char *) * (size_t)(argc + 3));
        if (!av) return 1;
        av[0] = argv[0];
        av[1] = argv[1];
        av[2] = "--expname";
        av[3] = "info";
        av[4] = "--datadir";
        for (int i = 2; i < argc; i++) av[i + 3] = argv[i];
        rc = parse_config_args(argc + 3, av, 2, &c, NULL, NULL, NULL, NULL, &err);
        free(av);
    } else {
        rc = parse_config_args(argc, argv, 2, &c, NULL, NULL, NULL, NULL, &err);
    }
    if (rc != 0) {
        fprintf(stderr, "deblur-nerf info: %s\n", err.msg);
        return 2;
    }
    if (bare && c.factor == 0 && !is_dir(c.datadir, "images")) {
        /* no --factor and no images/: take the one images_<N>/ there is */
        int found = 0, n = 0;
        for (int f = 2; f <= 64; f++) {
            char sub[32];
            snprintf(sub, sizeof sub, "images_%d", f);
            if (is_dir(c.datadir, sub)) found = f, n++;
        }
        if (n == 1) c.factor = found;
    }
    Scene s;
    LlffOptions lo = {c.factor, c.llffhold > 0 ? c.llffhold : 8, c.render_focuspoint_scale, c.render_radius_scale, 0};
    if (llff_load(c.datadir, &lo, &s, &err) != 0) {
        fprintf(stderr, "deblur-nerf info: %s\n", err.msg);
        return 2;
    }
    double bmin = INFINITY, bmax = -INFINITY;
    for (int i = 0; i < 2 * s.n; i++) {
        if (s.bds[i] < bmin) bmin = s.bds[i];
        if (s.bds[i] > bmax) bmax = s.bds[i];
    }
    printf("scene      %s (LLFF, factor %d)\n", c.datadir, c.factor);
    printf("views      %d, %dx%d, focal %.3f px\n", s.n, s.W, s.H, s.focal);
    printf("bounds     %.4f .. %.4f (after rescaling)\n", bmin, bmax);
    printf("test views");
    for (int i = 0; i < s.n_test; i++) printf(" %d", s.i_test[i]);
    printf("  (llffhold %d)\ntrain      %d views\n", lo.llffhold, s.n_train);
    scene_free(&s);
    return 0;
}
