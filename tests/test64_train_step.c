/* The same whole-step test in double: separates our float32 round-off from the
 * reference's own (the golden case was computed in float32). */
#include "test32_train_step.c"
