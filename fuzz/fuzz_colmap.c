/* colmap_model_read_bin / _txt on arbitrary files (layout: fuzz_inputs.h),
 * then colmap_to_llff on every model the reader accepts (what `deblur-nerf
 * colmap` does with it). */
#include <stdint.h>
#include <sys/stat.h>
#include <math.h>
#include "../src/data/colmap_to_llff.h"
#include "../src/io/colmap_model.h"
#include "fuzz_inputs.h"

static char dir[200];

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    if (!dir[0]) {
        snprintf(dir, sizeof dir, "/dev/shm/dnfuzz_colmap_%ld", (long)getpid());
        mkdir(dir, 0700);
    }
    int bin = fz_colmap_unpack(dir, data, size);
    if (bin < 0) return 0;
    ColmapModel m;
    DnErr err = {{0}};
    int rc = bin ? colmap_model_read_bin(dir, &m, &err) : colmap_model_read_txt(dir, &m, &err);
    if (rc != 0) {
        if (!err.msg[0] || strchr(err.msg, '\n')) {
            fprintf(stderr, "bad error message: '%s'\n", err.msg);
            abort();
        }
        return 0;
    }
    /* every reference the reader accepted must resolve */
    for (int i = 0; i < m.n_images; i++)
        if (colmap_find_camera(&m, m.images[i].camera_id) < 0 || !m.images[i].name) abort();
    /* the conversion: one line on failure; on success every row finite and
     * every near/far bound positive (the loader's NDC scale divides by them) */
    LlffPoses lp;
    DnErr cerr = {{0}};
    if (colmap_to_llff(&m, "fuzz", &lp, &cerr) != 0) {
        if (!cerr.msg[0] || strchr(cerr.msg, '\n')) {
            fprintf(stderr, "bad conversion message: '%s'\n", cerr.msg);
            abort();
        }
    } else {
        for (int i = 0; i < lp.n; i++) {
            const double *r = lp.rows + 17 * (size_t)i;
            for (int k = 0; k < 17; k++)
                if (!isfinite(r[k])) abort();
            if (!(r[15] > 0 && r[16] >= r[15])) abort();
        }
        llff_poses_free(&lp);
    }
    colmap_model_free(&m);
    return 0;
}
