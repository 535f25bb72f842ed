/* Kernel pictures: drawing primitives on small canvases, and the kernel points
 * that are drawn equal the DSK's outputs (pixel + q_k, softmax weights) for a
 * fixed tiny model whose MLP is set by hand so that the outputs have a closed form. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/core/params.h"
#include "../src/train/kernel_viz.h"
#include "testutil.h"

static void check_canvas(void) {
    enum { S = 20 };
    static float buf[S * S * 3];
    KvCanvas c = {S, S, buf};
    const float red[3] = {1, 0, 0};
    /* r = 3 at (10, 10): pixels whose centre is within 3: offsets +-0.5, +-1.5, +-2.5 with
     * a^2 + b^2 <= 9, i.e. all 36 but the 4 corners (2.5, 2.5): 32, centred on (10, 10) */
    kv_fill_disc(&c, 10, 10, 3, red, 1);
    int n = 0;
    double sx = 0, sy = 0;
    for (int y = 0; y < S; y++)
        for (int x = 0; x < S; x++)
            if (buf[(y * S + x) * 3] == 1) {
                n++;
                sx += x + 0.5;
                sy += y + 0.5;
                CHECK(buf[(y * S + x) * 3 + 1] == 0);
            }
    CHECK(n == 32);
    CHECK(n > 0 && sx / n == 10 && sy / n == 10);
    /* r = 1 at (5.2, 7.7): pixel centres (5.5, 7.5), (4.5, 7.5), (5.5, 8.5) only */
    memset(buf, 0, sizeof buf);
    kv_fill_disc(&c, 5.2, 7.7, 1, red, 0.5);
    n = 0;
    for (int i = 0; i < S * S; i++) n += buf[i * 3] != 0;
    CHECK(n == 3);
    CHECK(buf[(7 * S + 5) * 3] == 0.5f && buf[(7 * S + 4) * 3] == 0.5f && buf[(8 * S + 5) * 3] == 0.5f);
    /* a disc partly outside is clipped, not a crash */
    kv_fill_disc(&c, -1, 19.5, 4, red, 1);
    CHECK(buf[(19 * S + 0) * 3] == 1);
    /* a horizontal line covers the pixels between its ends once each (alpha 0.5 once) */
    memset(buf, 0, sizeof buf);
    kv_line(&c, 2.5, 4.5, 9.5, 4.5, red, 0.5);
    n = 0;
    for (int i = 0; i < S * S; i++) n += buf[i * 3] != 0;
    CHECK(n == 8);
    for (int x = 2; x <= 9; x++) CHECK(buf[(4 * S + x) * 3] == 0.5f);
    /* points far off the canvas or NaN (a diverged kernel) draw nothing there and finish at
     * once (the int conversions would overflow; a line of 1e300 px would never end); a line
     * from inside to far outside draws its part on the canvas */
    memset(buf, 0, sizeof buf);
    kv_fill_disc(&c, 1e300, -1e300, 3, red, 1);
    kv_fill_disc(&c, NAN, 5, 3, red, 1);
    kv_fill_disc(&c, 5, 5, 1e300, red, 1); /* covers the canvas: clipped to it */
    n = 0;
    for (int i = 0; i < S * S; i++) n += buf[i * 3] != 0;
    CHECK(n == S * S);
    memset(buf, 0, sizeof buf);
    kv_line(&c, NAN, 1, 5, 5, red, 1);
    kv_line(&c, 1e300, 1e300, -1e300, 1e299, red, 1);
    n = 0;
    for (int i = 0; i < S * S; i++) n += buf[i * 3] != 0;
    CHECK(n == 0);
    kv_line(&c, 0.5, 3.5, 4e9, 3.5, red, 1); /* ~1e9 steps were it not capped */
    CHECK(buf[(3 * S + 0) * 3] == 1 && buf[(3 * S + 2) * 3] == 1);
    /* upscale: nearest, times the gain */
    float src[2 * 1 * 3] = {0.2f, 0.4f, 0.6f, 1, 0, 0.5f}, dst[6 * 3 * 3];
    kv_upscale(src, 2, 1, 3, 0.5f, dst);
    CHECK(dst[0] == 0.1f && dst[(2 * 6 + 2) * 3 + 2] == 0.3f && dst[(1 * 6 + 3) * 3] == 0.5f && dst[(2 * 6 + 5) * 3 + 2] == 0.25f);
    /* dot size grows with the weight; uniform weights give the scale clamped to 3..6 */
    CHECK(fabs(kv_dot_radius(0.2, 5, 4) - 4) < 1e-12 && fabs(kv_dot_radius(0.2, 5, 16) - 6) < 1e-12);
    CHECK(kv_dot_radius(0.05, 5, 4) < kv_dot_radius(0.3, 5, 4) && kv_dot_radius(0.3, 5, 4) < kv_dot_radius(1, 5, 4));
    CHECK(kv_default_scale(210) == 5 && kv_default_scale(504) == 2 && kv_default_scale(50) == 8);
}

/* kernel_draw: dots at pixel + offset times the scale, point 0 red, radius from the weight */
static void check_draw(void) {
    enum { W = 16, H = 12, s = 4 };
    static float img[W * H * 3], out[W * s * H * s * 3];
    for (int i = 0; i < W * H * 3; i++) img[i] = 0.5f;
    real px[1] = {8.5}, py[1] = {6.5};
    double ux[2] = {8.5, 11.0}, uy[2] = {6.5, 3.0}, w[2] = {0.9, 0.1};
    kernel_draw(img, W, H, s, 1, px, py, 2, ux, uy, w, out);
    const int CW = W * s;
#define PX(x, y) (out + ((size_t)(y) * CW + (x)) * 3)
    float c0[3], c1[3];
    kv_point_color(0, c0);
    kv_point_color(1, c1);
    CHECK(c0[0] == 1 && c0[1] < 0.2f && c0[2] < 0.2f); /* point 0 red */
    CHECK(!memcmp(PX(34, 26), c0, sizeof c0));        /* canvas (34, 26) = image (8.5, 6.5) */
    CHECK(!memcmp(PX(44, 12), c1, sizeof c1));        /* canvas (44, 12) = image (11, 3) */
    /* point 0: radius 4 * (0.3 + 0.7 sqrt(1.8)) = 4.96, outline to 6.46; along the
     * diagonal away from the lines and the centre cross: pixel (31, 23) (centre 3.5 px
     * away) red, (29, 21) (6.4) the dark outline, (28, 20) (7.8) the dimmed image 0.5 * 0.7 */
    CHECK(!memcmp(PX(31, 23), c0, sizeof c0));
    CHECK(fabsf(PX(29, 21)[1] - 0.35f * 0.2f) < 1e-6f);
    CHECK(fabsf(PX(28, 20)[1] - 0.35f) < 1e-6f);
    CHECK(fabsf(PX(2, 45)[0] - 0.35f) < 1e-6f);
#undef PX
}

/* A DSK of 5 points on 2 views, MLP set so that, with pin = tanh(pattern_pos) * pi (the
 * in_embed input, x column 0) and h1 = pin_x + 4 (> 0 for |pin_x| < pi):
 *   dq = (c * h1 + bq0, bq1), logit = a * h1 + bw, dt = (bt0, bt1) (origin shift 0.01 dt).
 * Then q_k = tanh(pattern_pos_k) * hwindow + dq_k and w = softmax(logit). */
static void check_points(void) {
    Dsk d;
    memset(&d, 0, sizeof d);
    d.num_img = 2;
    d.num_pt = 5;
    d.hwindow = 10;
    d.random_hwindow = 0.15; /* must be ignored: the pictures are deterministic */
    d.init_radius = 0.1;
    d.in_embed = 2;
    d.img_embed = 4;
    d.spatial_embed = 2;
    d.num_hidden = 1;
    d.num_wide = 8;
    d.shortcut = 1;
    d.sv_trans = 1;
    ParamSet ps;
    params_init(&ps);
    dsk_register(&d, &ps, "kernelsnet");
    CHECK(params_alloc(&ps) == 0);
    real *P = ps.data;
    const double a = 0.8, c = 0.3, bq0 = 0.7, bq1 = -1.1, bw = 0.2, bt0 = 5, bt1 = -3;
    for (int v = 0; v < 2; v++)
        for (int k = 0; k < 5; k++)
            for (int j = 0; j < 2; j++) P[d.pattern_pos + (v * 5 + k) * 2 + j] = (real)(0.4 * sin(1.3 * (v * 10 + k * 2 + j) + 0.5));
    for (int i = 0; i < 2 * 4; i++) P[d.img_embed_off + i] = (real)(0.1 * i); /* feeds only zero weights */
    const Linear *l0 = &d.lin1[0], *l1 = &d.lin1[1];
    P[l0->w + 0] = 1;  /* h1_0 = x_0 + 4 */
    P[l0->b + 0] = 4;
    P[l1->w + 0 * l1->in] = 0, P[l1->b + 0] = (real)bt0; /* outputs: dt0, dt1, dq0, dq1, logit */
    P[l1->b + 1] = (real)bt1;
    P[l1->w + 2 * l1->in + 0] = (real)c, P[l1->b + 2] = (real)bq0;
    P[l1->b + 3] = (real)bq1;
    P[l1->w + 4 * l1->in + 0] = (real)a, P[l1->b + 4] = (real)bw;

    /* cameras: a rotated, translated view 1; 64 x 48, focal 100 */
    const double ca = cos(0.3), sa = sin(0.3), cb = cos(-0.2), sb = sin(-0.2);
    real poses[24] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    double Rz[9] = {ca, -sa, 0, sa, ca, 0, 0, 0, 1}, Ry[9] = {cb, 0, sb, 0, 1, 0, -sb, 0, cb}, T[3] = {0.5, -0.2, 1.0};
    for (int r = 0; r < 3; r++) {
        for (int q = 0; q < 3; q++) {
            double s = 0;
            for (int m = 0; m < 3; m++) s += Rz[r * 3 + m] * Ry[m * 3 + q];
            poses[12 + r * 4 + q] = (real)s;
        }
        poses[12 + r * 4 + 3] = (real)T[r];
    }
    Cameras cam;
    cam.poses = poses;
    cam.H = 48;
    cam.W = 64;
    double K[9] = {100, 0, 32, 0, 100, 24, 0, 0, 1};
    memcpy(cam.K, K, sizeof K);

    real px[9], py[9];
    kernel_grid(64, 48, 3, px, py);
    CHECK(px[0] == 10.5 && px[1] == 32.5 && px[2] == 53.5 && py[0] == 8.5 && py[3] == 24.5 && py[8] == 40.5);
    double ux[45], uy[45], w[45];
    DnErr err;
    double worst_p = 0, worst_w = 0;
    for (int v = 0; v < 2; v++) {
        CHECK(kernel_eval(&d, P, &cam, v, 9, px, py, ux, uy, w, &err) == 0);
        for (int i = 0; i < 9; i++) {
            double lg[5], mx = -1e300, s = 0;
            for (int k = 0; k < 5; k++) {
                double pin = tanh(P[d.pattern_pos + (v * 5 + k) * 2]) * DN_PI;
                lg[k] = a * (pin + 4) + bw;
                mx = lg[k] > mx ? lg[k] : mx;
            }
            for (int k = 0; k < 5; k++) s += exp(lg[k] - mx);
            for (int k = 0; k < 5; k++) {
                const real *pp = P + d.pattern_pos + (v * 5 + k) * 2;
                double pin = tanh(pp[0]) * DN_PI;
                double qx = tanh(pp[0]) * 10 + c * (pin + 4) + bq0, qy = tanh(pp[1]) * 10 + bq1;
                double ex = px[i] + qx, ey = py[i] + qy, ew = exp(lg[k] - mx) / s;
                double ep = fmax(fabs(ux[i * 5 + k] - ex), fabs(uy[i * 5 + k] - ey));
                worst_p = ep > worst_p ? ep : worst_p;
                worst_w = fmax(worst_w, fabs(w[i * 5 + k] - ew));
            }
        }
    }
    /* double throughout; the image-plane point is recovered by inverting the pose
     * rotation: round-off ~1e-13 px at focal 100, so 1e-9 px and 1e-12 in weight */
    printf("kernel points vs closed form: worst position %.2e px, worst weight %.2e\n", worst_p, worst_w);
    CHECK(worst_p < 1e-9);
    CHECK(worst_w < 1e-12);
    /* the offsets are not trivially zero and differ between views */
    double ux0[45], uy0[45], w0[45];
    kernel_eval(&d, P, &cam, 0, 9, px, py, ux0, uy0, w0, &err);
    CHECK(fabs(ux0[0] - ux[0]) > 0.1 && fabs(ux0[0] - px[0]) > 0.1);
    params_free(&ps);
}

int main(void) {
    check_canvas();
    check_draw();
    check_points();
    return tu_finish("test64_kernel_viz");
}
