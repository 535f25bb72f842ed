#include "signals.h"
#include <signal.h>
#include <string.h>
#include <unistd.h>

static volatile sig_atomic_t g_first; /* first signal number, 0: none */
static volatile sig_atomic_t g_count;
static struct sigaction g_old_int, g_old_term;
static int g_installed;

/* Async-signal-safe: only sig_atomic_t stores, write(2) and _exit(2). */
static void on_signal(int sig) {
    if (!g_first) g_first = sig;
    g_count = g_count + 1;
    if (g_count >= 3) {
        static const char msg[] = "deblur-nerf: third interrupt, exiting at once\n";
        ssize_t r = write(STDERR_FILENO, msg, sizeof msg - 1);
        (void)r;
        _exit(130);
    }
}

void train_signals_install(void) {
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaddset(&sa.sa_mask, SIGINT);
    sigaddset(&sa.sa_mask, SIGTERM);
    sa.sa_flags = SA_RESTART;
    g_first = 0;
    g_count = 0;
    sigaction(SIGINT, &sa, &g_old_int);
    sigaction(SIGTERM, &sa, &g_old_term);
    g_installed = 1;
}

void train_signals_restore(void) {
    if (!g_installed) return;
    sigaction(SIGINT, &g_old_int, NULL);
    sigaction(SIGTERM, &g_old_term, NULL);
    g_installed = 0;
}

int train_signals_pending(void) { return g_first; }

const char *train_signals_name(int sig) { return sig == SIGINT ? "SIGINT" : "SIGTERM"; }

void train_signals_raise(int sig) { on_signal(sig); }
