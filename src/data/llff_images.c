#include "llff_images.h"
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include "../io/image.h"
#include "scene_folder.h"

/* The names llff.c lists: ending JPG, jpg or png (case-sensitive, as published). */
static int llff_ext(const char *f) {
    size_t n = strlen(f);
    return n >= 3 && (!strcmp(f + n - 3, "JPG") || !strcmp(f + n - 3, "jpg") || !strcmp(f + n - 3, "png"));
}

/* COLMAP names may hold '/' (images in subfolders): flatten for LLFF's one folder. */
static void flat_name(const char *name, char *out, size_t cap, int force_png_stem) {
    snprintf(out, cap, "%s", name);
    for (char *p = out; *p; p++)
        if (*p == '/') *p = '_';
    if (force_png_stem) {
        char *d = strrchr(out, '.');
        if (d) *d = 0;
        strncat(out, ".png", cap - strlen(out) - 1);
    } else if (!llff_ext(out)) {
        strncat(out, ".png", cap - strlen(out) - 1);
    }
}

static float *box_down(const float *rgb, int W, int H, int f, int *w2, int *h2) {
    int w = W / f, h = H / f;
    float *o = malloc((size_t)w * h * 3 * sizeof *o);
    if (!o) return NULL;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++)
            for (int c = 0; c < 3; c++) {
                double s = 0;
                for (int dy = 0; dy < f; dy++)
                    for (int dx = 0; dx < f; dx++) s += rgb[((size_t)(y * f + dy) * W + (x * f + dx)) * 3 + c];
                o[((size_t)y * w + x) * 3 + c] = (float)(s / ((double)f * f));
            }
    *w2 = w;
    *h2 = h;
    return o;
}

/* Names must sort (strcmp, as llff.c lists them) in the poses' order. */
static int check_order(char **names, int n, const char *dir, DnErr *err) {
    for (int i = 1; i < n; i++)
        if (strcmp(names[i - 1], names[i]) >= 0)
            return dn_fail(err, "%s: output names %s and %s would not list in the poses' order (rename the photos)",
                           dir, names[i - 1], names[i]);
    return 0;
}

int llff_factor_fits(const char *what, int w, int h, int factor, DnErr *err) {
    if (factor > 1 && (w / factor < 1 || h / factor < 1))
        return dn_fail(err, "%s: --factor %d is larger than the image (%dx%d)", what, factor, w, h);
    return 0;
}

int llff_write_images(const char *src_dir, const LlffPoses *lp, int factor, const char *dst, DnErr *err) {
    int n = lp->n, rc = -1;
    char **o1 = calloc((size_t)n, sizeof *o1), **of = calloc((size_t)n, sizeof *of);
    char d1[4200], df[4200], sp[8400], dp[8400];
    if (!o1 || !of) {
        free(o1);
        free(of);
        return dn_fail(err, "out of memory");
    }
    for (int i = 0; i < n; i++) {
        char b[4096];
        flat_name(lp->names[i], b, sizeof b, 0);
        o1[i] = strdup(b);
        flat_name(lp->names[i], b, sizeof b, 1);
        of[i] = strdup(b);
        if (!o1[i] || !of[i]) {
            dn_fail(err, "out of memory");
            goto done;
        }
    }
    snprintf(d1, sizeof d1, "%s/images", dst);
    snprintf(df, sizeof df, "%s/images_%d", dst, factor);
    if (check_order(o1, n, d1, err) || (factor > 1 && check_order(of, n, df, err))) {
        rc = -2;
        goto done;
    }
    if (mkdir(d1, 0755) || (factor > 1 && mkdir(df, 0755))) {
        dn_fail(err, "%s: cannot create image folders: %s", dst, strerror(errno));
        goto done;
    }
    for (int i = 0; i < n; i++) {
        snprintf(sp, sizeof sp, "%s/%s", src_dir, lp->names[i]);
        int w, h;
        if (!fs_exists(sp)) {
            dn_fail(err, "%s: registered image is missing", sp);
            rc = -2;
            goto done;
        }
        if (image_info(sp, &w, &h, err) != 0) {
            rc = -2;
            goto done;
        }
        if (w != lp->width || h != lp->height) {
            dn_fail(err, "%s: image is %dx%d but its COLMAP camera is %ldx%ld", sp, w, h, lp->width, lp->height);
            rc = -2;
            goto done;
        }
        if (llff_factor_fits(sp, w, h, factor, err) != 0) {
            rc = -2;
            goto done;
        }
        snprintf(dp, sizeof dp, "%s/%s", d1, o1[i]);
        float *rgb = NULL;
        int need_pixels = factor > 1 || !llff_ext(lp->names[i]);
        if (need_pixels && image_load(sp, 0, &rgb, &w, &h, err)) goto done;
        int r = llff_ext(lp->names[i]) ? fs_copy_file(sp, dp, err) : image_save_png(dp, rgb, w, h, err);
        if (!r && factor > 1) {
            int w2, h2;
            float *small = box_down(rgb, w, h, factor, &w2, &h2);
            if (!small) r = dn_fail(err, "%s: out of memory", sp);
            else {
                snprintf(dp, sizeof dp, "%s/%s", df, of[i]);
                r = image_save_png(dp, small, w2, h2, err);
                free(small);
            }
        }
        free(rgb);
        if (r) goto done;
    }
    rc = 0;
done:
    for (int i = 0; i < n; i++) {
        free(o1[i]);
        free(of[i]);
    }
    free(o1);
    free(of);
    return rc;
}
