#include "scene_folder.h"
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

int fs_is_dir(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

int fs_exists(const char *path) {
    struct stat st;
    return lstat(path, &st) == 0;
}

void fs_rm_rf(const char *path) {
    struct stat st;
    if (lstat(path, &st) != 0) return;
    if (S_ISDIR(st.st_mode)) {
        DIR *d = opendir(path);
        if (d) {
            struct dirent *e;
            while ((e = readdir(d))) {
                if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
                char sub[4200];
                snprintf(sub, sizeof sub, "%s/%s", path, e->d_name);
                fs_rm_rf(sub);
            }
            closedir(d);
        }
        rmdir(path);
    } else {
        unlink(path);
    }
}

int fs_copy_file(const char *src, const char *dst, DnErr *err) {
    int in = open(src, O_RDONLY);
    if (in < 0) return dn_fail(err, "%s: cannot open: %s", src, strerror(errno));
    int out = open(dst, O_WRONLY | O_CREAT | O_EXCL, 0644);
    if (out < 0) {
        close(in);
        return dn_fail(err, "%s: cannot create: %s", dst, strerror(errno));
    }
    char buf[1 << 16];
    ssize_t r;
    int rc = 0;
    while ((r = read(in, buf, sizeof buf)) > 0) {
        for (ssize_t off = 0; off < r;) {
            ssize_t w = write(out, buf + off, (size_t)(r - off));
            if (w < 0) {
                rc = dn_fail(err, "%s: write error: %s", dst, strerror(errno));
                break;
            }
            off += w;
        }
        if (rc) break;
    }
    if (r < 0 && !rc) rc = dn_fail(err, "%s: read error: %s", src, strerror(errno));
    if (close(out) != 0 && !rc) rc = dn_fail(err, "%s: write error: %s", dst, strerror(errno));
    close(in);
    return rc;
}

int scene_temp_beside(const char *path, char *out, size_t cap) {
    char buf[4096];
    snprintf(buf, sizeof buf, "%s", path);
    size_t n = strlen(buf);
    while (n > 1 && buf[n - 1] == '/') buf[--n] = 0;
    char *slash = strrchr(buf, '/');
    const char *base = slash ? slash + 1 : buf;
    if (slash == buf) snprintf(out, cap, "/.%s.tmp-XXXXXX", base);
    else if (slash) {
        *slash = 0;
        snprintf(out, cap, "%s/.%s.tmp-XXXXXX", buf, base);
    } else {
        snprintf(out, cap, ".%s.tmp-XXXXXX", base);
    }
    return mkdtemp(out) ? 0 : -1;
}

int scene_finish(const char *tmp, const char *scene, DnErr *err) {
    if (rename(tmp, scene) == 0) return 0;
    dn_fail(err, "%s: cannot rename the finished scene %s into place: %s", scene, tmp, strerror(errno));
    fs_rm_rf(tmp);
    return -1;
}
