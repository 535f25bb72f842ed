#define _GNU_SOURCE
#include "thread_adapt.h"
#include "../core/cmp.h"
#include <dirent.h>
#include <math.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#ifdef _OPENMP
#include <omp.h>
#endif

_Static_assert(sizeof(((ThreadAdapt *)0)->all) >= sizeof(cpu_set_t), "ThreadAdapt.all holds a cpu_set_t");

#define SAMPLE_S 0.1 /* seconds between samples */
#define HOLD THREAD_ADAPT_HOLD /* samples a new load must hold before it counts */
#define DEAD_BAND 0.75

/* Gives every thread of an n-thread team the CPU set s. */
static void team_affinity(const cpu_set_t *s, int n) {
#ifdef _OPENMP
#pragma omp parallel num_threads(n)
    (void)sched_setaffinity(0, sizeof *s, s); /* this thread only; a failure leaves it as it was */
#else
    (void)s, (void)n;
#endif
}

/* k of the process's CPUs, from the one this thread runs on: beside busy
 * processes that may move, a team packed onto the CPUs they leave (the kernel
 * moves them off) waits at its barriers for a partner on its own CPU, which
 * runs at once, instead of for one preempted on another (session 21: the demo's
 * 2 threads beside two busy processes on 2 cores, both on one CPU 11.4 it/s;
 * free 8.3-9.9; one on each CPU 8.3; 1 thread 8.1). */
static void pack_set(const cpu_set_t *all, int k, cpu_set_t *out) {
    int cpu[CPU_SETSIZE], nc = 0, at = 0;
    const int here = sched_getcpu();
    for (int c = 0; c < CPU_SETSIZE; c++)
        if (CPU_ISSET(c, all)) {
            if (c == here) at = nc;
            cpu[nc++] = c;
        }
    CPU_ZERO(out);
    for (int i = 0; i < k && i < nc; i++) CPU_SET(cpu[(at + i) % nc], out);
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
    a->cur = a->max;
    a->busy_last = -1;
    cpu_set_t *all = (cpu_set_t *)a->all;
    const int have_set = sched_getaffinity(0, sizeof *all, all) == 0;
    a->cores = have_set && CPU_COUNT(all) > 0 ? CPU_COUNT(all) : 1;
    const long online = sysconf(_SC_NPROCESSORS_ONLN);
    a->elsewhere = online > a->cores ? (int)online - a->cores : 0;
    a->on = on && a->max > 1;
    /* a user's own binding is kept */
    a->pin_ok = a->on && have_set && !getenv("OMP_PROC_BIND") && !getenv("OMP_PLACES") && !getenv("GOMP_CPU_AFFINITY");
    a->ema = -1;
    a->trial_step = -1;
    a->want_for = -1;
}

int thread_adapt_step(ThreadAdapt *a, double now, double step_s) {
    if (!a->on) return a->cur;
    const int was = a->cur;
    a->decided = 0;
    if (!thread_adapt_timed(a, step_s) && now >= a->next_t) {
        a->next_t = now + SAMPLE_S;
        const int all = machine_running();
        /* /proc/loadavg counts the whole machine (a container's host too): take the
         * tasks as filling the CPUs this process may not use first */
        if (all >= 0) thread_adapt_sample(a, all - own_running() - a->elsewhere);
    }
#ifdef _OPENMP
    if (a->cur != was) omp_set_num_threads(a->cur);
#endif
    if (a->pack != a->packed || (a->pack && a->cur != was)) {
        if (a->pack) {
            cpu_set_t s;
            pack_set((const cpu_set_t *)a->all, a->pack, &s);
            team_affinity(&s, a->cur);
        } else {
            /* every thread of the pool: libgomp keeps the threads of a larger team
             * waiting with their masks and hands them to the next one */
            team_affinity((const cpu_set_t *)a->all, a->max);
        }
        a->packed = a->pack;
    }
    return a->cur;
}

void thread_adapt_end(ThreadAdapt *a) {
    if (a->packed) team_affinity((const cpu_set_t *)a->all, a->max);
    a->packed = a->pack = 0;
}

static double median(double *v, int n) { return n == 0 ? 1e300 : dn_percentile(v, n, 50); }

static void use(ThreadAdapt *a, int k) {
    a->cur = a->cand[k];
    a->pack = a->cpack[k];
}

static void start_trial(ThreadAdapt *a) {
    for (int q = 0; q < a->ncand; q++) a->nt[q] = 0;
    a->trial_step = 0;
    a->nw = 0;
    use(a, 0);
}

int thread_adapt_timed(ThreadAdapt *a, double step_s) {
    if (a->trial_step < 0) {
        /* after a decision under load: watch the choice; a trial's few steps may
         * have caught the scheduler in a passing state, so a choice that runs
         * THREAD_ADAPT_WATCH_MARGIN slower than another candidate timed is timed again */
        if (a->watching && step_s >= 0) {
            a->ws[a->nw++] = step_s;
            if (a->nw == THREAD_ADAPT_WATCH) {
                a->nw = 0;
                double alt = 1e300;
                for (int q = 0; q < a->ncand; q++)
                    if (q != a->chosen && a->med[q] < alt) alt = a->med[q];
                if (median(a->ws, THREAD_ADAPT_WATCH) > (1 + THREAD_ADAPT_WATCH_MARGIN) * alt) {
                    a->rechecks++;
                    start_trial(a);
                    return 1;
                }
            }
        }
        return 0;
    }
    /* the step just done ran at candidate `which`; the first of a block paid for the switch */
    const int k = a->trial_step % THREAD_ADAPT_BLOCK, which = (a->trial_step / THREAD_ADAPT_BLOCK) % a->ncand;
    if (k > 0 && step_s >= 0) a->ts[which][a->nt[which]++] = step_s;
    if (++a->trial_step < THREAD_ADAPT_ROUNDS * a->ncand * THREAD_ADAPT_BLOCK) {
        use(a, (a->trial_step / THREAD_ADAPT_BLOCK) % a->ncand);
        return 1;
    }
    int best = 0;
    for (int q = 0; q < a->ncand; q++) {
        a->med[q] = median(a->ts[q], a->nt[q]);
        if (a->med[q] < a->med[best]) best = q;
    }
    /* the last candidate within THREAD_ADAPT_MARGIN of the fastest: the fewest
     * threads (the others' share), else packed (its speed holds; a free team's
     * comes and goes with where the kernel puts it), else free */
    int q = a->ncand - 1;
    while (q > 0 && (1 - THREAD_ADAPT_MARGIN) * a->med[q] > a->med[best]) q--;
    use(a, q);
    a->chosen = q;
    a->watching = 1;
    a->nw = 0;
    a->trial_step = -1;
    a->since = 0;
    a->decided = 1;
    return 1;
}

void thread_adapt_sample(ThreadAdapt *a, int others) {
    if (others < 0) others = 0;
    a->ema = a->ema < 0 ? others : 0.7 * a->ema + 0.3 * others;
    /* the smoothed count rounded, with a dead band: a load that hovers at x.5
     * (a task running half the time) keeps its level instead of flipping it
     * every sample and never holding */
    int busy = (int)(a->ema + 0.5);
    if (a->busy_last >= 0 && fabs(a->ema - a->busy_last) < DEAD_BAND) busy = a->busy_last;
    /* nothing else running: the configured count, even above the cores */
    int want = busy == 0 ? a->max : a->cores - busy;
    want = want < 1 ? 1 : want > a->max ? a->max : want;
    /* a load must hold a while: one that passes (the smoothed count falling
     * from 2 to 0 passes 1) starts no trial */
    a->held = busy == a->busy_last ? a->held + 1 : 1;
    a->busy_last = busy;
    a->since++;
    if (a->held < HOLD) return;
    if (want == a->max) { /* idle, or enough cores for all: no question */
        a->cur = a->max;
        a->pack = 0;
        a->want_for = want;
        a->watching = 0;
        return;
    }
    /* others run: measure the configured count free, packed onto the CPUs the
     * load rule leaves, and the load rule's count (again when those change) */
    if (want != a->want_for || a->since >= THREAD_ADAPT_RETRY) {
        a->want_for = want;
        a->ncand = 0;
        a->cand[a->ncand] = a->max, a->cpack[a->ncand++] = 0;
        if (a->pin_ok && want < a->cores) a->cand[a->ncand] = a->max, a->cpack[a->ncand++] = want;
        a->cand[a->ncand] = want, a->cpack[a->ncand++] = 0;
        start_trial(a);
    }
}
