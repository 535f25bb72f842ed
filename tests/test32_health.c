/* Robustness pieces of the training loop, each exact (no tolerances: these are
 * decisions and bytes, not numerics): the non-finite gradient check names the
 * first bad tensor; the DN_INJECT_NAN hook parses and poisons only its range;
 * the occupancy side file round-trips bit for bit and refuses corruption; the
 * checkpoint integrity check and the newest-first listing used by resume; the
 * fallback past a corrupt newest checkpoint; the signal flag; the memory
 * estimate grows with N_rand. */
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include "../src/train/checkpoint.h"
#include "../src/train/health.h"
#include "../src/train/occ_file.h"
#include "../src/train/resume.h"
#include "../src/train/signals.h"
#include "testutil.h"

static void build(ParamSet *ps) {
    params_init(ps);
    params_add(ps, "a.weight", 2, (int[]){4, 3});
    params_add(ps, "b.bias", 1, (int[]){5});
    params_add(ps, "c.table", 2, (int[]){100, 7});
    if (params_alloc(ps) != 0) exit(1);
}

static void grads_check(void) {
    ParamSet ps;
    build(&ps);
    for (size_t i = 0; i < ps.total; i++) ps.grad[i] = (real)((int)(i % 7) - 3) * (real)1e30; /* large but finite */
    CHECK(health_bad_grad_tensor(&ps) == -1);
    ps.grad[ps.t[2].offset + 650] = (real)NAN;
    CHECK(health_bad_grad_tensor(&ps) == 2);
    ps.grad[ps.t[1].offset + 4] = (real)INFINITY;
    CHECK(health_bad_grad_tensor(&ps) == 1); /* the first in tensor order, not the first set */
    ps.grad[ps.t[2].offset + 650] = 0;
    ps.grad[ps.t[1].offset + 4] = 0;
    ps.grad[ps.t[0].offset] = (real)-INFINITY;
    ps.grad[ps.t[2].offset] = (real)INFINITY; /* -inf + inf: still caught */
    CHECK(health_bad_grad_tensor(&ps) == 0);
    CHECK(health_bad_tensor(&ps, ps.data) == -1);

    /* the hook: off when unset; a range; the named tensor only */
    NanInject inj;
    DnErr err;
    unsetenv("DN_INJECT_NAN");
    CHECK(health_inject_from_env(&inj, &ps, &err) == 0 && inj.count == 0);
    setenv("DN_INJECT_NAN", "7:3:b.bias", 1);
    CHECK(health_inject_from_env(&inj, &ps, &err) == 0 && inj.iter == 7 && inj.count == 3);
    memset(ps.grad, 0, ps.total * sizeof(real));
    CHECK(health_inject_apply(&inj, &ps, 6) == 0 && health_bad_grad_tensor(&ps) == -1);
    CHECK(health_inject_apply(&inj, &ps, 9) == 1 && health_bad_grad_tensor(&ps) == 1);
    memset(ps.grad, 0, ps.total * sizeof(real));
    CHECK(health_inject_apply(&inj, &ps, 10) == 0 && health_bad_grad_tensor(&ps) == -1);
    setenv("DN_INJECT_NAN", "5", 1);
    CHECK(health_inject_from_env(&inj, &ps, &err) == 0 && inj.count == 1 && !strcmp(inj.tensor, "a.weight"));
    const char *bad[] = {"", "x", "5:", "5:0", "0", "5:1:nope", "5x"};
    for (size_t i = 1; i < sizeof bad / sizeof bad[0]; i++) {
        setenv("DN_INJECT_NAN", bad[i], 1);
        int r = health_inject_from_env(&inj, &ps, &err);
        CHECK(r == -1 && strstr(err.msg, "DN_INJECT_NAN") && !strchr(err.msg, '\n'));
        if (r != -1) fprintf(stderr, "  accepted DN_INJECT_NAN=%s\n", bad[i]);
    }
    unsetenv("DN_INJECT_NAN");
    params_free(&ps);
}

static void occ_file_check(const char *dir) {
    OccGrid g, h;
    DnErr err;
    CHECK(occgrid_alloc(&g, 16, 0.01, 0.95) == 0 && occgrid_alloc(&h, 16, 0.01, 0.95) == 0);
    for (int i = 0; i < 16 * 16 * 16; i++) g.density[i] = (float)((i * 37) % 101) * 0.001f - 0.02f;
    g.updates = 9;
    occgrid_rebuild_bits(&g);
    char p[512];
    occ_file_path(dir, 40, p, sizeof p);
    CHECK(occ_file_save(p, &g, 40, &err) == 0);
    CHECK(occ_file_load(p, &h, 40, &err) == 0);
    CHECK(h.updates == 9 && !memcmp(g.density, h.density, 16 * 16 * 16 * sizeof(float)));
    CHECK(!memcmp(g.bits, h.bits, (16 * 16 * 16 + 63) / 64 * 8));
    CHECK(occ_file_load(p, &h, 30, &err) == -1); /* another step's grid */
    /* one flipped byte: refused, h untouched */
    FILE *f = fopen(p, "r+b");
    fseek(f, 1000, SEEK_SET);
    fputc(0x7f, f);
    fclose(f);
    h.updates = 123;
    CHECK(occ_file_load(p, &h, 40, &err) == -1 && strstr(err.msg, "checksum") && h.updates == 123);
    /* a grid of another resolution: intact, so OCC_OTHER_RES (a changed setting, which
     * resume reports instead of setting the pair aside as damaged), naming both */
    OccGrid k;
    CHECK(occgrid_alloc(&k, 8, 0.01, 0.95) == 0);
    CHECK(occ_file_save(p, &g, 40, &err) == 0 && occ_file_load(p, &k, 40, &err) == OCC_OTHER_RES);
    CHECK(strstr(err.msg, "saved with occ_res 16, this run has occ_res 8"));
    /* the same file one byte short: damage again */
    {
        FILE *t = fopen(p, "r+b");
        CHECK(t && fseek(t, 0, SEEK_END) == 0);
        const long sz = t ? ftell(t) : 0;
        if (t) fclose(t);
        CHECK(truncate(p, sz - 1) == 0);
        CHECK(occ_file_load(p, &k, 40, &err) == -1 && strstr(err.msg, "checksum or size mismatch"));
    }
    /* prune: a .occ without its .bin goes, one with it stays */
    char bin[512], orphan[512];
    checkpoint_path(dir, 40, bin, sizeof bin);
    FILE *b = fopen(bin, "wb");
    fclose(b);
    occ_file_path(dir, 30, orphan, sizeof orphan);
    CHECK(occ_file_save(orphan, &g, 30, &err) == 0);
    occ_file_prune(dir);
    CHECK(access(p, F_OK) == 0 && access(orphan, F_OK) != 0);
    remove(bin);
    remove(p);
    occgrid_free(&g);
    occgrid_free(&h);
    occgrid_free(&k);
}

static void resume_check(const char *dir) {
    ParamSet ps;
    build(&ps);
    Adam a;
    adam_init(&a, ps.total);
    DnErr err;
    char p[512], got[512];
    for (int s = 10; s <= 30; s += 10) {
        for (size_t i = 0; i < ps.total; i++) ps.data[i] = (real)(s + i);
        a.t = s;
        CkptState st = {s, 0, 0, 0, 0};
        checkpoint_path(dir, s, p, sizeof p);
        CHECK(checkpoint_save(p, &ps, &a, &st, &err) == 0);
        CHECK(ckpt_file_intact(p));
    }
    int n;
    long long *steps = ckpt_list_steps(dir, &n);
    CHECK(n == 3 && steps[0] == 30 && steps[1] == 20 && steps[2] == 10);
    free(steps);
    /* the newest truncated by one byte: not intact; resume sets it aside, loads 20 */
    checkpoint_path(dir, 30, p, sizeof p);
    struct stat sb;
    stat(p, &sb);
    CHECK(truncate(p, sb.st_size - 1) == 0);
    CHECK(!ckpt_file_intact(p));
    CkptState st;
    fprintf(stderr, "(expected below: one line about ckpt_000030.bin)\n");
    CHECK(resume_newest_intact(dir, &ps, &a, &st, NULL, NULL, got, sizeof got, &err) == 1);
    CHECK(st.step == 20 && a.t == 20 && ps.data[0] == (real)20 && strstr(got, "ckpt_000020.bin"));
    char bad[600];
    snprintf(bad, sizeof bad, "%s.corrupt", p);
    CHECK(access(bad, F_OK) == 0 && access(p, F_OK) != 0);
    remove(bad);
    /* an intact checkpoint of another layout: an error, nothing renamed */
    ParamSet other;
    params_init(&other);
    params_add(&other, "a.weight", 2, (int[]){4, 4});
    params_alloc(&other);
    Adam ao;
    adam_init(&ao, other.total);
    CHECK(resume_newest_intact(dir, &other, &ao, &st, NULL, NULL, got, sizeof got, &err) == -1);
    checkpoint_path(dir, 20, p, sizeof p);
    CHECK(access(p, F_OK) == 0);
    /* none at all */
    remove(p);
    checkpoint_path(dir, 10, p, sizeof p);
    remove(p);
    CHECK(resume_newest_intact(dir, &ps, &a, &st, NULL, NULL, got, sizeof got, &err) == 0);
    adam_free(&a);
    adam_free(&ao);
    params_free(&ps);
    params_free(&other);
}

static void signals_check(void) {
    train_signals_install();
    CHECK(train_signals_pending() == 0);
    raise(SIGTERM); /* handled: the process goes on */
    CHECK(train_signals_pending() == SIGTERM);
    raise(SIGINT); /* a second one: counted, the first is kept */
    CHECK(train_signals_pending() == SIGTERM);
    train_signals_restore();
    train_signals_install(); /* a fresh run starts clean */
    CHECK(train_signals_pending() == 0);
    train_signals_restore();
}

int main(void) {
    char dir[] = "/tmp/test32_health.XXXXXX";
    if (!mkdtemp(dir)) return 1;
    grads_check();
    occ_file_check(dir);
    resume_check(dir);
    signals_check();
    rmdir(dir);
    return tu_finish("test32_health");
}
