/* The thread-count controller's decisions (thread_adapt_sample and the timed
 * trials of thread_adapt_timed), with the machine's cores fixed at 2 and at 8
 * and the configured count at 2, 4 and 8. A simulated step takes t_max seconds
 * at the configured count free, t_pack packed, t_few at fewer threads; a load
 * sample follows every step outside a trial, as thread_adapt_step does.
 * 1. an idle machine keeps the configured count free, and runs no trial;
 * 2. two other busy tasks on 2 cores: a trial starts on the THREAD_ADAPT_HOLD-th
 *    sample of that load (past the dead band), times 2 free, 2 packed onto 1 CPU and 1, and keeps
 *    the fastest (here 1 thread); no new trial under the same load before
 *    THREAD_ADAPT_RETRY samples;
 * 3. two threads free fastest: kept; packed fastest: packed onto 1 CPU; a
 *    choice that later runs THREAD_ADAPT_WATCH_MARGIN slower than another
 *    candidate timed is timed again;
 * 4. faster by less than THREAD_ADAPT_MARGIN than the fewest threads: those;
 * 5. the first step of each block (the switch) is not counted, a slow step
 *    that is counted does not move the median, and each counted step goes to
 *    the candidate that ran it;
 * 6. a steady load: a new trial after THREAD_ADAPT_RETRY samples, which follows
 *    a change of the speeds;
 * 7. a blip (one sample of 5 others between idle ones) starts no trial, nor
 *    does the smoothed load passing 1 on its way from 2 to 0; a load hovering
 *    at x.5 keeps its level (dead band), so the level holds and retries come;
 * 8. the others gone: back to the configured count, free;
 * 9. 8 cores, 8 threads, 3 others: candidates 8, 8 on 5 CPUs, 5; 8 cores,
 *    2 threads, 3 others: cores enough, no trial;
 * 10. more threads than cores: kept on an idle machine, a trial beside one other;
 * 11. no packing where the user binds the threads (pin_ok 0): two candidates;
 * 12. off (on = 0): never changes. */
#include <stdio.h>
#include "../src/train/thread_adapt.h"
#include "testutil.h"

static ThreadAdapt make(int cores, int max, int on) {
    ThreadAdapt a;
    thread_adapt_init(&a, max, on);
    a.cores = cores; /* the machine's, fixed for the test */
    a.elsewhere = 0;
    a.pin_ok = on;
    return a;
}

static int trials; /* trials ended during the last run() */

/* n steps beside `others` other tasks; slow_first: the first step of a new
 * candidate takes 10 x as long, and so does the third step of every trial
 * (counted: the median must ignore it) */
static void run3(ThreadAdapt *a, int others, int n, double t_max, double t_pack, double t_few, int slow_first) {
    trials = 0;
    int last = a->cur * 100 + a->pack;
    for (int i = 0; i < n; i++) {
        double t = a->pack ? t_pack : a->cur == a->max ? t_max : t_few;
        if (slow_first && (a->cur * 100 + a->pack != last || a->trial_step == 2)) t *= 10;
        last = a->cur * 100 + a->pack;
        a->decided = 0;
        if (!thread_adapt_timed(a, t)) thread_adapt_sample(a, others);
        trials += a->decided;
        CHECK(a->cur >= 1 && a->cur <= a->max && a->pack >= 0 && a->pack < a->cores);
    }
}

static void run(ThreadAdapt *a, int others, int n, double t_max, double t_few, int slow_first) {
    run3(a, others, n, t_max, 10 * t_max, t_few, slow_first); /* packing slow */
}

int main(void) {
    const int trial3 = THREAD_ADAPT_ROUNDS * 3 * THREAD_ADAPT_BLOCK;
    ThreadAdapt a = make(2, 2, 1);
    run(&a, 0, 50, 0.1, 0.2, 0);
    CHECK(a.cur == 2 && a.pack == 0 && trials == 0 && a.trial_step < 0);

    /* 2: the smoothed count (0.6, 1.02, 1.31, 1.52, 1.66, 1.77) leaves the dead band
     * around 1 on sample 5: the trial starts on sample 5 + HOLD - 1 */
    run(&a, 2, THREAD_ADAPT_HOLD + 4, 0.2, 0.1, 0);
    CHECK(a.trial_step < 0 && a.cur == 2);
    run(&a, 2, 1, 0.2, 0.1, 0);
    CHECK(a.trial_step == 0); /* started */
    CHECK(a.ncand == 3 && a.cand[0] == 2 && a.cpack[0] == 0 && a.cand[1] == 2 && a.cpack[1] == 1 &&
          a.cand[2] == 1 && a.cpack[2] == 0);
    run(&a, 2, trial3 - 1, 0.2, 0.1, 0);
    CHECK(trials == 0 && a.trial_step == trial3 - 1);
    run(&a, 2, 1, 0.2, 0.1, 0);
    CHECK(trials == 1 && a.cur == 1 && a.pack == 0 && a.trial_step < 0);
    CHECK(a.med[0] == 0.2 && a.med[1] == 2.0 && a.med[2] == 0.1);
    for (int q = 0; q < 3; q++) { /* every counted step went to the candidate that ran it */
        CHECK(a.nt[q] == THREAD_ADAPT_ROUNDS * (THREAD_ADAPT_BLOCK - 1));
        for (int i = 0; i < a.nt[q]; i++) CHECK(a.ts[q][i] == (q == 0 ? 0.2 : q == 1 ? 2.0 : 0.1));
    }
    run(&a, 2, 100, 0.2, 0.1, 0); /* the same load: no new trial before THREAD_ADAPT_RETRY */
    CHECK(trials == 0 && a.cur == 1);

    ThreadAdapt b = make(2, 2, 1); /* 3: two threads free fastest */
    run(&b, 2, 100, 0.08, 0.1, 0);
    CHECK(b.cur == 2 && b.pack == 0);
    ThreadAdapt p = make(2, 2, 1); /* packed fastest */
    run3(&p, 2, 100, 0.12, 0.085, 0.13, 0);
    CHECK(p.cur == 2 && p.pack == 1 && trials == 1);
    /* 3b: the packed choice later runs slower than the others timed (0.2 s against
     * 0.12 and 0.13): timed again within THREAD_ADAPT_WATCH steps, then free */
    run3(&p, 2, THREAD_ADAPT_WATCH, 0.12, 0.2, 0.13, 0);
    CHECK(p.rechecks == 1 && p.trial_step >= 0);
    run3(&p, 2, trial3, 0.12, 0.2, 0.13, 0);
    CHECK(trials == 1 && p.cur == 2 && p.pack == 0 && p.trial_step < 0);
    run3(&p, 2, 5 * THREAD_ADAPT_WATCH, 0.12, 0.2, 0.13, 0); /* as timed: no more */
    CHECK(p.rechecks == 1 && trials == 0);
    ThreadAdapt c = make(2, 2, 1); /* 4: faster by 2%, under the margin */
    run3(&c, 2, 100, 0.098, 0.099, 0.1, 0);
    CHECK(c.cur == 1 && c.pack == 0);
    ThreadAdapt d = make(2, 2, 1); /* 5: each candidate's first step 10x slower, and one counted step */
    run(&d, 2, 100, 0.08, 0.1, 1);
    CHECK(d.cur == 2 && d.pack == 0);
    CHECK(d.med[0] == 0.08 && d.med[2] == 0.1);
    CHECK(d.nt[0] == THREAD_ADAPT_ROUNDS * (THREAD_ADAPT_BLOCK - 1));
    int slow = 0;
    for (int i = 0; i < d.nt[0]; i++) slow += d.ts[0][i] > 0.5;
    CHECK(slow == 1); /* the third step was counted, the switches were not */

    /* 6: after RETRY samples (2 threads now faster) the controller follows */
    run(&a, 2, THREAD_ADAPT_RETRY + trial3 + 5, 0.05, 0.1, 0);
    CHECK(trials == 1 && a.cur == 2 && a.pack == 0);

    ThreadAdapt e = make(2, 2, 1); /* 7: a blip */
    for (int i = 0; i < 30; i++) thread_adapt_sample(&e, i == 15 ? 5 : 0);
    CHECK(e.cur == 2 && e.trial_step < 0);
    /* a load hovering at 0.5 (a task running every other sample) holds its level:
     * idle, no trial; then hovering at 1.5 beside it after a steady 1 holds 1 */
    for (int i = 0; i < 500; i++) thread_adapt_sample(&e, i % 2);
    CHECK(e.cur == 2 && e.trial_step < 0 && e.busy_last == 0 && e.held > 400);
    ThreadAdapt e2 = make(2, 2, 1);
    run(&e2, 1, 80, 0.2, 0.1, 0);
    CHECK(e2.cur == 1 && trials == 1);
    trials = 0;
    for (int i = 0; i < 2 * THREAD_ADAPT_RETRY; i++) {
        e2.decided = 0;
        if (!thread_adapt_timed(&e2, e2.cur == 2 ? 0.2 : 0.1)) thread_adapt_sample(&e2, 1 + i % 2);
        trials += e2.decided;
    }
    CHECK(e2.busy_last == 1 && e2.cur == 1 && trials >= 1); /* the retries still come */

    run(&a, 0, 2 * THREAD_ADAPT_HOLD, 0.5, 0.1, 0); /* 8: the others gone (2 -> 0 passes 1: no trial) */
    CHECK(a.cur == 2 && a.pack == 0 && trials == 0);
    run3(&p, 0, 2 * THREAD_ADAPT_HOLD, 0.12, 0.085, 0.13, 0);
    CHECK(p.cur == 2 && p.pack == 0 && trials == 0);

    ThreadAdapt f = make(8, 8, 1); /* 9 */
    run(&f, 3, 80, 0.2, 0.1, 0);
    CHECK(f.cur == 5 && f.pack == 0 && f.cand[1] == 8 && f.cpack[1] == 5 && trials == 1);
    ThreadAdapt g = make(8, 2, 1);
    run(&g, 3, 80, 0.2, 0.1, 0);
    CHECK(g.cur == 2 && trials == 0);

    ThreadAdapt h = make(2, 4, 1); /* 10 */
    run(&h, 0, 40, 0.1, 0.2, 0);
    CHECK(h.cur == 4 && trials == 0);
    run(&h, 1, 80, 0.2, 0.1, 0);
    CHECK(h.cur == 1 && trials == 1);

    ThreadAdapt u = make(2, 2, 1); /* 11 */
    u.pin_ok = 0;
    run3(&u, 2, 80, 0.12, 0.01, 0.1, 0);
    CHECK(u.ncand == 2 && u.cur == 1 && u.pack == 0 && trials == 1);

    ThreadAdapt o = make(2, 2, 0); /* 12 */
    for (int i = 0; i < 40; i++) thread_adapt_step(&o, (double)i, 0.1);
    CHECK(o.cur == 2);
    return tu_finish("test32_thread_adapt");
}
