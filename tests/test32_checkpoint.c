/* Checkpoints: bit-exact round trip of parameters, Adam state and run state;
 * truncated and corrupted files and a different layout are refused with a
 * one-line error and leave the caller's buffers untouched; latest/prune pick
 * files by step number. Exact comparisons throughout (memcmp): a checkpoint
 * must restore the same bits. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "../src/train/checkpoint.h"
#include "testutil.h"

static void build(ParamSet *ps, int bsize, const char *cname, int extra) {
    params_init(ps);
    params_add(ps, "mlp.a.weight", 2, (int[]){4, 3});
    params_add(ps, "mlp.b.bias", 1, (int[]){bsize});
    params_add(ps, cname, 3, (int[]){2, 2, 5});
    if (extra) params_add(ps, "extra", 1, (int[]){2});
    if (params_alloc(ps) != 0) exit(1);
}

static unsigned char *slurp(const char *path, size_t *n) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    *n = (size_t)ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *b = malloc(*n);
    if (fread(b, 1, *n, f) != *n) *n = 0;
    fclose(f);
    return b;
}

static void spit(const char *path, const unsigned char *b, size_t n) {
    FILE *f = fopen(path, "wb");
    fwrite(b, 1, n, f);
    fclose(f);
}

/* The file's last 8 bytes: the FNV-1a checksum of those before (an edited file made valid again). */
static void put_checksum(unsigned char *b, size_t n) {
    uint64_t h = 14695981039346656037ull;
    for (size_t i = 0; i < n - 8; i++) h = (h ^ b[i]) * 1099511628211ull;
    for (int i = 0; i < 8; i++) b[n - 8 + i] = (unsigned char)(h >> (8 * i));
}

static void touch(const char *dir, const char *name) {
    char p[512];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    spit(p, (const unsigned char *)"x", 1);
}

/* Loading path must fail with a message containing want, leaving ps/adam as they were. */
static void expect_fail(const char *label, const char *path, ParamSet *ps, Adam *adam, const char *want) {
    size_t nb = ps->total * sizeof(real);
    real *before = malloc(nb);
    for (size_t i = 0; i < ps->total; i++) ps->data[i] = (real)(0.25 * (double)i);
    memcpy(before, ps->data, nb);
    DnErr err = {{0}};
    CkptState st = {-7, 0, 0, 0, 0};
    int rc = checkpoint_load(path, ps, adam, &st, &err);
    int ok = rc != 0 && strstr(err.msg, want) && !strchr(err.msg, '\n') && memcmp(before, ps->data, nb) == 0 &&
             st.step == -7;
    printf("%-28s %s  %s\n", label, ok ? "ok  " : "FAIL", err.msg);
    if (!ok) tu_failures++;
    free(before);
}

int main(void) {
    char dir[] = "ckpt_test_XXXXXX";
    if (!mkdtemp(dir)) {
        perror("mkdtemp");
        return 1;
    }
    char path[512], tmp[600], bad[600];
    checkpoint_path(dir, 1234, path, sizeof path);
    CHECK(strcmp(path + strlen(dir), "/ckpt_001234.bin") == 0);

    ParamSet ps;
    build(&ps, 4, "mlp.c.weight", 0);
    Adam adam;
    CHECK(adam_init(&adam, ps.total) == 0);
    /* Values with awkward bits: negative zero, subnormals, huge (no NaN: a checkpoint
     * holding one is refused, below). */
    for (size_t i = 0; i < ps.total; i++) {
        ps.data[i] = (real)sin(1.0 + (double)i) * (real)1e-3;
        adam.m[i] = (real)cos((double)i) * (real)1e-5;
        adam.v[i] = (real)(1e-12 * (double)(i + 1));
    }
    ps.data[0] = (real)-0.0;
    ps.data[1] = (real)1e-40;
    ps.data[2] = (real)3e38;
    ps.data[3] = (real)-3e38;
    adam.t = 4242;
    for (int i = 0; i < ps.ntensors; i++) adam.tensor_t[i] = 4000 + 17 * i; /* per-tensor counts (torch) */
    CkptState st = {123456, 0xDEADBEEFCAFEF00Dull, 17, 98765, 1234.5625};
    DnErr err;
    CHECK(checkpoint_save(path, &ps, &adam, &st, &err) == 0);
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    CHECK(access(tmp, F_OK) != 0); /* renamed into place */

    /* Round trip into a fresh model of the same layout. */
    ParamSet ps2;
    build(&ps2, 4, "mlp.c.weight", 0);
    Adam adam2;
    CHECK(adam_init(&adam2, ps2.total) == 0);
    CkptState st2;
    int rc = checkpoint_load(path, &ps2, &adam2, &st2, &err);
    CHECK(rc == 0);
    if (rc) printf("load: %s\n", err.msg);
    size_t nb = ps.total * sizeof(real);
    CHECK(memcmp(ps.data, ps2.data, nb) == 0);
    CHECK(memcmp(adam.m, adam2.m, nb) == 0);
    CHECK(memcmp(adam.v, adam2.v, nb) == 0);
    CHECK(adam2.t == 4242);
    for (int i = 0; i < ps.ntensors; i++) CHECK(adam2.tensor_t[i] == 4000 + 17 * i);
    CHECK(st2.step == st.step && st2.seed == st.seed && st2.epoch == st.epoch && st2.batch_pos == st.batch_pos);
    CHECK(st2.train_s == 1234.5625); /* exact: the double's bits are stored */
    /* Parameters only (render/eval): the seconds are read without the Adam counts before them. */
    memset(ps2.data, 0, nb);
    st2.train_s = 0;
    CHECK(checkpoint_load(path, &ps2, NULL, &st2, &err) == 0 && memcmp(ps.data, ps2.data, nb) == 0);
    CHECK(st2.train_s == 1234.5625);
    /* Seconds that cannot be a run's (NaN, negative, 30 000 years) load as 0: the budget starts afresh. */
    {
        const double odd[3] = {NAN, -1, 1e12};
        for (int q = 0; q < 3; q++) {
            CkptState so = st;
            so.train_s = odd[q];
            CHECK(checkpoint_save(path, &ps, &adam, &so, &err) == 0);
            st2.train_s = 5;
            CHECK(checkpoint_load(path, &ps2, &adam2, &st2, &err) == 0 && st2.train_s == 0);
        }
        CHECK(checkpoint_save(path, &ps, &adam, &st, &err) == 0);
    }

    size_t n = 0;
    unsigned char *file = slurp(path, &n);
    CHECK(file && n > 200 && memcmp(file, "DBNRFCKP", 8) == 0);
    snprintf(bad, sizeof bad, "%s/bad.bin", dir);

    /* Truncations: in the arrays, inside the header, and the checksum itself. */
    spit(bad, file, n - 100);
    expect_fail("truncated (arrays)", bad, &ps2, &adam2, "checksum mismatch (file is corrupted or truncated)");
    spit(bad, file, 40);
    expect_fail("truncated (header)", bad, &ps2, &adam2, "checksum mismatch");
    spit(bad, file, n - 3);
    expect_fail("truncated (checksum)", bad, &ps2, &adam2, "checksum mismatch");
    spit(bad, file, 0);
    expect_fail("empty file", bad, &ps2, &adam2, "bad magic");
    /* One flipped bit in the parameters, in the table, in the Adam step, in a
     * tensor's Adam count, in the training seconds. Tail: arrays, t (8),
     * ntensors counts (8 each), training seconds (8), checksum (8). */
    const size_t counts = 8 * (size_t)ps.ntensors, arrays = n - 8 - 8 - counts - 8 - 3 * nb;
    file[arrays + 5] ^= 0x10;
    spit(bad, file, n);
    expect_fail("flipped bit (params)", bad, &ps2, &adam2, "checksum mismatch");
    file[arrays + 5] ^= 0x10;
    file[70] ^= 0x01;
    spit(bad, file, n);
    expect_fail("flipped bit (table)", bad, &ps2, &adam2, "checksum mismatch");
    file[70] ^= 0x01;
    file[n - 16 - counts - 4] ^= 0x80;
    spit(bad, file, n);
    expect_fail("flipped bit (adam t)", bad, &ps2, &adam2, "checksum mismatch");
    file[n - 16 - counts - 4] ^= 0x80;
    file[n - 16 - 3] ^= 0x01;
    spit(bad, file, n);
    expect_fail("flipped bit (tensor count)", bad, &ps2, &adam2, "checksum mismatch");
    file[n - 16 - 3] ^= 0x01;
    file[n - 8 - 3] ^= 0x01;
    spit(bad, file, n);
    expect_fail("flipped bit (training seconds)", bad, &ps2, &adam2, "checksum mismatch");
    file[n - 8 - 3] ^= 0x01;
    /* Values no run writes, in files whose checksum holds (a bug elsewhere, a file
     * made by hand): refused by name before anything is loaded. A NaN parameter
     * rendered black views and scored them; a negative count made Adam's bias
     * correction a square root of a negative number, every parameter NaN. */
    {
        unsigned char *f2 = malloc(n);
        const size_t tpos = n - 16 - counts - 8; /* Adam's t */
        struct {
            const char *label, *want;
            size_t at;
            int64_t v;   /* an i64 written at `at` (8 bytes) ... */
            double real_v; /* ... or, with v == 0, a `real` written there */
        } cases[] = {
            {"negative step", "bad step -5", 16, -5, 0},
            {"negative adam t", "bad Adam step counts", tpos, -1, 0},
            {"negative tensor count", "bad Adam step counts", tpos + 8, -3, 0},
            {"tensor count above t", "bad Adam step counts", tpos + 8 + 8, 4243, 0},
            {"NaN parameter", "non-finite parameters in tensor", arrays + 3 * sizeof(real), 0, NAN},
            {"Inf first moment", "non-finite Adam first moments", arrays + nb + 2 * sizeof(real), 0, INFINITY},
            {"negative second moment", "negative Adam second moments", arrays + 2 * nb, 0, -1.0},
            {"NaN second moment", "non-finite Adam second moments", arrays + 2 * nb + sizeof(real), 0, NAN},
        };
        for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
            memcpy(f2, file, n);
            if (cases[k].v) {
                for (int b = 0; b < 8; b++) f2[cases[k].at + b] = (unsigned char)((uint64_t)cases[k].v >> (8 * b));
            } else {
                const real r = (real)cases[k].real_v;
                memcpy(f2 + cases[k].at, &r, sizeof r); /* little-endian hosts (the tests' too) */
            }
            put_checksum(f2, n);
            spit(bad, f2, n);
            expect_fail(cases[k].label, bad, &ps2, &adam2, cases[k].want);
        }
        /* +inf second moments a run can write (a finite gradient over ~1.8e19, squared in
         * float): the update is m / inf = 0, so the file loads; and render, which reads no
         * moments, loads a file with a NaN moment too */
        for (int k = 0; k < 2; k++) {
            memcpy(f2, file, n);
            const real r = k ? (real)NAN : (real)INFINITY;
            memcpy(f2 + arrays + 2 * nb + sizeof(real), &r, sizeof r);
            put_checksum(f2, n);
            spit(bad, f2, n);
            rc = checkpoint_load(bad, &ps2, k ? NULL : &adam2, &st2, &err);
            CHECK(rc == 0 && memcmp(ps.data, ps2.data, nb) == 0);
            if (rc) printf("+inf moment / render: %s\n", err.msg);
        }
        free(f2);
    }
    file[0] = 'X';
    spit(bad, file, n);
    expect_fail("bad magic", bad, &ps2, &adam2, "bad magic");
    file[0] = 'D';
    spit(bad, file, n); /* restored: loads again */
    CHECK(checkpoint_load(bad, &ps2, &adam2, &st2, &err) == 0);
    expect_fail("missing file", "no/such/ckpt.bin", &ps2, &adam2, "cannot open");

    /* Format version 2 (no training seconds) still loads, with 0 seconds:
     * a run resumed from it starts its time budget afresh, as before. */
    {
        const size_t n2 = n - 8;
        unsigned char *v2 = malloc(n2);
        memcpy(v2, file, n - 16);
        v2[8] = 2, v2[9] = v2[10] = v2[11] = 0;
        put_checksum(v2, n2);
        spit(bad, v2, n2);
        Adam a2;
        CHECK(adam_init(&a2, ps.total) == 0);
        st2.train_s = 99;
        rc = checkpoint_load(bad, &ps2, &a2, &st2, &err);
        if (rc) printf("v2 load: %s\n", err.msg);
        CHECK(rc == 0 && a2.t == 4242 && st2.train_s == 0 && st2.step == st.step && memcmp(ps.data, ps2.data, nb) == 0);
        for (int i = 0; i < ps.ntensors; i++) CHECK(a2.tensor_t[i] == 4000 + 17 * i);
        adam_free(&a2);
        free(v2);
    }

    /* Format version 1 (one shared Adam count, no per-tensor counts) still
     * loads: a tensor with all-zero moments was never stepped (count 0, as
     * torch's), every other one gets the shared count. */
    {
        const size_t n1 = n - counts - 8;
        unsigned char *v1 = malloc(n1);
        memcpy(v1, file, n - 16 - counts);
        v1[8] = 1, v1[9] = v1[10] = v1[11] = 0;
        /* tensor 2's moments zeroed: m and v arrays start after the parameters */
        const ParamTensor *t2 = &ps.t[2];
        for (int a = 1; a <= 2; a++)
            memset(v1 + (arrays + a * nb) + t2->offset * sizeof(real), 0, t2->count * sizeof(real));
        put_checksum(v1, n1);
        spit(bad, v1, n1);
        Adam a1;
        CHECK(adam_init(&a1, ps.total) == 0);
        st2.train_s = 99;
        rc = checkpoint_load(bad, &ps2, &a1, &st2, &err);
        if (rc) printf("v1 load: %s\n", err.msg);
        CHECK(rc == 0 && a1.t == 4242 && st2.train_s == 0 && memcmp(ps.data, ps2.data, nb) == 0);
        CHECK(a1.tensor_t[0] == 4242 && a1.tensor_t[1] == 4242 && a1.tensor_t[2] == 0);
        v1[8] = 4; /* a future version is refused by name */
        spit(bad, v1, n1);
        expect_fail("format version 4", bad, &ps2, &a1, "format version 4, this build reads versions 1 to 3");
        adam_free(&a1);
        free(v1);
    }

    /* Other layouts: a shape, a name, a tensor more. */
    ParamSet w1, w2, w3;
    build(&w1, 5, "mlp.c.weight", 0);
    expect_fail("wrong shape", path, &w1, NULL, "tensor 1 is mlp.b.bias [4] in the file but mlp.b.bias [5]");
    build(&w2, 4, "mlp.c.kernel", 0);
    expect_fail("wrong name", path, &w2, NULL, "mlp.c.weight [2,2,5] in the file but mlp.c.kernel [2,2,5]");
    build(&w3, 4, "mlp.c.weight", 1);
    expect_fail("extra tensor", path, &w3, NULL, "first missing from the file: extra");
    Adam small;
    CHECK(adam_init(&small, 3) == 0);
    expect_fail("optimiser size", path, &ps2, &small, "optimiser");
    CHECK(checkpoint_save(path, &ps, &small, &st, &err) != 0 && strstr(err.msg, "optimiser"));

    /* latest / prune: by step number (7 digits beat 6), tmp files and strays ignored. */
    remove(bad);
    char sub[600], out[700];
    snprintf(sub, sizeof sub, "%s", dir);
    touch(sub, "ckpt_000005.bin");
    touch(sub, "ckpt_000100.bin");
    touch(sub, "ckpt_1000000.bin");
    touch(sub, "ckpt_2000000.bin.tmp");
    touch(sub, "ckpt_abc.bin");
    touch(sub, "ckpt_000900.bin.bak");
    CHECK(checkpoint_latest(sub, out, sizeof out) == 0);
    CHECK(strstr(out, "/ckpt_1000000.bin") != NULL);
    CHECK(checkpoint_latest(sub, out, 5) != 0); /* does not fit */
    int removed = checkpoint_prune(sub, 2);     /* keeps 1000000 and 1234 (the real one) */
    CHECK(removed == 3);                        /* 5, 100 and the stale tmp */
    char p[700];
    snprintf(p, sizeof p, "%s/ckpt_001234.bin", sub);
    CHECK(access(p, F_OK) == 0);
    snprintf(p, sizeof p, "%s/ckpt_000100.bin", sub);
    CHECK(access(p, F_OK) != 0);
    snprintf(p, sizeof p, "%s/ckpt_2000000.bin.tmp", sub);
    CHECK(access(p, F_OK) != 0);
    CHECK(checkpoint_prune(sub, 0) == 2);
    CHECK(checkpoint_latest(sub, out, sizeof out) != 0);
    CHECK(checkpoint_latest("no/such/dir", out, sizeof out) != 0);

    /* cleanup */
    snprintf(p, sizeof p, "%s/ckpt_abc.bin", sub);
    remove(p);
    snprintf(p, sizeof p, "%s/ckpt_000900.bin.bak", sub);
    remove(p);
    CHECK(rmdir(dir) == 0);
    free(file);
    adam_free(&adam);
    adam_free(&adam2);
    adam_free(&small);
    params_free(&ps);
    params_free(&ps2);
    params_free(&w1);
    params_free(&w2);
    params_free(&w3);
    return tu_finish("test32_checkpoint");
}
