/* The published iteration windows, at their boundaries (first and last
 * iteration on each side). run_nerf.py counts iterations i from 1 (our step
 * + 1) and uses force_naive = i < kernel_start_iter and the align loss for
 * align_start_iter <= i <= align_end_iter (both ends inclusive). Checked
 * through train_step_grad: which rays it renders (kernel or plain), whether
 * the loss holds the align term, and that the DSK gets no gradient before it
 * starts. */
#include <math.h>
#include <stdio.h>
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

    step_work_free(&w);
    model_free(&m);
    return tu_finish("test64_step_windows");
}
