#include "runtime.h"
#include <stdlib.h>
#include <unistd.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif

/* Debian's OpenBLAS 0.3.21 runs its AVX2 kernels on AVX-512 CPUs it does not
 * recognise; its SkylakeX kernels are ~1.5x faster here (bench_mlp). libgomp's
 * threads busy-wait at every barrier unless OMP_WAIT_POLICY is passive: on a
 * machine busy with other work a waiting thread then burns the time slice its
 * partner needs (bench/busy_machine.sh). */
void dn_runtime_env(char **argv) {
    if (getenv("DN_NO_REEXEC")) return;
    int set = 0;
    if (!getenv("OMP_WAIT_POLICY")) {
        setenv("OMP_WAIT_POLICY", "passive", 1);
        set = 1;
    }
#if defined(__x86_64__) && defined(__GNUC__)
    __builtin_cpu_init();
    if (!getenv("OPENBLAS_CORETYPE") && __builtin_cpu_supports("avx512f")) {
        setenv("OPENBLAS_CORETYPE", "SkylakeX", 1);
        set = 1;
    }
#endif
    if (set) execv("/proc/self/exe", argv); /* failed: go on as we are */
}

/* A training step mallocs and frees work buffers of up to a few MB (DSK, tone
 * curve, renderer). With glibc's defaults those above its adaptive mmap threshold
 * are mapped and unmapped each time, and a freed heap top is trimmed: ~700 page
 * faults per demo step, each a trap into a virtualised kernel. The largest mmap
 * threshold glibc takes (32 MB) and no trimming keep them in the heap; the
 * process holds on to its peak, which it reaches every step anyway. */
void dn_heap_keep(void) {
#ifdef __GLIBC__
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
    mallopt(M_TRIM_THRESHOLD, -1);
#endif
}
