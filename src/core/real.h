/* The floating-point type of every numeric op.
 * Numeric sources are compiled twice: as float (the program) and as double
 * (the float64 golden tests and finite-difference checks). */
#ifndef DN_REAL_H
#define DN_REAL_H

#ifndef DN_REAL
#define DN_REAL float
#endif
typedef DN_REAL real;

#define DN_PI 3.14159265358979323846

#endif
