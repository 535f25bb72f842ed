#include "report.h"
#include "../io/read_file.h"
#include <dirent.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>
#include <cJSON.h>
#include "../data/llff.h"
#include "../data/scene_folder.h"

/* ---- a growable text buffer ------------------------------------------------ */
typedef struct {
    char *s;
    size_t n, cap;
    int oom;
} Buf;

static void bput(Buf *b, const char *s, size_t n) {
    if (b->oom || !s) return;
    if (b->n + n + 1 > b->cap) {
        size_t cap = b->cap ? b->cap : 1 << 16;
        while (b->n + n + 1 > cap) cap *= 2;
        char *t = realloc(b->s, cap);
        if (!t) {
            b->oom = 1;
            return;
        }
        b->s = t;
        b->cap = cap;
    }
    memcpy(b->s + b->n, s, n);
    b->n += n;
    b->s[b->n] = 0;
}
static void bs(Buf *b, const char *s) { bput(b, s, strlen(s)); }
static void bf(Buf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void bf(Buf *b, const char *fmt, ...) {
    char tmp[1024];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    if (n < 0) return;
    if ((size_t)n < sizeof tmp) {
        bput(b, tmp, (size_t)n);
        return;
    }
    char *big = malloc((size_t)n + 1);
    if (!big) {
        b->oom = 1;
        return;
    }
    va_start(ap, fmt);
    vsnprintf(big, (size_t)n + 1, fmt, ap);
    va_end(ap);
    bput(b, big, (size_t)n);
    free(big);
}
/* Text for HTML content and attribute values. */
static void besc(Buf *b, const char *s) {
    for (; *s; s++) {
        switch (*s) {
        case '&': bs(b, "&amp;"); break;
        case '<': bs(b, "&lt;"); break;
        case '>': bs(b, "&gt;"); break;
        case '"': bs(b, "&quot;"); break;
        case '\'': bs(b, "&#39;"); break;
        default: bput(b, s, 1);
        }
    }
}
/* A relative path as a URL (percent-encoded bytes, '/' kept), HTML-escaped. */
static void burl(Buf *b, const char *path) {
    static const char hex[] = "0123456789ABCDEF";
    for (const unsigned char *p = (const unsigned char *)path; *p; p++) {
        if ((*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') || (*p >= '0' && *p <= '9') || strchr("-_.~/", *p)) {
            char c = (char)*p;
            bput(b, &c, 1);
        } else {
            char e[3] = {'%', hex[*p >> 4], hex[*p & 15]};
            bput(b, e, 3);
        }
    }
}

/* ---- files ------------------------------------------------------------------ */
static int is_file(const char *p) {
    struct stat st;
    return stat(p, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0;
}
static char *read_all(const char *path, size_t *len) {
    FILE *f = dn_fopen_regular(path, "rb");
    if (!f) return NULL;
    Buf b = {0};
    char tmp[65536];
    size_t n;
    while ((n = fread(tmp, 1, sizeof tmp, f)) > 0) bput(&b, tmp, n);
    int bad = ferror(f) || b.oom;
    fclose(f);
    if (bad) {
        free(b.s);
        return NULL;
    }
    if (!b.s) bput(&b, "", 0);
    if (len) *len = b.n;
    return b.s;
}
/* Whole-file write (n pieces) through a temporary name, so readers never see half a file. */
static int write_atomic(const char *path, const char *const *data, const size_t *len, int n, DnErr *err) {
    char tmp[4700];
    snprintf(tmp, sizeof tmp, "%s.tmp%ld", path, (long)getpid());
    FILE *f = fopen(tmp, "wb");
    if (!f) return dn_fail(err, "%s: cannot write: %s", tmp, strerror(errno));
    int bad = 0;
    for (int i = 0; i < n; i++) bad |= fwrite(data[i], 1, len[i], f) != len[i];
    bad |= fclose(f) != 0;
    if (bad || rename(tmp, path) != 0) {
        int e = errno;
        remove(tmp);
        return dn_fail(err, "%s: cannot write: %s", path, strerror(e));
    }
    return 0;
}
static int copy_file(const char *src, const char *dst, DnErr *err) {
    size_t n;
    char *d = read_all(src, &n);
    if (!d) return dn_fail(err, "%s: cannot read: %s", src, dn_open_reason(errno));
    const char *pc[1] = {d};
    int rc = write_atomic(dst, pc, &n, 1, err);
    free(d);
    return rc;
}
static const char *ext_of(const char *name) {
    const char *e = strrchr(name, '.');
    return e && !strchr(e, '/') ? e : "";
}

/* The largest N of the subfolders prefixN (N all digits); -1 if none. */
static long long newest_dir(const char *dir, const char *prefix, char *name, size_t cap) {
    DIR *d = opendir(dir);
    if (!d) return -1;
    long long best = -1;
    size_t pl = strlen(prefix);
    struct dirent *de;
    while ((de = readdir(d))) {
        const char *s = de->d_name;
        if (strncmp(s, prefix, pl) || !s[pl] || strspn(s + pl, "0123456789") != strlen(s + pl)) continue;
        char path[4200];
        snprintf(path, sizeof path, "%s/%s", dir, s);
        long long v = strtoll(s + pl, NULL, 10);
        if (fs_is_dir(path) && v > best) {
            best = v;
            snprintf(name, cap, "%s", s);
        }
    }
    closedir(d);
    return best;
}

static int cmp_str(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }
/* Sorted names of dir's regular files that end in one of exts (";"-separated, lower case). */
static int list_files(const char *dir, const char *exts, char ***out) {
    *out = NULL;
    DIR *d = opendir(dir);
    if (!d) return 0;
    int n = 0, cap = 0;
    char **v = NULL;
    struct dirent *de;
    while ((de = readdir(d))) {
        const char *e = ext_of(de->d_name);
        char lo[16] = {0};
        if (*e == '.') e++;
        for (int i = 0; e[i] && i < 15; i++) lo[i] = (char)(e[i] >= 'A' && e[i] <= 'Z' ? e[i] + 32 : e[i]);
        char want[64];
        snprintf(want, sizeof want, ";%s;", exts);
        char key[20];
        snprintf(key, sizeof key, ";%s;", lo);
        if (!*e || !strstr(want, key)) continue;
        char path[4200];
        snprintf(path, sizeof path, "%s/%s", dir, de->d_name);
        if (!is_file(path)) continue;
        if (n == cap) {
            cap = cap ? 2 * cap : 32;
            char **t = realloc(v, sizeof *v * cap);
            if (!t) break;
            v = t;
        }
        if (!(v[n] = strdup(de->d_name))) break;
        n++;
    }
    closedir(d);
    if (n) qsort(v, n, sizeof *v, cmp_str);
    *out = v;
    return n;
}
static void free_list(char **v, int n) {
    for (int i = 0; i < n; i++) free(v[i]);
    free(v);
}

/* ---- csv ---------------------------------------------------------------------- */
typedef struct {
    int rows, cols;
    double *v;       /* rows x cols */
    int skipped;     /* rows that did not parse (e.g. being written) */
} Table;

/* Reads the columns named in want (comma-separated header); 0 ok, -1 no file,
 * -2 header lacks a column (why says which). */
static int read_csv(const char *path, const char *const *want, int nw, Table *t, char *why, size_t cap) {
    memset(t, 0, sizeof *t);
    t->cols = nw;
    char *text = read_all(path, NULL);
    if (!text) return -1;
    int idx[16], ncol = 0, rc = 0, cap_rows = 0;
    for (int k = 0; k < nw; k++) idx[k] = -1;
    char *save = NULL;
    char *line = strtok_r(text, "\n", &save);
    if (!line) {
        snprintf(why, cap, "empty file");
        free(text);
        return -2;
    }
    {
        line[strcspn(line, "\r")] = 0;
        char *s2 = NULL;
        for (char *f = strtok_r(line, ",", &s2); f; f = strtok_r(NULL, ",", &s2), ncol++)
            for (int k = 0; k < nw; k++)
                if (!strcmp(f, want[k])) idx[k] = ncol;
        for (int k = 0; k < nw; k++)
            if (idx[k] < 0) {
                snprintf(why, cap, "header has no column '%s'", want[k]);
                free(text);
                return -2;
            }
    }
    while ((line = strtok_r(NULL, "\n", &save))) {
        line[strcspn(line, "\r")] = 0;
        if (!*line) continue;
        double f[32];
        int nf = 0, ok = 1;
        char *p = line;
        while (nf < 32) {
            char *end;
            f[nf] = strtod(p, &end);
            if (end == p || (*end != ',' && *end)) ok = 0;
            nf++;
            if (*end != ',') break;
            p = end + 1;
        }
        if (!ok || nf != ncol) {
            t->skipped++;
            continue;
        }
        for (int k = 0; k < nw; k++)
            if (!isfinite(f[idx[k]])) ok = 0;
        if (!ok) {
            t->skipped++;
            continue;
        }
        if (t->rows == cap_rows) {
            cap_rows = cap_rows ? 2 * cap_rows : 256;
            double *nv = realloc(t->v, sizeof(double) * nw * cap_rows);
            if (!nv) {
                rc = -2;
                snprintf(why, cap, "out of memory");
                break;
            }
            t->v = nv;
        }
        for (int k = 0; k < nw; k++) t->v[(size_t)t->rows * nw + k] = f[idx[k]];
        t->rows++;
    }
    free(text);
    return rc;
}

/* ---- svg curves -------------------------------------------------------------- */
enum { PW = 560, PH = 320, ML = 66, MR = 18, MT = 34, MB = 50 };

static double nice_step(double range, int n) {
    double raw = range / (n > 1 ? n : 1);
    double p = pow(10, floor(log10(raw))), m = raw / p;
    return p * (m < 1.5 ? 1 : m < 3 ? 2 : m < 7 ? 5 : 10);
}
static void fmt_tick(char *out, size_t cap, double v, double step) {
    if (fabs(v) < 1e-12 * (step > 0 ? step : 1)) v = 0;
    if (step > 0 && step >= 1 && fabs(v) < 1e6) {
        snprintf(out, cap, "%.0f", v);
    } else if (step > 0 && step >= 1e-4) {
        int d = (int)ceil(-log10(step) - 1e-9);
        snprintf(out, cap, "%.*f", d < 0 ? 0 : d, v);
    } else {
        snprintf(out, cap, "%.3g", v);
    }
}

typedef struct {
    const char *id, *title, *xlabel, *ylabel;
    const double *x, *y;     /* n points */
    int n;
    int logy;
    double mark_x;           /* NAN: none */
    const char *mark_label;
    const char *color;
} Plot;

/* An axis from lo to hi with ticks every step can be drawn: finite, and the
 * step not lost in the values' rounding (1e17 and 1e17 + 16 in a CSV). */
static int axis_ok(double lo, double hi, double step) {
    return isfinite(lo) && isfinite(hi) && isfinite(step) && step > 0 &&
           step > 1e-9 * (fabs(lo) > fabs(hi) ? fabs(lo) : fabs(hi)) && (hi - lo) / step < 100;
}

/* One <svg class="curve">; its <path class="series"> has one "x,y" per point.
 * Returns -1, writing nothing, for values that no axis can show. */
static int svg_plot(Buf *b, const Plot *p) {
    double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
    for (int i = 0; i < p->n; i++) {
        double y = p->logy ? log10(p->y[i]) : p->y[i];
        if (p->x[i] < x0) x0 = p->x[i];
        if (p->x[i] > x1) x1 = p->x[i];
        if (y < y0) y0 = y;
        if (y > y1) y1 = y;
    }
    if (x0 > 0) x0 = 0; /* iterations and minutes: from the start of training */
    if (isfinite(p->mark_x) && p->mark_x < x0) x0 = p->mark_x;
    if (isfinite(p->mark_x) && p->mark_x > x1) x1 = p->mark_x;
    if (!(x1 > x0)) {
        x0 -= 0.5;
        x1 += 0.5;
    }
    if (!(y1 > y0)) {
        double d = p->logy ? 0.05 : (fabs(y0) > 0 ? 0.05 * fabs(y0) : 0.5);
        y0 -= d;
        y1 += d;
    } else {
        double d = 0.06 * (y1 - y0);
        y0 -= d;
        y1 += d;
    }
    const double xs = nice_step(x1 - x0, 6), ys = nice_step(y1 - y0, 5);
    if (!axis_ok(x0, x1, xs) || !axis_ok(y0, y1, ys) || (p->logy && !(y0 > -300 && y1 < 300))) return -1;
    const double iw = PW - ML - MR, ih = PH - MT - MB;
#define SX(v) (ML + ((v) - x0) / (x1 - x0) * iw)
#define SY(v) (MT + ih - ((v) - y0) / (y1 - y0) * ih)
    bf(b, "<svg class=\"curve\" id=\"");
    besc(b, p->id);
    bf(b, "\" viewBox=\"0 0 %d %d\" role=\"img\" aria-label=\"", PW, PH);
    besc(b, p->title);
    bs(b, "\">\n");
    bf(b, "<text class=\"title\" x=\"%d\" y=\"20\">", ML);
    besc(b, p->title);
    bs(b, "</text>\n");
    bf(b, "<rect class=\"frame\" x=\"%d\" y=\"%d\" width=\"%.0f\" height=\"%.0f\"/>\n", ML, MT, iw, ih);
    /* x ticks */
    for (double v0 = ceil(x0 / xs) * xs, v = v0, k = 0; v <= x1 + 1e-9 * xs; v = v0 + ++k * xs) {
        char t[64];
        fmt_tick(t, sizeof t, v, xs);
        double X = SX(v);
        bf(b, "<line class=\"grid\" x1=\"%.1f\" y1=\"%d\" x2=\"%.1f\" y2=\"%.0f\"/>", X, MT, X, MT + ih);
        bf(b, "<line class=\"tick\" x1=\"%.1f\" y1=\"%.0f\" x2=\"%.1f\" y2=\"%.0f\"/>", X, MT + ih, X, MT + ih + 5);
        bf(b, "<text class=\"xt\" x=\"%.1f\" y=\"%.0f\">%s</text>\n", X, MT + ih + 18, t);
    }
    /* y ticks: decades (and 2, 5 within them when the range is short) on a log axis */
    if (p->logy) {
        /* decades; 1, 2, 5 within them over a short range; every 1..9 (or linear steps) shorter still */
        double tv[64];
        int nt = 0, lab_all = 1;
        for (int nm = (y1 - y0 > 2.5 ? 1 : 3); nm <= 9 && nt < 2; nm = nm == 1 ? 3 : 9 + (nm == 9)) {
            static const double mult[3] = {1, 2, 5};
            nt = 0;
            lab_all = nm < 9;
            for (int k = (int)floor(y0); k <= (int)ceil(y1); k++)
                for (int j = 0; j < nm && nt < 64; j++) {
                    double v = (nm == 9 ? j + 1 : mult[j]) * pow(10, k);
                    if (log10(v) >= y0 && log10(v) <= y1) tv[nt++] = v;
                }
        }
        double ls = 0;
        if (nt < 2) {
            double lo = pow(10, y0), hi = pow(10, y1);
            ls = nice_step(hi - lo, 4);
            nt = 0;
            for (double v = ceil(lo / ls) * ls; v <= hi && nt < 64; v += ls) tv[nt++] = v;
        }
        for (int i = 0; i < nt; i++) {
            double Y = SY(log10(tv[i]));
            double m = tv[i] / pow(10, floor(log10(tv[i]) + 1e-9));
            int labelled = lab_all || nt <= 7 || fabs(m - 1) < 1e-6 || fabs(m - 2) < 1e-6 || fabs(m - 5) < 1e-6;
            bf(b, "<line class=\"grid\" x1=\"%d\" y1=\"%.1f\" x2=\"%.0f\" y2=\"%.1f\"/>", ML, Y, ML + iw, Y);
            bf(b, "<line class=\"tick\" x1=\"%d\" y1=\"%.1f\" x2=\"%d\" y2=\"%.1f\"/>", ML - 5, Y, ML, Y);
            if (labelled) {
                char t[64];
                if (ls > 0) fmt_tick(t, sizeof t, tv[i], ls);
                else snprintf(t, sizeof t, "%g", tv[i]);
                bf(b, "<text class=\"yt\" x=\"%d\" y=\"%.1f\">%s</text>\n", ML - 8, Y + 4, t);
            }
        }
    } else {
        for (double v0 = ceil(y0 / ys) * ys, v = v0, k = 0; v <= y1 + 1e-9 * ys; v = v0 + ++k * ys) {
            char t[64];
            fmt_tick(t, sizeof t, v, ys);
            double Y = SY(v);
            bf(b, "<line class=\"grid\" x1=\"%d\" y1=\"%.1f\" x2=\"%.0f\" y2=\"%.1f\"/>", ML, Y, ML + iw, Y);
            bf(b, "<line class=\"tick\" x1=\"%d\" y1=\"%.1f\" x2=\"%d\" y2=\"%.1f\"/>", ML - 5, Y, ML, Y);
            bf(b, "<text class=\"yt\" x=\"%d\" y=\"%.1f\">%s</text>\n", ML - 8, Y + 4, t);
        }
    }
    bf(b, "<text class=\"xl\" x=\"%.0f\" y=\"%d\">", ML + iw / 2, PH - 8);
    besc(b, p->xlabel);
    bs(b, "</text>\n");
    bf(b, "<text class=\"yl\" transform=\"translate(16 %.0f) rotate(-90)\">", MT + ih / 2);
    besc(b, p->ylabel);
    bs(b, "</text>\n");
    if (isfinite(p->mark_x)) {
        double X = SX(p->mark_x);
        bf(b, "<line class=\"mark\" x1=\"%.1f\" y1=\"%d\" x2=\"%.1f\" y2=\"%.0f\"/>", X, MT, X, MT + ih);
        /* label inside the plot, on the side with room */
        int right = X < ML + iw * 0.7;
        bf(b, "<text class=\"markl\" x=\"%.1f\" y=\"%d\" text-anchor=\"%s\">", right ? X + 5 : X - 5, MT + 14,
           right ? "start" : "end");
        besc(b, p->mark_label ? p->mark_label : "");
        bs(b, "</text>\n");
    }
    bf(b, "<path class=\"series\" stroke=\"%s\" d=\"", p->color);
    for (int i = 0; i < p->n; i++) {
        double y = p->logy ? log10(p->y[i]) : p->y[i];
        bf(b, "%s%.1f,%.1f", i ? " L" : "M", SX(p->x[i]), SY(y));
    }
    bs(b, "\"/>\n");
    if (p->n <= 40) /* few points: show them */
        for (int i = 0; i < p->n; i++) {
            double y = p->logy ? log10(p->y[i]) : p->y[i];
            bf(b, "<circle class=\"pt\" fill=\"%s\" cx=\"%.1f\" cy=\"%.1f\" r=\"3\"/>", p->color, SX(p->x[i]), SY(y));
        }
    bs(b, "</svg>\n");
#undef SX
#undef SY
    return 0;
}

/* ---- page pieces ------------------------------------------------------------- */
static const char *CSS =
    "body{font:15px/1.45 system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0;background:#f4f5f7;color:#1d2330}\n"
    "main{max-width:1220px;margin:0 auto;padding:18px 22px 40px}\n"
    "h1{font-size:26px;margin:6px 0 2px}h2{font-size:19px;margin:28px 0 10px;border-bottom:1px solid #d5d9e0;padding-bottom:4px}\n"
    ".sub{color:#5b6475;margin:0 0 12px;word-break:break-all}\n"
    ".card{background:#fff;border:1px solid #dde1e7;border-radius:8px;padding:12px 14px;margin:10px 0}.card.tbl{display:inline-block}\n"
    "table{border-collapse:collapse}td,th{padding:3px 12px 3px 0;text-align:left;vertical-align:top}\n"
    "table.kv th{color:#5b6475;font-weight:600;white-space:nowrap}\n"
    "table.metrics td.n,table.metrics th.n{text-align:right;font-variant-numeric:tabular-nums;padding-left:18px}\n"
    "table.metrics tr.mean td{border-top:1px solid #999;font-weight:700}\n"
    ".plots{display:grid;grid-template-columns:repeat(2,minmax(0,1fr));gap:12px;margin:12px 0}\n"
    "@media (max-width:820px){.plots{grid-template-columns:1fr}.row{grid-template-columns:repeat(2,1fr)}}\n"
    "svg.curve{width:100%;height:auto;background:#fff;border:1px solid #dde1e7;border-radius:8px;font-size:13px}\n"
    "svg .frame{fill:none;stroke:#8a93a3}svg .grid{stroke:#eceef2}svg .tick{stroke:#8a93a3}\n"
    "svg .xt{text-anchor:middle;fill:#333}svg .yt{text-anchor:end;fill:#333}\n"
    "svg .xl,svg .yl{text-anchor:middle;fill:#222;font-weight:600}svg .title{font-weight:700;font-size:15px;fill:#1d2330}\n"
    "svg .series{fill:none;stroke-width:1.8;stroke-linejoin:round}\n"
    "svg .mark{stroke:#d62728;stroke-dasharray:5 4;stroke-width:1.4}svg .markl{fill:#d62728;font-size:12px}\n"
    ".view{background:#fff;border:1px solid #dde1e7;border-radius:8px;padding:10px 12px;margin:12px 0}\n"
    ".view h3{font-size:15px;margin:0 0 8px}.view h3 span{color:#5b6475;font-weight:400}\n"
    ".row{display:grid;grid-template-columns:repeat(4,1fr);gap:10px}\n"
    "figure{margin:0}figure img{display:block;width:100%;height:auto;border-radius:4px;background:#ddd}\n"
    "figcaption{font-size:13px;color:#444;margin-top:3px}\n"
    ".cmp{position:relative;line-height:0}.cmp img.top{position:absolute;left:0;top:0;clip-path:inset(0 50% 0 0)}\n"
    ".cmp .bar{position:absolute;top:0;bottom:0;left:50%;width:2px;margin-left:-1px;background:#fff;box-shadow:0 0 3px #000;pointer-events:none}\n"
    ".cmp input{position:absolute;left:0;bottom:4px;width:100%;margin:0;opacity:.85;cursor:ew-resize}\n"
    ".kernels{display:grid;grid-template-columns:repeat(auto-fill,minmax(150px,1fr));gap:10px}\n"
    "video{display:block;width:640px;max-width:100%;border-radius:6px;background:#000}\n"
    ".note{color:#7a5b00;background:#fff8e1;border:1px solid #f0dc9a;border-radius:6px;padding:6px 10px;margin:8px 0}\n"
    "#selfcheck{font:13px ui-monospace,monospace;padding:4px 8px;border-radius:4px;display:inline-block;background:#eee}\n"
    "#selfcheck.ok{background:#e3f6e6;color:#17622a}#selfcheck.fail{background:#fde4e4;color:#9b1c1c}\n"
    "footer{color:#778;font-size:12px;margin-top:30px}\n";

/* The wipe: the ground truth under, the render over it clipped to the slider's left part. */
static const char *JS =
    "function wipe(r){var c=r.parentNode,v=r.value;c.querySelector('img.top').style.clipPath='inset(0 '+(100-v)+'% 0 0)';"
    "c.querySelector('.bar').style.left=v+'%';}\n"
    "window.addEventListener('load',function(){\n"
    " var el=document.getElementById('selfcheck'),bad=[],im=document.images,cv=document.querySelectorAll('svg.curve'),nc=0;\n"
    " for(var i=0;i<im.length;i++){if(!(im[i].complete&&im[i].naturalWidth>0))bad.push(im[i].getAttribute('src'));}\n"
    " for(var j=0;j<cv.length;j++){var p=cv[j].querySelector('path.series'),d=p?p.getAttribute('d'):'';"
    "if(/^M\\s*[-0-9.]+,[-0-9.]+/.test(d||''))nc++;else bad.push('curve '+cv[j].id);}\n"
    " var want=+el.getAttribute('data-images'),wantc=+el.getAttribute('data-curves');\n"
    " if(im.length!=want)bad.push('expected '+want+' images, found '+im.length);\n"
    " if(cv.length!=wantc)bad.push('expected '+wantc+' curves, found '+cv.length);\n"
    " var ok=!bad.length;el.className=ok?'ok':'fail';\n"
    " el.textContent=(ok?'OK':'FAIL')+' images='+(im.length-bad.filter(function(s){return s&&s.indexOf('curve ')&&s.indexOf('expected')}).length)"
    "+' curves='+nc+(ok?'':' bad: '+bad.join(' '));\n"
    "});\n";

static void note(Buf *b, FILE *notes, ReportSummary *sum, const char *msg) {
    bs(b, "<p class=\"note\">");
    besc(b, msg);
    bs(b, "</p>\n");
    if (notes) fprintf(notes, "report: %s\n", msg);
    sum->notes++;
}
static void kv(Buf *b, const char *k, const char *v) {
    bs(b, "<tr><th>");
    besc(b, k);
    bs(b, "</th><td>");
    besc(b, v);
    bs(b, "</td></tr>\n");
}
static void img_tag(Buf *b, ReportSummary *sum, const char *src, const char *alt, const char *cls) {
    bs(b, "<img src=\"");
    burl(b, src);
    bs(b, "\" alt=\"");
    besc(b, alt);
    bs(b, "\"");
    if (cls) bf(b, " class=\"%s\"", cls);
    bs(b, ">");
    sum->images++;
}
static void figure(Buf *b, ReportSummary *sum, const char *src, const char *alt, const char *caption) {
    bs(b, "<figure>");
    img_tag(b, sum, src, alt, NULL);
    bs(b, "<figcaption>");
    besc(b, caption);
    bs(b, "</figcaption></figure>\n");
}
static const char *base_name(const char *p) {
    size_t n = strlen(p);
    while (n > 1 && p[n - 1] == '/') n--;
    static char out[CFG_STR];
    size_t s = n;
    while (s > 0 && p[s - 1] != '/') s--;
    snprintf(out, sizeof out, "%.*s", (int)(n - s), p + s);
    return out;
}

/* ---- sections ---------------------------------------------------------------- */
static void settings_section(Buf *b, const Config *c, const Scene *s, const Table *log, const cJSON *metrics) {
    char v[1200];
    bs(b, "<div class=\"card\"><table class=\"kv\">\n");
    snprintf(v, sizeof v, "%s (%s, factor %d, llffhold %d)", base_name(c->datadir), c->datadir, c->factor, c->llffhold);
    kv(b, "scene", v);
    if (s) {
        snprintf(v, sizeof v, "%d views (%d train, %d test), %dx%d", s->n, s->n_train, s->n_test, s->W, s->H);
        kv(b, "views", v);
    }
    if (!strcmp(c->backbone, "hash") && c->prop_samples > 0)
        snprintf(v, sizeof v,
                 "hash (%d levels x %d features, 2^%d table; proposal sampler: %d bins of a %d-level 2^%d field -> %d "
                 "samples, interlevel loss %g)",
                 c->hash_levels, c->hash_features, c->hash_log2_size, c->prop_samples, c->prop_levels,
                 c->prop_log2_size, c->prop_fine, c->interlevel_loss);
    else if (!strcmp(c->backbone, "hash"))
        snprintf(v, sizeof v, "hash (%d levels x %d features, 2^%d table, march step %g)", c->hash_levels,
                 c->hash_features, c->hash_log2_size, c->march_step);
    else
        snprintf(v, sizeof v, "%s (depth %d, width %d; fine %d x %d; %d + %d samples)", c->backbone, c->netdepth,
                 c->netwidth, c->netdepth_fine, c->netwidth_fine, c->N_samples, c->N_importance);
    kv(b, "backbone", v);
    char late[64] = ""; /* blur_samples_late */
    if (c->blur_samples_late > 0)
        snprintf(late, sizeof late, " (%d from %g of the run)", c->blur_samples_late, c->blur_samples_late_at);
    if (!strcmp(c->kernel_type, "none"))
        snprintf(v, sizeof v, "none (plain NeRF)");
    else if (!strcmp(c->kernel_type, "motion"))
        snprintf(v, sizeof v, "motion: %d control poses, %d samples%s%s, given pose: %s%s, starts at iteration %d, rate %g",
                 c->motion_ctrl, c->motion_samples, late,
                 !c->motion_jitter ? "" : config_jitter_paired(c) ? " (jittered, paired)" : " (jittered)",
                 c->motion_anchor, c->motion_refine_pose ? " (refined)" : "", c->kernel_start_iter, c->blur_lrate);
    else if (!strcmp(c->kernel_type, "defocus"))
        snprintf(v, sizeof v, "defocus: %d lens points%s%s, learned as %s, aperture from %g, starts at iteration %d, rate %g",
                 c->defocus_samples, late, config_jitter_paired(c) ? " (paired)" : "",
                 config_defocus_linear(c) ? "(aperture, aperture / focus)" : "(aperture, 1 / focus)",
                 c->defocus_aperture_init, c->kernel_start_iter, c->blur_lrate);
    else
        snprintf(v, sizeof v, "%s: %d points, starts at iteration %d, align weight %g", c->kernel_type,
                 c->kernel_ptnum, c->kernel_start_iter, c->kernel_align_weight);
    kv(b, "kernel", v);
    if (!strcmp(c->kernel_type, "motion") && c->shake_patches > 0) {
        char edge[200] = "", fade[64] = "";
        if (c->shake_edge_end > 0) snprintf(fade, sizeof fade, ", fading to 0 by %g of the run", c->shake_edge_end);
        if (c->shake_edge > 0)
            snprintf(edge, sizeof edge, ", the paths%s through an unsharp mask of %g (shake_edge)%s",
                     c->shake_edge_shape ? "' shapes" : "", c->shake_edge, fade);
        snprintf(v, sizeof v, "%d of %d x %d px every %d steps from %g of the run, %d exposure times, damping %g%s",
                 c->shake_patches, c->shake_patch_size, c->shake_patch_size, c->shake_every, c->shake_start_at,
                 c->shake_exposures, c->shake_gn_damping, edge);
        kv(b, "shake patches", v);
    }
    kv(b, "tone mapping", c->tone_mapping_type);
    const double lastd = log && log->rows ? log->v[(size_t)(log->rows - 1) * log->cols] : -1;
    int last = lastd >= 0 && lastd <= INT_MAX ? (int)lastd : -1; /* (int) of 1e300 is undefined */
    if (last >= 0)
        snprintf(v, sizeof v, "%d of %d (%.1f minutes of training)", last, c->N_iters,
                 log->v[(size_t)(log->rows - 1) * log->cols + 1] / 60.0);
    else
        snprintf(v, sizeof v, "%d planned", c->N_iters);
    kv(b, "iterations", v);
    char fin[64] = "";
    if (c->lrate_final != 1) snprintf(fin, sizeof fin, "; x %g by the end of the run", c->lrate_final);
    snprintf(v, sizeof v, "%d rays per step, learning rate %g (decay %d k%s)", c->N_rand, c->lrate, c->lrate_decay, fin);
    kv(b, "batch", v);
    const cJSON *mp = metrics ? cJSON_GetObjectItemCaseSensitive(metrics, "mean_psnr") : NULL;
    const cJSON *ms = metrics ? cJSON_GetObjectItemCaseSensitive(metrics, "mean_ssim") : NULL;
    const cJSON *it = metrics ? cJSON_GetObjectItemCaseSensitive(metrics, "iter") : NULL;
    if (cJSON_IsNumber(mp) && cJSON_IsNumber(ms)) {
        snprintf(v, sizeof v, "PSNR %.3f dB, SSIM %.4f (iteration %.0f)", mp->valuedouble, ms->valuedouble,
                 cJSON_IsNumber(it) ? it->valuedouble : -1.0);
        kv(b, "test views", v);
    }
    bs(b, "</table></div>\n");
}

static void metrics_section(Buf *b, const cJSON *m) {
    const cJSON *views = cJSON_GetObjectItemCaseSensitive(m, "views");
    const cJSON *it = cJSON_GetObjectItemCaseSensitive(m, "iter");
    bf(b, "<p>Held-out views at iteration %.0f (test_metrics.json; PSNR and SSIM as the published "
          "compute_img_metric).</p>\n",
       cJSON_IsNumber(it) ? it->valuedouble : -1.0);
    bs(b, "<div class=\"card tbl\"><table class=\"metrics\"><tr><th>#</th><th>image</th><th class=\"n\">PSNR (dB)</th>"
          "<th class=\"n\">SSIM</th></tr>\n");
    int k = 0;
    const cJSON *v;
    cJSON_ArrayForEach(v, views) {
        const cJSON *nm = cJSON_GetObjectItemCaseSensitive(v, "name");
        const cJSON *p = cJSON_GetObjectItemCaseSensitive(v, "psnr"), *s = cJSON_GetObjectItemCaseSensitive(v, "ssim");
        bf(b, "<tr><td>%03d</td><td>", k++);
        besc(b, cJSON_IsString(nm) ? nm->valuestring : "?");
        if (cJSON_IsNumber(p)) bf(b, "</td><td class=\"n\">%.3f</td>", p->valuedouble);
        else bs(b, "</td><td class=\"n\">n/a</td>");
        if (cJSON_IsNumber(s)) bf(b, "<td class=\"n\">%.4f</td></tr>\n", s->valuedouble);
        else bs(b, "<td class=\"n\">n/a</td></tr>\n");
    }
    const cJSON *mp = cJSON_GetObjectItemCaseSensitive(m, "mean_psnr"), *ms = cJSON_GetObjectItemCaseSensitive(m, "mean_ssim");
    bs(b, "<tr class=\"mean\"><td></td><td>mean</td>");
    if (cJSON_IsNumber(mp)) bf(b, "<td class=\"n\">%.3f</td>", mp->valuedouble);
    else bs(b, "<td class=\"n\">n/a</td>");
    if (cJSON_IsNumber(ms)) bf(b, "<td class=\"n\">%.4f</td></tr>\n", ms->valuedouble);
    else bs(b, "<td class=\"n\">n/a</td></tr>\n");
    bs(b, "</table></div>\n");
}

/* Training view whose camera centre is nearest to view t's. */
static int nearest_train(const Scene *s, int t) {
    int best = -1;
    double bd = INFINITY;
    const double *c = s->poses + 12 * t;
    for (int k = 0; k < s->n_train; k++) {
        const double *o = s->poses + 12 * s->i_train[k];
        double dx = o[3] - c[3], dy = o[7] - c[7], dz = o[11] - c[11], d = dx * dx + dy * dy + dz * dz;
        if (d < bd) {
            bd = d;
            best = s->i_train[k];
        }
    }
    return best;
}

/* llff_load's choice of image folder. */
static void image_dir(const Config *c, char *out, size_t cap) {
    if (c->factor > 1) {
        snprintf(out, cap, "%s/images_%d", c->datadir, c->factor);
        return;
    }
    snprintf(out, cap, "%s/images_1", c->datadir);
    if (!fs_is_dir(out)) snprintf(out, cap, "%s/images", c->datadir);
}

static int views_section(Buf *b, const char *expdir, const Config *c, const Scene *s, const char *tdir,
                         const cJSON *metrics, FILE *notes, ReportSummary *sum, DnErr *err) {
    char path[4400], imgdir[4200];
    char **renders = NULL;
    snprintf(path, sizeof path, "%s/%s", expdir, tdir);
    int nr = list_files(path, "png", &renders);
    /* only NNN.png (depth maps and others aside) */
    int n = 0;
    for (int i = 0; i < nr; i++) {
        if (strlen(renders[i]) == 7 && strspn(renders[i], "0123456789") == 3) renders[n++] = renders[i];
        else free(renders[i]);
    }
    if (n == 0) {
        free(renders);
        note(b, notes, sum, "no NNN.png renders in the newest test folder: test views left out");
        return 0;
    }
    bf(b, "<p>Renders from <code>");
    besc(b, tdir);
    bs(b, "</code>. Blurry input: the training view with the nearest camera centre. Drag the slider in the "
          "last picture to wipe between our render (left) and the ground truth (right).</p>\n");
    if (!s)
        note(b, notes, sum, "scene not readable: blurry inputs and ground truth left out");
    else if (s->n_test != n)
        note(b, notes, sum, "the newest test folder's view count differs from the scene's test split: blurry inputs and ground truth left out");
    int with_scene = s && s->n_test == n;
    if (with_scene) {
        image_dir(c, imgdir, sizeof imgdir);
        snprintf(path, sizeof path, "%s/report_files", expdir);
        if (mkdir(path, 0755) != 0 && errno != EEXIST) {
            dn_fail(err, "%s: cannot create directory: %s", path, strerror(errno));
            free_list(renders, n);
            return -1;
        }
    }
    const cJSON *mviews = metrics ? cJSON_GetObjectItemCaseSensitive(metrics, "views") : NULL;
    int rc = 0;
    for (int k = 0; k < n && rc == 0; k++) {
        int vi = (int)strtol(renders[k], NULL, 10);
        char rsrc[600], gsrc[600], bsrc[600], cap[CFG_STR + 200];
        snprintf(rsrc, sizeof rsrc, "%s/%s", tdir, renders[k]);
        bs(b, "<div class=\"view\"><h3>");
        bf(b, "Test view %03d", vi);
        const cJSON *mv = cJSON_GetArrayItem(mviews, vi);
        const cJSON *mp = mv ? cJSON_GetObjectItemCaseSensitive(mv, "psnr") : NULL;
        const cJSON *ms = mv ? cJSON_GetObjectItemCaseSensitive(mv, "ssim") : NULL;
        if (with_scene && vi < s->n_test) {
            bs(b, " <span>(");
            besc(b, s->names[s->i_test[vi]]);
            bs(b, ")</span>");
        }
        if (cJSON_IsNumber(mp) && cJSON_IsNumber(ms))
            bf(b, " <span>PSNR %.3f dB, SSIM %.4f</span>", mp->valuedouble, ms->valuedouble);
        bs(b, "</h3><div class=\"row\">\n");
        if (with_scene && vi < s->n_test) {
            int t = s->i_test[vi], bl = nearest_train(s, t);
            const char *gn = s->names[t];
            char src[4600], dst[4600];
            snprintf(gsrc, sizeof gsrc, "report_files/gt_%03d%s", vi, ext_of(gn));
            snprintf(src, sizeof src, "%s/%s", imgdir, gn);
            snprintf(dst, sizeof dst, "%s/%s", expdir, gsrc);
            if (copy_file(src, dst, err) != 0) {
                rc = -1;
                break;
            }
            if (bl >= 0) {
                snprintf(bsrc, sizeof bsrc, "report_files/blurry_%03d%s", vi, ext_of(s->names[bl]));
                snprintf(src, sizeof src, "%s/%s", imgdir, s->names[bl]);
                snprintf(dst, sizeof dst, "%s/%s", expdir, bsrc);
                if (copy_file(src, dst, err) != 0) {
                    rc = -1;
                    break;
                }
                snprintf(cap, sizeof cap, "blurry input (training view %s)", s->names[bl]);
                figure(b, sum, bsrc, "blurry input", cap);
            } else {
                bs(b, "<figure><figcaption>no training view</figcaption></figure>\n");
            }
            figure(b, sum, rsrc, "our render", "our sharp render");
            snprintf(cap, sizeof cap, "ground truth (held-out %s)", gn);
            figure(b, sum, gsrc, "ground truth", cap);
            bs(b, "<figure><div class=\"cmp\">");
            img_tag(b, sum, gsrc, "ground truth", NULL);
            img_tag(b, sum, rsrc, "our render", "top");
            bs(b, "<div class=\"bar\"></div><input type=\"range\" min=\"0\" max=\"100\" value=\"50\" "
                  "oninput=\"wipe(this)\" aria-label=\"wipe between render and ground truth\"></div>"
                  "<figcaption>compare: render | ground truth</figcaption></figure>\n");
        } else {
            figure(b, sum, rsrc, "our render", "our sharp render");
        }
        bs(b, "</div></div>\n");
        sum->views++;
    }
    free_list(renders, n);
    return rc;
}

static void kernels_section(Buf *b, const char *expdir, FILE *notes, ReportSummary *sum) {
    char name[512], path[4200];
    long long step = newest_dir(expdir, "kernels_", name, sizeof name);
    if (step < 0) return; /* not every run draws kernels: no note */
    char **f = NULL;
    snprintf(path, sizeof path, "%s/%s", expdir, name);
    int n = list_files(path, "png;jpg;jpeg;svg", &f);
    bs(b, "<h2>Blur kernels</h2>\n");
    if (n == 0) {
        note(b, notes, sum, "the kernels folder holds no pictures");
        return;
    }
    bs(b, "<p>From <code>");
    besc(b, name);
    bs(b, "</code>.</p><div class=\"kernels\">\n");
    for (int i = 0; i < n; i++) {
        char src[1200];
        snprintf(src, sizeof src, "%s/%s", name, f[i]);
        figure(b, sum, src, "kernel", f[i]);
        sum->kernels++;
    }
    bs(b, "</div>\n");
    free_list(f, n);
}

/* video.mp4 in the experiment folder and in its render folders (spiral_*, renderonly_*, testset_*). */
static void videos_section(Buf *b, const char *expdir) {
    DIR *d = opendir(expdir);
    if (!d) return;
    char **v = NULL;
    int n = 0, cap = 0;
    struct dirent *de;
    char path[4400];
    snprintf(path, sizeof path, "%s/video.mp4", expdir);
    if (is_file(path) && (v = malloc(sizeof *v * (cap = 8))) && (v[0] = strdup("video.mp4"))) n = 1;
    while ((de = readdir(d))) {
        if (de->d_name[0] == '.') continue;
        snprintf(path, sizeof path, "%s/%s/video.mp4", expdir, de->d_name);
        if (!is_file(path)) continue;
        if (n == cap) {
            cap = cap ? 2 * cap : 8;
            char **t = realloc(v, sizeof *v * cap);
            if (!t) break;
            v = t;
        }
        char rel[600];
        snprintf(rel, sizeof rel, "%s/video.mp4", de->d_name);
        if (!(v[n] = strdup(rel))) break;
        n++;
    }
    closedir(d);
    if (n) {
        qsort(v, n, sizeof *v, cmp_str);
        bs(b, "<h2>Videos</h2>\n");
        for (int i = 0; i < n; i++) {
            bs(b, "<figure class=\"card\"><video controls muted loop playsinline preload=\"metadata\" src=\"");
            burl(b, v[i]);
            bs(b, "\"></video><figcaption>");
            besc(b, v[i]);
            bs(b, "</figcaption></figure>\n");
        }
    }
    free_list(v, n);
}


/* render --train --gt: the newest trainset_N/ that holds metrics.csv
 * (view,name,split,psnr,ssim); the means of its train and test rows. */
static void trainset_section(Buf *b, const char *expdir) {
    DIR *d = opendir(expdir);
    long long best = -1;
    char name[512] = "", path[4400];
    struct dirent *de;
    while (d && (de = readdir(d))) {
        const char *s = de->d_name;
        if (strncmp(s, "trainset_", 9) || !s[9] || strspn(s + 9, "0123456789") != strlen(s + 9)) continue;
        long long v = strtoll(s + 9, NULL, 10);
        snprintf(path, sizeof path, "%s/%s/metrics.csv", expdir, s);
        if (v > best && is_file(path)) {
            best = v;
            snprintf(name, sizeof name, "%s", s);
        }
    }
    if (d) closedir(d);
    bs(b, "<h2>Training views, sharp</h2>\n");
    char *csv = NULL;
    if (best >= 0) {
        snprintf(path, sizeof path, "%s/%s/metrics.csv", expdir, name);
        csv = read_all(path, NULL);
    }
    if (!csv) {
        bs(b, "<p>No <code>trainset_*/metrics.csv</code> yet: <code>deblur-nerf render --train --gt DIR</code> renders "
              "every view without the blur model and scores it against DIR's sharp images, training views and held-out "
              "views apart.</p>\n");
        return;
    }
    /* rows: view,name,split,psnr,ssim[,shift_x,shift_y,shift_gain_db]; the name may be
     * quoted, so the fields are read from the end */
    int n[2] = {0, 0}, bad = 0;
    double sp[2] = {0, 0}, ss[2] = {0, 0}, sg[2] = {0, 0};
    char *line = strchr(csv, '\n');
    const int shifts = line && line - csv >= 14 && !strncmp(line - 14, ",shift_gain_db", 14);
    while (line && *++line) {
        char *end = strchr(line, '\n');
        if (end) *end = 0;
        size_t len = strlen(line);
        if (len && line[len - 1] == '\r') line[--len] = 0;
        double gain = 0;
        int gbad = 0;
        for (int f = 0; shifts && len && f < 3; f++) { /* shift_gain_db, shift_y, shift_x */
            char *cf = strrchr(line, ','), *e;
            if (!cf) { gbad = 1; break; }
            if (f == 0) {
                gain = strtod(cf + 1, &e);
                gbad |= e == cf + 1 || *e;
            }
            *cf = 0;
        }
        char *c3 = gbad ? NULL : strrchr(line, ','), *c2 = NULL, *c1 = NULL;
        if (c3) { *c3 = 0; c2 = strrchr(line, ','); }
        if (c2) { *c2 = 0; c1 = strrchr(line, ','); }
        if (len) {
            char *e2, *e3;
            double p = c2 ? strtod(c2 + 1, &e2) : 0, q = c3 ? strtod(c3 + 1, &e3) : 0;
            int k = c1 && !strcmp(c1 + 1, "train") ? 0 : c1 && !strcmp(c1 + 1, "test") ? 1 : -1;
            if (k < 0 || e2 == c2 + 1 || *e2 || e3 == c3 + 1 || *e3) {
                bad++;
            } else {
                n[k]++;
                sp[k] += p;
                ss[k] += q;
                sg[k] += gain;
            }
        }
        line = end;
    }
    free(csv);
    bf(b, "<p>Every view rendered without the blur model at iteration %lld (<code>render --train --gt</code>; ", best);
    bs(b, "<a href=\"");
    char rel[600];
    snprintf(rel, sizeof rel, "%s/metrics.csv", name);
    burl(b, rel);
    bs(b, "\">");
    besc(b, rel);
    bs(b, "</a>): PSNR and SSIM against sharp images, the means of the training views (the model saw them only "
          "blurred) and of the held-out views.</p>\n");
    bs(b, "<div class=\"card tbl\"><table class=\"metrics trainset\"><tr><th>views</th><th class=\"n\">count</th>"
          "<th class=\"n\">PSNR (dB)</th><th class=\"n\">SSIM</th>");
    /* what registering each render with its ground truth would add: a blur model that drifted */
    if (shifts) bs(b, "<th class=\"n\">best shift adds (dB)</th>");
    bs(b, "</tr>\n");
    static const char *const lab[2] = {"train mean", "test mean"};
    for (int k = 0; k < 2; k++) {
        bf(b, "<tr><td>%s</td><td class=\"n\">%d</td>", lab[k], n[k]);
        if (n[k]) bf(b, "<td class=\"n\">%.3f</td><td class=\"n\">%.4f</td>", sp[k] / n[k], ss[k] / n[k]);
        else bs(b, "<td class=\"n\">n/a</td><td class=\"n\">n/a</td>");
        if (shifts) {
            if (n[k]) bf(b, "<td class=\"n\">%.2f</td>", sg[k] / n[k]);
            else bs(b, "<td class=\"n\">n/a</td>");
        }
        bs(b, "</tr>\n");
    }
    bs(b, "</table></div>\n");
    if (bad) bf(b, "<p class=\"sub\">%d malformed row(s) of metrics.csv skipped.</p>\n", bad);
}

/* ---- the page ---------------------------------------------------------------- */
/* The page but for its self-check line, which goes at *check_pos (chk: 300 bytes). */
static int build(Buf *b, const char *expdir, const Config *c, FILE *notes, ReportSummary *sum, char *chk,
                 size_t *check_pos, DnErr *err) {
    char path[4400], why[256];
    /* train_log.csv */
    static const char *const lcols[] = {"iteration", "train_seconds", "loss", "psnr", "dsk"};
    Table log;
    snprintf(path, sizeof path, "%s/train_log.csv", expdir);
    int lrc = read_csv(path, lcols, 5, &log, why, sizeof why);
    /* test_metrics.json */
    cJSON *metrics = NULL;
    snprintf(path, sizeof path, "%s/test_metrics.json", expdir);
    char *js = read_all(path, NULL);
    if (js) {
        metrics = cJSON_Parse(js);
        free(js);
        if (metrics && !cJSON_IsArray(cJSON_GetObjectItemCaseSensitive(metrics, "views"))) {
            cJSON_Delete(metrics);
            metrics = NULL;
        }
        js = (char *)1; /* present, maybe malformed */
    }
    /* the scene: poses only */
    Scene scene, *s = NULL;
    DnErr serr = {{0}};
    memset(&scene, 0, sizeof scene);
    if (!strcmp(c->dataset_type, "llff")) {
        LlffOptions lo = {c->factor, c->llffhold, c->render_focuspoint_scale, c->render_radius_scale, 0, c->spherify};
        if (llff_load(c->datadir, &lo, &scene, &serr) == 0) s = &scene;
    } else {
        snprintf(serr.msg, sizeof serr.msg, "dataset_type %s: only llff scenes are read", c->dataset_type);
    }

    bs(b, "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n"
          "<meta name=\"viewport\" content=\"width=device-width,initial-scale=1\">\n<title>");
    besc(b, c->expname);
    bs(b, " - deblur-nerf report</title>\n<style>\n");
    bs(b, CSS);
    bs(b, "</style>\n<script>\n");
    bs(b, JS);
    bs(b, "</script>\n</head><body><main>\n<h1>");
    besc(b, c->expname);
    bs(b, "</h1>\n<p class=\"sub\">deblur-nerf experiment <code>");
    besc(b, expdir);
    bs(b, "</code></p>\n");
    size_t check_at = b->n; /* the self-check line goes here once the counts are known */
    bs(b, "\n<h2>Settings</h2>\n");
    settings_section(b, c, s, lrc == 0 ? &log : NULL, metrics);
    if (!s) {
        char m[1200];
        snprintf(m, sizeof m, "scene not read (%s; report EXPDIR --datadir DIR names another): blurry inputs and ground truth left out", serr.msg);
        note(b, notes, sum, m);
    }

    bs(b, "<h2>Training curves</h2>\n");
    if (lrc == -1) {
        note(b, notes, sum, "no train_log.csv: training curves left out");
    } else if (lrc == -2) {
        char m[400];
        snprintf(m, sizeof m, "train_log.csv: %s: training curves left out", why);
        note(b, notes, sum, m);
    } else if (log.rows == 0) {
        note(b, notes, sum, "train_log.csv has no rows yet: training curves left out");
    }
    double mark_it = NAN, mark_min = NAN;
    if (lrc == 0 && log.rows > 0) {
        if (log.skipped) {
            char m[200];
            snprintf(m, sizeof m, "train_log.csv: %d malformed row(s) skipped", log.skipped);
            note(b, notes, sum, m);
        }
        double *x = malloc(sizeof(double) * log.rows * 3), *ly = x + log.rows, *py = x + 2 * log.rows;
        if (!x) return dn_fail(err, "out of memory"), 1;
        int nl = 0;
        for (int i = 0; i < log.rows; i++) {
            const double *r = log.v + (size_t)i * 5;
            x[i] = r[0];
            py[i] = r[3];
            if (r[4] != 0 && !isfinite(mark_it)) {
                /* the DSK is on from kernel_start_iter (0-based step >= it); a log row is later */
                mark_it = strcmp(c->kernel_type, "none") && c->kernel_start_iter <= r[0] ? c->kernel_start_iter : r[0];
                /* the time axis: interpolate the row before and this one */
                double t1 = r[1], t0 = i ? log.v[(size_t)(i - 1) * 5 + 1] : 0, i0 = i ? log.v[(size_t)(i - 1) * 5] : 0;
                mark_min = (r[0] > i0 ? t0 + (t1 - t0) * (mark_it - i0) / (r[0] - i0) : t1) / 60.0;
            }
        }
        /* the log axis: only positive losses (a zero loss has no place on it) */
        double *lx = malloc(sizeof(double) * log.rows);
        if (!lx) {
            free(x);
            return dn_fail(err, "out of memory"), 1;
        }
        for (int i = 0; i < log.rows; i++)
            if (log.v[(size_t)i * 5 + 2] > 0) {
                lx[nl] = log.v[(size_t)i * 5];
                ly[nl++] = log.v[(size_t)i * 5 + 2];
            }
        if (nl && nl < log.rows) {
            /* jitter_loss paired: the error product can be negative */
            char msg[160];
            snprintf(msg, sizeof msg, "train_log.csv: %d of %d rows with a loss <= 0 are not on the loss curve's log axis",
                     log.rows - nl, log.rows);
            note(b, notes, sum, msg);
        }
        bs(b, "<div class=\"plots\">\n");
        if (nl) {
            Plot pl = {"curve_loss", "Training loss (log scale)", "iteration", "loss", lx, ly, nl, 1, mark_it,
                       "DSK starts", "#1f6fd1"};
            if (svg_plot(b, &pl) == 0) sum->curves++;
            else note(b, notes, sum, "train_log.csv: values no axis can show: loss curve left out");
        }
        Plot pp = {"curve_psnr", "Training PSNR (batch, blurry target)", "iteration", "PSNR (dB)", x, py, log.rows,
                   0, mark_it, "DSK starts", "#2a9d4a"};
        if (svg_plot(b, &pp) == 0) sum->curves++;
        else note(b, notes, sum, "train_log.csv: values no axis can show: PSNR curve left out");
        bs(b, "</div>\n");
        if (!nl) note(b, notes, sum, "train_log.csv: no positive loss: loss curve left out");
        free(x);
        free(lx);
    }
    if (lrc == 0) free(log.v);

    /* quality.csv: test PSNR against training time (train --eval_minutes) */
    static const char *const qcols[] = {"train_minutes", "test_psnr"};
    Table q;
    snprintf(path, sizeof path, "%s/quality.csv", expdir);
    int qrc = read_csv(path, qcols, 2, &q, why, sizeof why);
    if (qrc == 0 && q.rows > 0) {
        double *x = malloc(sizeof(double) * q.rows * 2);
        if (!x) return dn_fail(err, "out of memory"), 1;
        for (int i = 0; i < q.rows; i++) {
            x[i] = q.v[2 * i];
            x[q.rows + i] = q.v[2 * i + 1];
        }
        bs(b, "<div class=\"plots\">\n");
        Plot pq = {"curve_quality", "Test PSNR against training time", "training time (minutes)", "test PSNR (dB)",
                   x, x + q.rows, q.rows, 0, mark_min, "DSK starts", "#c2571a"};
        if (svg_plot(b, &pq) == 0) sum->curves++;
        else note(b, notes, sum, "quality.csv: values no axis can show: test PSNR curve left out");
        bs(b, "</div>\n");
        free(x);
    } else if (qrc == -2) {
        char m[400];
        snprintf(m, sizeof m, "quality.csv: %s: test PSNR curve left out", why);
        note(b, notes, sum, m);
    } else {
        note(b, notes, sum, qrc == 0 ? "quality.csv has no rows yet: test PSNR curve left out"
                                     : "no quality.csv (train --eval_minutes M writes it): test PSNR curve left out");
    }
    if (qrc == 0) free(q.v);

    bs(b, "<h2>Test metrics</h2>\n");
    if (metrics)
        metrics_section(b, metrics);
    else
        note(b, notes, sum, js ? "test_metrics.json is not valid: metrics left out" : "no test_metrics.json yet: metrics left out");
    trainset_section(b, expdir);

    bs(b, "<h2>Test views</h2>\n");
    char tdir[512];
    int rc = 0;
    if (newest_dir(expdir, "testset_", tdir, sizeof tdir) < 0)
        note(b, notes, sum, "no testset_* renders yet: test views left out");
    else if (views_section(b, expdir, c, s, tdir, metrics, notes, sum, err) != 0)
        rc = 1;
    if (rc == 0) {
        kernels_section(b, expdir, notes, sum);
        videos_section(b, expdir);
        time_t now = time(NULL);
        char when[64] = "";
        strftime(when, sizeof when, "%Y-%m-%d %H:%M", localtime(&now));
        bf(b, "<footer>Written by deblur-nerf report on %s. A static page: everything it shows lies in this "
              "folder.</footer>\n</main></body></html>\n",
           when);
        /* count <video> tags written */
        for (const char *p = b->s; p && (p = strstr(p, "<video ")); p++) sum->videos++;
        snprintf(chk, 300,
                 "<div id=\"selfcheck\" data-images=\"%d\" data-curves=\"%d\">self-check did not run "
                 "(JavaScript off?)</div>\n",
                 sum->images, sum->curves);
        *check_pos = check_at < b->n ? check_at : b->n;
        if (b->oom) {
            dn_fail(err, "out of memory");
            rc = 1;
        }
    }
    cJSON_Delete(metrics);
    if (s) scene_free(s);
    return rc;
}

int report_write(const char *expdir, const Config *c, FILE *notes, ReportSummary *sum, DnErr *err) {
    ReportSummary local;
    if (!sum) sum = &local;
    memset(sum, 0, sizeof *sum);
    if (!expdir || !*expdir) return dn_fail(err, "report: no experiment folder given"), 2;
    if (!fs_is_dir(expdir)) return dn_fail(err, "%s: no such experiment folder", expdir), 2;
    Config own;
    char path[4400];
    if (!c) {
        snprintf(path, sizeof path, "%s/config.txt", expdir);
        FILE *f = dn_fopen_regular(path, "r");
        if (!f) return dn_fail(err, "%s: cannot read: %s", path, dn_open_reason(errno)), 2;
        fclose(f);
        config_defaults(&own);
        if (config_load_file(&own, path, NULL, err) != 0) return 2;
        c = &own;
    }
    Buf b = {0};
    char chk[300];
    size_t at = 0;
    int rc = build(&b, expdir, c, notes, sum, chk, &at, err);
    if (rc == 0) {
        snprintf(path, sizeof path, "%s/report.html", expdir);
        const char *pc[3] = {b.s, chk, b.s + at};
        size_t len[3] = {at, strlen(chk), b.n - at};
        if (write_atomic(path, pc, len, 3, err) != 0) rc = 1;
    }
    free(b.s);
    return rc;
}
