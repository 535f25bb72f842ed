#include <math.h>
#include <stdio.h>
#include <string.h>
#include "../data/llff.h"
#include "args.h"
#include "commands.h"

int cmd_info(int argc, char **argv) {
    Config c;
    DnErr err;
    if (argc == 3 && strncmp(argv[2], "--", 2) != 0) {
        config_defaults(&c);
        snprintf(c.datadir, sizeof c.datadir, "%s", argv[2]);
    } else if (parse_config_args(argc, argv, 2, &c, NULL, NULL, NULL, NULL, &err) != 0) {
        fprintf(stderr, "deblur-nerf info: %s\n", err.msg);
        return 2;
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
