/* `deblur-nerf colmap`: the arguments; the work is in src/data/colmap_pipeline.c
 * (photos -> COLMAP -> scene), src/data/colmap_scene.c (--convert) and
 * src/data/poses_bounds_file.c (--compare-poses). */
#include "cmd_colmap.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../core/err.h"
#include "../data/colmap_pipeline.h"
#include "../data/colmap_scene.h"
#include "../data/poses_bounds_file.h"

#define PFX "deblur-nerf colmap: "

typedef struct {
    const char *images_dir, *scene_dir, *sparse_dir, *cmp_a, *cmp_b;
    int convert, compare;
    int factor;
    const char *camera, *matcher;
    int max_image_size, max_features, threads;
    double tol_pos, tol_deg;
} Opts;

static int parse_int(const char *s, int lo, int *out) {
    char *e;
    errno = 0;
    long v = strtol(s, &e, 10);
    if (e == s || *e || errno || v < lo || v > 1000000) return -1;
    *out = (int)v;
    return 0;
}
static int parse_pos_double(const char *s, double *out) {
    char *e;
    double v = strtod(s, &e);
    if (e == s || *e || !isfinite(v) || v < 0) return -1;
    *out = v;
    return 0;
}

static int usage_err(const char *msg, const char *arg) {
    fprintf(stderr, PFX "%s%s%s (usage: colmap IMAGES_DIR SCENE_DIR [--factor N] [--camera SIMPLE_RADIAL|PINHOLE] "
                    "[--matcher exhaustive|sequential] | colmap --convert SPARSE_DIR SCENE_DIR [--images DIR] "
                    "[--factor N] | colmap --compare-poses A.npy B.npy [--tol_pos X] [--tol_deg D])\n",
            msg, arg ? " " : "", arg ? arg : "");
    return 2;
}

static int parse_opts(int argc, char **argv, Opts *o) {
    memset(o, 0, sizeof *o);
    o->camera = "SIMPLE_RADIAL";
    o->matcher = "exhaustive";
    o->factor = 1;
    o->tol_pos = 0.05;
    o->tol_deg = 2.0;
    const char *pos[2] = {NULL, NULL};
    int npos = 0;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--convert")) { o->convert = 1; continue; }
        if (!strcmp(a, "--compare-poses") || !strcmp(a, "--compare_poses")) { o->compare = 1; continue; }
        if (strncmp(a, "--", 2) != 0) {
            if (npos == 2) return usage_err("unexpected argument", a);
            pos[npos++] = a;
            continue;
        }
        if (!v) return usage_err("missing value for", a);
        i++;
        if (!strcmp(a, "--factor")) {
            if (parse_int(v, 1, &o->factor)) return usage_err("--factor needs an integer >= 1, got", v);
        } else if (!strcmp(a, "--camera")) {
            if (strcmp(v, "SIMPLE_RADIAL") && strcmp(v, "PINHOLE"))
                return usage_err("--camera takes SIMPLE_RADIAL or PINHOLE, got", v);
            o->camera = v;
        } else if (!strcmp(a, "--matcher")) {
            if (strcmp(v, "exhaustive") && strcmp(v, "sequential"))
                return usage_err("--matcher takes exhaustive or sequential, got", v);
            o->matcher = v;
        } else if (!strcmp(a, "--images")) {
            o->images_dir = v;
        } else if (!strcmp(a, "--max_image_size")) {
            if (parse_int(v, 16, &o->max_image_size)) return usage_err("--max_image_size needs an integer >= 16, got", v);
        } else if (!strcmp(a, "--max_features")) {
            if (parse_int(v, 16, &o->max_features)) return usage_err("--max_features needs an integer >= 16, got", v);
        } else if (!strcmp(a, "--threads")) {
            if (parse_int(v, 1, &o->threads)) return usage_err("--threads needs an integer >= 1, got", v);
        } else if (!strcmp(a, "--tol_pos")) {
            if (parse_pos_double(v, &o->tol_pos)) return usage_err("--tol_pos needs a number >= 0, got", v);
        } else if (!strcmp(a, "--tol_deg")) {
            if (parse_pos_double(v, &o->tol_deg)) return usage_err("--tol_deg needs a number >= 0, got", v);
        } else {
            return usage_err("unknown option", a);
        }
    }
    if (o->convert + o->compare > 1) return usage_err("--convert and --compare-poses exclude each other", NULL);
    if (npos != 2) return usage_err("expected two paths", NULL);
    if (o->convert && o->factor > 1 && !o->images_dir)
        return usage_err("--factor with --convert needs --images DIR (the photos to downscale)", NULL);
    if (o->compare) {
        o->cmp_a = pos[0];
        o->cmp_b = pos[1];
    } else if (o->convert) {
        o->sparse_dir = pos[0];
        o->scene_dir = pos[1];
    } else {
        if (o->images_dir) return usage_err("--images is for --convert (the photos are the first argument)", NULL);
        o->images_dir = pos[0];
        o->scene_dir = pos[1];
    }
    return 0;
}

static int run_compare(const Opts *o) {
    PoseAgreement r;
    DnErr err;
    if (poses_bounds_compare_files(o->cmp_a, o->cmp_b, &r, &err)) {
        fprintf(stderr, PFX "%s\n", err.msg);
        return 2;
    }
    int ok = r.rel_rms <= o->tol_pos && r.max_deg <= o->tol_deg;
    printf("poses      %d, A aligned onto B by a similarity (scale %.6g)\n", r.n, r.scale);
    printf("position   RMS centre error %.6f of the scene size (RMS distance of B's centres from their mean)\n",
           r.rel_rms);
    printf("rotation   max error %.4f deg\n", r.max_deg);
    printf("%s (tol_pos %g, tol_deg %g)\n", ok ? "within tolerance" : "OUT OF TOLERANCE", o->tol_pos, o->tol_deg);
    return ok ? 0 : 1;
}

static int run_convert(const Opts *o) {
    ColmapConvertOptions c = {o->sparse_dir, o->scene_dir, o->images_dir, o->factor};
    DnErr err;
    int rc = colmap_convert(&c, &err);
    if (rc) fprintf(stderr, PFX "%s\n", err.msg);
    return rc;
}

static int run_pipeline(const Opts *o) {
    ColmapPipelineOptions p = {o->images_dir, o->scene_dir,      o->factor,       o->camera,
                               o->matcher,    o->max_image_size, o->max_features, o->threads};
    DnErr err;
    char kept_log[4200];
    int rc = colmap_pipeline_run(&p, kept_log, sizeof kept_log, &err);
    if (rc && err.msg[0]) fprintf(stderr, PFX "%s\n", err.msg);
    if (kept_log[0]) fprintf(stderr, PFX "colmap's output is in %s\n", kept_log);
    return rc;
}

int cmd_colmap(int argc, char **argv) {
    int skip = argc >= 2 && !strcmp(argv[1], "colmap") ? 2 : 1;
    Opts o;
    if (parse_opts(argc - skip, argv + skip, &o)) return 2;
    setvbuf(stdout, NULL, _IOLBF, 0);
    if (o.compare) return run_compare(&o);
    if (o.convert) return run_convert(&o);
    return run_pipeline(&o);
}
