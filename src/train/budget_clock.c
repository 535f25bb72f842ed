#include "budget_clock.h"
#include "../io/read_file.h"
#include <errno.h>
#include <stdio.h>
#include <string.h>

int budget_clock_read(const char *dir) {
    char path[4200], line[16] = {0};
    snprintf(path, sizeof path, "%s/%s", dir, BUDGET_CLOCK_FILE);
    FILE *f = dn_fopen_regular(path, "r");
    if (!f) return -1;
    const int got = fgets(line, sizeof line, f) != NULL;
    fclose(f);
    if (!got) return -1;
    if (!strcmp(line, "cpu\n")) return 1;
    if (!strcmp(line, "wall\n")) return 0;
    return -1;
}

int budget_clock_write(const char *dir, int cpu, DnErr *err) {
    char path[4200], tmp[4300];
    snprintf(path, sizeof path, "%s/%s", dir, BUDGET_CLOCK_FILE);
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "w");
    if (!f) {
        dn_fail(err, "%s: cannot write: %s", tmp, strerror(errno));
        return -1;
    }
    const int ok = fputs(cpu ? "cpu\n" : "wall\n", f) >= 0;
    if (fclose(f) != 0 || !ok || rename(tmp, path) != 0) {
        dn_fail(err, "%s: cannot write: %s", path, strerror(errno));
        remove(tmp);
        return -1;
    }
    return 0;
}
