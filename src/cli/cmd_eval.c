#include "cmd_eval.h"
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../eval/image_list.h"
#include "../eval/metrics.h"
#include "../io/image.h"

static int load(const char *dir, const char *name, float **rgb, int *W, int *H) {
    char path[4200];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    DnErr err;
    if (image_load(path, 0, rgb, W, H, &err) != 0) {
        fprintf(stderr, "deblur-nerf eval: %s\n", err.msg);
        return -1;
    }
    return 0;
}

/* strcmp with digit runs compared as numbers ("a2" < "a10") */
static int natural_cmp(const char *a, const char *b) {
    while (*a && *b) {
        if (isdigit((unsigned char)*a) && isdigit((unsigned char)*b)) {
            while (*a == '0') a++;
            while (*b == '0') b++;
            size_t na = 0, nb = 0;
            while (isdigit((unsigned char)a[na])) na++;
            while (isdigit((unsigned char)b[nb])) nb++;
            if (na != nb) return na < nb ? -1 : 1;
            const int c = strncmp(a, b, na);
            if (c) return c;
            a += na;
            b += nb;
        } else {
            if (*a != *b) return (unsigned char)*a < (unsigned char)*b ? -1 : 1;
            a++;
            b++;
        }
    }
    return *a ? 1 : *b ? -1 : 0;
}

/* the first name (of two in byte order) that comes later as numbers, or -1 */
static int numbers_out_of_order(const ImageList *l) {
    for (int i = 0; i + 1 < l->n; i++)
        if (natural_cmp(l->names[i], l->names[i + 1]) > 0) return i;
    return -1;
}

static char **g_names; /* qsort's context */
static int cmp_natural_idx(const void *a, const void *b) {
    return natural_cmp(g_names[*(const int *)a], g_names[*(const int *)b]);
}

/* rank[i]: the place of name i (byte order) in numeric order; 0, or -1 out of memory */
static int natural_ranks(const ImageList *l, int *rank) {
    int *idx = malloc(sizeof(int) * (size_t)(l->n > 0 ? l->n : 1));
    if (!idx) return -1;
    for (int i = 0; i < l->n; i++) idx[i] = i;
    g_names = l->names;
    qsort(idx, (size_t)l->n, sizeof *idx, cmp_natural_idx);
    for (int r = 0; r < l->n; r++) rank[idx[r]] = r;
    free(idx);
    return 0;
}

/* Whether pairing by numeric order would pair other images than byte order does */
static int pairs_differ_as_numbers(const ImageList *la, const ImageList *lb) {
    int *ra = malloc(sizeof(int) * (size_t)la->n), *rb = malloc(sizeof(int) * (size_t)la->n), differ = 0;
    if (ra && rb && natural_ranks(la, ra) == 0 && natural_ranks(lb, rb) == 0)
        for (int i = 0; i < la->n && !differ; i++) differ = ra[i] != rb[i];
    free(ra);
    free(rb);
    return differ;
}

int cmd_eval(int argc, char **argv) {
    int s = (argc > 1 && !strcmp(argv[1], "eval")) ? 2 : 1;
    if (argc - s != 2) {
        fprintf(stderr, "usage: deblur-nerf eval A_DIR B_DIR  (A: ground truth, B: rendered; png/jpg paired by "
                        "sorted name)\n");
        return 2;
    }
    const char *da = argv[s], *db = argv[s + 1];
    ImageList la, lb;
    DnErr lerr;
    if (image_list(da, &la, &lerr) != 0) {
        fprintf(stderr, "deblur-nerf eval: %s\n", lerr.msg);
        return 2;
    }
    if (image_list(db, &lb, &lerr) != 0) {
        fprintf(stderr, "deblur-nerf eval: %s\n", lerr.msg);
        image_list_free(&la);
        return 2;
    }
    int rc = 0;
    if (la.n == 0) {
        fprintf(stderr, "deblur-nerf eval: %s: no png/jpg images\n", da);
        rc = 2;
    } else if (la.n != lb.n) {
        fprintf(stderr, "deblur-nerf eval: %s has %d png/jpg images but %s has %d\n", da, la.n, db, lb.n);
        rc = 2;
    }
    /* Pairs are by sorted name. Where numbers written without zero padding (a2,
     * a10) would pair other images in numeric order, say so. */
    const int differ = rc == 0 && la.n > 1 && pairs_differ_as_numbers(&la, &lb);
    for (int q = 0; differ && q < 2; q++) {
        const ImageList *l = q ? &lb : &la;
        const int i = numbers_out_of_order(l);
        if (i >= 0) {
            fprintf(stderr,
                    "deblur-nerf eval: warning: %s: %s sorts before %s, though its number is larger: images are "
                    "paired by sorted name (pad the numbers with zeros)\n",
                    q ? db : da, l->names[i], l->names[i + 1]);
            break;
        }
    }
    /* Published means: Python sum of per-image values over their count, so the
     * PSNR mean is a float64 sum and the SSIM mean a float32 one. */
    double psnr_sum = 0, mse_sum = 0;
    float ssim_sum = 0;
    int header = 0;
    for (int i = 0; rc == 0 && i < la.n; i++) {
        float *a = NULL, *b = NULL;
        int Wa, Ha, Wb, Hb;
        if (load(da, la.names[i], &a, &Wa, &Ha) != 0 || load(db, lb.names[i], &b, &Wb, &Hb) != 0) {
            rc = 2;
        } else if (Wa != Wb || Ha != Hb) {
            fprintf(stderr, "deblur-nerf eval: %s/%s is %dx%d but %s/%s is %dx%d\n", db, lb.names[i], Wb, Hb, da,
                    la.names[i], Wa, Ha);
            rc = 2;
        } else if (Wa < 7 || Ha < 7) {
            fprintf(stderr, "deblur-nerf eval: %s/%s is %dx%d, smaller than the 7x7 SSIM window\n", da,
                    la.names[i], Wa, Ha);
            rc = 2;
        } else {
            /* The published call is compute_img_metric(rendered, target): the
             * rendered image is skimage's image_true, whose values fix the PSNR
             * range (2 unless it has no value below 0.5). */
            ImageMetrics m;
            image_metrics(b, a, Wa, Ha, &m);
            if (!isfinite(m.ssim) || isnan(m.psnr)) { /* the metrics' work buffers (finite inputs) */
                fprintf(stderr, "deblur-nerf eval: %s/%s: out of memory for the metrics\n", da, la.names[i]);
                rc = 1;
                free(a);
                free(b);
                break;
            }
            if (!header) {
                printf("%-32s %10s %9s %6s\n", "image", "PSNR", "SSIM", "LPIPS");
                header = 1;
            }
            char label[80];
            if (strcmp(la.names[i], lb.names[i]) == 0) snprintf(label, sizeof label, "%s", la.names[i]);
            else snprintf(label, sizeof label, "%s | %s", la.names[i], lb.names[i]);
            printf("%-32s %10.5f %9.6f %6s\n", label, m.psnr, m.ssim, "n/a");
            psnr_sum += m.psnr;
            mse_sum += m.mse;
            ssim_sum += (float)m.ssim;
        }
        free(a);
        free(b);
    }
    if (rc == 0) {
        printf("%-32s %10.5f %9.6f %6s\n", "mean", psnr_sum / la.n, (double)(ssim_sum / (float)la.n), "n/a");
        printf("%d image pairs; MSE (in [-1,1]) mean %.8g\n", la.n, mse_sum / la.n);
        printf("LPIPS: not computed (needs pretrained AlexNet weights, unavailable offline)\n");
    }
    image_list_free(&la);
    image_list_free(&lb);
    return rc;
}
