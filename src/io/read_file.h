/* A whole file into memory (readers that parse from a buffer: images, COLMAP
 * binary models). */
#ifndef DN_READ_FILE_H
#define DN_READ_FILE_H
#include <stddef.h>
#include "../core/err.h"

/* Reads path into a malloc'ed *buf of *len bytes. max_bytes > 0: a larger file
 * fails with "PATH: too_large". */
int read_whole_file(const char *path, size_t max_bytes, const char *too_large, unsigned char **buf, size_t *len,
                    DnErr *err);

#endif
