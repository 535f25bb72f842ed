/* Error reporting: functions that can fail take a DnErr* and return 0 on
 * success, -1 on failure with a one-line message in err->msg. */
#ifndef DN_ERR_H
#define DN_ERR_H

typedef struct {
    char msg[1024];
} DnErr;

/* Formats the message into err (if non-NULL; control characters become '?') and
 * returns -1. */
int dn_fail(DnErr *err, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

#endif
