#include "poses_compare.h"
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../io/read_file.h"
#include "scene_folder.h"

typedef struct {
    double *rows; /* n x 17 */
    int n;
    char **names; /* n keys (name without folder and extension), or NULL */
} Side;

static void free_strs(char **v, int n) {
    if (!v) return;
    for (int i = 0; i < n; i++) free(v[i]);
    free(v);
}
static void side_free(Side *s) {
    free(s->rows);
    free_strs(s->names, s->n);
}
static int cmp_str(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

/* "images/IMG_1.JPG" -> "IMG_1" (malloc'd). */
static char *name_key(const char *name) {
    const char *b = strrchr(name, '/');
    b = b ? b + 1 : name;
    const char *dot = strrchr(b, '.');
    size_t n = dot && dot != b ? (size_t)(dot - b) : strlen(b);
    char *k = malloc(n + 1);
    if (k) memcpy(k, b, n), k[n] = 0;
    return k;
}

/* llff.c's filter (the published one: the name ends in JPG, jpg or png), so
 * that the names are those of the images the loader pairs with the rows. */
static int llff_image_name(const char *f) {
    size_t n = strlen(f);
    return n >= 3 && (!strcmp(f + n - 3, "JPG") || !strcmp(f + n - 3, "jpg") || !strcmp(f + n - 3, "png"));
}

static int push(char ***v, int *n, int *cap, char *s) {
    if (!s) return -1;
    if (*n == *cap) {
        *cap = *cap ? 2 * *cap : 64;
        char **nv = realloc(*v, (size_t)*cap * sizeof *nv);
        if (!nv) { free(s); return -1; }
        *v = nv;
    }
    (*v)[(*n)++] = s;
    return 0;
}

/* The loader's image folder of a scene at factor 0: images_1/ or images/, else
 * (a scene shipped downscaled only, as the demo) images_K/ of the smallest K. */
static int scene_image_dir(const char *dir, char *out, size_t cap, DnErr *err) {
    snprintf(out, cap, "%s/images_1", dir);
    if (fs_is_dir(out)) return 0;
    snprintf(out, cap, "%s/images", dir);
    if (fs_is_dir(out)) return 0;
    DIR *d = opendir(dir);
    int best = 0;
    struct dirent *e;
    while (d && (e = readdir(d))) {
        int k;
        char tail;
        if (sscanf(e->d_name, "images_%d%c", &k, &tail) != 1 || k < 2 || (best && k >= best)) continue;
        snprintf(out, cap, "%s/%s", dir, e->d_name);
        if (fs_is_dir(out)) best = k;
    }
    if (d) closedir(d);
    if (!best) return dn_fail(err, "%s: no images/ or images_N/ folder to take the views' names from", dir);
    snprintf(out, cap, "%s/images_%d", dir, best);
    return 0;
}

static int list_folder(const char *dir, char ***names, int *n, DnErr *err) {
    DIR *d = opendir(dir);
    if (!d) return dn_fail(err, "%s: cannot open directory", dir);
    int cap = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        if (llff_image_name(e->d_name) && push(names, n, &cap, strdup(e->d_name))) {
            closedir(d);
            return dn_fail(err, "%s: out of memory", dir);
        }
    closedir(d);
    qsort(*names, (size_t)*n, sizeof **names, cmp_str);
    return 0;
}

/* One name a line; blank lines are skipped, spaces and a CR at the ends trimmed. */
static int list_file(const char *path, char ***names, int *n, DnErr *err) {
    unsigned char *buf;
    size_t len;
    if (read_whole_file(path, 64u << 20, "larger than 64 MiB, not a list of image names", &buf, &len, err)) return -1;
    int cap = 0, rc = 0;
    char *s = (char *)buf;
    for (size_t i = 0, start = 0; i <= len && !rc; i++) {
        if (i < len && buf[i] != '\n') continue;
        size_t a = start, b = i;
        start = i + 1;
        while (a < b && (s[a] == ' ' || s[a] == '\t')) a++;
        while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t' || s[b - 1] == '\r')) b--;
        if (a == b) continue;
        if (memchr(s + a, 0, b - a)) rc = dn_fail(err, "%s: a NUL byte in line %d: not a text file", path, *n + 1);
        else if (push(names, n, &cap, strndup(s + a, b - a))) rc = dn_fail(err, "%s: out of memory", path);
    }
    free(buf);
    return rc;
}

/* Rows, and with a folder or a list the names as keys; checks the counts. */
static int load_side(const char *path, const char *list, Side *s, char *from, size_t cap, DnErr *err) {
    memset(s, 0, sizeof *s);
    from[0] = 0;
    int folder = fs_is_dir(path);
    if (folder && list) return dn_fail(err, "%s: a scene folder names its views itself (--names is for .npy files)", path);
    char npy[4300];
    snprintf(npy, sizeof npy, folder ? "%s/poses_bounds.npy" : "%s", path);
    if (poses_bounds_read(npy, &s->rows, &s->n, err)) return -1;
    if (!folder && !list) return 0;
    char **names = NULL;
    int nn = 0, rc;
    if (folder) {
        rc = scene_image_dir(path, from, cap, err) || list_folder(from, &names, &nn, err) ? -1 : 0;
        if (!rc && nn != s->n)
            rc = dn_fail(err, "%s: %d images but %s has %d poses", from, nn, npy, s->n);
    } else {
        snprintf(from, cap, "%s", list);
        rc = list_file(list, &names, &nn, err);
        if (!rc && nn != s->n)
            rc = dn_fail(err, "%s: %d names but %s has %d poses (one name a line, in row order)", list, nn, npy, s->n);
    }
    for (int i = 0; i < nn && !rc; i++) {
        char *k = name_key(names[i]);
        if (!k) rc = dn_fail(err, "%s: out of memory", from);
        free(names[i]);
        names[i] = k;
    }
    if (rc) {
        free_strs(names, nn);
        side_free(s);
        memset(s, 0, sizeof *s);
        return -1;
    }
    s->names = names;
    return 0;
}

typedef struct {
    const char *key;
    int row;
} Entry;
static int cmp_entry(const void *a, const void *b) { return strcmp(((const Entry *)a)->key, ((const Entry *)b)->key); }

/* Sorted (key, row) of a side; a name twice fails. */
static Entry *sorted_entries(const Side *s, const char *label, DnErr *err) {
    Entry *e = malloc((size_t)s->n * sizeof *e);
    if (!e) { dn_fail(err, "out of memory"); return NULL; }
    for (int i = 0; i < s->n; i++) e[i].key = s->names[i], e[i].row = i;
    qsort(e, (size_t)s->n, sizeof *e, cmp_entry);
    for (int i = 1; i < s->n; i++)
        if (!strcmp(e[i].key, e[i - 1].key)) {
            dn_fail(err, "%s: two views are named %s (without extension); names must be unique", label, e[i].key);
            free(e);
            return NULL;
        }
    return e;
}

/* Merges the sorted names: the paired rows into pa/pb (n x 17), the rest into out's only_ lists. */
static int pair_by_name(const Side *a, const Side *b, const char *la, const char *lb, double *pa, double *pb, int *np,
                        PoseComparison *out, DnErr *err) {
    Entry *ea = sorted_entries(a, la, err), *eb = ea ? sorted_entries(b, lb, err) : NULL;
    int i = 0, j = 0, rc = ea && eb ? 0 : -1, ca = 0, cb = 0;
    *np = 0;
    while (!rc && (i < a->n || j < b->n)) {
        int c = i == a->n ? 1 : j == b->n ? -1 : strcmp(ea[i].key, eb[j].key);
        if (c == 0) {
            memcpy(pa + (size_t)*np * 17, a->rows + (size_t)ea[i++].row * 17, 17 * sizeof *pa);
            memcpy(pb + (size_t)*np * 17, b->rows + (size_t)eb[j++].row * 17, 17 * sizeof *pb);
            (*np)++;
        } else if (c < 0) {
            rc = push(&out->only_a, &out->n_only_a, &ca, strdup(ea[i++].key));
        } else {
            rc = push(&out->only_b, &out->n_only_b, &cb, strdup(eb[j++].key));
        }
        if (rc) dn_fail(err, "out of memory");
    }
    free(ea);
    free(eb);
    return rc;
}

int poses_compare(const char *a, const char *names_a, const char *b, const char *names_b, PoseComparison *out,
                  DnErr *err) {
    memset(out, 0, sizeof *out);
    Side sa, sb;
    if (load_side(a, names_a, &sa, out->names_from[0], sizeof out->names_from[0], err)) return -1;
    if (load_side(b, names_b, &sb, out->names_from[1], sizeof out->names_from[1], err)) {
        side_free(&sa);
        return -1;
    }
    out->n_a = sa.n;
    out->n_b = sb.n;
    out->by_name = sa.names && sb.names;
    int m = sa.n < sb.n ? sa.n : sb.n, np = m, rc = 0;
    double *pa = malloc((size_t)m * 17 * sizeof *pa), *pb = malloc((size_t)m * 17 * sizeof *pb);
    if (!pa || !pb) {
        rc = dn_fail(err, "out of memory");
    } else if (out->by_name) {
        rc = pair_by_name(&sa, &sb, a, b, pa, pb, &np, out, err);
        if (!rc && np < 3)
            rc = dn_fail(err, "%s and %s have %d view name%s in common (%s vs %s); at least 3 are needed to compare",
                         out->names_from[0], out->names_from[1], np, np == 1 ? "" : "s", sa.names[0], sb.names[0]);
    } else if (sa.n != sb.n) {
        rc = dn_fail(err, "%s has %d poses but %s has %d (rows are paired in order; a scene folder or --names "
                          "pairs them by image name)", a, sa.n, b, sb.n);
    } else {
        memcpy(pa, sa.rows, (size_t)m * 17 * sizeof *pa);
        memcpy(pb, sb.rows, (size_t)m * 17 * sizeof *pb);
    }
    if (!rc) {
        DnErr why;
        out->agree.n = np;
        if (compare_poses_bounds(pa, pb, np, &out->agree.rel_rms, &out->agree.max_deg, &out->agree.scale, &why))
            rc = dn_fail(err, "%s vs %s: %s", a, b, why.msg);
    }
    free(pa);
    free(pb);
    side_free(&sa);
    side_free(&sb);
    if (rc) poses_comparison_free(out);
    return rc;
}

void poses_comparison_free(PoseComparison *c) {
    free_strs(c->only_a, c->n_only_a);
    free_strs(c->only_b, c->n_only_b);
    c->only_a = c->only_b = NULL;
    c->n_only_a = c->n_only_b = 0;
}
