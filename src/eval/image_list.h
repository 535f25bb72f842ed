/* The png/jpg images of a folder, sorted by name: how `eval` and `render --train
 * --gt` pair a folder of ground truth with renders or views. */
#ifndef DN_IMAGE_LIST_H
#define DN_IMAGE_LIST_H
#include "../core/err.h"

typedef struct {
    char **names; /* file names (no folder), sorted bytewise as Python's sorted */
    int n;
} ImageList;

/* The files of dir ending in .png, .jpg or .jpeg (any case). 0, or -1 with err
 * ("DIR: cannot open directory (why)", out of memory); l is empty then. */
int image_list(const char *dir, ImageList *l, DnErr *err);
void image_list_free(ImageList *l);

#endif
