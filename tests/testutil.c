#include "testutil.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "../src/io/npy.h"

int tu_failures = 0;

const char *tu_golden_path(const char *gcase, const char *name) {
    static char path[1024];
    snprintf(path, sizeof path, "%s/%s/%s.npy", DN_GOLDEN_DIR, gcase, name);
    return path;
}

double *tu_load_f64(const char *gcase, const char *name, size_t *count) {
    NpyArray a;
    DnErr err;
    if (npy_load(tu_golden_path(gcase, name), &a, &err) != 0) {
        /* a missing golden file fails the test (never a skip) */
        fprintf(stderr, "FAIL: cannot load golden %s/%s: %s\n", gcase, name, err.msg);
        printf("FAIL: golden file missing or unreadable: %s\n", tu_golden_path(gcase, name));
        exit(1);
    }
    double *d = malloc((a.count ? a.count : 1) * sizeof(double));
    for (size_t i = 0; i < a.count; i++) d[i] = npy_get(&a, i);
    if (count) *count = a.count;
    npy_free(&a);
    return d;
}

real *tu_load(const char *gcase, const char *name, size_t *count) {
    size_t n;
    double *d = tu_load_f64(gcase, name, &n);
    real *r = malloc((n ? n : 1) * sizeof(real));
    for (size_t i = 0; i < n; i++) r[i] = (real)d[i];
    free(d);
    if (count) *count = n;
    return r;
}

int tu_close(const char *label, const real *a, const double *b, size_t n, double rtol, double atol) {
    size_t worst = 0;
    double worst_excess = -1, worst_err = 0;
    int ok = 1;
    for (size_t i = 0; i < n; i++) {
        double e = fabs((double)a[i] - b[i]);
        double lim = atol + rtol * fabs(b[i]);
        if (!(e <= lim)) ok = 0;
        double excess = isnan(e) ? INFINITY : e - lim;
        if (excess > worst_excess) { worst_excess = excess; worst = i; worst_err = e; }
    }
    printf("%-44s %s  n=%zu worst[%zu]: got %.10g want %.10g (abs err %.3g)\n", label, ok ? "ok  " : "FAIL",
           n, worst, n ? (double)a[worst] : 0.0, n ? b[worst] : 0.0, worst_err);
    if (!ok) tu_failures++;
    return ok;
}

int tu_close_norm(const char *label, const real *a, const double *b, size_t n, double tol) {
    double maxb = 0, maxe = 0;
    size_t worst = 0;
    for (size_t i = 0; i < n; i++) {
        double e = fabs((double)a[i] - b[i]);
        if (isnan(e)) e = INFINITY;
        if (fabs(b[i]) > maxb) maxb = fabs(b[i]);
        if (e > maxe) { maxe = e; worst = i; }
    }
    double rel = maxb > 0 ? maxe / maxb : maxe;
    int ok = rel <= tol;
    printf("%-44s %s  n=%zu max|err|/max|want| = %.3g (tol %.1g) worst[%zu]\n", label, ok ? "ok  " : "FAIL", n, rel,
           tol, worst);
    if (!ok) tu_failures++;
    return ok;
}

int tu_finish(const char *name) {
    if (tu_failures) {
        printf("%s: FAIL (%d checks failed)\n", name, tu_failures);
        return 1;
    }
    printf("%s: PASS\n", name);
    return 0;
}
