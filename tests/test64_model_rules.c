/* Settings the model takes from the config as the published code does, and
 * the hash backbone's deviations said or honoured:
 * - lindisp only without NDC (run_nerf.py passes it only then; with NDC and
 *   near 0 it would sample at 1/0);
 * - backbone = hash honours rgb_activate (the *_crf configs' none) and names
 *   the keys set away from their defaults that it does not use. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "hash_fixture.h"
#include "testutil.h"

static void build_or_die(Model *m, const Config *c) {
    ModelScene sc = {1, 40, 60, 50, 0.5, 3.5, 2};
    DnErr err;
    if (model_build(m, c, &sc, &err) != 0) {
        fprintf(stderr, "%s\n", err.msg);
        exit(1);
    }
}

/* The note model_note_unused_keys prints for c (empty if none). */
static void note_of(const Config *c, char *out, size_t n) {
    FILE *f = tmpfile();
    model_note_unused_keys(c, f);
    rewind(f);
    size_t k = fread(out, 1, n - 1, f);
    out[k] = 0;
    fclose(f);
}

int main(void) {
    Config c;
    Model m;
    config_defaults(&c);
    c.netdepth = c.netdepth_fine = 2;
    c.netwidth = c.netwidth_fine = 8;
    c.lindisp = 1;
    build_or_die(&m, &c);
    CHECK(m.rs.ndc == 1 && m.rs.lindisp == 0); /* NDC: ignored, as published */
    model_free(&m);
    c.no_ndc = 1;
    build_or_die(&m, &c);
    CHECK(m.rs.ndc == 0 && m.rs.lindisp == 1);
    model_free(&m);

    static const struct {
        const char *act;
        HashRgbAct want;
    } acts[] = {{"sigmoid", HASH_RGB_SIGMOID}, {"exp", HASH_RGB_EXP}, {"none", HASH_RGB_NONE}};
    for (int i = 0; i < 3; i++) {
        hash_fixture_config(&c, 1, 1.0 / 32);
        snprintf(c.rgb_activate, sizeof c.rgb_activate, "%s", acts[i].act);
        build_or_die(&m, &c);
        CHECK(m.field.rgb_act == acts[i].want);
        model_free(&m);
    }

    char note[1024];
    hash_fixture_config(&c, 1, 1.0 / 32);
    note_of(&c, note, sizeof note);
    CHECK(note[0] == 0); /* defaults: nothing to say */
    c.N_importance = 64;
    note_of(&c, note, sizeof note);
    printf("note: %s", note);
    CHECK(strstr(note, "backbone = hash: N_importance has no effect") != NULL);
    snprintf(c.sigma_activate, sizeof c.sigma_activate, "softplus");
    c.use_viewdirs = 1;
    c.raw_noise_std = 1; /* honoured: not named */
    note_of(&c, note, sizeof note);
    printf("note: %s", note);
    CHECK(strstr(note, "N_importance, use_viewdirs, sigma_activate have no effect") != NULL);
    CHECK(strstr(note, "raw_noise_std") == NULL && strchr(note, '\n') == note + strlen(note) - 1);
    snprintf(c.backbone, sizeof c.backbone, "mlp");
    note_of(&c, note, sizeof note);
    CHECK(note[0] == 0); /* the mlp backbone uses them all */
    return tu_finish("test64_model_rules");
}
