/* A whole file into memory (readers that parse from a buffer: images, COLMAP
 * binary models). */
#ifndef DN_READ_FILE_H
#define DN_READ_FILE_H
#include <stddef.h>
#include <stdio.h>
#include "../core/err.h"

/* fopen(path, mode) for reading, of a regular file only: a FIFO named like an
 * input would block the open (and a device read for ever). NULL with errno:
 * EISDIR for a directory, EINVAL for another file that is not regular. */
FILE *dn_fopen_regular(const char *path, const char *mode);
/* The reason for a NULL of dn_fopen_regular with errno e, for a message. */
const char *dn_open_reason(int e);

/* Reads path into a malloc'ed *buf of *len bytes. max_bytes > 0: a larger file
 * fails with "PATH: too_large". */
int read_whole_file(const char *path, size_t max_bytes, const char *too_large, unsigned char **buf, size_t *len,
                    DnErr *err);

#endif
