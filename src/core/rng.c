#include "rng.h"
#include <math.h>

static uint64_t splitmix64(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

uint64_t rng_bits(uint64_t seed, uint64_t stream, uint64_t index) {
    return splitmix64(splitmix64(splitmix64(seed) ^ stream) ^ index);
}

double rng_uniform(uint64_t seed, uint64_t stream, uint64_t index) {
    return (double)(rng_bits(seed, stream, index) >> 11) * (1.0 / 9007199254740992.0);
}

double rng_normal(uint64_t seed, uint64_t stream, uint64_t index) {
    uint64_t b = rng_bits(seed, stream, index);
    double u1 = ((double)(b >> 11) + 0.5) * (1.0 / 9007199254740992.0);
    double u2 = rng_uniform(seed ^ 0xA5A5A5A5A5A5A5A5ull, stream, index);
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}
