#include "health.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int range_finite(const real *x, size_t n) {
    for (size_t i = 0; i < n; i++)
        if (!isfinite(x[i])) return 0;
    return 1;
}

int health_bad_tensor(const ParamSet *ps, const real *buf) {
    /* A NaN or an Inf anywhere makes the sum non-finite; in double a sum of finite
     * floats cannot overflow. (Double build: huge finite values could overflow;
     * the scan below then finds no bad tensor and the buffer counts as finite.) */
    double a[8] = {0};
    size_t n = ps->total, i = 0;
    for (; i + 8 <= n; i += 8) /* 8 independent sums: a few ms on millions of values */
        for (int k = 0; k < 8; k++) a[k] += (double)buf[i + k];
    for (; i < n; i++) a[0] += (double)buf[i];
    double s = ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]));
    if (isfinite(s)) return -1;
    for (int t = 0; t < ps->ntensors; t++)
        if (!range_finite(buf + ps->t[t].offset, ps->t[t].count)) return t;
    return -1;
}

int health_bad_grad_tensor(const ParamSet *ps) { return health_bad_tensor(ps, ps->grad); }

int health_inject_from_env(NanInject *inj, const ParamSet *ps, DnErr *err) {
    memset(inj, 0, sizeof *inj);
    const char *s = getenv("DN_INJECT_NAN");
    if (!s || !*s) return 0;
    char *end;
    long long it = strtoll(s, &end, 10), cnt = 1;
    if (end == s || it < 1) return dn_fail(err, "DN_INJECT_NAN=%s: expected <iteration>[:<count>[:<tensor>]]", s);
    if (*end == ':') {
        const char *c = end + 1;
        cnt = strtoll(c, &end, 10);
        if (end == c || cnt < 1) return dn_fail(err, "DN_INJECT_NAN=%s: expected <iteration>[:<count>[:<tensor>]]", s);
    }
    const char *name = ps->ntensors > 0 ? ps->t[0].name : "";
    if (*end == ':') name = end + 1;
    else if (*end) return dn_fail(err, "DN_INJECT_NAN=%s: expected <iteration>[:<count>[:<tensor>]]", s);
    if (!params_find(ps, name)) return dn_fail(err, "DN_INJECT_NAN=%s: the model has no tensor '%s'", s, name);
    inj->iter = it;
    inj->count = cnt;
    snprintf(inj->tensor, sizeof inj->tensor, "%s", name);
    return 0;
}

int health_inject_apply(const NanInject *inj, ParamSet *ps, long long iter) {
    if (inj->count <= 0 || iter < inj->iter || iter >= inj->iter + inj->count) return 0;
    const ParamTensor *t = params_find(ps, inj->tensor);
    if (!t || t->count == 0) return 0;
    ps->grad[t->offset + t->count / 2] = (real)NAN;
    return 1;
}
