#include "interrupt.h"
#include <string.h>

volatile sig_atomic_t dn_interrupted;

static void on_signal(int sig) { dn_interrupted = sig; }

void interrupt_catch(InterruptScope *s) {
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal; /* no SA_RESTART */
    sigemptyset(&sa.sa_mask);
    dn_interrupted = 0;
    sigaction(SIGINT, &sa, &s->old_int);
    sigaction(SIGTERM, &sa, &s->old_term);
}

void interrupt_release(const InterruptScope *s) {
    sigaction(SIGINT, &s->old_int, NULL);
    sigaction(SIGTERM, &s->old_term, NULL);
}
