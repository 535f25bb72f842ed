/* Seconds for timing: wall (monotonic, for durations) and this process's CPU time
 * (--budget_clock cpu). */
#ifndef DN_CLOCK_H
#define DN_CLOCK_H

double dn_wall_s(void);
double dn_cpu_s(void);

#endif
