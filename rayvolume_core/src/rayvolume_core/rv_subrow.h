/* 3x sub-grid shell update, a row of an octant's face array at a time (see rv_subrow.c). */
#ifndef RV_SUBROW_H
#define RV_SUBROW_H

#include "rv_common.h"

typedef struct {
    long e0[3];              /* lattice point nearest the eye */
    double f[3];             /* eye - e0 */
    int fs[3];               /* the octant's signs */
    long m;                  /* the shell (sub-lattice coordinates sum to 3 m) */
    long a;                  /* the row: first sub-lattice coordinate */
    long lo[3], hi[3], wb;   /* the face array's coordinate ranges and row length */
    rv_cell *cur;            /* this shell's face array */
    float *cur_rad;          /* its distances from the eye, minus rad0 */
    const rv_cell *prev;     /* the previous shell's face array */
} rv_subrow_ctx;

/* Update the points b in [b0, b1] of the row (shell m > 4): medium, C and t, distance, and the
 * voxel outputs.  Returns how many points need the general path (octant edges, stencils across
 * octants), listed in fb_b (room for b1 - b0 + 1); those are computed anyway and must be redone. */
long rv_subrow_run(rv_job *j, const rv_subrow_ctx *c, long b0, long b1, long *fb_b);

#endif
