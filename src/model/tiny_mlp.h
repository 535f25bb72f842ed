/* Small fully connected networks for the hash backbone (tiny-cuda-nn's
 * FullyFusedMLP on a CPU): in -> [width, ReLU] x n_hidden -> out (no output
 * activation). Row-blocked kernels sized for width 64 that the compiler
 * vectorises (AVX-512/AVX2), with a plain scalar path selected at build time
 * (-DDN_SCALAR_KERNELS) and tested to agree. Weights in PyTorch (out, in)
 * layout: "<prefix>.layers.<i>.weight" / ".bias". */
#ifndef DN_TINY_MLP_H
#define DN_TINY_MLP_H
#include <stddef.h>
#include <stdint.h>
#include "linear.h"

#define TINY_MAX_LAYERS 8
/* Widest hidden layer supported (the plain-loop path keeps two rows on the stack);
 * the vectorised path covers width 64 (any multiple of the vector up to 64). */
#define TINY_MAX_WIDTH 256

typedef struct {
    int in, width, n_hidden, out;
    int nl;                       /* n_hidden + 1 */
    int bf16;                     /* products on bf16 operands where the CPU has AVX512-BF16 (else ignored) */
    Linear l[TINY_MAX_LAYERS];
} TinyMlp;

void tiny_mlp_register(TinyMlp *m, ParamSet *ps, const char *prefix, int in, int width, int n_hidden, int out);
/* PyTorch nn.Linear default init. */
void tiny_mlp_init(const TinyMlp *m, real *P, uint64_t seed, uint64_t stream);
size_t tiny_mlp_act_floats(const TinyMlp *m, int n);
size_t tiny_mlp_scratch_floats(const TinyMlp *m, int n);
/* in: n rows (stride ldi); out: n rows of m->out (stride ldo). act keeps the hidden
 * activations: hidden layer h (post-ReLU) is n x width at act + h*n*width. */
void tiny_mlp_forward(const TinyMlp *m, const real *P, const real *in, int ldi, int n, real *act, real *out, int ldo);
/* Accumulates parameter gradients into G (deterministic: fixed reduction order
 * for a given thread count); writes d in (stride lddin) when din is non-NULL. */
void tiny_mlp_backward(const TinyMlp *m, const real *P, real *G, const real *in, int ldi, int n, const real *act,
                       const real *dout, int ldo, real *din, int lddin, real *scratch);
/* G NULL: tiny_mlp_backward leaves the parameter gradients in scratch, and this
 * adds them into G later, bit for bit as the call with G would have (same n and
 * scratch, nothing else written to scratch in between): lets independent row
 * chunks run their backward concurrently and add into G in a fixed order. */
void tiny_mlp_backward_reduce(const TinyMlp *m, real *G, int n, real *scratch);
/* Whether m->bf16 takes effect in this build (AVX512-BF16 compiled in). */
int tiny_mlp_bf16_available(void);
/* The scalar reference path, always compiled (for the equality test). */
void tiny_mlp_forward_scalar(const TinyMlp *m, const real *P, const real *in, int ldi, int n, real *act, real *out,
                             int ldo);
void tiny_mlp_backward_scalar(const TinyMlp *m, const real *P, real *G, const real *in, int ldi, int n,
                              const real *act, const real *dout, int ldo, real *din, int lddin, real *scratch);

#endif
