/* Where a helper program (colmap, ffmpeg, ffprobe) is on PATH, so that it can
 * be spawned with an argv array and a missing one reported in one line. */
#ifndef DN_FIND_PROGRAM_H
#define DN_FIND_PROGRAM_H
#include <stddef.h>

/* Looks name up on PATH as execvp would (unset PATH: /usr/bin:/bin; an empty
 * entry is the current directory): an executable regular file. 0 and its path
 * in out, or -1. */
int find_program(const char *name, char *out, size_t cap);

#endif
