#include "err.h"
#include <stdarg.h>
#include <stdio.h>

int dn_fail(DnErr *err, const char *fmt, ...) {
    if (err) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err->msg, sizeof err->msg, fmt, ap);
        va_end(ap);
        /* Messages quote names read from files (tensor names, image paths, a
         * decoder's reason): control bytes there must not break the one line. */
        for (char *p = err->msg; *p; p++)
            if ((unsigned char)*p < 0x20 || *p == 0x7f) *p = '?';
    }
    return -1;
}
