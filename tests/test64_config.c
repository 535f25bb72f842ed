/* Config parsing: every published config parses and validates; the blurball
 * DSK config gives the published values; configargparse syntax variants;
 * unknown keys and bad values fail with FILE:LINE messages; config_write
 * round-trips exactly (doubles compared bit for bit). */
#include <dirent.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../src/io/config.h"
#include "testutil.h"

#define PUB DN_SOURCE_DIR "/configs/published"

static void write_text(const char *path, const char *text) {
    FILE *f = fopen(path, "w");
    fputs(text, f);
    fclose(f);
}

static char *slurp(FILE *f) {
    fflush(f);
    long n = ftell(f);
    rewind(f);
    char *b = calloc(1, (size_t)n + 1);
    if (fread(b, 1, (size_t)n, f) != (size_t)n) b[0] = 0;
    return b;
}

/* Loads `text` as a config file; expects failure with exactly `msg` (NULL: expect success). */
static void expect_load(const char *text, const char *msg) {
    const char *path = "cfgtest_case.txt";
    write_text(path, text);
    Config c;
    config_defaults(&c);
    DnErr err = {{0}};
    int rc = config_load_file(&c, path, NULL, &err);
    int ok = msg ? rc != 0 && strcmp(err.msg, msg) == 0 : rc == 0;
    printf("%s  %s\n", ok ? "ok  " : "FAIL", rc ? err.msg : "(loaded)");
    if (!ok && msg) printf("      wanted: %s\n", msg);
    CHECK(ok);
}

static void published(void) {
    DIR *d = opendir(PUB);
    CHECK(d != NULL);
    int n = 0, good = 0;
    struct dirent *de;
    while (d && (de = readdir(d))) {
        if (!strstr(de->d_name, ".txt")) continue;
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", PUB, de->d_name);
        Config c;
        config_defaults(&c);
        DnErr err;
        n++;
        if (config_load_file(&c, path, NULL, &err) != 0 || config_validate(&c, &err) != 0) {
            printf("FAIL %s\n", err.msg);
            continue;
        }
        int dsk = strstr(de->d_name, "_naive") == NULL; /* *_full*, demo_*: DSK */
        int kt_ok = strcmp(c.kernel_type, dsk ? "deformablesparsekernel" : "none") == 0;
        int tm_ok = strcmp(c.tone_mapping_type, strstr(de->d_name, "_crf") ? "learn" : dsk ? "gamma" : "none") == 0;
        if (kt_ok && tm_ok && c.use_viewdirs == 1) good++;
        else printf("FAIL %s: kernel_type %s tone_mapping_type %s\n", path, c.kernel_type, c.tone_mapping_type);
    }
    if (d) closedir(d);
    printf("published configs: %d of %d parse, validate and have the expected kernel/tone mapping\n", good, n);
    CHECK(n == 79);
    CHECK(good == n);
}

static void blurball(void) {
    Config c;
    config_defaults(&c);
    DnErr err;
    FILE *notes = tmpfile();
    const char *path = PUB "/tx_blurball_full.txt";
    CHECK(config_load_file(&c, path, notes, &err) == 0);
    CHECK(config_validate(&c, &err) == 0);
    CHECK(c.factor == 4 && c.llffhold == 7);
    CHECK(c.N_rand == 1024 && c.N_samples == 64 && c.N_importance == 64 && c.N_iters == 200000);
    CHECK(c.lrate == 5e-4 && c.lrate_decay == 250);
    CHECK(c.raw_noise_std == 1.0 && c.use_viewdirs == 1 && strcmp(c.rgb_activate, "sigmoid") == 0);
    CHECK(c.kernel_ptnum == 5 && c.kernel_start_iter == 1200 && c.kernel_align_weight == 0.1);
    CHECK(c.align_start_iter == 0 && c.align_end_iter == 180000);
    CHECK(strcmp(c.kernel_type, "deformablesparsekernel") == 0 && c.kernel_random_hwindow == 0.15);
    CHECK(strcmp(c.kernel_random_mode, "input") == 0);
    CHECK(c.kernel_img_embed == 32 && c.kernel_rand_embed == 2 && c.kernel_spatial_embed == 2 &&
          c.kernel_depth_embed == 0);
    CHECK(c.kernel_num_hidden == 4 && c.kernel_num_wide == 64);
    CHECK(c.kernel_shortcut == 1 && c.kernel_spatialvariant_trans == 1 && c.kernel_global_trans == 0);
    CHECK(strcmp(c.tone_mapping_type, "gamma") == 0 && c.render_rmnearplane == 10);
    CHECK(strcmp(c.expname, "blurball1_full_woprior_wodepth") == 0);
    CHECK(strcmp(c.datadir, "/apdcephfs/private_leema/data/NeRF/blurball") == 0);
    CHECK(strcmp(c.config, path) == 0);
    /* Untouched keys keep the published defaults. */
    CHECK(c.netdepth == 8 && c.netwidth == 256 && c.kernel_hwindow == 10 && c.perturb == 1.0 &&
          c.kernel_pattern_init_radius == 0.1 && c.chunk == 32768 && c.multires == 10 && c.multires_views == 4);
    char *txt = slurp(notes);
    printf("notes:\n%s", txt);
    char want[1200];
    snprintf(want, sizeof want, "%s:1: note: 'num_gpu' is used only by the PyTorch code; ignored\n%s:5: note: 'tbdir' is used only by the PyTorch code; ignored\n", path, path);
    CHECK(strcmp(txt, want) == 0);
    free(txt);
    fclose(notes);
}

static void defaults(void) {
    Config c;
    config_defaults(&c);
    CHECK(c.N_rand == 4096 && c.N_iters == 50000 && c.N_samples == 64 && c.N_importance == 0);
    CHECK(c.lrate == 5e-4 && c.lrate_decay == 250 && c.netchunk == 65536 && c.llffhold == 8);
    CHECK(c.align_end_iter == 10000000000LL && c.align_start_iter == 0);
    CHECK(strcmp(c.kernel_type, "none") == 0 && c.factor == 0 && c.seed == 0 && c.threads == 0);
    CHECK(strcmp(c.backbone, "mlp") == 0 && strcmp(c.basedir, "./logs/") == 0 && c.expname[0] == 0);
    CHECK(c.kernel_rand_embed == 3 && c.kernel_num_hidden == 3 && c.kernel_random_hwindow == 0.25);
    CHECK(c.i_print == 200 && c.i_weights == 20000 && c.render_focuspoint_scale == 1.0);
    DnErr err;
    CHECK(config_validate(&c, &err) != 0 && strstr(err.msg, "datadir"));
}

static void syntax(void) {
    const char *path = "cfgtest_syntax.txt";
    write_text(path,
               "# whole-line comment\n"
               "; another\n"
               "[section headers are skipped]\n"
               "---\n"
               "\n"
               "   expname: my exp  # inline comment\n"
               "datadir   /data/scene ; inline too\n"
               "basedir = \"/a b/#not a comment\"\n"
               "N_iters=123\r\n"
               "--N_rand = 64\n"
               "lrate = 1e-3\n"
               "align_end_iter = 1e10\n"
               "align_start_iter = 5.0e2\n"
               "use_viewdirs\n"
               "no_ndc = True\n"
               "lindisp = yes\n"
               "kernel_shortcut = 1\n"
               "spherify = on\n"
               "spherify = off\n"
               "white_bkgd = FALSE\n"
               "kernel_rand_embed = 2  # the in_embed\n"
               "ft_path =\n"
               "tone_mapping_type = 'learn'\n"
               "N_samples = 8\n"
               "N_samples = +16\n");
    Config c;
    config_defaults(&c);
    DnErr err;
    CHECK(config_load_file(&c, path, NULL, &err) == 0);
    CHECK(strcmp(c.expname, "my exp") == 0);
    CHECK(strcmp(c.datadir, "/data/scene") == 0);
    CHECK(strcmp(c.basedir, "/a b/#not a comment") == 0);
    CHECK(c.N_iters == 123 && c.N_rand == 64 && c.lrate == 1e-3 && c.N_samples == 16);
    CHECK(c.align_end_iter == 10000000000LL && c.align_start_iter == 500);
    CHECK(c.use_viewdirs == 1 && c.no_ndc == 1 && c.lindisp == 1 && c.kernel_shortcut == 1 && c.spherify == 0 &&
          c.white_bkgd == 0);
    CHECK(c.kernel_rand_embed == 2 && c.ft_path[0] == 0 && strcmp(c.tone_mapping_type, "learn") == 0);
    if (config_validate(&c, &err) != 0) printf("validate: %s\n", err.msg);
    CHECK(config_validate(&c, &err) == 0);

    /* Command-line style setting. */
    CHECK(config_set(&c, "--N_iters", "77", "--N_iters", NULL, &err) == 0 && c.N_iters == 77);
    CHECK(config_set(&c, "N_iters", "x", "--N_iters", NULL, &err) != 0 &&
          strcmp(err.msg, "--N_iters: bad value 'x' for N_iters (expected an integer)") == 0);
    CHECK(config_key_is_flag("kernel_shortcut") && config_key_is_flag("--use_viewdirs") &&
          config_key_is_flag("render_only") && !config_key_is_flag("N_rand") && !config_key_is_flag("nope"));
}

static void errors(void) {
    expect_load("N_rand = 4\n\nfoo = 3\n", "cfgtest_case.txt:3: unknown key 'foo'");
    expect_load("expname = x\nN_rand = abc\n", "cfgtest_case.txt:2: bad value 'abc' for N_rand (expected an integer)");
    expect_load("N_rand = 1.5\n", "cfgtest_case.txt:1: bad value '1.5' for N_rand (expected an integer)");
    expect_load("N_rand = 99999999999\n", "cfgtest_case.txt:1: bad value '99999999999' for N_rand (expected an integer)");
    expect_load("kernel_start_iter = 1e3\n",
                "cfgtest_case.txt:1: bad value '1e3' for kernel_start_iter (expected an integer)");
    expect_load("align_end_iter = 1.5\n", "cfgtest_case.txt:1: bad value '1.5' for align_end_iter (expected an integer)");
    expect_load("lrate = fast\n", "cfgtest_case.txt:1: bad value 'fast' for lrate (expected a finite number)");
    expect_load("lrate = 0x10\n", "cfgtest_case.txt:1: bad value '0x10' for lrate (expected a finite number)");
    /* strtod reads these; no key means anything by them */
    expect_load("render_radius_scale = nan\n",
                "cfgtest_case.txt:1: bad value 'nan' for render_radius_scale (expected a finite number)");
    expect_load("hash_finest_res = inf\n",
                "cfgtest_case.txt:1: bad value 'inf' for hash_finest_res (expected a finite number)");
    expect_load("lr_tables = -Infinity\n",
                "cfgtest_case.txt:1: bad value '-Infinity' for lr_tables (expected a finite number)");
    expect_load("kernel_type = sparsekernel\n",
                "cfgtest_case.txt:1: bad value 'sparsekernel' for kernel_type (expected one of: deformablesparsekernel, none, motion, defocus)");
    expect_load("tone_mapping_type = Gamma\n",
                "cfgtest_case.txt:1: bad value 'Gamma' for tone_mapping_type (expected one of: none, gamma, learn)");
    expect_load("sigma_activate = softplue\n",
                "cfgtest_case.txt:1: bad value 'softplue' for sigma_activate (expected one of: relu, exp, softplus)");
    expect_load("use_viewdirs = maybe\n",
                "cfgtest_case.txt:1: bad value 'maybe' for use_viewdirs (expected true/false, yes/no, on/off or 1/0)");
    expect_load("N_rand\n", "cfgtest_case.txt:1: N_rand needs a value");
    expect_load("=3\n", "cfgtest_case.txt:1: cannot parse line '=3'");
    expect_load("config = other.txt\n", "cfgtest_case.txt:1: 'config' cannot be set inside a config file");
    expect_load("datadownsample = 2\n",
                "cfgtest_case.txt:1: datadownsample = 2 is not supported (training-image resizing is not implemented; use factor)");
    expect_load("plenoxel\n", "cfgtest_case.txt:1: plenoxel is not supported (the Plenoxel backbone is not implemented)");
    expect_load("kernel_sparsity_type = l1\n",
                "cfgtest_case.txt:1: bad value 'l1' for kernel_sparsity_type (expected one of: tv, normalize, robust)");
    /* Accepted no-op keys of the published code. */
    expect_load("tbdir = /x\nnum_gpu = 2\ndatadownsample = -1\nkernel_prior_weight = 0.1\nrender_only\n"
                "half_res = False\nkernel_rand_mode = int5\nprior_end_iter = 1e10\n",
                NULL);
    Config c;
    DnErr err;
    config_defaults(&c);
    CHECK(config_load_file(&c, "cfgtest_missing.txt", NULL, &err) != 0 && strstr(err.msg, "cfgtest_missing.txt"));
}

static void validation(void) {
    DnErr err;
    Config base;
    config_defaults(&base);
    CHECK(config_load_file(&base, PUB "/tx_blurball_full.txt", NULL, &err) == 0);
    struct {
        const char *key, *value, *needle;
    } cases[] = {
        {"kernel_random_mode", "output", "not implemented"}, {"kernel_num_hidden", "9", "kernel_num_hidden"},
        {"kernel_num_hidden", "0", "kernel_num_hidden"},      {"kernel_ptnum", "0", "kernel_ptnum"},
        {"kernel_hwindow", "0", "kernel_hwindow"},            {"netdepth", "0", "netdepth"},
        {"netdepth_fine", "17", "netdepth_fine"},             {"N_rand", "0", "N_rand"},
        {"N_samples", "-1", "N_samples"},                     {"N_importance", "-1", "N_importance"},
        {"llffhold", "-1", "llffhold"},                       {"lrate_decay", "0", "lrate_decay"},
        {"datadir", "", "datadir"},                           {"expname", "", "expname"},
        {"i_embed", "-1", "i_embed"},                         {"netwidth", "0", "netwidth"},
        {"multires", "33", "multires must be in [0, 32]"},   {"multires_views", "1024", "multires_views"},
        {"threads", "1025", "threads must be in [0, 1024]"}, {"N_rand", "16777217", "N_rand must be in [1, 16777216]"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        Config c = base;
        CHECK(config_set(&c, cases[i].key, cases[i].value, "test", NULL, &err) == 0);
        int rc = config_validate(&c, &err);
        int ok = rc != 0 && strstr(err.msg, cases[i].needle) && strstr(err.msg, "tx_blurball_full.txt");
        printf("%s  %s = %s: %s\n", ok ? "ok  " : "FAIL", cases[i].key, cases[i].value, rc ? err.msg : "(valid)");
        CHECK(ok);
    }
    /* Accepted edge values. */
    Config c = base;
    config_set(&c, "kernel_random_mode", "output", "t", NULL, &err);
    config_set(&c, "kernel_random_hwindow", "0", "t", NULL, &err); /* no noise: published runs fine */
    config_set(&c, "netdepth", "1", "t", NULL, &err);
    config_set(&c, "llffhold", "0", "t", NULL, &err);
    config_set(&c, "multires", "32", "t", NULL, &err);
    config_set(&c, "threads", "1024", "t", NULL, &err);
    CHECK(config_validate(&c, &err) == 0);
    /* The kernel checks apply only with the DSK. */
    c = base;
    config_set(&c, "kernel_type", "none", "t", NULL, &err);
    config_set(&c, "kernel_num_hidden", "0", "t", NULL, &err);
    CHECK(config_validate(&c, &err) == 0);
}

static void round_trip(void) {
    Config a;
    config_defaults(&a);
    DnErr err;
    CHECK(config_load_file(&a, PUB "/tx_blurball_full_crf.txt", NULL, &err) == 0);
    /* Awkward values: strings the reader would otherwise cut, doubles needing 17 digits. */
    config_set(&a, "expname", "run #1 ; x", "t", NULL, &err);
    config_set(&a, "basedir", " lead and trail ", "t", NULL, &err);
    config_set(&a, "ft_path", "say \"hi\" # x", "t", NULL, &err);
    config_set(&a, "lrate", "0.1", "t", NULL, &err);
    config_set(&a, "perturb", "0.30000000000000004", "t", NULL, &err);
    config_set(&a, "kernel_random_hwindow", "1e-310", "t", NULL, &err);
    config_set(&a, "raw_noise_std", "123456789.123456789", "t", NULL, &err);
    config_set(&a, "seed", "9000000000000000000", "t", NULL, &err);
    config_set(&a, "white_bkgd", "true", "t", NULL, &err);
    FILE *f = fopen("cfgtest_written.txt", "w");
    config_write(&a, f);
    fclose(f);
    Config b;
    config_defaults(&b);
    FILE *notes = tmpfile();
    CHECK(config_load_file(&b, "cfgtest_written.txt", notes, &err) == 0);
    fclose(notes);
    FILE *fa = tmpfile(), *fb = tmpfile();
    config_write(&a, fa);
    config_write(&b, fb);
    char *ta = slurp(fa), *tb = slurp(fb);
    CHECK(strcmp(ta, tb) == 0);
    CHECK(strstr(ta, "use_viewdirs = True\n") && strstr(ta, "kernel_isglobal = False\n") &&
          strstr(ta, "align_end_iter = 180000\n") && strstr(ta, "lrate = 0.1\n"));
    free(ta);
    free(tb);
    fclose(fa);
    fclose(fb);
    CHECK(strcmp(a.expname, b.expname) == 0 && strcmp(a.basedir, b.basedir) == 0 && strcmp(a.ft_path, b.ft_path) == 0);
    CHECK(memcmp(&a.perturb, &b.perturb, sizeof(double)) == 0 && a.perturb == 0.30000000000000004);
    CHECK(b.kernel_random_hwindow == 1e-310 && b.raw_noise_std == 123456789.123456789 && b.lrate == 0.1);
    CHECK(b.seed == 9000000000000000000LL && b.white_bkgd == 1 && b.lrate_decay == a.lrate_decay);
    CHECK(strcmp(b.tone_mapping_type, "learn") == 0 && strcmp(b.rgb_activate, "none") == 0);
    /* Every numeric field equal (the struct minus strings, compared as bytes). */
    CHECK(memcmp(&a.factor, &b.factor, offsetof(Config, rgb_activate) - offsetof(Config, factor)) == 0);
    CHECK(memcmp(&a.no_ndc, &b.no_ndc, offsetof(Config, ft_path) - offsetof(Config, no_ndc)) == 0);
    CHECK(memcmp(&a.kernel_ptnum, &b.kernel_ptnum, offsetof(Config, kernel_random_mode) - offsetof(Config, kernel_ptnum)) == 0);
    CHECK(memcmp(&a.kernel_img_embed, &b.kernel_img_embed,
                 offsetof(Config, tone_mapping_type) - offsetof(Config, kernel_img_embed)) == 0);
    CHECK(memcmp(&a.render_rmnearplane, &b.render_rmnearplane,
                 offsetof(Config, backbone) - offsetof(Config, render_rmnearplane)) == 0);
    CHECK(a.threads == b.threads);
}

/* Every string of up to 5 characters over the characters the reader treats
 * specially: either set refuses it, or write + load gives it back exactly. */
static void string_round_trip_exhaustive(void) {
    static const char alpha[] = "a #;'\"\t";
    const int na = (int)sizeof alpha - 1;
    int tried = 0, refused = 0, bad = 0;
    for (int len = 0; len <= 5; len++) {
        int total = 1;
        for (int i = 0; i < len; i++) total *= na;
        for (int code = 0; code < total; code++) {
            char v[8];
            for (int i = 0, x = code; i < len; i++, x /= na) v[i] = alpha[x % na];
            v[len] = 0;
            Config a, b;
            config_defaults(&a);
            config_defaults(&b);
            DnErr err;
            tried++;
            if (config_set(&a, "expname", v, "t", NULL, &err) != 0) {
                refused++;
                continue;
            }
            FILE *f = fopen("cfgtest_str.txt", "w");
            config_write(&a, f);
            fclose(f);
            if (config_load_file(&b, "cfgtest_str.txt", NULL, &err) != 0 || strcmp(b.expname, v) != 0) {
                if (bad++ < 5) fprintf(stderr, "round trip of [%s] gave [%s]\n", v, b.expname);
            }
        }
    }
    fprintf(stderr, "string round trip: %d values, %d refused\n", tried, refused);
    CHECK(bad == 0);
    /* Refusals are rare (both quote kinds needed) and never for plain text. */
    CHECK(refused * 50 < tried);
    Config c;
    config_defaults(&c);
    DnErr err;
    CHECK(config_set(&c, "expname", "a\nb", "t", NULL, &err) != 0 && strstr(err.msg, "expname"));
}

int main(void) {
    published();
    blurball();
    defaults();
    syntax();
    errors();
    validation();
    round_trip();
    string_round_trip_exhaustive();
    return tu_finish("test64_config");
}
