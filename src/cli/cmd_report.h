/* `deblur-nerf report EXPDIR [--key value ...]` or
 * `deblur-nerf report --config FILE [--key value ...]`: writes
 * EXPDIR/report.html (EXPDIR = basedir/expname with --config). */
#ifndef DN_CMD_REPORT_H
#define DN_CMD_REPORT_H

/* Takes the program's argv (argv[1] == "report"). Returns the exit status:
 * 0 ok, 2 bad input (usage, missing EXPDIR or config.txt), 1 write failure. */
int cmd_report(int argc, char **argv);

#endif
