/* Command-line handling shared by the subcommands: --config FILE then
 * --key value overrides, as configargparse (command line wins). */
#ifndef DN_ARGS_H
#define DN_ARGS_H
#include "../io/config.h"

/* Parses argv[start..] into c (defaults, then the config file, then overrides).
 * extra_flags: NULL-terminated names of subcommand flags without value (e.g. "test"),
 * whose presence is stored in extra_set[i]; extra_opts: names taking a value
 * (e.g. "time_budget"), stored in extra_val[i] (NULL if absent). Returns 0 or -1. */
int parse_config_args(int argc, char **argv, int start, Config *c, const char *const *extra_flags, int *extra_set,
                      const char *const *extra_opts, const char **extra_val, DnErr *err);

#endif
