/* The published iteration windows, at their boundaries (first and last
 * iteration on each side). run_nerf.py counts iterations i from 1 (our step
 * + 1) and uses force_naive = i < kernel_start_iter and the align loss for
 * align_start_iter <= i <= align_end_iter (both ends inclusive). Checked
 * through train_step_grad: which rays it renders (kernel or plain), whether
 * the loss holds the align term, and that the DSK gets no gradient before it
 * starts. Then the distortion loss (distortion_loss) through the same step: in
 * the loss with its weight, and its gradient (mean over the step's rays) against
 * central finite differences of the step's loss on hash table entries. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/train/step.h"
#include "hash_fixture.h"
#include "testutil.h"

int main(void) {
    Config c;
    hash_fixture_config(&c, 1, 1.0 / 32);
    snprintf(c.kernel_type, sizeof c.kernel_type, "deformablesparsekernel");
    c.kernel_start_iter = 7;
    c.kernel_align_weight = 0.1;
    c.align_start_iter = 9;
    c.align_end_iter = 12;
    Model m;
    hash_fixture_build(&m, &c);

    enum { B = 4 };
    const real pose[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    int img[B] = {0, 0, 0, 0};
    real px[B] = {10.5, 30.5, 45.5, 5.5}, py[B] = {5.5, 20.5, 35.5, 12.5};
    real tg[B * 3] = {0.2, 0.4, 0.6, 0.1, 0.9, 0.3, 0.5, 0.5, 0.5, 0.7, 0.2, 0.1};
    Cameras cam = {pose, 40, 60, {50, 0, 30, 0, 50, 20, 0, 0, 1}};
    PixelBatch pb = {B, img, px, py, tg};
    StepWork w;
    CHECK(step_work_alloc(&w, &m, B, 4096) == 0);
    StepStats st;

    /* iteration i = step + 1 */
    static const struct {
        int iter, kernel, align;
    } cases[] = {
        {1, 0, 0},  /* first iteration */
        {6, 0, 0},  /* last before kernel_start_iter */
        {7, 1, 0},  /* kernel_start_iter itself */
        {8, 1, 0},  /* last before align_start_iter */
        {9, 1, 1},  /* align_start_iter */
        {12, 1, 1}, /* align_end_iter (inclusive) */
        {13, 1, 0}, /* first after it */
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        train_step_grad(&m, &cam, &pb, cases[i].iter - 1, 1, 1, &w, &st);
        char lab[96];
        snprintf(lab, sizeof lab, "iteration %d", cases[i].iter);
        int ok = st.used_kernel == cases[i].kernel && st.used_align == cases[i].align;
        /* rays: kernel_ptnum per pixel with the kernel, one without */
        ok &= st.rays == (long long)B * (cases[i].kernel ? c.kernel_ptnum : 1);
        /* the loss holds the align term exactly when the window is open */
        double want = st.mse + st.mse0 + (cases[i].align ? c.kernel_align_weight * st.align : 0);
        ok &= fabs(st.loss - want) <= 1e-15 * fabs(want);
        if (cases[i].kernel) ok &= st.align > 0; /* computed once the kernel runs */
        /* no DSK gradient before the start */
        double gd = 0;
        for (int ti = m.blur_t0; ti < m.blur_t1; ti++)
            for (size_t k = 0; k < m.ps.t[ti].count; k++) gd += fabs(m.ps.grad[m.ps.t[ti].offset + k]);
        ok &= cases[i].kernel ? gd > 0 : gd == 0;
        printf("%-16s %s kernel %d align %d rays %lld loss %.6g (mse %.6g align %.6g) |dDSK| %.3g\n", lab,
               ok ? "ok  " : "FAIL", st.used_kernel, st.used_align, st.rays, st.loss, st.mse, st.align, gd);
        if (!ok) tu_failures++;
    }
    /* kernel_start_iter 0 and 1 both mean from the first iteration */
    m.kernel_start_iter = 1;
    train_step_grad(&m, &cam, &pb, 0, 1, 1, &w, &st);
    CHECK(st.used_kernel == 1);
    m.kernel_start_iter = 0;
    train_step_grad(&m, &cam, &pb, 0, 1, 1, &w, &st);
    CHECK(st.used_kernel == 1);

    /* distortion loss: loss = mse + align + weight x mean distortion; FD of the loss.
     * Spread the densities so that rays hold several samples of weight. */
    m.kernel_start_iter = 1;
    m.distortion = 0.5;
    for (size_t i = 0; i < m.field.grid.table_floats; i++)
        m.ps.data[m.field.grid.table + i] = (real)(0.3 * sin(0.7 * (double)i));
    const long long stp = 20; /* after the align window: loss = mse + distortion */
    train_step_grad(&m, &cam, &pb, stp, 1, 1, &w, &st);
    CHECK(st.dist > 1e-5);
    CHECK(fabs(st.loss - (st.mse + 0.5 * st.dist)) <= 1e-12 * st.loss);
    real *g = malloc(sizeof(real) * m.ps.total);
    memcpy(g, m.ps.grad, sizeof(real) * m.ps.total);
    double gmax = 0;
    size_t imax = 0;
    for (size_t i = 0; i < m.field.grid.table_floats; i++)
        if (fabs(g[m.field.grid.table + i]) > gmax) gmax = fabs(g[m.field.grid.table + (imax = i)]);
    CHECK(gmax > 1e-8);
    int bad = 0, n = 0;
    for (size_t i = imax; i < m.field.grid.table_floats && n < 40; i++) {
        size_t j = m.field.grid.table + i;
        if (g[j] == 0) continue;
        const double eps = 1e-6;
        real keep = m.ps.data[j];
        m.ps.data[j] = keep + eps;
        train_step_grad(&m, &cam, &pb, stp, 1, 1, &w, &st);
        double lp = st.loss;
        m.ps.data[j] = keep - eps;
        train_step_grad(&m, &cam, &pb, stp, 1, 1, &w, &st);
        double lm = st.loss;
        m.ps.data[j] = keep;
        double fd = (lp - lm) / (2 * eps);
        if (!(fabs(fd - g[j]) <= 1e-6 * fmax(fabs(fd), gmax) + 1e-12)) bad++;
        n++;
    }
    printf("distortion loss 0.5: %d table entries, gradient against finite differences of the step loss: %s\n", n,
           bad ? "FAIL" : "ok");
    CHECK(n >= 10 && bad == 0);
    /* and it changes the gradient: without it the same step's gradient differs */
    m.distortion = 0;
    train_step_grad(&m, &cam, &pb, stp, 1, 1, &w, &st);
    CHECK(fabs(m.ps.grad[m.field.grid.table + imax] - g[m.field.grid.table + imax]) > 1e-6 * gmax);
    free(g);

    step_work_free(&w);
    model_free(&m);
    return tu_finish("test64_step_windows");
}
