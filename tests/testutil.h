/* Minimal test helpers: golden .npy loading into `real` buffers, tolerant
 * comparisons that report the worst element, and a failure counter. */
#ifndef DN_TESTUTIL_H
#define DN_TESTUTIL_H
#include <stddef.h>
#include "../src/core/real.h"

extern int tu_failures;

#define CHECK(cond)                                                                   \
    do {                                                                              \
        if (!(cond)) {                                                                \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
            tu_failures++;                                                            \
        }                                                                             \
    } while (0)

/* Path of a golden file: DN_GOLDEN_DIR/<case>/<name>.npy (static buffer). */
const char *tu_golden_path(const char *gcase, const char *name);
/* Loads a golden array converted to real; a missing or unreadable file fails
 * the test at once (message, exit 1), never skips it.
 * If count is non-NULL, stores the element count. Caller frees. */
real *tu_load(const char *gcase, const char *name, size_t *count);
/* Same, as doubles. */
double *tu_load_f64(const char *gcase, const char *name, size_t *count);

/* Compares n values: passes if |a - b| <= atol + rtol * |b| for every element.
 * Prints the label, the worst element and its error; returns 1 if ok. Counts failures. */
int tu_close(const char *label, const real *a, const double *b, size_t n, double rtol, double atol);
/* Relative error of the whole tensor: max|a - b| / max|b| <= tol (for gradients whose
 * small entries are dominated by round-off). Returns 1 if ok. Counts failures. */
int tu_close_norm(const char *label, const real *a, const double *b, size_t n, double tol);

/* Exit status of the test: prints PASS/FAIL. */
int tu_finish(const char *name);

#endif
