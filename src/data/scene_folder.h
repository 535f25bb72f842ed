/* A scene folder is built under a temporary name beside it and renamed into
 * place at the end, so that a failure never leaves half of one; and the few
 * file operations that takes. */
#ifndef DN_SCENE_FOLDER_H
#define DN_SCENE_FOLDER_H
#include <stddef.h>
#include "../core/err.h"

int fs_is_dir(const char *path); /* follows links */
int fs_exists(const char *path); /* anything, a dangling link too */

/* rm -r without following links; errors are ignored (it only removes our own
 * temporary folders). */
void fs_rm_rf(const char *path);

/* Copies src to dst, which must not exist yet (O_EXCL). */
int fs_copy_file(const char *src, const char *dst, DnErr *err);

/* Creates the folder <parent>/.<base>.tmp-XXXXXX beside path (mkdtemp) into
 * out; -1 with errno set on failure. */
int scene_temp_beside(const char *path, char *out, size_t cap);

/* Renames the finished temporary folder tmp to scene; on failure removes tmp. */
int scene_finish(const char *tmp, const char *scene, DnErr *err);

#endif
