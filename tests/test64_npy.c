/* .npy reader/writer: every golden file loads with the manifest's shape and
 * dtype and re-saves byte-identically to numpy's output; hand-built files cover
 * versions 2.0/3.0, 0-d and empty shapes; malformed files fail with an error
 * naming the file. Exact comparisons throughout (no arithmetic involved). */
#include <cJSON.h>
#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include "../src/io/npy.h"
#include "testutil.h"

static char *read_all(const char *path, size_t *n) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long sz = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = malloc((size_t)sz + 1);
    *n = fread(b, 1, (size_t)sz, f);
    b[*n] = 0;
    fclose(f);
    return b;
}

static void write_all(const char *path, const void *b, size_t n) {
    FILE *f = fopen(path, "wb");
    fwrite(b, 1, n, f);
    fclose(f);
}

static const char *dtype_name(NpyDtype t) {
    static const char *n[] = {"float32", "float64", "int64", "int32", "uint8", "bool"};
    return n[t];
}

/* A raw .npy with the given version and header dict, padded as numpy does, then data. */
static void write_raw(const char *path, int major, const char *dict, const void *data, size_t nbytes) {
    size_t pre = major == 1 ? 10 : 12, dl = strlen(dict);
    size_t total = pre + dl + 1, pad = (64 - total % 64) % 64, hlen = dl + pad + 1;
    size_t n = pre + hlen + nbytes;
    unsigned char *b = calloc(1, n);
    memcpy(b, "\x93NUMPY", 6);
    b[6] = (unsigned char)major;
    b[7] = 0;
    for (size_t k = 0; k < pre - 8; k++) b[8 + k] = (unsigned char)(hlen >> (8 * k));
    memcpy(b + pre, dict, dl);
    memset(b + pre + dl, ' ', pad);
    b[pre + hlen - 1] = '\n';
    if (nbytes) memcpy(b + pre + hlen, data, nbytes);
    write_all(path, b, n);
    free(b);
}

/* Expects npy_load to fail with a message containing the path and `needle`. */
static void expect_fail(const char *path, const char *needle) {
    NpyArray a;
    DnErr err = {{0}};
    int rc = npy_load(path, &a, &err);
    int ok = rc != 0 && strstr(err.msg, path) && strstr(err.msg, needle) && !strchr(err.msg, '\n');
    printf("%-34s %s  %s\n", needle, ok ? "ok  " : "FAIL", err.msg);
    CHECK(ok);
    CHECK(a.data == NULL);
    if (rc == 0) npy_free(&a);
}

static void golden_files(void) {
    char mpath[1024];
    snprintf(mpath, sizeof mpath, "%s/manifest.json", DN_GOLDEN_DIR);
    size_t n;
    char *txt = read_all(mpath, &n);
    CHECK(txt != NULL);
    if (!txt) return;
    cJSON *root = cJSON_Parse(txt);
    CHECK(root != NULL);
    int nfiles = 0, nok = 0, nident = 0;
    cJSON *gcase;
    cJSON_ArrayForEach(gcase, root) {
        cJSON *files = cJSON_GetObjectItemCaseSensitive(gcase, "files");
        if (!cJSON_IsObject(files)) continue;
        cJSON *fe;
        cJSON_ArrayForEach(fe, files) {
            nfiles++;
            const char *path = tu_golden_path(gcase->string, fe->string);
            char p[1024];
            snprintf(p, sizeof p, "%s", path);
            NpyArray a;
            DnErr err;
            if (npy_load(p, &a, &err) != 0) {
                printf("FAIL %s\n", err.msg);
                tu_failures++;
                continue;
            }
            cJSON *shape = cJSON_GetObjectItemCaseSensitive(fe, "shape");
            cJSON *dt = cJSON_GetObjectItemCaseSensitive(fe, "dtype");
            int ok = cJSON_GetArraySize(shape) == a.ndim && cJSON_IsString(dt) &&
                     strcmp(dt->valuestring, dtype_name(a.dtype)) == 0;
            size_t cnt = 1;
            for (int d = 0; ok && d < a.ndim; d++) {
                ok = (long)cJSON_GetArrayItem(shape, d)->valuedouble == a.shape[d];
                cnt *= (size_t)a.shape[d];
            }
            ok = ok && cnt == a.count;
            if (!ok) {
                printf("FAIL %s: shape/dtype differ from manifest\n", p);
                tu_failures++;
            } else {
                nok++;
            }
            /* Re-save: numpy's header layout is reproduced, so bytes are identical. */
            const char *tmp = "npytest_resave.npy";
            if (npy_save(tmp, a.dtype, a.ndim, a.shape, a.data, &err) == 0) {
                size_t n1 = 0, n2 = 0;
                char *b1 = read_all(p, &n1), *b2 = read_all(tmp, &n2);
                if (b1 && b2 && n1 == n2 && memcmp(b1, b2, n1) == 0) nident++;
                else printf("differs after re-save: %s\n", p);
                free(b1);
                free(b2);
            }
            npy_free(&a);
        }
    }
    printf("golden: %d files in manifest, %d match shape/dtype, %d re-save byte-identical\n", nfiles, nok, nident);
    CHECK(nfiles > 250);
    CHECK(nok == nfiles);
    CHECK(nident == nfiles);
    cJSON_Delete(root);
    free(txt);

    /* Every .npy on disk is in the manifest (so none escapes the check above). */
    int ondisk = 0;
    DIR *top = opendir(DN_GOLDEN_DIR);
    CHECK(top != NULL);
    struct dirent *de;
    while (top && (de = readdir(top))) {
        if (de->d_name[0] == '.') continue;
        char sub[1024];
        snprintf(sub, sizeof sub, "%s/%s", DN_GOLDEN_DIR, de->d_name);
        DIR *d = opendir(sub);
        if (!d) continue;
        struct dirent *fe;
        while ((fe = readdir(d))) {
            size_t l = strlen(fe->d_name);
            if (l > 4 && strcmp(fe->d_name + l - 4, ".npy") == 0) {
                char fp[2048];
                snprintf(fp, sizeof fp, "%s/%s", sub, fe->d_name);
                NpyArray a;
                DnErr err;
                if (npy_load(fp, &a, &err) == 0) {
                    ondisk++;
                    npy_free(&a);
                } else {
                    printf("FAIL %s\n", err.msg);
                    tu_failures++;
                }
            }
        }
        closedir(d);
    }
    if (top) closedir(top);
    printf("golden: %d .npy files on disk load\n", ondisk);
    CHECK(ondisk == nfiles);
}

static void round_trips(void) {
    DnErr err;
    NpyArray a;
    /* Each dtype, with values that are exact in every representation. */
    float f32[6] = {1.5f, -2.25f, 0.f, 3e-8f, -1e30f, 7.f};
    double f64[6] = {0.1, -1e-300, 3.141592653589793, 1e300, -0.0, 2.0};
    int64_t i64[6] = {0, -1, INT64_MAX, INT64_MIN + 1, 123456789012345LL, 42};
    int32_t i32[6] = {0, -1, INT32_MAX, INT32_MIN, 77, -77};
    uint8_t u8[6] = {0, 1, 127, 128, 254, 255};
    uint8_t b1[6] = {0, 1, 1, 0, 0, 1};
    const void *bufs[6] = {f32, f64, i64, i32, u8, b1};
    long shape[2] = {2, 3};
    for (int t = 0; t <= NPY_BOOL; t++) {
        CHECK(npy_save("npytest_rt.npy", (NpyDtype)t, 2, shape, bufs[t], &err) == 0);
        CHECK(npy_load("npytest_rt.npy", &a, &err) == 0);
        CHECK(a.dtype == (NpyDtype)t && a.ndim == 2 && a.shape[0] == 2 && a.shape[1] == 3 && a.count == 6);
        for (size_t i = 0; i < 6; i++) {
            double want = t == NPY_F32 ? f32[i] : t == NPY_F64 ? f64[i] : t == NPY_I64 ? (double)i64[i]
                        : t == NPY_I32 ? i32[i] : t == NPY_U8 ? u8[i] : b1[i];
            CHECK(npy_get(&a, i) == want);
        }
        npy_free(&a);
    }
    struct stat st;
    CHECK(stat("npytest_rt.npy.tmp", &st) != 0); /* temporary renamed away */

    /* 0-d and (n,) and empty shapes. */
    double scalar = 2.5;
    CHECK(npy_save("npytest_0d.npy", NPY_F64, 0, NULL, &scalar, &err) == 0);
    CHECK(npy_load("npytest_0d.npy", &a, &err) == 0);
    CHECK(a.ndim == 0 && a.count == 1 && npy_get(&a, 0) == 2.5);
    npy_free(&a);
    size_t n;
    char *b = read_all("npytest_0d.npy", &n);
    CHECK(b && n == 128 + 8 && strstr(b + 10, "'shape': (), }") != NULL);
    free(b);
    long s1 = 4;
    CHECK(npy_save("npytest_1d.npy", NPY_I32, 1, &s1, i32, &err) == 0);
    b = read_all("npytest_1d.npy", &n);
    CHECK(b && n == 128 + 16 && strstr(b + 10, "'shape': (4,), }") != NULL && b[127] == '\n');
    free(b);
    long s0[2] = {0, 5};
    CHECK(npy_save("npytest_empty.npy", NPY_F32, 2, s0, NULL, &err) == 0);
    CHECK(npy_load("npytest_empty.npy", &a, &err) == 0);
    CHECK(a.count == 0 && a.ndim == 2 && a.shape[1] == 5);
    npy_free(&a);

    /* Versions 2.0 and 3.0 (4-byte header length), double-quoted keys, no trailing comma. */
    double v[3] = {1, 2, 3};
    write_raw("npytest_v2.npy", 2, "{\"descr\": \"<f8\", \"fortran_order\": False, \"shape\": (3,)}", v, sizeof v);
    CHECK(npy_load("npytest_v2.npy", &a, &err) == 0);
    CHECK(a.count == 3 && npy_get(&a, 2) == 3.0);
    npy_free(&a);
    write_raw("npytest_v3.npy", 3, "{'descr': '|u1', 'fortran_order': False, 'shape': (1, 3), }", u8, 3);
    CHECK(npy_load("npytest_v3.npy", &a, &err) == 0);
    CHECK(a.dtype == NPY_U8 && a.count == 3 && npy_get(&a, 2) == 127);
    npy_free(&a);
}

static void malformed(void) {
    double v[4] = {1, 2, 3, 4};
    long s = 4;
    DnErr err;
    CHECK(npy_save("npytest_ok.npy", NPY_F64, 1, &s, v, &err) == 0);
    size_t n;
    char *b = read_all("npytest_ok.npy", &n);
    write_all("npytest_trunc.npy", b, n - 5);
    expect_fail("npytest_trunc.npy", "truncated: expected 32 bytes of data, found 27");
    write_all("npytest_hdr.npy", b, 40);
    expect_fail("npytest_hdr.npy", "truncated header");
    memcpy(b, "\x93NUMPZ", 6);
    write_all("npytest_magic.npy", b, n);
    expect_fail("npytest_magic.npy", "bad magic");
    write_all("npytest_tiny.npy", "\x93NU", 3);
    expect_fail("npytest_tiny.npy", "bad magic");
    free(b);
    write_raw("npytest_fortran.npy", 1, "{'descr': '<f8', 'fortran_order': True, 'shape': (2, 2), }", v, sizeof v);
    expect_fail("npytest_fortran.npy", "fortran_order arrays are not supported");
    write_raw("npytest_be.npy", 1, "{'descr': '>f8', 'fortran_order': False, 'shape': (4,), }", v, sizeof v);
    expect_fail("npytest_be.npy", "big-endian");
    write_raw("npytest_c16.npy", 1, "{'descr': '<c16', 'fortran_order': False, 'shape': (2,), }", v, sizeof v);
    expect_fail("npytest_c16.npy", "unsupported dtype '<c16'");
    write_raw("npytest_rec.npy", 1, "{'descr': [('a', '<f8')], 'fortran_order': False, 'shape': (4,), }", v, sizeof v);
    expect_fail("npytest_rec.npy", "unsupported dtype");
    write_raw("npytest_trail.npy", 1, "{'descr': '<f8', 'fortran_order': False, 'shape': (3,), }", v, sizeof v);
    expect_fail("npytest_trail.npy", "trailing");
    write_raw("npytest_shape.npy", 1, "{'descr': '<f8', 'fortran_order': False, 'shape': (2, x), }", v, sizeof v);
    expect_fail("npytest_shape.npy", "malformed 'shape'");
    write_raw("npytest_nokey.npy", 1, "{'descr': '<f8', 'shape': (4,), }", v, sizeof v);
    expect_fail("npytest_nokey.npy", "lacks 'fortran_order'");
    write_raw("npytest_v9.npy", 9, "{'descr': '<f8', 'fortran_order': False, 'shape': (4,), }", v, sizeof v);
    expect_fail("npytest_v9.npy", "unsupported .npy format version 9.0");
    expect_fail("npytest_does_not_exist.npy", "cannot open");
    CHECK(npy_save("no_such_dir/x.npy", NPY_F64, 1, &s, v, &err) != 0 && strstr(err.msg, "no_such_dir/x.npy"));
}

int main(void) {
    golden_files();
    round_trips();
    malformed();
    return tu_finish("test64_npy");
}
