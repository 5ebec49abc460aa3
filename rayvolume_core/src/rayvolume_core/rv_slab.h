/* Linear perspective build in slab order (see rv_slab.c). */
#ifndef RV_SLAB_H
#define RV_SLAB_H

#include "rv_common.h"

#define RV_EXACT_SHELLS 3    /* shells n <= 3 are marched exactly */
/* Slabs this near the eye are filled before the build starts: the exact march of the first shells
 * reads them (and, through rounding, one slab past its voxel with a weight of 1e-16). */
#define RV_PREFILL (RV_EXACT_SHELLS + 1)

typedef struct {
    long e0[3];
    double f[3];
} rv_slab_geo;

typedef struct rv_slab_plan rv_slab_plan;

/* Marches the voxels of shell n in row dx exactly (shells n <= RV_EXACT_SHELLS). */
typedef void (*rv_exact_row_fn)(rv_job *j, const rv_slab_geo *g, long n, long dx, long y0, long y1, long zlo,
                                long zhi);

/* Fill the slabs within RV_PREFILL of the eye (when the job fills slab by slab). */
void rv_slab_prefill(rv_job *j, const rv_slab_geo *g);
rv_slab_plan *rv_slab_plan_new(const rv_job *j, const rv_slab_geo *g);
void rv_slab_plan_free(rv_slab_plan *p);
/* Run by every thread: takes slabs until none are left, copies each finished slab to the outputs. */
void rv_slab_task(rv_job *j, const rv_slab_geo *g, rv_slab_plan *p, rv_exact_row_fn exact_row);

#endif
