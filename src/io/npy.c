/* NumPy .npy format (numpy/lib/format.py): magic "\x93NUMPY", major/minor
 * version, little-endian header length (2 bytes in 1.0, 4 in 2.0/3.0), then a
 * Python dict literal {'descr': ..., 'fortran_order': ..., 'shape': (...)}
 * padded with spaces and '\n', then the raw C-order data. */
#include "npy.h"
#include "read_file.h"
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static const size_t itemsize[] = {4, 8, 8, 4, 1, 1};
static const char *const descr_of[] = {"<f4", "<f8", "<i8", "<i4", "|u1", "|b1"};

static int host_little_endian(void) {
    const uint16_t one = 1;
    unsigned char b;
    memcpy(&b, &one, 1);
    return b == 1;
}

/* ---- header dict parser ---- */

typedef struct {
    const char *p, *end;
} Cur;

static void skip_ws(Cur *c) {
    while (c->p < c->end && (*c->p == ' ' || *c->p == '\t' || *c->p == '\n' || *c->p == '\r')) c->p++;
}

static int eat(Cur *c, char ch) {
    skip_ws(c);
    if (c->p < c->end && *c->p == ch) {
        c->p++;
        return 1;
    }
    return 0;
}

/* Python string literal in ' or " quotes (no escapes appear in npy headers).
 * The header is ASCII: a control byte is malformed (and would break the
 * one-line error messages that quote keys). */
static int parse_str(Cur *c, char *out, size_t cap) {
    skip_ws(c);
    if (c->p >= c->end || (*c->p != '\'' && *c->p != '"')) return -1;
    char q = *c->p++;
    size_t n = 0;
    while (c->p < c->end && *c->p != q) {
        unsigned char ch = (unsigned char)*c->p;
        if (ch == '\\' || ch < 0x20 || ch > 0x7e || n + 1 >= cap) return -1;
        out[n++] = *c->p++;
    }
    if (c->p >= c->end) return -1;
    c->p++;
    out[n] = 0;
    return 0;
}

static int parse_word(Cur *c, const char *w) {
    skip_ws(c);
    size_t n = strlen(w);
    if ((size_t)(c->end - c->p) >= n && memcmp(c->p, w, n) == 0) {
        c->p += n;
        return 1;
    }
    return 0;
}

/* Shape tuple: (), (n,), (a, b), (a, b,). Returns -1 on syntax error, -2 on too many dims. */
static int parse_shape(Cur *c, int *ndim, long *shape) {
    if (!eat(c, '(')) return -1;
    *ndim = 0;
    for (;;) {
        if (eat(c, ')')) return 0;
        skip_ws(c);
        if (c->p >= c->end || *c->p < '0' || *c->p > '9') return -1;
        long v = 0;
        while (c->p < c->end && *c->p >= '0' && *c->p <= '9') {
            if (v > (long)(INT64_MAX / 10 - 10)) return -1;
            v = v * 10 + (*c->p++ - '0');
        }
        if (c->p < c->end && *c->p == 'L') c->p++; /* Python 2 writers */
        if (*ndim >= NPY_MAX_DIMS) return -2;
        shape[(*ndim)++] = v;
        if (eat(c, ',')) continue;
        if (eat(c, ')')) return 0;
        return -1;
    }
}

/* Maps a descr string to a dtype; sets *bigendian for '>' multi-byte types. */
static int dtype_of(const char *d, NpyDtype *t, int *bigendian) {
    static const struct {
        const char *code;
        NpyDtype t;
    } tab[] = {{"f4", NPY_F32}, {"f8", NPY_F64}, {"i8", NPY_I64}, {"i4", NPY_I32}, {"u1", NPY_U8}, {"b1", NPY_BOOL}};
    *bigendian = 0;
    if (strlen(d) != 3) return -1;
    for (size_t k = 0; k < sizeof tab / sizeof tab[0]; k++) {
        if (strcmp(d + 1, tab[k].code) != 0) continue;
        int onebyte = itemsize[tab[k].t] == 1;
        /* Byte order is meaningless for 1-byte types: numpy writes '|', accept any. */
        if (onebyte && strchr("<>|=", d[0])) { *t = tab[k].t; return 0; }
        if (!onebyte && d[0] == '<') { *t = tab[k].t; return 0; }
        if (!onebyte && d[0] == '>') { *bigendian = 1; return -1; }
        return -1;
    }
    return -1;
}

static int parse_header(const char *path, const char *h, size_t len, NpyArray *out, DnErr *err) {
    Cur c = {h, h + len};
    char key[64], descr[64];
    int have_descr = 0, have_fortran = 0, have_shape = 0, fortran = 0;
    if (!eat(&c, '{')) return dn_fail(err, "%s: malformed header (expected a dict)", path);
    for (;;) {
        if (eat(&c, '}')) break;
        if (parse_str(&c, key, sizeof key) != 0 || !eat(&c, ':'))
            return dn_fail(err, "%s: malformed header dict", path);
        if (strcmp(key, "descr") == 0) {
            if (parse_str(&c, descr, sizeof descr) != 0)
                return dn_fail(err, "%s: unsupported dtype (structured or malformed 'descr')", path);
            have_descr = 1;
        } else if (strcmp(key, "fortran_order") == 0) {
            if (parse_word(&c, "True")) fortran = 1;
            else if (parse_word(&c, "False")) fortran = 0;
            else return dn_fail(err, "%s: malformed 'fortran_order' (expected True or False)", path);
            have_fortran = 1;
        } else if (strcmp(key, "shape") == 0) {
            int r = parse_shape(&c, &out->ndim, out->shape);
            if (r == -2) return dn_fail(err, "%s: more than %d dimensions are not supported", path, NPY_MAX_DIMS);
            if (r != 0) return dn_fail(err, "%s: malformed 'shape' (expected a tuple of integers)", path);
            have_shape = 1;
        } else {
            return dn_fail(err, "%s: unexpected header key '%s'", path, key);
        }
        if (eat(&c, ',')) continue;
        if (eat(&c, '}')) break;
        return dn_fail(err, "%s: malformed header dict", path);
    }
    if (!have_descr || !have_fortran || !have_shape)
        return dn_fail(err, "%s: header lacks '%s'", path,
                       !have_descr ? "descr" : !have_fortran ? "fortran_order" : "shape");
    int big = 0;
    if (dtype_of(descr, &out->dtype, &big) != 0) {
        if (big) return dn_fail(err, "%s: big-endian dtype '%s' is not supported", path, descr);
        return dn_fail(err, "%s: unsupported dtype '%s' (expected <f4 <f8 <i8 <i4 |u1 |b1)", path, descr);
    }
    if (fortran) return dn_fail(err, "%s: fortran_order arrays are not supported", path);
    return 0;
}

int npy_load(const char *path, NpyArray *out, DnErr *err) {
    memset(out, 0, sizeof *out);
    if (!host_little_endian()) return dn_fail(err, "%s: .npy reading needs a little-endian host", path);
    FILE *f = dn_fopen_regular(path, "rb");
    if (!f) return dn_fail(err, "%s: cannot open: %s", path, dn_open_reason(errno));
    struct stat st;
    if (fstat(fileno(f), &st) != 0 || !S_ISREG(st.st_mode)) {
        fclose(f);
        return dn_fail(err, "%s: not a regular file", path);
    }
    size_t fsize = (size_t)st.st_size;
    unsigned char pre[12];
    size_t got = fread(pre, 1, 10, f);
    if (got < 8 || memcmp(pre, "\x93NUMPY", 6) != 0) {
        fclose(f);
        return dn_fail(err, "%s: not a .npy file (bad magic)", path);
    }
    int major = pre[6], minor = pre[7];
    if (!((major == 1 || major == 2 || major == 3) && minor == 0)) {
        fclose(f);
        return dn_fail(err, "%s: unsupported .npy format version %d.%d", path, major, minor);
    }
    size_t pre_len = major == 1 ? 10 : 12;
    if (major != 1) got += fread(pre + 10, 1, 2, f);
    if (got < pre_len) {
        fclose(f);
        return dn_fail(err, "%s: truncated header", path);
    }
    size_t hlen = major == 1 ? (size_t)pre[8] | (size_t)pre[9] << 8
                             : (size_t)pre[8] | (size_t)pre[9] << 8 | (size_t)pre[10] << 16 | (size_t)pre[11] << 24;
    if (pre_len + hlen > fsize) {
        fclose(f);
        return dn_fail(err, "%s: truncated header (%zu bytes declared, file has %zu)", path, hlen, fsize);
    }
    char *h = malloc(hlen + 1);
    if (!h || fread(h, 1, hlen, f) != hlen) {
        free(h);
        fclose(f);
        return dn_fail(err, "%s: cannot read header", path);
    }
    h[hlen] = 0;
    int rc = parse_header(path, h, hlen, out, err);
    free(h);
    if (rc != 0) {
        fclose(f);
        memset(out, 0, sizeof *out);
        return -1;
    }
    size_t count = 1, isz = itemsize[out->dtype];
    for (int d = 0; d < out->ndim; d++) {
        size_t s = (size_t)out->shape[d];
        if (s != 0 && count > SIZE_MAX / isz / s) {
            fclose(f);
            memset(out, 0, sizeof *out);
            return dn_fail(err, "%s: shape too large", path);
        }
        count *= s;
    }
    size_t want = count * isz, have = fsize - pre_len - hlen;
    if (have != want) {
        fclose(f);
        memset(out, 0, sizeof *out);
        if (have < want) return dn_fail(err, "%s: truncated: expected %zu bytes of data, found %zu", path, want, have);
        return dn_fail(err, "%s: expected %zu bytes of data, found %zu (trailing bytes)", path, want, have);
    }
    out->count = count;
    out->data = malloc(want ? want : 1);
    if (!out->data || fread(out->data, 1, want, f) != want) {
        fclose(f);
        npy_free(out);
        return dn_fail(err, "%s: cannot read %zu bytes of data", path, want);
    }
    fclose(f);
    return 0;
}

void npy_free(NpyArray *a) {
    if (!a) return;
    free(a->data);
    a->data = NULL;
    a->count = 0;
}

double npy_get(const NpyArray *a, size_t i) {
    switch (a->dtype) {
    case NPY_F32: return ((const float *)a->data)[i];
    case NPY_F64: return ((const double *)a->data)[i];
    case NPY_I64: return (double)((const int64_t *)a->data)[i];
    case NPY_I32: return ((const int32_t *)a->data)[i];
    case NPY_U8: return ((const uint8_t *)a->data)[i];
    case NPY_BOOL: return ((const uint8_t *)a->data)[i] != 0;
    }
    return 0;
}

int npy_save(const char *path, NpyDtype dtype, int ndim, const long *shape, const void *data, DnErr *err) {
    if ((int)dtype < 0 || dtype > NPY_BOOL) return dn_fail(err, "%s: unknown dtype", path);
    if (ndim < 0 || ndim > NPY_MAX_DIMS) return dn_fail(err, "%s: bad number of dimensions %d", path, ndim);
    if (!host_little_endian()) return dn_fail(err, "%s: .npy writing needs a little-endian host", path);
    /* Same text numpy writes, so files are byte-identical to np.save's. */
    char dict[512];
    int n = snprintf(dict, sizeof dict, "{'descr': '%s', 'fortran_order': False, 'shape': (", descr_of[dtype]);
    size_t count = 1;
    for (int d = 0; d < ndim; d++) {
        if (shape[d] < 0) return dn_fail(err, "%s: negative dimension", path);
        n += snprintf(dict + n, sizeof dict - n, d ? ", %ld" : "%ld", shape[d]);
        count *= (size_t)shape[d];
    }
    n += snprintf(dict + n, sizeof dict - n, "%s), }", ndim == 1 ? "," : "");
    /* Pad with spaces so that magic + length + header + '\n' is a multiple of 64. */
    size_t total = 10 + (size_t)n + 1;
    size_t pad = (64 - total % 64) % 64;
    size_t hlen = (size_t)n + pad + 1;
    if (hlen > 65535) return dn_fail(err, "%s: header too long", path);
    unsigned char pre[10] = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0, (unsigned char)(hlen & 0xff),
                             (unsigned char)(hlen >> 8)};

    char tmp[4096];
    if (snprintf(tmp, sizeof tmp, "%s.tmp", path) >= (int)sizeof tmp) return dn_fail(err, "%s: path too long", path);
    FILE *f = fopen(tmp, "wb");
    if (!f) return dn_fail(err, "%s: cannot create: %s", tmp, strerror(errno));
    size_t bytes = count * itemsize[dtype];
    int ok = fwrite(pre, 1, 10, f) == 10 && fwrite(dict, 1, (size_t)n, f) == (size_t)n;
    for (size_t k = 0; ok && k < pad; k++) ok = fputc(' ', f) != EOF;
    ok = ok && fputc('\n', f) != EOF;
    ok = ok && (bytes == 0 || fwrite(data, 1, bytes, f) == bytes);
    ok = ok && fflush(f) == 0 && fsync(fileno(f)) == 0;
    int saved = errno;
    if (fclose(f) != 0) ok = 0;
    if (!ok) {
        remove(tmp);
        return dn_fail(err, "%s: write failed: %s", tmp, strerror(saved ? saved : EIO));
    }
    if (rename(tmp, path) != 0) {
        saved = errno;
        remove(tmp);
        return dn_fail(err, "%s: cannot rename %s into place: %s", path, tmp, strerror(saved));
    }
    return 0;
}
