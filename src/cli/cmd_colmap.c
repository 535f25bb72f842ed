/* `deblur-nerf colmap`: the arguments; the work is in src/data/colmap_pipeline.c
 * (photos -> COLMAP -> scene), src/data/colmap_video.c (a video's frames ->
 * the same), src/data/colmap_scene.c (--convert) and src/data/poses_compare.c
 * (--compare-poses). */
#include "cmd_colmap.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../core/err.h"
#include "../data/colmap_pipeline.h"
#include "../data/colmap_scene.h"
#include "../data/colmap_video.h"
#include "../data/poses_compare.h"
#include "../data/scene_folder.h"

#define PFX "deblur-nerf colmap: "

typedef struct {
    const char *images_dir, *scene_dir, *sparse_dir, *cmp_a, *cmp_b;
    int convert, compare;
    int factor;
    const char *camera, *matcher;
    int max_image_size, max_features, threads;
    double tol_pos, tol_deg;
    int video, n_frames, frames_set; /* the input is a video file; --frames */
    double fps;                      /* --fps, 0: not given */
    const char *names[4];            /* --names lists as given; [2], [3]: A's and B's */
    int n_names;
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
    if (e == s || *e || !isfinite(v) || v < 0 || v > 1e9) return -1;
    *out = v;
    return 0;
}

static int usage_err(const char *msg, const char *arg) {
    fprintf(stderr, PFX "%s%s%s (usage: colmap IMAGES_DIR|VIDEO SCENE_DIR [--frames N | --fps F] [--factor N] "
                    "[--camera SIMPLE_RADIAL|SIMPLE_PINHOLE|PINHOLE] [--matcher exhaustive|sequential] | colmap "
                    "--convert SPARSE_DIR SCENE_DIR [--images DIR] [--factor N] | colmap --compare-poses A B [--names "
                    "LIST] [--tol_pos X] [--tol_deg D])\n",
            msg, arg ? " " : "", arg ? arg : "");
    return 2;
}

/* Each --names list goes to the next side that is a bare .npy (A, then B). */
static int assign_names(Opts *o) {
    const char *side[2] = {o->cmp_a, o->cmp_b};
    int k = 0;
    for (int i = 0; i < 2; i++) {
        o->names[2 + i] = NULL;
        if (!fs_is_dir(side[i]) && k < o->n_names) o->names[2 + i] = o->names[k++];
    }
    if (k < o->n_names)
        return usage_err("more --names lists than bare .npy sides (a scene folder names its own views)", NULL);
    if (o->n_names && !o->names[2] != !o->names[3] && !fs_is_dir(o->cmp_a) && !fs_is_dir(o->cmp_b))
        return usage_err("both sides are .npy files: give --names twice (A's list, then B's) to pair by name", NULL);
    return 0;
}

static int parse_opts(int argc, char **argv, Opts *o) {
    memset(o, 0, sizeof *o);
    o->camera = "SIMPLE_RADIAL";
    o->matcher = "exhaustive";
    o->factor = 1;
    o->tol_pos = 0.05;
    o->tol_deg = 2.0;
    o->n_frames = 40;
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
            if (strcmp(v, "SIMPLE_RADIAL") && strcmp(v, "PINHOLE") && strcmp(v, "SIMPLE_PINHOLE"))
                return usage_err("--camera takes SIMPLE_RADIAL, SIMPLE_PINHOLE or PINHOLE, got", v);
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
        } else if (!strcmp(a, "--frames")) {
            if (parse_int(v, 2, &o->n_frames)) return usage_err("--frames needs an integer >= 2, got", v);
            o->frames_set = 1;
        } else if (!strcmp(a, "--fps")) {
            if (parse_pos_double(v, &o->fps) || !(o->fps > 0)) return usage_err("--fps needs a number > 0, got", v);
        } else if (!strcmp(a, "--names")) {
            if (o->n_names == 2) return usage_err("--names is given at most twice (A's list, then B's)", NULL);
            o->names[o->n_names++] = v;
        } else {
            return usage_err("unknown option", a);
        }
    }
    if (o->convert + o->compare > 1) return usage_err("--convert and --compare-poses exclude each other", NULL);
    if (npos != 2) return usage_err("expected two paths", NULL);
    if (o->convert && o->factor > 1 && !o->images_dir)
        return usage_err("--factor with --convert needs --images DIR (the photos to downscale)", NULL);
    if (o->frames_set && o->fps > 0) return usage_err("--frames and --fps exclude each other", NULL);
    if (o->n_names && !o->compare) return usage_err("--names is for --compare-poses", NULL);
    int frames_opt = o->frames_set || o->fps > 0;
    if (frames_opt && (o->compare || o->convert)) return usage_err("--frames and --fps are for a video input", NULL);
    if (o->fps > 0) o->n_frames = 0;
    if (o->compare) {
        o->cmp_a = pos[0];
        o->cmp_b = pos[1];
        if (assign_names(o)) return 2;
    } else if (o->convert) {
        o->sparse_dir = pos[0];
        o->scene_dir = pos[1];
    } else {
        if (o->images_dir) return usage_err("--images is for --convert (the photos are the first argument)", NULL);
        o->images_dir = pos[0];
        o->scene_dir = pos[1];
        /* a folder is photos; anything else is taken for a video (its checks say what is wrong) */
        o->video = !fs_is_dir(pos[0]);
        if (frames_opt && !o->video)
            return usage_err("--frames and --fps are for a video input, and this is a folder of photos:", pos[0]);
    }
    return 0;
}

static void print_only(const char *side, char **names, int n) {
    if (!n) return;
    printf("only in %s  %d:", side, n);
    for (int i = 0; i < n; i++) printf(" %s", names[i]);
    printf("\n");
}

static int run_compare(const Opts *o) {
    PoseComparison c;
    DnErr err;
    if (poses_compare(o->cmp_a, o->names[2], o->cmp_b, o->names[3], &c, &err)) {
        fprintf(stderr, PFX "%s\n", err.msg);
        return 2;
    }
    const PoseAgreement *r = &c.agree;
    for (int i = 0; i < 2; i++)
        printf("%s          %s: %d views%s%s\n", i ? "B" : "A", i ? o->cmp_b : o->cmp_a, i ? c.n_b : c.n_a,
               c.names_from[i][0] ? ", names from " : " (no names: a bare .npy)", c.names_from[i]);
    if (c.by_name) printf("paired     %d views by image name\n", r->n);
    else printf("paired     %d views in row order%s\n", r->n,
                c.names_from[0][0] || c.names_from[1][0] ? " (one side has no names; --names LIST gives them)" : "");
    print_only("A", c.only_a, c.n_only_a);
    print_only("B", c.only_b, c.n_only_b);
    int ok = r->rel_rms <= o->tol_pos && r->max_deg <= o->tol_deg;
    printf("poses      %d, A aligned onto B by a similarity (scale %.6g)\n", r->n, r->scale);
    printf("position   RMS centre error %.6f of the scene size (RMS distance of B's centres from their mean)\n",
           r->rel_rms);
    printf("rotation   max error %.4f deg\n", r->max_deg);
    printf("%s (tol_pos %g, tol_deg %g)\n", ok ? "within tolerance" : "OUT OF TOLERANCE", o->tol_pos, o->tol_deg);
    poses_comparison_free(&c);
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
    ColmapPipelineOptions p = {o->images_dir,     o->scene_dir,    o->factor,  o->camera, o->matcher,
                               o->max_image_size, o->max_features, o->threads, NULL,      NULL};
    DnErr err;
    char kept_log[4200];
    int rc;
    if (o->video) {
        ColmapVideoOptions v = {o->images_dir, o->n_frames, o->fps, p};
        v.colmap.images_dir = NULL;
        rc = colmap_video_run(&v, kept_log, sizeof kept_log, &err);
    } else {
        rc = colmap_pipeline_run(&p, kept_log, sizeof kept_log, &err);
    }
    /* one line: the error, and where colmap's log was kept (its folder is gone) */
    if (rc && err.msg[0] && kept_log[0]) fprintf(stderr, PFX "%s; colmap's output is in %s\n", err.msg, kept_log);
    else if (rc && err.msg[0]) fprintf(stderr, PFX "%s\n", err.msg);
    else if (kept_log[0]) fprintf(stderr, PFX "colmap's output is in %s\n", kept_log);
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
