#include "colmap_scene.h"
#include <dirent.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "colmap_to_llff.h"
#include "llff_images.h"
#include "poses_bounds_file.h"
#include "scene_folder.h"

static int has_model_files(const char *dir) {
    char p[8400];
    snprintf(p, sizeof p, "%s/images.bin", dir);
    if (fs_exists(p)) return 1;
    snprintf(p, sizeof p, "%s/images.txt", dir);
    return fs_exists(p);
}

int colmap_read_largest_model(const char *dir, ColmapModel *m, char *chosen, size_t cap, int *n_models, DnErr *err) {
    *n_models = 0;
    if (has_model_files(dir)) {
        snprintf(chosen, cap, "%s", dir);
        *n_models = 1;
        return colmap_model_read(dir, m, err);
    }
    DIR *d = opendir(dir);
    if (!d) return dn_fail(err, "%s: cannot open: %s", dir, strerror(errno));
    struct dirent *e;
    char **subs = NULL;
    int ns = 0;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.') continue;
        char p[4200];
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        if (!fs_is_dir(p) || !has_model_files(p)) continue;
        char **nsubs = realloc(subs, (size_t)(ns + 1) * sizeof *subs);
        if (!nsubs) break;
        subs = nsubs;
        subs[ns++] = strdup(p);
    }
    closedir(d);
    if (!ns) {
        free(subs);
        return dn_fail(err, "%s: no COLMAP model here or in its subfolders", dir);
    }
    int best = -1, rc = 0;
    memset(m, 0, sizeof *m);
    for (int i = 0; i < ns; i++) {
        ColmapModel t;
        if (!subs[i] || colmap_model_read(subs[i], &t, err)) {
            rc = -1;
            break;
        }
        if (best < 0 || t.n_images > m->n_images || (t.n_images == m->n_images && strcmp(subs[i], subs[best]) < 0)) {
            colmap_model_free(m);
            *m = t;
            best = i;
        } else {
            colmap_model_free(&t);
        }
    }
    if (!rc) {
        snprintf(chosen, cap, "%s", subs[best]);
        *n_models = ns;
    } else {
        colmap_model_free(m);
    }
    for (int i = 0; i < ns; i++) free(subs[i]);
    free(subs);
    return rc;
}

void colmap_print_notes(const char *notes) {
    const char *p = notes;
    while (*p) {
        const char *nl = strchr(p, '\n');
        int len = nl ? (int)(nl - p) : (int)strlen(p);
        printf("note       %.*s\n", len, p);
        p += len + (nl ? 1 : 0);
    }
}

/* Into an existing scene folder: poses_bounds.npy only, beside its images/. */
static int convert_in_place(const char *scene_dir, const LlffPoses *lp, DnErr *err) {
    if (poses_bounds_save(scene_dir, lp, err)) return 1;
    printf("wrote      %s/poses_bounds.npy (%d views; the scene's images/ must hold the same %d photos)\n", scene_dir,
           lp->n, lp->n);
    return 0;
}

/* A new scene folder, through a temporary one. */
static int convert_new(const ColmapConvertOptions *o, const LlffPoses *lp, DnErr *err) {
    char tmp[4200];
    if (scene_temp_beside(o->scene_dir, tmp, sizeof tmp)) {
        dn_fail(err, "%s: cannot create a temporary folder beside it: %s", o->scene_dir, strerror(errno));
        return 1;
    }
    int wr = poses_bounds_save(tmp, lp, err);
    if (!wr && o->images_dir) wr = llff_write_images(o->images_dir, lp, o->factor, tmp, err);
    if (wr) {
        fs_rm_rf(tmp);
        return wr == -2 ? 2 : 1;
    }
    if (scene_finish(tmp, o->scene_dir, err)) return 1;
    printf("wrote      %s: poses_bounds.npy (%d views)%s", o->scene_dir, lp->n, o->images_dir ? ", images/" : "");
    if (o->images_dir && o->factor > 1) printf(", images_%d/", o->factor);
    printf("%s\n", o->images_dir ? "" : " (no --images: add the photos as images/)");
    return 0;
}

int colmap_convert(const ColmapConvertOptions *o, DnErr *err) {
    if (!fs_is_dir(o->sparse_dir)) {
        dn_fail(err, "%s: no such directory", o->sparse_dir);
        return 2;
    }
    if (o->images_dir && !fs_is_dir(o->images_dir)) {
        dn_fail(err, "%s: no such directory", o->images_dir);
        return 2;
    }
    int in_place = fs_is_dir(o->scene_dir) && !o->images_dir;
    if (fs_exists(o->scene_dir) && !in_place) {
        dn_fail(err, "%s: already exists (remove it, or name a new scene folder)", o->scene_dir);
        return 2;
    }
    ColmapModel m;
    char chosen[4200];
    int nmodels;
    if (colmap_read_largest_model(o->sparse_dir, &m, chosen, sizeof chosen, &nmodels, err)) return 2;
    LlffPoses lp;
    if (colmap_to_llff(&m, chosen, &lp, err)) {
        colmap_model_free(&m);
        return 2;
    }
    printf("model      %s (%s, %d images, %ld points%s)\n", chosen, m.is_binary ? "binary" : "text", lp.n, m.n_points,
           nmodels > 1 ? ", the largest of several" : "");
    colmap_model_free(&m);
    printf("camera     %ldx%ld, focal %.4f px\n", lp.width, lp.height, lp.focal);
    colmap_print_notes(lp.notes);
    int rc = in_place ? convert_in_place(o->scene_dir, &lp, err) : convert_new(o, &lp, err);
    llff_poses_free(&lp);
    return rc;
}
