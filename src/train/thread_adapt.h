/* Fewer threads while other processes keep the cores busy. OpenMP's threads
 * meet at a barrier many times a step: beside busy processes each of them is
 * preempted in turn and the others sleep waiting for it, so two threads may do
 * less than one (bench/busy_machine.sh: the demo's 2 threads beside two busy
 * processes 2.7-8 it/s from one sitting to the next, one thread 8.1 every
 * time). Between steps the controller counts the runnable tasks of the machine
 * that are not this program's (/proc/loadavg, /proc/self/task; less one per
 * online CPU outside this process's affinity, as the tasks there are counted
 * too) and uses min(max, cores - others) threads, at least 1 (max when no other
 * task runs), once that count has held for a while. Only for a trainer whose
 * numbers do not depend on the thread count. */
#ifndef DN_THREAD_ADAPT_H
#define DN_THREAD_ADAPT_H

typedef struct {
    int max;         /* the most threads (the configured count) */
    int cur;         /* in use */
    int cores;       /* CPUs this process may run on */
    int elsewhere;   /* online CPUs it may not run on (their tasks are not its concern) */
    int want, held;  /* the last decision and for how many samples in a row */
    double ema;      /* smoothed count of other runnable tasks */
    double next_t;   /* wall time of the next sample */
    int on;
} ThreadAdapt;

void thread_adapt_init(ThreadAdapt *a, int max_threads, int on);
/* Call between steps with the wall clock; returns the thread count to use from
 * now on (changes it with omp_set_num_threads when it changes). */
int thread_adapt_step(ThreadAdapt *a, double now);
/* One sample of the other runnable tasks: the decision (a->cur) without reading
 * /proc or touching OpenMP (thread_adapt_step's core; for the tests). A new
 * count takes effect on the THREAD_ADAPT_HOLD-th sample in a row that asks for it. */
void thread_adapt_sample(ThreadAdapt *a, int others);
#define THREAD_ADAPT_HOLD 10

#endif
