/* Pixel rays (published get_rays with pixel centres passed in) and the
 * published ndc_rays with its exact derivative. */
#include "rays.h"
#include <math.h>

void ray_for_pixel(const real *c2w, const double *K, real x, real y, real *o, real *d) {
    real dc[3] = {(real)((x - K[2]) / K[0]), (real)(-(y - K[5]) / K[4]), (real)-1};
    for (int r = 0; r < 3; r++) {
        d[r] = dc[0] * c2w[r * 4] + dc[1] * c2w[r * 4 + 1] + dc[2] * c2w[r * 4 + 2];
        o[r] = c2w[r * 4 + 3];
    }
}

/* Same operation order as the published code: shift o to z = -near, then
 * o_ndc = (ax px/pz, ay py/pz, 1 + 2n/pz), d_ndc = (ax (dx/dz - px/pz), ...,
 * -2n/pz) with ax = -1/(W/(2f)), ay = -1/(H/(2f)). pz is computed, not set to -n. */
void ndc_forward(double H, double W, double focal, double near, const real *o, const real *d,
                 real *o_ndc, real *d_ndc) {
    const real ax = (real)(-1. / (W / (2. * focal))), ay = (real)(-1. / (H / (2. * focal)));
    const real n = (real)near;
    real t = -(n + o[2]) / d[2];
    real px = o[0] + t * d[0], py = o[1] + t * d[1], pz = o[2] + t * d[2];
    o_ndc[0] = ax * px / pz;
    o_ndc[1] = ay * py / pz;
    o_ndc[2] = (real)1 + (real)2 * n / pz;
    d_ndc[0] = ax * (d[0] / d[2] - px / pz);
    d_ndc[1] = ay * (d[1] / d[2] - py / pz);
    d_ndc[2] = (real)-2 * n / pz;
}

/* Chain rule through the outputs to the shifted origin p and d, then through
 * p = o + t d with t = -(n + o.z)/d.z (dt/do.z = -1/d.z, dt/dd.z = -t/d.z). */
void ndc_backward(double H, double W, double focal, double near, const real *o, const real *d,
                  const real *go, const real *gd, real *do_, real *dd) {
    const real ax = (real)(-1. / (W / (2. * focal))), ay = (real)(-1. / (H / (2. * focal)));
    const real n = (real)near;
    real t = -(n + o[2]) / d[2];
    real px = o[0] + t * d[0], py = o[1] + t * d[1], pz = o[2] + t * d[2];
    real ipz = (real)1 / pz, ipz2 = ipz * ipz, idz = (real)1 / d[2];

    real gpx = ax * (go[0] - gd[0]) * ipz;
    real gpy = ay * (go[1] - gd[1]) * ipz;
    real gpz = (-ax * px * (go[0] - gd[0]) - ay * py * (go[1] - gd[1]) + (real)2 * n * (gd[2] - go[2])) * ipz2;

    /* direct dependence of d_ndc on d */
    real gdx = ax * gd[0] * idz, gdy = ay * gd[1] * idz;
    real gdz = -(ax * gd[0] * d[0] + ay * gd[1] * d[1]) * idz * idz;

    /* p = o + t d */
    real gt = gpx * d[0] + gpy * d[1] + gpz * d[2];
    do_[0] += gpx;
    do_[1] += gpy;
    do_[2] += gpz - gt * idz;
    dd[0] += gdx + t * gpx;
    dd[1] += gdy + t * gpy;
    dd[2] += gdz + t * gpz - gt * t * idz;
}

static real norm3(const real *d) {
#ifdef DN_REAL_IS_DOUBLE
    return sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
#else
    return sqrtf(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
#endif
}

void normalize3_forward(const real *d, real *v) {
    real nrm = norm3(d);
    v[0] = d[0] / nrm;
    v[1] = d[1] / nrm;
    v[2] = d[2] / nrm;
}

/* dv/dd = (I - v v^T) / |d| */
void normalize3_backward(const real *d, const real *dv, real *dd) {
    real nrm = norm3(d), inv = (real)1 / nrm;
    real v[3] = {d[0] * inv, d[1] * inv, d[2] * inv};
    real vd = v[0] * dv[0] + v[1] * dv[1] + v[2] * dv[2];
    for (int k = 0; k < 3; k++) dd[k] += (dv[k] - v[k] * vd) * inv;
}
