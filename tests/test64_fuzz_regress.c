/* Inputs the fuzzers (fuzz/, scripts/fuzz.sh) once crashed on, kept in
 * tests/data/fuzz_regress/ as <parser>_<what>.<ext>. Each must now be
 * rejected with a one-line message naming the file, and leave no output
 * (run it under scripts/sanitize.sh to also catch memory errors). Checkpoint
 * inputs are loaded into the fuzzer's fixed layout (fuzz/ckpt_layout.h). */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../fuzz/ckpt_layout.h"
#include "../fuzz/fuzz_inputs.h"
#include "../src/io/colmap_model.h"
#include "../src/io/config.h"
#include "../src/io/image.h"
#include "../src/io/npy.h"
#include "../src/train/checkpoint.h"
#include "testutil.h"

static int one_line_naming(const DnErr *e, const char *path) {
    int ok = e->msg[0] && !strchr(e->msg, '\n') && strstr(e->msg, path);
    if (!ok) fprintf(stderr, "%s: bad message '%s'\n", path, e->msg);
    return ok;
}

static void check_npy(const char *path) {
    NpyArray a;
    DnErr e = {{0}};
    CHECK(npy_load(path, &a, &e) != 0);
    CHECK(a.data == NULL);
    CHECK(one_line_naming(&e, path));
}

static void check_image(const char *path) {
    float *rgb = (float *)1;
    int W, H;
    DnErr e = {{0}};
    CHECK(image_load(path, 0, &rgb, &W, &H, &e) != 0);
    CHECK(rgb == NULL);
    CHECK(one_line_naming(&e, path));
}

static void check_config(const char *path) {
    static Config c;
    DnErr e = {{0}};
    config_defaults(&c);
    CHECK(config_load_file(&c, path, NULL, &e) != 0);
    CHECK(one_line_naming(&e, path));
}

static void check_ckpt(const char *path) {
    static ParamSet ps;
    Adam adam;
    fz_layout(&ps);
    CHECK(params_alloc(&ps) == 0 && adam_init(&adam, ps.total) == 0);
    for (size_t i = 0; i < ps.total; i++) ps.data[i] = adam.m[i] = adam.v[i] = 7;
    CkptState st = {7, 7, 7, 7, 7};
    DnErr e = {{0}};
    CHECK(checkpoint_load(path, &ps, &adam, &st, &e) != 0);
    CHECK(one_line_naming(&e, path));
    int same = st.step == 7 && st.train_s == 7 && adam.t == 0;
    for (size_t i = 0; i < ps.total; i++) same = same && ps.data[i] == 7 && adam.m[i] == 7 && adam.v[i] == 7;
    CHECK(same); /* a failed load leaves the model as it was */
    adam_free(&adam);
    params_free(&ps);
}

static uint8_t *slurp(const char *path, size_t *n) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    uint8_t *b = malloc(1 << 20);
    *n = b ? fread(b, 1, 1 << 20, f) : 0;
    fclose(f);
    return b;
}

/* Multi-file inputs (fuzz_inputs.h): unpacked as the fuzzer did; the load must
 * fail with one line naming the scene folder, or succeed. */
static void check_colmap(const char *path, const char *tmp) {
    size_t n;
    uint8_t *b = slurp(path, &n);
    CHECK(b != NULL);
    int bin = b ? fz_colmap_unpack(tmp, b, n) : -1;
    free(b);
    CHECK(bin >= 0);
    ColmapModel m;
    DnErr e = {{0}};
    int rc = bin ? colmap_model_read_bin(tmp, &m, &e) : colmap_model_read_txt(tmp, &m, &e);
    if (rc == 0) colmap_model_free(&m);
    else CHECK(one_line_naming(&e, tmp));
}

static void check_blender(const char *path, const char *tmp) {
    size_t n;
    uint8_t *b = slurp(path, &n);
    CHECK(b != NULL);
    BlenderOptions o;
    int rc = b ? fz_blender_unpack(tmp, b, n, &o) : -1;
    free(b);
    CHECK(rc == 0);
    Scene sc;
    DnErr e = {{0}};
    if (blender_load(tmp, &o, &sc, &e) == 0) scene_free(&sc);
    else CHECK(one_line_naming(&e, tmp));
}

int main(void) {
    char tmp[] = "/tmp/dn_fuzz_regress_XXXXXX";
    CHECK(mkdtemp(tmp) != NULL);
    const char *dir = DN_SOURCE_DIR "/tests/data/fuzz_regress";
    DIR *d = opendir(dir);
    CHECK(d != NULL);
    int n = 0;
    struct dirent *ent;
    while (d && (ent = readdir(d))) {
        const char *f = ent->d_name;
        if (f[0] == '.') continue;
        char path[4096];
        snprintf(path, sizeof path, "%s/%s", dir, f);
        if (!strncmp(f, "npy_", 4)) check_npy(path);
        else if (!strncmp(f, "image_", 6)) check_image(path);
        else if (!strncmp(f, "config_", 7)) check_config(path);
        else if (!strncmp(f, "ckpt_", 5)) check_ckpt(path);
        else if (!strncmp(f, "colmap_", 7)) check_colmap(path, tmp);
        else if (!strncmp(f, "blender_", 8)) check_blender(path, tmp);
        else {
            fprintf(stderr, "%s: unknown parser prefix (npy_, image_, config_, ckpt_, colmap_, blender_)\n", path);
            CHECK(0);
        }
        n++;
    }
    if (d) closedir(d);
    char cmd[200];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmp);
    if (system(cmd) != 0) fprintf(stderr, "could not remove %s\n", tmp);
    printf("%d regression inputs\n", n);
    CHECK(n >= 6);
    return tu_finish("fuzz_regress");
}
