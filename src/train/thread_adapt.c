#define _GNU_SOURCE
#include "thread_adapt.h"
#include <dirent.h>
#include <sched.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>
#ifdef _OPENMP
#include <omp.h>
#endif

#define SAMPLE_S 0.1 /* seconds between samples */
#define HOLD THREAD_ADAPT_HOLD /* samples a new count must hold before it is used (1 s) */

static int affinity_cores(void) {
    cpu_set_t set;
    CPU_ZERO(&set);
    if (sched_getaffinity(0, sizeof set, &set) != 0) return 1;
    int n = CPU_COUNT(&set);
    return n > 0 ? n : 1;
}

/* Runnable tasks of the machine now (/proc/loadavg's "R/T"); -1 if unknown. */
static int machine_running(void) {
    FILE *f = fopen("/proc/loadavg", "r");
    if (!f) return -1;
    double a, b, c;
    int r = -1, t;
    if (fscanf(f, "%lf %lf %lf %d/%d", &a, &b, &c, &r, &t) != 5) r = -1;
    fclose(f);
    return r;
}

/* This program's runnable threads (state R in /proc/self/task/N/stat). */
static int own_running(void) {
    DIR *d = opendir("/proc/self/task");
    if (!d) return 1;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.') continue;
        char path[300], buf[512];
        snprintf(path, sizeof path, "/proc/self/task/%s/stat", e->d_name);
        FILE *f = fopen(path, "r");
        if (!f) continue;
        size_t k = fread(buf, 1, sizeof buf - 1, f);
        fclose(f);
        buf[k] = 0;
        const char *p = strrchr(buf, ')'); /* the name may hold spaces and parentheses */
        if (p && p[1] == ' ' && p[2] == 'R') n++;
    }
    closedir(d);
    return n > 0 ? n : 1; /* this thread runs */
}

void thread_adapt_init(ThreadAdapt *a, int max_threads, int on) {
    memset(a, 0, sizeof *a);
    a->max = max_threads > 0 ? max_threads : 1;
    a->cur = a->want = a->max;
    a->cores = affinity_cores();
    const long online = sysconf(_SC_NPROCESSORS_ONLN);
    a->elsewhere = online > a->cores ? (int)online - a->cores : 0;
    a->on = on && a->max > 1;
    a->ema = -1;
}

int thread_adapt_step(ThreadAdapt *a, double now) {
    if (!a->on || now < a->next_t) return a->cur;
    a->next_t = now + SAMPLE_S;
    const int all = machine_running();
    if (all < 0) return a->cur;
    const int was = a->cur;
    /* /proc/loadavg counts the whole machine (a container's host too): take the
     * tasks as filling the CPUs this process may not use first */
    thread_adapt_sample(a, all - own_running() - a->elsewhere);
#ifdef _OPENMP
    if (a->cur != was) omp_set_num_threads(a->cur);
#endif
    return a->cur;
}

void thread_adapt_sample(ThreadAdapt *a, int others) {
    if (others < 0) others = 0;
    a->ema = a->ema < 0 ? others : 0.7 * a->ema + 0.3 * others;
    const int busy = (int)(a->ema + 0.5);
    /* nothing else running: the configured count, even above the cores */
    int want = busy == 0 ? a->max : a->cores - busy;
    want = want < 1 ? 1 : want > a->max ? a->max : want;
    a->held = want == a->want ? a->held + 1 : 1;
    a->want = want;
    if (want != a->cur && a->held >= HOLD) a->cur = want;
}
