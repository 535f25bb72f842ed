#include "clock.h"
#include <time.h>

static double secs(clockid_t id) {
    struct timespec t;
    clock_gettime(id, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

double dn_wall_s(void) { return secs(CLOCK_MONOTONIC); }
double dn_cpu_s(void) { return secs(CLOCK_PROCESS_CPUTIME_ID); }
