/* The HTML report of an experiment: basedir/expname/report.html, a static
 * page (inline SVG curves, inline CSS/JS, no network) next to its pictures. */
#ifndef DN_REPORT_H
#define DN_REPORT_H
#include <stdio.h>
#include "../core/err.h"
#include "../io/config.h"

/* What went into the page (also written into it, for its load-time self-check). */
typedef struct {
    int images;    /* <img> elements */
    int curves;    /* <svg class="curve"> plots */
    int views;     /* test views shown */
    int videos;    /* <video> elements */
    int kernels;   /* kernel pictures */
    int notes;     /* pieces left out, each with a short note */
} ReportSummary;

/* Writes expdir/report.html (temp name + rename) from what the experiment
 * folder holds: config.txt settings (c; NULL: read expdir/config.txt),
 * train_log.csv, quality.csv, the newest testset_* and test_metrics.json,
 * kernels_* pictures and video.mp4 files. The blurry inputs and the ground
 * truth are copied from the scene (c->datadir) into expdir/report_files/;
 * renders, kernel pictures and videos are referenced where they are. Missing
 * pieces get a note in the page (and a line on `notes` if non-NULL).
 * A malformed csv row (say, one being written) is skipped, a malformed csv
 * header or json leaves its piece out, with a note. Returns 0, 2 for bad
 * input (expdir or its config.txt missing or unreadable; err says which), 1
 * for failure to write. sum may be NULL. */
int report_write(const char *expdir, const Config *c, FILE *notes, ReportSummary *sum, DnErr *err);

#endif
