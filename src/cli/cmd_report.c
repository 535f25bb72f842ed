#include "cmd_report.h"
#include "../io/read_file.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include "../report/report.h"
#include "args.h"

int cmd_report(int argc, char **argv) {
    DnErr err;
    Config c;
    char dir[2 * CFG_STR + 2], cfgpath[4200];
    if (argc < 3) {
        fprintf(stderr, "deblur-nerf report: usage: deblur-nerf report EXPDIR | --config FILE [--key value ...]\n");
        return 2;
    }
    int rc;
    if (strncmp(argv[2], "--", 2) != 0) {
        /* EXPDIR: its config.txt (written by train), then any overrides (e.g. --datadir) */
        const char *expdir = argv[2];
        struct stat st;
        if (stat(expdir, &st) != 0 || !S_ISDIR(st.st_mode)) {
            fprintf(stderr, "deblur-nerf report: %s: no such experiment folder\n", expdir);
            return 2;
        }
        snprintf(cfgpath, sizeof cfgpath, "%s/config.txt", expdir);
        FILE *f = dn_fopen_regular(cfgpath, "r");
        if (!f) {
            fprintf(stderr, "deblur-nerf report: %s: cannot read (is %s an experiment folder?)\n", cfgpath, expdir);
            return 2;
        }
        fclose(f);
        char **av = malloc(sizeof(char *) * (size_t)(argc + 2));
        if (!av) return 1;
        av[0] = argv[0];
        av[1] = argv[1];
        av[2] = "--config";
        av[3] = cfgpath;
        for (int i = 3; i < argc; i++) av[i + 1] = argv[i];
        int bad = parse_config_args(argc + 1, av, 2, &c, NULL, NULL, NULL, NULL, &err) != 0;
        free(av);
        if (bad) {
            fprintf(stderr, "deblur-nerf report: %s\n", err.msg);
            return 2;
        }
        snprintf(dir, sizeof dir, "%s", expdir); /* the folder, wherever it was moved */
    } else {
        if (parse_config_args(argc, argv, 2, &c, NULL, NULL, NULL, NULL, &err) != 0) {
            fprintf(stderr, "deblur-nerf report: %s\n", err.msg);
            return 2;
        }
        snprintf(dir, sizeof dir, "%s/%s", c.basedir, c.expname);
    }
    ReportSummary s;
    rc = report_write(dir, &c, stdout, &s, &err);
    if (rc != 0) {
        fprintf(stderr, "deblur-nerf report: %s\n", err.msg);
        return rc;
    }
    printf("%s/report.html: %d test views, %d images, %d curves, %d kernel pictures, %d videos\n", dir, s.views,
           s.images, s.curves, s.kernels, s.videos);
    return 0;
}
