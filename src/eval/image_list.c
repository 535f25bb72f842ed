#include "image_list.h"
#include <dirent.h>
#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

static int is_image_name(const char *s) {
    const char *dot = strrchr(s, '.');
    if (!dot || dot == s) return 0;
    return !strcasecmp(dot, ".png") || !strcasecmp(dot, ".jpg") || !strcasecmp(dot, ".jpeg");
}

static int cmp_str(const void *a, const void *b) {
    return strcmp(*(char *const *)a, *(char *const *)b);
}

void image_list_free(ImageList *l) {
    for (int i = 0; i < l->n; i++) free(l->names[i]);
    free(l->names);
    l->names = NULL;
    l->n = 0;
}

int image_list(const char *dir, ImageList *l, DnErr *err) {
    l->names = NULL;
    l->n = 0;
    DIR *d = opendir(dir);
    if (!d) return dn_fail(err, "%s: cannot open directory (%s)", dir, strerror(errno));
    int cap = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (!is_image_name(e->d_name)) continue;
        if (l->n == cap) {
            cap = cap ? 2 * cap : 64;
            char **nn = realloc(l->names, sizeof(char *) * (size_t)cap);
            if (!nn) break;
            l->names = nn;
        }
        if (!(l->names[l->n] = strdup(e->d_name))) break;
        l->n++;
    }
    int oom = e != NULL;
    closedir(d);
    if (oom) {
        image_list_free(l);
        return dn_fail(err, "%s: out of memory listing the images", dir);
    }
    if (l->n) qsort(l->names, (size_t)l->n, sizeof(char *), cmp_str);
    return 0;
}
