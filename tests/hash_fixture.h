/* The small hash-backbone model the hash renderer tests share: 4 levels of a
 * 2^10 table (the finer ones hashed), 16-wide MLPs, a [-2, 2] box, one 60x40
 * view; parameters from seed 3. Tests tweak the Config between the two calls. */
#ifndef DN_TEST_HASH_FIXTURE_H
#define DN_TEST_HASH_FIXTURE_H
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "../src/render/hash_render.h"
#include "../src/train/model.h"
#include "testutil.h"

static inline void hash_fixture_config(Config *c, int ndc, double march_step) {
    config_defaults(c);
    snprintf(c->backbone, sizeof c->backbone, "hash");
    c->no_ndc = !ndc;
    c->hash_levels = 4;
    c->hash_log2_size = 10;
    c->hash_base_res = 4;
    c->hash_finest_res = 64;
    c->density_hidden = 16;
    c->color_hidden = 16;
    c->march_step = march_step;
    c->box_min = -2;
    c->box_max = 2;
}

static inline void hash_fixture_build(Model *m, const Config *c) {
    ModelScene sc = {1, 40, 60, 50, 0.5, 3.5, 2};
    DnErr err;
    if (model_build(m, c, &sc, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        exit(1);
    }
    model_init_params(m, 3);
}

/* The scalar the renderer FD checks differentiate: sum of rgb x G over nr rays,
 * plus dist x each ray's distortion loss when dist > 0. */
static inline double hash_fixture_loss(Model *m, RenderWork *w, int nr, const real *o, const real *d, const real *G,
                                       const RenderRng *rng, double dist) {
    render_forward(&m->rs, m->ps.data, w, nr, o, d, rng);
    const real *rgb = render_final_rgb(&m->rs, w);
    double L = 0;
    for (int i = 0; i < nr * 3; i++) L += rgb[i] * G[i];
    if (dist > 0) {
        real *v = malloc(sizeof(real) * (size_t)nr);
        hash_render_distortion(&m->rs, w, nr, v);
        for (int r = 0; r < nr; r++) L += dist * v[r];
        free(v);
    }
    return L;
}
/* One analytic gradient against its central difference: relative 1e-6 of the
 * larger of |fd| and scale (the tensor's magnitude), plus 1e-10 absolute. */
static inline int hash_fixture_check(const char *what, double g, double fd, double scale) {
    double e = fabs(g - fd), lim = 1e-6 * fmax(fabs(fd), scale) + 1e-10;
    if (!(e <= lim)) {
        printf("  %-28s FAIL grad %.10g fd %.10g\n", what, g, fd);
        tu_failures++;
        return 0;
    }
    return 1;
}
#endif
