/* Process-wide settings the program and its benchmarks share, so that a bench
 * measures what `deblur-nerf` runs. */
#ifndef DN_RUNTIME_H
#define DN_RUNTIME_H

/* Sets the environment the libraries read when they load (OMP_WAIT_POLICY,
 * OPENBLAS_CORETYPE) and re-executes the program once; a user's own settings are
 * kept, DN_NO_REEXEC=1 disables it. Returns only when nothing had to change (or
 * execv failed). */
void dn_runtime_env(char **argv);

/* Keeps freed heap memory in the process instead of handing it back to the kernel
 * after every step (glibc only; elsewhere a no-op). */
void dn_heap_keep(void);

#endif
