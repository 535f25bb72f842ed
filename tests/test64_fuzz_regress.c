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
    CkptState st = {7, 7, 7, 7};
    DnErr e = {{0}};
    CHECK(checkpoint_load(path, &ps, &adam, &st, &e) != 0);
    CHECK(one_line_naming(&e, path));
    int same = st.step == 7 && adam.t == 0;
    for (size_t i = 0; i < ps.total; i++) same = same && ps.data[i] == 7 && adam.m[i] == 7 && adam.v[i] == 7;
    CHECK(same); /* a failed load leaves the model as it was */
    adam_free(&adam);
    params_free(&ps);
}

int main(void) {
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
        else {
            fprintf(stderr, "%s: unknown parser prefix (npy_, image_, config_, ckpt_)\n", path);
            CHECK(0);
        }
        n++;
    }
    if (d) closedir(d);
    printf("%d regression inputs\n", n);
    CHECK(n >= 2);
    return tu_finish("fuzz_regress");
}
