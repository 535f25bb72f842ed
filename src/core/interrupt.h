/* Ctrl-C / SIGTERM while a long external step runs (COLMAP, ffmpeg): caught
 * without SA_RESTART, so a blocking waitpid or read returns and the caller can
 * stop the child and clean up. dn_interrupted holds the signal (0: none). */
#ifndef DN_INTERRUPT_H
#define DN_INTERRUPT_H
#include <signal.h>

extern volatile sig_atomic_t dn_interrupted;

typedef struct {
    struct sigaction old_int, old_term;
} InterruptScope;

/* Clears dn_interrupted and installs the handler for SIGINT and SIGTERM. */
void interrupt_catch(InterruptScope *s);
/* Puts the previous handlers back (dn_interrupted is kept). */
void interrupt_release(const InterruptScope *s);

#endif
