#include "colmap_pipeline.h"
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include "../io/colmap_model.h"
#include "../io/image.h"
#include "../core/clock.h"
#include "../core/interrupt.h"
#include "../io/find_program.h"
#include "colmap_scene.h"
#include "colmap_to_llff.h"
#include "llff_images.h"
#include "poses_bounds_file.h"
#include "scene_folder.h"

#define INSTALL_HINT "sudo apt-get install colmap"

/* Runs argv (argv[0] = the colmap path) with stdout and stderr into logfd. */
static int run_tool(char *const *argv, int logfd, const char *what, const char *logpath, DnErr *err) {
    dprintf(logfd, "\n$");
    for (int i = 0; argv[i]; i++) dprintf(logfd, " %s", argv[i]);
    dprintf(logfd, "\n");
    printf("colmap     %s ... ", what);
    fflush(stdout);
    double t0 = dn_wall_s();
    pid_t pid = fork();
    if (pid < 0) {
        printf("\n");
        return dn_fail(err, "cannot start colmap: %s", strerror(errno));
    }
    if (pid == 0) {
        dup2(logfd, 1);
        dup2(logfd, 2);
        int nul = open("/dev/null", O_RDONLY);
        if (nul >= 0) dup2(nul, 0);
        execv(argv[0], argv);
        dprintf(logfd, "cannot run %s: %s\n", argv[0], strerror(errno));
        _exit(127);
    }
    int st;
    for (;;) {
        pid_t r = waitpid(pid, &st, 0);
        if (r == pid) break;
        if (r < 0 && errno == EINTR) {
            if (dn_interrupted) kill(pid, SIGTERM);
            continue;
        }
        printf("\n");
        return dn_fail(err, "waiting for colmap: %s", strerror(errno));
    }
    if (dn_interrupted) {
        printf("interrupted\n");
        return -1;
    }
    if (!WIFEXITED(st) || WEXITSTATUS(st) != 0) {
        printf("failed\n");
        /* the log's folder is removed: the caller names where the log was kept */
        if (WIFEXITED(st)) return dn_fail(err, "colmap %s failed (exit status %d)", what, WEXITSTATUS(st));
        return dn_fail(err, "colmap %s was killed by signal %d", what, WTERMSIG(st));
    }
    printf("%.1f s\n", dn_wall_s() - t0);
    return 0;
}

static int photo_ext(const char *f) {
    const char *d = strrchr(f, '.');
    if (!d) return 0;
    static const char *ext[] = {"jpg", "jpeg", "png", "bmp", "tif", "tiff"};
    for (size_t i = 0; i < sizeof ext / sizeof *ext; i++)
        if (!strcasecmp(d + 1, ext[i])) return 1;
    return 0;
}

/* Photos COLMAP will read (relative names, recursive, as its ImageReader). */
static int list_photos(const char *root, const char *rel, char ***names, int *n, int *cap) {
    char p[4200];
    snprintf(p, sizeof p, "%s%s%s", root, *rel ? "/" : "", rel);
    DIR *d = opendir(p);
    if (!d) return -1;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.') continue;
        char r[4200], full[8400];
        snprintf(r, sizeof r, "%s%s%s", rel, *rel ? "/" : "", e->d_name);
        snprintf(full, sizeof full, "%s/%s", root, r);
        if (fs_is_dir(full)) {
            list_photos(root, r, names, n, cap);
            continue;
        }
        if (!photo_ext(e->d_name)) continue;
        if (*n == *cap) {
            *cap = *cap ? 2 * *cap : 64;
            char **nn = realloc(*names, (size_t)*cap * sizeof *nn);
            if (!nn) break;
            *names = nn;
        }
        (*names)[(*n)++] = strdup(r);
    }
    closedir(d);
    return 0;
}
static int cmp_str(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

static void free_names(char **names, int n) {
    for (int i = 0; i < n; i++) free(names[i]);
    free(names);
}

/* Moves the log out of the work folder before it is removed; out: where to. */
static void keep_log(const char *log, char *out, size_t cap) {
    const char *td = getenv("TMPDIR");
    char dst[4200];
    snprintf(dst, sizeof dst, "%s/deblur-nerf-colmap-XXXXXX", td && *td ? td : "/tmp");
    int fd = mkstemp(dst);
    DnErr err;
    if (fd < 0) return;
    close(fd);
    unlink(dst);
    if (rename(log, dst) == 0 || fs_copy_file(log, dst, &err) == 0) snprintf(out, cap, "%s", dst);
}

/* What the input images are called in messages: photos, or a video's frames. */
static const char *noun(const ColmapPipelineOptions *o) { return o->noun ? o->noun : "photos"; }

/* The photos of the scene that COLMAP left out, and what to try. */
static void report_unregistered(char **photos, int nph, const LlffPoses *lp, const ColmapPipelineOptions *o) {
    const char *matcher = o->matcher;
    printf("unregistered %d:", nph - lp->n);
    for (int i = 0; i < nph; i++) {
        char **hit = bsearch(&photos[i], lp->names, (size_t)lp->n, sizeof *lp->names, cmp_str);
        if (!hit) printf(" %s", photos[i]);
    }
    printf("\nwarning    COLMAP could not register %d of %d %s. Blurry images often fail to register; %s. "
           "The scene contains only the %d registered images.\n",
           nph - lp->n, nph, noun(o),
           strcmp(matcher, "exhaustive") ? "try --matcher exhaustive, or fewer or sharper views"
                                         : "try fewer or sharper views",
           lp->n);
}

/* feature_extractor, the matcher and the mapper into tmp/database.db and tmp/sparse/. */
static int run_colmap(const ColmapPipelineOptions *o, char *colmap, const char *tmp, int logfd, const char *log,
                      DnErr *err) {
    char db[4300], sparse[4300];
    snprintf(db, sizeof db, "%s/database.db", tmp);
    snprintf(sparse, sizeof sparse, "%s/sparse", tmp);
    char thr[16] = "-1", mis[16], mnf[16];
    if (o->threads) snprintf(thr, sizeof thr, "%d", o->threads);
    snprintf(mis, sizeof mis, "%d", o->max_image_size);
    snprintf(mnf, sizeof mnf, "%d", o->max_features);
    char *fe[32] = {colmap, "feature_extractor", "--database_path", db, "--image_path", (char *)o->images_dir,
                    "--ImageReader.single_camera", "1", "--ImageReader.camera_model", (char *)o->camera,
                    "--SiftExtraction.use_gpu", "0", "--SiftExtraction.num_threads", thr};
    int k = 14;
    if (o->max_image_size) fe[k++] = "--SiftExtraction.max_image_size", fe[k++] = mis;
    if (o->max_features) fe[k++] = "--SiftExtraction.max_num_features", fe[k++] = mnf;
    fe[k] = NULL;
    char matcher[32];
    snprintf(matcher, sizeof matcher, "%s_matcher", o->matcher);
    char *ma[] = {colmap, matcher, "--database_path", db, "--SiftMatching.use_gpu", "0",
                  "--SiftMatching.num_threads", thr, NULL};
    /* LLFF's mapper settings (init_min_tri_angle 4 suits forward-facing captures) */
    char *mp[] = {colmap, "mapper", "--database_path", db, "--image_path", (char *)o->images_dir, "--output_path",
                  sparse, "--Mapper.num_threads", thr, "--Mapper.init_min_tri_angle", "4",
                  "--Mapper.extract_colors", "0", NULL};
    double t0 = dn_wall_s();
    if (run_tool(fe, logfd, "feature_extractor", log, err) || run_tool(ma, logfd, matcher, log, err) ||
        run_tool(mp, logfd, "mapper", log, err))
        return -1;
    printf("colmap     %.1f s in all\n", dn_wall_s() - t0);
    return 0;
}

/* COLMAP's largest model in tmp/sparse -> poses_bounds.npy and the images in
 * tmp; *n_views: the photos registered. */
static int write_scene(const ColmapPipelineOptions *o, char **photos, int nph, const char *tmp, int *n_views,
                       DnErr *err) {
    char sparse[4300], chosen[4300];
    snprintf(sparse, sizeof sparse, "%s/sparse", tmp);
    ColmapModel m;
    memset(&m, 0, sizeof m);
    LlffPoses lp;
    memset(&lp, 0, sizeof lp);
    int nmodels, rc = -1;
    if (colmap_read_largest_model(sparse, &m, chosen, sizeof chosen, &nmodels, err)) {
        if (strstr(err->msg, "no COLMAP model"))
            dn_fail(err, "COLMAP registered none of the %d %s (no model); blurry images often fail to "
                         "register: try --matcher exhaustive, fewer or sharper views", nph, noun(o));
        goto done;
    }
    if (colmap_to_llff(&m, chosen, &lp, err)) goto done;
    printf("model      sparse/%s: %d of %d %s registered, %ld points%s\n", strrchr(chosen, '/') + 1, lp.n, nph,
           noun(o), m.n_points, nmodels > 1 ? " (the largest of several models)" : "");
    printf("camera     %s %ldx%ld, focal %.4f px\n", o->camera, lp.width, lp.height, lp.focal);
    colmap_print_notes(lp.notes);
    if (lp.n < nph) report_unregistered(photos, nph, &lp, o);
    *n_views = lp.n;
    if (poses_bounds_save(tmp, &lp, err) || llff_write_images(o->images_dir, &lp, o->factor, tmp, err)) goto done;
    rc = 0;
done:
    colmap_model_free(&m);
    llff_poses_free(&lp);
    return rc;
}

int colmap_pipeline_check(const char *scene_dir, char *colmap, size_t cap, DnErr *err) {
    if (find_program("colmap", colmap, cap))
        return dn_fail(err, "the colmap program is not installed (install it with: %s)", INSTALL_HINT);
    if (fs_exists(scene_dir)) return dn_fail(err, "%s: already exists (remove it, or name a new scene folder)", scene_dir);
    return 0;
}

int colmap_pipeline_run(const ColmapPipelineOptions *o, char *kept_log, size_t cap, DnErr *err) {
    err->msg[0] = 0;
    kept_log[0] = 0;
    char colmap[4200];
    if (colmap_pipeline_check(o->scene_dir, colmap, sizeof colmap, err)) return 2;
    if (!fs_is_dir(o->images_dir)) {
        dn_fail(err, "%s: no such directory", o->images_dir);
        return 2;
    }
    char **photos = NULL;
    int nph = 0, cap_ph = 0;
    list_photos(o->images_dir, "", &photos, &nph, &cap_ph);
    if (nph < 2) {
        dn_fail(err, "%s: found %d photos (jpg, png, tif, bmp); COLMAP needs at least 2", o->images_dir, nph);
        free_names(photos, nph);
        return 2;
    }
    qsort(photos, (size_t)nph, sizeof *photos, cmp_str);
    /* what the scene writer will need of every photo, before COLMAP runs for minutes: a PNG or JPEG the
     * loader reads, and large enough for --factor */
    for (int i = 0; i < nph; i++) {
        char p[8400];
        int w, h;
        snprintf(p, sizeof p, "%s/%s", o->images_dir, photos[i]);
        /* a video's frames lie in a temporary folder: name the video */
        if (image_info(p, &w, &h, err) != 0 || llff_factor_fits(o->source ? o->source : p, w, h, o->factor, err) != 0) {
            free_names(photos, nph);
            return 2;
        }
    }

    char tmp[4200], sparse[4300], log[4300], db[4300];
    if (scene_temp_beside(o->scene_dir, tmp, sizeof tmp)) {
        const int e = errno; /* a missing or unwritable parent folder is the user's to fix */
        dn_fail(err, "%s: cannot create a temporary folder beside it: %s", o->scene_dir, strerror(e));
        free_names(photos, nph);
        return e == ENOENT || e == ENOTDIR || e == EACCES || e == EROFS ? 2 : 1;
    }
    snprintf(sparse, sizeof sparse, "%s/sparse", tmp);
    snprintf(log, sizeof log, "%s/colmap.log", tmp);
    snprintf(db, sizeof db, "%s/database.db", tmp);
    int rc = 1, nv = 0, logfd = open(log, O_WRONLY | O_CREAT | O_TRUNC | O_APPEND, 0644);
    InterruptScope intr; /* waitpid returns on Ctrl-C and we clean up */
    interrupt_catch(&intr);
    if (logfd < 0 || mkdir(sparse, 0755)) {
        dn_fail(err, "%s: cannot write: %s", tmp, strerror(errno));
        goto fail;
    }
    if (!o->source) printf("photos     %d in %s\n", nph, o->images_dir); /* a video's source said it already */
    if (run_colmap(o, colmap, tmp, logfd, log, err) || write_scene(o, photos, nph, tmp, &nv, err)) goto fail;
    unlink(db); /* the features database is large and only COLMAP reads it */
    close(logfd);
    logfd = -1;
    if (scene_finish(tmp, o->scene_dir, err)) goto done;
    char down[32] = "";
    if (o->factor > 1) snprintf(down, sizeof down, ", images_%d/", o->factor);
    printf("wrote      %s: poses_bounds.npy (%d views), images/%s, sparse/, colmap.log\n", o->scene_dir, nv, down);
    if (o->factor > 1) printf("train with --datadir %s --dataset_type llff --factor %d\n", o->scene_dir, o->factor);
    else printf("train with --datadir %s --dataset_type llff --factor 0\n", o->scene_dir);
    rc = 0;
    goto done;
fail:
    if (logfd >= 0) close(logfd);
    if (fs_exists(log)) keep_log(log, kept_log, cap);
    fs_rm_rf(tmp);
    if (dn_interrupted) rc = 130;
done:
    interrupt_release(&intr);
    free_names(photos, nph);
    return rc;
}
