/* Memory a training run needs, estimated from the config, the model and the
 * scene before the large buffers are allocated, and the memory the machine
 * can give this process (MemAvailable, capped by the cgroup limit). */
#ifndef DN_MEM_ESTIMATE_H
#define DN_MEM_ESTIMATE_H
#include "../data/scene.h"
#include "model.h"

typedef struct {
    /* bytes */
    double images;  /* the scene's images (float) */
    double pool;    /* the pixel pool (shuffled + base indices) and the batch arrays */
    double params;  /* parameters, gradients and the two Adam moments */
    double step;    /* step work: DSK rays and activations, the render chunk's activations */
    double extra;   /* occupancy grid and its density work, runtime, BLAS and per-thread buffers */
    double total;
} MemEstimate;

/* threads: the OpenMP threads the run uses. The step work mirrors
 * step_work_alloc / render_work_alloc / hash_render_alloc (the large terms). */
void mem_estimate_train(const Model *m, const Scene *s, int N_rand, int netchunk, int threads, MemEstimate *e);

/* Bytes this process may still allocate: min(MemAvailable of /proc/meminfo,
 * cgroup v2 memory.max - memory.current (or the v1 limit)), or -1 when neither
 * can be read. Test hook: DN_MEM_AVAILABLE_MIB=<n> replaces the answer. */
double mem_available_bytes(void);
/* Bytes of one training render work for R rays (render_work_alloc). */
double mem_render_work_bytes(const Model *m, int R);

#endif
