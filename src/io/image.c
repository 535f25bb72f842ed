/* Image I/O through stb (Debian's libstb.so already holds the implementations,
 * so no STB_*_IMPLEMENTATION here). */
#include "image.h"
#include "read_file.h"
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <stb_image.h>
#include <stb_image_write.h>

/* Larger images are refused before decoding: a few hundred bytes of JPEG can
 * declare 16k x 16k pixels (stb decodes missing data as grey), gigabytes of
 * output. LLFF full-size photos are ~12 Mpx. */
#ifndef DN_IMAGE_MAX_PIXELS
#define DN_IMAGE_MAX_PIXELS (1L << 27)
#endif

/* Two holes in stb v2.27 (Debian's libstb), both found by fuzz/fuzz_image.c:
 * it writes past a Huffman table when a DHT segment declares more than 256
 * codes (fixed upstream in 2.28), and it decodes a scan with a table that no
 * DHT defined: its decoder is malloc'ed, not cleared, so it indexes with
 * whatever the heap held (an out-of-bounds read). Walks every marker segment,
 * between scans too (progressive files define tables there), and returns why
 * the file is refused, or NULL. */
static const char *jpeg_tables_bad(const unsigned char *b, size_t n) {
    int defined[2][4] = {{0}}, progressive = 0;
    size_t i = 2; /* after SOI */
    while (i + 1 < n) {
        if (b[i] != 0xFF) { /* entropy-coded data: skip to the next real marker */
            i++;
            continue;
        }
        unsigned m = b[i + 1];
        if (m == 0xFF) { i++; continue; }                     /* fill byte */
        if (m == 0x00 || (m >= 0xD0 && m <= 0xD8) || m == 0x01) { i += 2; continue; } /* stuffing, RSTn, SOI, TEM */
        if (m == 0xD9) return NULL;                           /* EOI */
        if (i + 3 >= n) return NULL;                          /* truncated: stb fails on its own */
        size_t L = (size_t)b[i + 2] << 8 | b[i + 3], end = i + 2 + L;
        if (L < 2) return NULL;
        if (end > n) end = n;
        if (m == 0xC2) progressive = 1;
        if (m == 0xC4) { /* as stb reads it: tables until the length is used up */
            long rem = (long)L - 2;
            size_t p = i + 4;
            while (rem > 0) {
                unsigned codes = 0;
                for (size_t k = 1; k <= 16; k++) codes += p + k < n ? b[p + k] : 0;
                if (codes > 256) return "a Huffman table of more than 256 codes";
                if (p < n && b[p] >> 4 <= 1 && (b[p] & 15) <= 3) defined[b[p] >> 4][b[p] & 15] = 1;
                rem -= 17 + (long)codes;
                p += 17 + codes;
            }
            if (rem < 0) return NULL; /* stb rejects the segment itself */
        }
        if (m == 0xDA && i + 4 < n) { /* SOS: Ns, then (component, DC table << 4 | AC table) each, then Ss */
            const unsigned ns = b[i + 4];
            const size_t ss_at = i + 5 + 2 * (size_t)ns;
            if (ss_at >= n) return NULL; /* truncated: stb fails on its own */
            /* a progressive scan with Ss 0 codes DC only, else AC only; a baseline scan both */
            const int dc = !progressive || b[ss_at] == 0, ac = !progressive || b[ss_at] != 0;
            for (unsigned c = 0; c < ns; c++) {
                const unsigned t = b[i + 6 + 2 * c];
                if ((dc && (t >> 4) <= 3 && !defined[0][t >> 4]) || (ac && (t & 15) <= 3 && !defined[1][t & 15]))
                    return "a scan uses a Huffman table that no DHT segment defines";
            }
        }
        i = end;
    }
    return NULL;
}

/* stb v2.27 grows its IDAT buffer to a chunk's declared length (doubling, up
 * to 4 GB) before it reads the chunk (found by fuzz/fuzz_image.c: a 60-byte
 * file asked for 2 GB). Every chunk up to IEND must fit in the file. */
static int png_chunks_fit(const unsigned char *b, size_t n) {
    size_t i = 8; /* after the signature */
    while (i + 8 <= n) {
        size_t L = (size_t)b[i] << 24 | (size_t)b[i + 1] << 16 | (size_t)b[i + 2] << 8 | b[i + 3];
        if (L > n - i - 8) return 0; /* data past the end (the CRC may be cut: stb skips it) */
        if (memcmp(b + i + 4, "IEND", 4) == 0) return 1;
        i += 12 + L;
    }
    return 1; /* no IEND: stb fails on its own */
}

/* stb's reason, or a plain one where stb has none that reads as text (v2.27
 * gives "\n" for some corrupt PNGs). */
static const char *stb_reason(void) {
    const char *r = stbi_failure_reason();
    if (!r || !r[0]) return "corrupt data";
    for (const char *p = r; *p; p++)
        if ((unsigned char)*p < 0x20) return "corrupt data";
    return r;
}

/* Reads and checks a file: PNG or JPEG, a sane JPEG, a supported size. With
 * px, decodes it too (req_comp as stbi_load; 0: the file's channels). */
static int guarded_open(const char *path, int req_comp, unsigned char **px, int *W, int *H, int *N, DnErr *err) {
    unsigned char *file = NULL;
    size_t fsize = 0;
    if (px) *px = NULL;
    /* stb takes an int length */
    if (read_whole_file(path, (size_t)INT_MAX / 2, "file too large for an image", &file, &fsize, err) != 0) return -1;
    /* PNG and JPEG only: the other stb decoders are not needed for the datasets
     * and have had more bugs (HDR, PNM, PSD, PIC, GIF, TGA, BMP). */
    int png = fsize >= 8 && memcmp(file, "\x89PNG\r\n\x1a\n", 8) == 0;
    int jpeg = fsize >= 3 && file[0] == 0xFF && file[1] == 0xD8 && file[2] == 0xFF;
    int w, h, n;
    const char *why = NULL, *bad_jpeg = jpeg ? jpeg_tables_bad(file, fsize) : NULL;
    char jpeg_why[96];
    if (bad_jpeg) snprintf(jpeg_why, sizeof jpeg_why, "corrupt JPEG (%s)", bad_jpeg);
    if (!png && !jpeg) why = "not a PNG or JPEG file";
    else if (bad_jpeg) why = jpeg_why;
    else if (png && !png_chunks_fit(file, fsize)) why = "truncated PNG (a chunk is longer than the file)";
    else if (!stbi_info_from_memory(file, (int)fsize, &w, &h, &n)) why = stb_reason();
    else if (w <= 0 || h <= 0 || (double)w * h > (double)DN_IMAGE_MAX_PIXELS) {
        free(file);
        return dn_fail(err, "%s: image of %dx%d pixels is larger than supported (%ld pixels)", path, w, h,
                       (long)DN_IMAGE_MAX_PIXELS);
    }
    if (why) {
        free(file);
        return dn_fail(err, "%s: cannot decode image: %s", path, why);
    }
    if (!px) {
        free(file);
        *W = w, *H = h, *N = n;
        return 0;
    }
    int w2, h2;
    *px = stbi_load_from_memory(file, (int)fsize, &w2, &h2, &n, req_comp);
    free(file);
    if (!*px) return dn_fail(err, "%s: cannot decode image: %s", path, stb_reason());
    if (w2 != w || h2 != h) { /* the header and the decoder disagree: trust neither */
        stbi_image_free(*px);
        *px = NULL;
        return dn_fail(err, "%s: cannot decode image: inconsistent size", path);
    }
    *W = w, *H = h, *N = n;
    return 0;
}

int image_info(const char *path, int *W, int *H, DnErr *err) {
    int n;
    return guarded_open(path, 0, NULL, W, H, &n, err);
}

int image_load_rgba8(const char *path, unsigned char **px, int *W, int *H, DnErr *err) {
    int n;
    return guarded_open(path, 4, px, W, H, &n, err);
}

void image_free_rgba8(unsigned char *px) { stbi_image_free(px); }

int image_load(const char *path, int white_bkgd, float **rgb, int *W, int *H, DnErr *err) {
    *rgb = NULL;
    unsigned char *px;
    int w, h, n;
    if (guarded_open(path, 0, &px, &w, &h, &n, err) != 0) return -1;
    if (w <= 0 || h <= 0 || n < 1 || n > 4) {
        stbi_image_free(px);
        return dn_fail(err, "%s: unsupported image layout (%dx%d, %d channels)", path, w, h, n);
    }
    size_t np = (size_t)w * (size_t)h;
    float *out = malloc(np * 3 * sizeof(float));
    if (!out) {
        stbi_image_free(px);
        return dn_fail(err, "%s: out of memory for %dx%d image", path, w, h);
    }
    int has_alpha = n == 2 || n == 4, grey = n <= 2;
    for (size_t i = 0; i < np; i++) {
        const unsigned char *p = px + i * (size_t)n;
        for (int k = 0; k < 3; k++) {
            /* numpy: uint8 / 255. in float64, then .astype(float32). */
            float c = (float)(p[grey ? 0 : k] / 255.0);
            if (has_alpha && white_bkgd) {
                /* Blender loader, in float32: rgb * a + (1 - a). */
                float a = (float)(p[n - 1] / 255.0);
                float ca = c * a;
                c = ca + (1.0f - a);
            }
            out[i * 3 + k] = c;
        }
    }
    stbi_image_free(px);
    *rgb = out;
    *W = w;
    *H = h;
    return 0;
}

static int save_png(const char *path, const float *v, int W, int H, int comp, DnErr *err) {
    if (W <= 0 || H <= 0) return dn_fail(err, "%s: bad image size %dx%d", path, W, H);
    if ((double)W * H > (double)IMAGE_MAX_PIXELS)
        return dn_fail(err, "%s: %dx%d is too large to write (at most %ld pixels)", path, W, H, (long)IMAGE_MAX_PIXELS);
    size_t n = (size_t)W * (size_t)H * (size_t)comp;
    unsigned char *b = malloc(n);
    if (!b) return dn_fail(err, "%s: out of memory", path);
    for (size_t i = 0; i < n; i++) {
        double x = v[i];
        x = x > 1.0 ? 1.0 : x >= 0.0 ? x : 0.0; /* NaN -> 0 */
        b[i] = (unsigned char)lrint(floor(x * 255.0 + 0.5));
    }
    char tmp[4096];
    if (snprintf(tmp, sizeof tmp, "%s.tmp", path) >= (int)sizeof tmp) {
        free(b);
        return dn_fail(err, "%s: path too long", path);
    }
    int ok = stbi_write_png(tmp, W, H, comp, b, W * comp);
    free(b);
    if (!ok) {
        remove(tmp);
        return dn_fail(err, "%s: cannot write PNG", tmp);
    }
    if (rename(tmp, path) != 0) {
        int e = errno;
        remove(tmp);
        return dn_fail(err, "%s: cannot rename %s into place: %s", path, tmp, strerror(e));
    }
    return 0;
}

int image_save_png(const char *path, const float *rgb, int W, int H, DnErr *err) {
    return save_png(path, rgb, W, H, 3, err);
}

int image_save_png_gray(const char *path, const float *v, int W, int H, DnErr *err) {
    return save_png(path, v, W, H, 1, err);
}
