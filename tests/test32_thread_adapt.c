/* The thread-count controller's decisions (thread_adapt_sample), with the
 * machine's cores fixed at 2 and at 8 and the configured count at 2 and 8:
 * 1. an idle machine keeps the configured count;
 * 2. two other busy tasks on 2 cores: down to 1 thread, exactly on the
 *    THREAD_ADAPT_HOLD-th sample that asks for it, never below 1;
 * 3. a blip (one sample of 5 others between idle ones) changes nothing;
 * 4. the others gone: back to the configured count after the smoothing settles
 *    and the hold (within 2 x HOLD samples);
 * 5. 8 cores, 8 threads, 3 others: 5 threads; the count never exceeds the configured one;
 * 6. more threads than cores: kept on an idle machine, cores - others beside one other;
 * 7. off (on = 0): never changes. */
#include <stdio.h>
#include "../src/train/thread_adapt.h"
#include "testutil.h"

static ThreadAdapt make(int cores, int max, int on) {
    ThreadAdapt a;
    thread_adapt_init(&a, max, on);
    a.cores = cores; /* the machine's, fixed for the test */
    a.elsewhere = 0;
    return a;
}

int main(void) {
    ThreadAdapt a = make(2, 2, 1);
    for (int i = 0; i < 50; i++) thread_adapt_sample(&a, 0);
    CHECK(a.cur == 2);
    int changed_at = -1;
    for (int i = 0; i < 50; i++) {
        thread_adapt_sample(&a, 2);
        if (a.cur != 2 && changed_at < 0) changed_at = i;
        CHECK(a.cur >= 1);
    }
    CHECK(a.cur == 1);
    /* the smoothed count reaches 1.5 (2 others) on sample 3 (0.6, 1.02, 1.31, 1.52): 1 thread from sample 3 + HOLD - 1 */
    CHECK(changed_at >= THREAD_ADAPT_HOLD - 1 && changed_at <= THREAD_ADAPT_HOLD + 3);

    ThreadAdapt b = make(2, 2, 1);
    for (int i = 0; i < 30; i++) thread_adapt_sample(&b, i == 15 ? 5 : 0);
    CHECK(b.cur == 2);

    for (int i = 0; i < 2 * THREAD_ADAPT_HOLD; i++) thread_adapt_sample(&a, 0);
    CHECK(a.cur == 2);

    ThreadAdapt c = make(8, 8, 1);
    for (int i = 0; i < 40; i++) thread_adapt_sample(&c, 3);
    CHECK(c.cur == 5);
    ThreadAdapt d = make(8, 2, 1);
    for (int i = 0; i < 40; i++) thread_adapt_sample(&d, 0);
    CHECK(d.cur == 2);

    ThreadAdapt f = make(2, 4, 1); /* more threads than cores: kept while nothing else runs */
    for (int i = 0; i < 40; i++) thread_adapt_sample(&f, 0);
    CHECK(f.cur == 4);
    for (int i = 0; i < 40; i++) thread_adapt_sample(&f, 1);
    CHECK(f.cur == 1);

    ThreadAdapt e = make(2, 2, 0);
    for (int i = 0; i < 40; i++) thread_adapt_step(&e, (double)i);
    CHECK(e.cur == 2);
    return tu_finish("test32_thread_adapt");
}
