/* Adam against a textbook double-precision Adam (Kingma & Ba with torch's eps
 * placement: p -= lr * mhat / (sqrt(vhat) + eps)) over 3 steps, with the
 * learning rate set as the published loop does (lr_schedule of the previous
 * global step), and the step-1 closed form p1 = p0 - lr g / (|g| + eps).
 * Tolerance: parameters start at 0 so they stay ~lr in size and float32
 * round-off (a few ulp per op, ~1e-7 relative) is not swamped by an offset;
 * 2e-6 relative + 1e-12 absolute admits that and nothing like a wrong bias
 * correction (relative error >= 1e-3 at t <= 3). One parameter starts at 1.5
 * and is compared to 2 float ulp of 1.5 (~2.4e-7). */
#include <math.h>
#include <stdio.h>
#include "../src/train/adam.h"
#include "testutil.h"

#define N 6

int main(void) {
    const double g[3][N] = {
        {0.3, -2.0, 1e-3, 0.0, 5.0, -0.7},
        {-0.1, -1.5, 2e-3, 0.0, 4.0, 0.7},
        {0.25, 0.5, -1e-3, 0.0, -3.0, 0.2},
    };
    const double p0[N] = {0, 0, 0, 0, 0, 1.5};
    const double lrate = 5e-3;
    const int decay = 1; /* decay_steps 1000: the schedule changes visibly */

    Adam a;
    CHECK(adam_init(&a, N) == 0);
    CHECK(a.beta1 == 0.9 && a.beta2 == 0.999 && a.eps == 1e-8 && a.t == 0);
    real p[N], gr[N];
    double rp[N], rm[N] = {0}, rv[N] = {0};
    for (int i = 0; i < N; i++) p[i] = (real)(rp[i] = p0[i]);

    for (long long gs = 0; gs < 3; gs++) {
        double lr = gs == 0 ? lrate : lr_schedule(lrate, decay, gs - 1);
        for (int i = 0; i < N; i++) gr[i] = (real)g[gs][i];
        adam_step(&a, p, gr, lr);
        double t = (double)(gs + 1);
        for (int i = 0; i < N; i++) {
            double gi = (double)gr[i];
            rm[i] = 0.9 * rm[i] + 0.1 * gi;
            rv[i] = 0.999 * rv[i] + 0.001 * gi * gi;
            double mhat = rm[i] / (1 - pow(0.9, t)), vhat = rv[i] / (1 - pow(0.999, t));
            rp[i] -= lr * mhat / (sqrt(vhat) + 1e-8);
        }
        char lab[64];
        snprintf(lab, sizeof lab, "step %lld params", gs + 1);
        tu_close(lab, p, rp, N - 1, 2e-6, 1e-12);
        snprintf(lab, sizeof lab, "step %lld param at 1.5", gs + 1);
        tu_close(lab, p + N - 1, rp + N - 1, 1, 0.0, 2.4e-7);
        snprintf(lab, sizeof lab, "step %lld m", gs + 1);
        tu_close(lab, a.m, rm, N, 2e-6, 0.0);
        snprintf(lab, sizeof lab, "step %lld v", gs + 1);
        tu_close(lab, a.v, rv, N, 2e-6, 0.0);
        if (gs == 0) {
            /* Bias correction makes the first step lr * sign(g), up to eps. */
            double want[N];
            for (int i = 0; i < N; i++) want[i] = p0[i] - lrate * g[0][i] / (fabs(g[0][i]) + 1e-8);
            tu_close("step 1 closed form", p, want, N - 1, 2e-6, 1e-12);
        }
        CHECK(p[3] == 0); /* zero gradient: m = 0, no move */
    }
    CHECK(a.t == 3);
    adam_free(&a);

    /* Schedule: float division in the exponent (smooth decay). */
    double r = lr_schedule(5e-4, 250, 0);
    CHECK(r == 5e-4);
    r = lr_schedule(5e-4, 250, 250000);
    CHECK(fabs(r - 5e-5) <= 1e-15 * 5e-5 * 10);
    r = lr_schedule(5e-4, 250, 125000);
    CHECK(fabs(r - 5e-4 * sqrt(0.1)) <= 1e-15);
    r = lr_schedule(5e-4, 250, 1);
    CHECK(r < 5e-4 && r > 5e-4 * 0.99999);
    printf("lr_schedule(5e-4, 250, 1) = %.17g\n", r);
    return tu_finish("test32_adam");
}
