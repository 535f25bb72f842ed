/* The thread count and placement while other processes keep the cores busy.
 * OpenMP's threads meet at a barrier many times a step: beside busy processes a
 * thread waits for a partner preempted on another CPU, so two threads may do
 * less than one, and what is faster depends on the host and on where the kernel
 * puts the threads (bench/busy_machine.sh, the demo's 2 threads beside two busy
 * processes on 2 cores: session 20 2.7-8 it/s free, session 21 8.3-11.6; one
 * thread 8.1; both threads packed onto one CPU 11.4). Between steps the
 * controller counts the runnable tasks of the machine that are not this
 * program's (/proc/loadavg, /proc/self/task; less one per online CPU outside
 * this process's affinity, as the tasks there are counted too). Nothing else
 * running (or cores enough for all): the configured count, free. Otherwise, once
 * the load has held a while, it does not guess: it times steps at each candidate
 * in turn (a trial): the configured count free, the same packed onto
 * cores - others CPUs, and cores - others threads free; it keeps the fastest,
 * the last unless another is faster by THREAD_ADAPT_MARGIN. A new trial when
 * cores - others changes, every THREAD_ADAPT_RETRY samples, and when the choice
 * runs slower than another candidate timed (median of THREAD_ADAPT_WATCH steps,
 * THREAD_ADAPT_WATCH_MARGIN). Only for a trainer whose numbers do not depend on
 * the thread count. */
#ifndef DN_THREAD_ADAPT_H
#define DN_THREAD_ADAPT_H

#define THREAD_ADAPT_HOLD 10   /* load samples (one per step, at most 10 a second) */
#define THREAD_ADAPT_BLOCK 6   /* steps per block; the first of each is not counted (the switch) */
#define THREAD_ADAPT_ROUNDS 2
#define THREAD_ADAPT_RETRY 300 /* samples between trials under a steady load (30 s on the demo) */
#define THREAD_ADAPT_MARGIN 0.05
#define THREAD_ADAPT_WATCH 12   /* steps per check of a choice */
#define THREAD_ADAPT_WATCH_MARGIN 0.15

typedef struct {
    int max;         /* the most threads (the configured count) */
    int cur;         /* in use */
    int cores;       /* CPUs this process may run on */
    int elsewhere;   /* online CPUs it may not run on (their tasks are not its concern) */
    int busy_last, held; /* the last sample's load (others, rounded), for how many samples in a row */
    double ema;      /* smoothed count of other runnable tasks */
    double next_t;   /* wall time of the next sample */
    int on;
    int pack;        /* CPUs the team is packed onto (0: free; thread_adapt_step applies it) */
    /* trials: THREAD_ADAPT_ROUNDS rounds of a block of THREAD_ADAPT_BLOCK steps at
     * each candidate: cand[q] threads packed onto cpack[q] CPUs (0: free) */
    int ncand, cand[3], cpack[3];
    int trial_step;  /* steps of the running trial so far; -1: none running */
    int nt[3];
    double ts[3][THREAD_ADAPT_ROUNDS * THREAD_ADAPT_BLOCK];
    double med[3];   /* the last trial's median wall seconds per step */
    int want_for;    /* the load rule's count the current choice was made for; -1 none */
    int since;       /* samples since the last trial */
    int decided;     /* set by the call that ended a trial (for the log line) */
    int chosen, watching, nw, rechecks; /* the choice under watch, its last steps, trials it asked for */
    double ws[THREAD_ADAPT_WATCH];
    int pin_ok, packed; /* packing allowed (no binding of the user's); applied */
    unsigned long all[1024 / (8 * sizeof(unsigned long))]; /* the process's CPUs (a cpu_set_t: 1024 bits) */
} ThreadAdapt;

void thread_adapt_init(ThreadAdapt *a, int max_threads, int on);
/* Call between steps with the wall clock and the wall seconds the last step took
 * (< 0: none, e.g. the first); returns the thread count to use from now on
 * (changes it with omp_set_num_threads when it changes). */
int thread_adapt_step(ThreadAdapt *a, double now, double step_s);
/* thread_adapt_step's core without /proc, OpenMP or affinity (for the tests):
 * thread_adapt_timed takes the last step's seconds and advances a running trial
 * (returns 1 while one runs: no samples then); thread_adapt_sample takes one
 * sample of the other runnable tasks. A new load takes effect on the
 * THREAD_ADAPT_HOLD-th sample in a row of it. Both set cur and pack only. */
int thread_adapt_timed(ThreadAdapt *a, double step_s);
void thread_adapt_sample(ThreadAdapt *a, int others);
/* Gives the threads all of the process's CPUs back (the end of training). */
void thread_adapt_end(ThreadAdapt *a);

#endif
