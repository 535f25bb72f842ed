/* config_load_file on arbitrary text, then config_validate; a loaded config
 * must survive config_write -> config_load_file -> config_write unchanged
 * (the program writes config.txt into each run and reads it back on resume). */
#include <stdint.h>
#include "../src/io/config.h"
#include "fuzz_util.h"

static char *dump(const Config *c, size_t *len) {
    char *buf = NULL;
    FILE *f = open_memstream(&buf, len);
    if (!f) abort();
    config_write(c, f);
    fclose(f);
    return buf;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    const char *path = fz_write("config", data, size);
    static Config c, c2;
    DnErr err = {{0}};
    config_defaults(&c);
    if (config_load_file(&c, path, NULL, &err) != 0) {
        fz_check_msg(err.msg, path);
        return 0;
    }
    if (config_validate(&c, &err) != 0 && (!err.msg[0] || strchr(err.msg, '\n'))) abort();
    if (getenv("FUZZ_NO_ROUNDTRIP")) return 0;
    size_t n1, n2;
    char *t1 = dump(&c, &n1);
    char p2[300];
    snprintf(p2, sizeof p2, "%s.rt", path);
    FILE *f = fopen(p2, "w");
    if (!f) abort();
    fwrite(t1, 1, n1, f);
    fclose(f);
    config_defaults(&c2);
    if (config_load_file(&c2, p2, NULL, &err) != 0) {
        fprintf(stderr, "round trip: config_write output does not load: %s\n", err.msg);
        abort();
    }
    unlink(p2);
    char *t2 = dump(&c2, &n2);
    if (n1 != n2 || memcmp(t1, t2, n1) != 0) {
        fprintf(stderr, "round trip: config_write output reloads differently\n");
        abort();
    }
    free(t1);
    free(t2);
    return 0;
}
