/* The physical blur models' geometry (their gradients are checked against
 * finite differences in test64_step_fd, through a whole training step):
 * - motion: no motion gives the pixel's own ray; a rotation w turns the
 *   direction by |w| about w (the quaternion (1, w/2) is a rotation by
 *   2 atan(|w|/2): exact for the rotation it parameterises); a translation
 *   moves only the origin; the bases sum to 1, the linear one hits both ends;
 *   the anchored path passes through the given pose at its anchor time;
 * - defocus: every lens ray meets the pixel's own ray at depth 1/kappa (what
 *   is in focus stays sharp) and leaves the lens disc of radius rho; the lens
 *   pattern's points lie in the unit disc, with equal area each;
 * - the plain model: the pixel's ray, weight 1.
 * Double build: identities to 1e-12. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "../src/model/blur.h"
#include "../src/render/rays.h"
#include "testutil.h"

static double dist3(const real *a, const real *b) {
    return sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}

int main(void) {
    const double a = 0.3;
    const real c2w[12] = {(real)cos(a), 0, (real)sin(a), 0.4, 0, 1, 0, -0.2, (real)-sin(a), 0, (real)cos(a), 1.5};
    const double K[9] = {50, 0, 30, 0, 50, 20, 0, 0, 1};
    const real x = 12.5, y = 33.5;
    real o0[3], d0[3], o[3], d[3];
    ray_for_pixel(c2w, K, x, y, o0, d0);

    /* motion */
    const real zero[6] = {0, 0, 0, 0, 0, 0};
    motion_ray(c2w, K, x, y, zero, o, d);
    CHECK(dist3(o, o0) <= 1e-15 && dist3(d, d0) <= 1e-15);
    const real xi[6] = {0.02, -0.05, 0.03, 0.1, -0.2, 0.05};
    motion_ray(c2w, K, x, y, xi, o, d);
    CHECK(fabs(o[0] - o0[0] - 0.1) < 1e-12 && fabs(o[1] - o0[1] + 0.2) < 1e-12 && fabs(o[2] - o0[2] - 0.05) < 1e-12);
    double nd = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), n0 = sqrt(d0[0] * d0[0] + d0[1] * d0[1] + d0[2] * d0[2]);
    CHECK(fabs(nd - n0) < 1e-12); /* a rotation keeps lengths */
    /* rotation angle 2 atan(|w|/2) about w: the component along w is kept */
    double wn = sqrt(0.02 * 0.02 + 0.05 * 0.05 + 0.03 * 0.03), ax[3] = {0.02 / wn, -0.05 / wn, 0.03 / wn};
    double pa = 0, pb = 0;
    for (int k = 0; k < 3; k++) pa += ax[k] * d[k], pb += ax[k] * d0[k];
    CHECK(fabs(pa - pb) < 1e-12);
    double cosang = 0, p0n = 0, p1n = 0, pd0[3], pd1[3];
    for (int k = 0; k < 3; k++) {
        pd0[k] = d0[k] - pb * ax[k];
        pd1[k] = d[k] - pa * ax[k];
        cosang += pd0[k] * pd1[k];
        p0n += pd0[k] * pd0[k];
        p1n += pd1[k] * pd1[k];
    }
    double ang = acos(cosang / sqrt(p0n * p1n)), want = 2 * atan(wn / 2);
    printf("motion: rotation by %.12f rad, expected %.12f\n", ang, want);
    CHECK(fabs(ang - want) < 1e-9);
    for (int ctrl = 2; ctrl <= MOTION_CTRL_MAX; ctrl += ctrl == 2 ? 2 : 1)
        for (int j = 0; j <= 10; j++) {
            double w[MOTION_CTRL_MAX], s = 0;
            motion_basis(ctrl, j / 10.0, w);
            for (int q = 0; q < ctrl; q++) {
                s += w[q];
                CHECK(w[q] >= -1e-15);
            }
            CHECK(fabs(s - 1) < 1e-14);
        }
    double w2[4];
    motion_basis(2, 0, w2);
    CHECK(w2[0] == 1 && w2[1] == 0);
    motion_basis(2, 1, w2);
    CHECK(w2[0] == 0 && w2[1] == 1);

    /* motion_anchor mean: the basis averaged over the exposure, against a
     * midpoint rule of 1e5 times (error ~ 1e-10 on smooth pieces; the knots
     * between segments fall on cell edges) */
    for (int ctrl = 2; ctrl <= 16; ctrl += ctrl == 2 ? 2 : 1) {
        if (ctrl == 3) continue;
        double wm[MOTION_CTRL_MAX], acc[MOTION_CTRL_MAX] = {0}, wq[MOTION_CTRL_MAX], worst = 0, sum = 0;
        motion_basis_mean(ctrl, wm);
        const int N = 100000;
        for (int i = 0; i < N; i++) {
            motion_basis(ctrl, (i + 0.5) / N, wq);
            for (int q = 0; q < ctrl; q++) acc[q] += wq[q] / N;
        }
        for (int q = 0; q < ctrl; q++) {
            worst = fmax(worst, fabs(acc[q] - wm[q]));
            sum += wm[q];
        }
        CHECK(worst < 1e-9);
        CHECK(fabs(sum - 1) < 1e-15);
    }

    /* motion anchor: the path passes through the given pose at the anchor
     * time (start: the first of 3 virtual cameras, middle and learn with
     * logit 0: the second), and the other cameras keep the path's shape
     * (their deltas differ by the control poses' differences); free: no */
    {
        int img0 = 0;
        real px0 = x, py0 = y;
        BlurBatch mbatch = {1, &img0, &px0, &py0, 40, 60, {50, 0, 30, 0, 50, 20, 0, 0, 1}, c2w};
        real Pm[19], act0[3], rays0[3 * 6], wt0[3], aux0;
        for (int k = 0; k < 12; k++) Pm[k] = (real)(0.02 * (k + 1) * (k % 2 ? -1 : 1)); /* 2 control poses */
        Pm[12] = 0;                                                                      /* anchor logit */
        /* mean: 2 control poses are linear, whose time average is the middle */
        const MotionAnchor an[5] = {MOTION_ANCHOR_START, MOTION_ANCHOR_MIDDLE, MOTION_ANCHOR_LEARN, MOTION_ANCHOR_FREE,
                                    MOTION_ANCHOR_MEAN};
        const int through[5] = {0, 1, 1, -1, 1};
        for (int t = 0; t < 5; t++) {
            BlurModel mm = blur_none;
            mm.kind = BLUR_MOTION;
            mm.motion = (MotionBlur){1, 2, 3, 0, 0, an[t], 0, 12, 0, 0, 0, 0, 0, 0, 0, 0, NULL, 0};
            blur_forward(&mm, Pm, &mbatch, NULL, act0, rays0, wt0, &aux0);
            for (int j = 0; j < 3; j++) {
                real oj[3], dj[3];
                for (int k = 0; k < 3; k++) {
                    oj[k] = rays0[6 * j + 2 * k];
                    dj[k] = rays0[6 * j + 2 * k + 1];
                }
                double e = dist3(oj, o0) + dist3(dj, d0);
                if (j == through[t]) CHECK(e < 1e-15);
                else CHECK(e > 1e-3);
            }
            /* the first camera's origin is the given one moved by v(0) - v(s) = -(s) (v1 - v0) */
            const double sa = an[t] == MOTION_ANCHOR_START ? 0 : an[t] == MOTION_ANCHOR_FREE ? -1 : 0.5;
            for (int k = 0; k < 3; k++) {
                double want = sa < 0 ? Pm[3 + k] : -sa * (Pm[9 + k] - Pm[3 + k]);
                CHECK(fabs(rays0[2 * k] - o0[k] - want) < 1e-14);
            }
        }
        /* motion_refine_pose: the path passes through the corrected pose (the
         * given one moved by the view's correction) at the anchor time */
        for (int k = 0; k < 6; k++) Pm[13 + k] = (real)(0.01 * (k + 1) * (k % 3 ? 1 : -1));
        BlurModel mm = blur_none;
        mm.kind = BLUR_MOTION;
        mm.motion = (MotionBlur){1, 2, 3, 0, 0, MOTION_ANCHOR_START, 0, 12, 1, 13, 0, 0, 0, 0, 0, 0, NULL, 0};
        blur_forward(&mm, Pm, &mbatch, NULL, act0, rays0, wt0, &aux0);
        real oc[3], dc[3], o2[3], d2[3];
        motion_ray(c2w, mbatch.K, x, y, Pm + 13, oc, dc);
        for (int k = 0; k < 3; k++) {
            o2[k] = rays0[2 * k];
            d2[k] = rays0[2 * k + 1];
        }
        CHECK(dist3(o2, oc) + dist3(d2, dc) < 1e-15);
        CHECK(dist3(oc, o0) > 1e-3); /* the correction moved it */
    }

    /* defocus: through blur_forward with 5 lens points of a view whose lens is (rho, kappa) */
    DefocusBlur df = {1, 5, 0.01, 2.0, 0, 0, 0};
    BlurModel bm = blur_none;
    bm.kind = BLUR_DEFOCUS;
    bm.defocus = df;
    real P[2] = {0.07, 0.4}; /* rho, kappa: focus at 2.5 */
    int img = 0;
    real px = x, py = y;
    BlurBatch b = {1, &img, &px, &py, 40, 60, {50, 0, 30, 0, 50, 20, 0, 0, 1}, c2w};
    real act[8], rays[5 * 6], wt[5], aux = 1;
    BlurRng rng = {3, 9, 1};
    blur_forward(&bm, P, &b, &rng, act, rays, wt, &aux);
    CHECK(aux == 0 && blur_rays_per_pixel(&bm) == 5);
    real focus0[3];
    for (int k = 0; k < 3; k++) focus0[k] = o0[k] + d0[k] / P[1];
    for (int j = 0; j < 5; j++) {
        real oj[3], fj[3];
        for (int k = 0; k < 3; k++) {
            oj[k] = rays[6 * j + 2 * k];
            fj[k] = oj[k] + rays[6 * j + 2 * k + 1] / P[1];
        }
        CHECK(dist3(fj, focus0) < 1e-12);     /* in focus at 1/kappa */
        CHECK(dist3(oj, o0) <= P[0] + 1e-12); /* on the lens disc */
        CHECK(fabs(wt[j] - 0.2) < 1e-15);
    }
    for (int n = 1; n <= 16; n++)
        for (int k = 0; k < n; k++) {
            double u, v;
            defocus_lens_point(k, n, 0.7, &u, &v);
            double r = sqrt(u * u + v * v);
            CHECK(r < 1 && fabs(r * r - (k + 0.5) / n) < 1e-12); /* equal-area rings */
        }

    /* blur_samples_late: the count follows the run's progress; buffers take the most */
    bm.samples_base = 5;
    bm.samples_late = 9;
    bm.late_at = 0.5;
    CHECK(blur_rays_per_pixel_max(&bm) == 9 && blur_rays_per_pixel(&bm) == 5);
    CHECK(blur_set_progress(&bm, 0.49) == 0 && blur_rays_per_pixel(&bm) == 5);
    CHECK(blur_set_progress(&bm, 0.5) == 1 && blur_rays_per_pixel(&bm) == 9 && bm.defocus.samples == 9);
    CHECK(blur_set_progress(&bm, 0.7) == 0 && blur_rays_per_pixel(&bm) == 9);
    CHECK(blur_set_progress(&bm, 0.2) == 1 && blur_rays_per_pixel(&bm) == 5); /* progress can fall: a resumed run given a larger budget */
    bm.kind = BLUR_MOTION;
    bm.motion.samples = 5;
    CHECK(blur_set_progress(&bm, 1) == 1 && bm.motion.samples == 9 && blur_rays_per_pixel_max(&bm) == 9);
    bm.samples_late = 0; /* off: unchanged */
    bm.motion.samples = 5;
    CHECK(blur_set_progress(&bm, 1) == 0 && bm.motion.samples == 5 && blur_rays_per_pixel_max(&bm) == 5);
    BlurModel none2 = blur_none;
    none2.samples_late = 9; /* ignored by the plain model (and the DSK) */
    CHECK(blur_set_progress(&none2, 1) == 0 && blur_rays_per_pixel_max(&none2) == 1);

    /* the plain model */
    blur_forward(&blur_none, P, &b, NULL, act, rays, wt, &aux);
    CHECK(wt[0] == 1 && blur_rays_per_pixel(&blur_none) == 1 && !blur_needs_ray_grad(&blur_none));
    for (int k = 0; k < 3; k++) CHECK(rays[2 * k] == o0[k] && rays[2 * k + 1] == d0[k]);
    /* motion_path_prior: 2 views x 3 control poses; the energy is the mean over
     * views of the squared steps in pixels (rotation x px_rot, translation x
     * px_trans), its gradient matches central differences, blur_forward reports
     * it as the aux term and blur_aux_weight gives its weight */
    {
        real Pp[36];
        for (int i = 0; i < 36; i++) Pp[i] = (real)(0.01 * sin(1.3 * i + 0.2));
        MotionBlur pm = (MotionBlur){2, 3, 3, 0, 0, MOTION_ANCHOR_START, 0, 0, 0, 0, 0.5, 300, 40, 0, 0, 0, NULL, 0};
        double want = 0;
        for (int v = 0; v < 2; v++)
            for (int q = 0; q < 2; q++)
                for (int k = 0; k < 6; k++) {
                    const double d = Pp[v * 18 + (q + 1) * 6 + k] - Pp[v * 18 + q * 6 + k], sk = k < 3 ? 300 : 40;
                    want += sk * sk * d * d / 2;
                }
        const double e = motion_path_prior(&pm, Pp, NULL, 0);
        CHECK(fabs(e - want) < 1e-12 * want && want > 1);
        real Gp[36] = {0};
        motion_path_prior(&pm, Pp, Gp, (real)0.5);
        double worst = 0;
        for (int i = 0; i < 36; i++) {
            const real keep = Pp[i], h = (real)1e-6;
            Pp[i] = keep + h;
            const double ep = motion_path_prior(&pm, Pp, NULL, 0);
            Pp[i] = keep - h;
            const double em = motion_path_prior(&pm, Pp, NULL, 0);
            Pp[i] = keep;
            const double fd = 0.5 * (ep - em) / (2 * h), err = fabs(fd - Gp[i]) / (fabs(fd) + 1e-3);
            if (err > worst) worst = err;
        }
        CHECK(worst < 1e-7); /* the energy is quadratic: central differences are exact up to rounding */
        BlurModel mm = blur_none;
        mm.kind = BLUR_MOTION;
        mm.motion = pm;
        mm.motion.num_img = 1; /* one view in this batch */
        const int img0 = 0;
        const real px0 = x, py0 = y;
        BlurBatch mbatch = {1, &img0, &px0, &py0, 40, 60, {50, 0, 30, 0, 50, 20, 0, 0, 1}, c2w};
        real act0[3], rays0[3 * 6], wt0[3], auxp = 0;
        blur_forward(&mm, Pp, &mbatch, NULL, act0, rays0, wt0, &auxp);
        /* the aux term comes weighted (motion_aux), its weight in the loss 1 */
        CHECK(fabs(auxp - 0.5 * motion_path_prior(&mm.motion, Pp, NULL, 0)) < 1e-12 && auxp > 0);
        CHECK(blur_aux_weight(&mm, 1) == 1);
        mm.motion.prior_w = 0;
        blur_forward(&mm, Pp, &mbatch, NULL, act0, rays0, wt0, &auxp);
        CHECK(auxp == 0 && blur_aux_weight(&mm, 1) == 0);
    }
    /* motion_gauge centroid: the mean over the views in mean_views of the
     * paths' time averages is taken out of every delta. 2 views, linear paths
     * from the start (their time average is the middle), the mean over view 0
     * only: view 0's middle camera sees the pixel's own ray, whatever its
     * control poses; view 1's cameras all move by minus view 0's middle */
    {
        real Pg[24];
        for (int i = 0; i < 24; i++) Pg[i] = (real)(0.02 * sin(0.9 * i + 0.4));
        int only0 = 0;
        BlurModel mm = blur_none;
        mm.kind = BLUR_MOTION;
        mm.motion = (MotionBlur){2, 2, 3, 0, 0, MOTION_ANCHOR_START, 0, 0, 0, 0, 0, 0, 0, 1, 0, 1, &only0, 0};
        const int imgs[2] = {0, 1};
        const real pxs[2] = {x, x}, pys[2] = {y, y};
        real c2w2[24]; /* both views at the same pose */
        for (int k = 0; k < 24; k++) c2w2[k] = c2w[k % 12];
        BlurBatch gb = {2, imgs, pxs, pys, 40, 60, {50, 0, 30, 0, 50, 20, 0, 0, 1}, c2w2};
        real actg[5], raysg[2 * 3 * 6], wtg[6], auxg;
        blur_forward(&mm, Pg, &gb, NULL, actg, raysg, wtg, &auxg);
        double e0 = 0;
        for (int k = 0; k < 3; k++) e0 += fabs(raysg[6 + 2 * k] - o0[k]) + fabs(raysg[6 + 2 * k + 1] - d0[k]);
        CHECK(e0 < 1e-14);
        for (int j = 0; j < 3; j++) /* view 1 at tau = j / 2: v(tau) - v(0) - m, m = (v1 - v0) / 2 of view 0 */
            for (int k = 0; k < 3; k++) {
                const double want = 0.5 * j * (Pg[12 + 9 + k] - Pg[12 + 3 + k]) - 0.5 * (Pg[9 + k] - Pg[3 + k]);
                CHECK(fabs(raysg[18 + 6 * j + 2 * k] - o0[k] - want) < 1e-14);
            }
        mm.motion.gauge_centroid = 0; /* off: view 0's path starts at its pose again */
        blur_forward(&mm, Pg, &gb, NULL, actg, raysg, wtg, &auxg);
        for (int k = 0; k < 3; k++) CHECK(fabs(raysg[2 * k] - o0[k]) < 1e-15 && fabs(raysg[2 * k + 1] - d0[k]) < 1e-15);
    }
    return tu_finish("test64_blur_models");
}
