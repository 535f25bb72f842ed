#include "args.h"
#include <string.h>

static int find(const char *const *list, const char *name) {
    for (int i = 0; list && list[i]; i++)
        if (!strcmp(list[i], name)) return i;
    return -1;
}

int parse_config_args(int argc, char **argv, int start, Config *c, const char *const *extra_flags, int *extra_set,
                      const char *const *extra_opts, const char **extra_val, DnErr *err) {
    config_defaults(c);
    /* the config file first, wherever --config appears; a second one would
     * otherwise be skipped silently (and a trailing one train on defaults) */
    const char *cfg = NULL;
    for (int i = start; i < argc; i++) {
        if (!strcmp(argv[i], "--config") || !strncmp(argv[i], "--config=", 9)) {
            const char *v = argv[i][8] == '=' ? argv[i] + 9 : (i + 1 < argc ? argv[++i] : NULL);
            if (!v || !*v) return dn_fail(err, "--config needs a file name");
            if (cfg) return dn_fail(err, "--config given twice ('%s' and '%s')", cfg, v);
            cfg = v;
        }
    }
    if (cfg && config_load_file(c, cfg, stdout, err) != 0) return -1;
    for (int i = start; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--config")) {
            i++;
            continue;
        }
        if (!strncmp(a, "--config=", 9)) continue;
        if (strncmp(a, "--", 2) != 0) return dn_fail(err, "unexpected argument '%s' (options are --key value)", a);
        char key[256];
        const char *val = NULL;
        const char *eq = strchr(a + 2, '=');
        if (eq) {
            snprintf(key, sizeof key, "%.*s", (int)(eq - a - 2), a + 2);
            val = eq + 1;
        } else {
            snprintf(key, sizeof key, "%s", a + 2);
        }
        int k;
        if ((k = find(extra_flags, key)) >= 0) {
            /* the command's own switches take no value: --train=False must not switch --train on */
            if (val) return dn_fail(err, "--%s takes no value (got '%s')", key, a);
            extra_set[k] = 1;
            continue;
        }
        if ((k = find(extra_opts, key)) >= 0) {
            if (!val) {
                if (i + 1 >= argc) return dn_fail(err, "--%s needs a value", key);
                val = argv[++i];
            }
            extra_val[k] = val;
            continue;
        }
        if (!val) {
            if (config_key_is_flag(key) && (i + 1 >= argc || strncmp(argv[i + 1], "--", 2) == 0)) {
                val = "True";
            } else {
                if (i + 1 >= argc) return dn_fail(err, "--%s needs a value", key);
                val = argv[++i];
            }
        }
        char where[300];
        snprintf(where, sizeof where, "--%s", key);
        if (config_set(c, key, val, where, stdout, err) != 0) return -1;
    }
    return config_validate(c, err);
}
