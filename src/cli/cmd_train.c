#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../report/report.h"
#include "../train/train_loop.h"
#include "args.h"
#include "commands.h"

int cmd_train(int argc, char **argv) {
    Config c;
    DnErr err;
    static const char *const opts[] = {"time_budget", "eval_minutes", "budget_clock", NULL};
    const char *vals[3] = {NULL, NULL, NULL};
    if (parse_config_args(argc, argv, 2, &c, NULL, NULL, opts, vals, &err) != 0) {
        fprintf(stderr, "deblur-nerf train: %s\n", err.msg);
        return 2;
    }
    TrainOptions o = {0};
    if (vals[2]) {
        if (strcmp(vals[2], "cpu") && strcmp(vals[2], "wall")) {
            fprintf(stderr, "deblur-nerf train: --budget_clock: expected cpu or wall, got '%s'\n", vals[2]);
            return 2;
        }
        o.cpu_clock = !strcmp(vals[2], "cpu");
        o.clock_given = 1;
    }
    if (vals[0]) {
        char *end;
        o.time_budget_min = strtod(vals[0], &end);
        if (*end || !(o.time_budget_min > 0) || !isfinite(o.time_budget_min)) {
            fprintf(stderr, "deblur-nerf train: --time_budget: expected minutes > 0, got '%s'\n", vals[0]);
            return 2;
        }
    }
    if (vals[1]) {
        char *end;
        o.eval_minutes = strtod(vals[1], &end);
        if (*end || !(o.eval_minutes > 0) || !isfinite(o.eval_minutes)) {
            fprintf(stderr, "deblur-nerf train: --eval_minutes: expected minutes > 0, got '%s'\n", vals[1]);
            return 2;
        }
    }
    int rc = train_run(&c, &o, &err);
    if (rc == 0) {
        /* the experiment's report.html; a failure here does not fail the training */
        char dir[2 * CFG_STR + 2];
        snprintf(dir, sizeof dir, "%s/%s", c.basedir, c.expname);
        DnErr rerr;
        if (report_write(dir, &c, NULL, NULL, &rerr) == 0)
            printf("Report: %s/report.html\n", dir);
        else
            fprintf(stderr, "deblur-nerf train: report not written: %s\n", rerr.msg);
    }
    if (rc != 0) fprintf(stderr, "deblur-nerf train: %s\n", err.msg);
    return rc;
}
