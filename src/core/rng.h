/* Counter-based random numbers: every draw is a pure function of
 * (seed, stream, index), so results do not depend on thread count or on the
 * order in which work is scheduled, and a resumed run needs only the seed
 * and the step to continue the same sequence. */
#ifndef DN_RNG_H
#define DN_RNG_H
#include <stdint.h>

/* 64-bit mix of (seed, stream, index). */
uint64_t rng_bits(uint64_t seed, uint64_t stream, uint64_t index);
/* Uniform in [0, 1). */
double rng_uniform(uint64_t seed, uint64_t stream, uint64_t index);
/* Standard normal (Box-Muller on two derived uniforms). */
double rng_normal(uint64_t seed, uint64_t stream, uint64_t index);

/* Streams used by the program; combine with the step as stream = base + step
 * so that each step has its own numbers. */
enum {
    RNG_STREAM_INIT = 1,               /* parameter initialisation */
    RNG_STREAM_SHUFFLE = 2,            /* pixel-pool shuffle, + epoch */
    RNG_STREAM_JITTER = 0x100000000ull,  /* DSK input jitter, + step */
    RNG_STREAM_PERTURB = 0x200000000ull, /* stratified sampling, + step */
    RNG_STREAM_NOISE = 0x300000000ull,   /* raw density noise, + step */
    RNG_STREAM_PDF = 0x400000000ull,     /* importance sampling, + step */
    RNG_STREAM_OCC = 0x500000000ull,        /* occupancy-grid updates, + step */
    RNG_STREAM_EXPOSURE = 0x600000000ull,   /* motion: exposure-time jitter, + step */
    RNG_STREAM_EXPOSURE_B = 0x680000000ull, /* motion: the second set's (paired) */
    RNG_STREAM_LENS = 0x700000000ull,       /* defocus: pattern angle, + step */
    RNG_STREAM_LENS_B = 0x780000000ull,     /* defocus: the second set's angle (paired) */
    RNG_STREAM_LENS_R = 0x800000000ull,     /* defocus: radial jitter of the first set (paired) */
    RNG_STREAM_LENS_R_B = 0x880000000ull,   /* defocus: radial jitter of the second set (paired) */
    RNG_STREAM_NEIGHBOUR = 0x900000000ull,  /* diff_loss: which neighbour of each pixel, + step */
    RNG_STREAM_SHAKE = 0xA00000000ull       /* shake patches: views, places, times, offsets, + step */
};

#endif
