/* 3x sub-grid shell update, a row of an octant's face array at a time (see rv_subrow.c). */
#ifndef RV_SUBROW_H
#define RV_SUBROW_H

#include "rv_row.h"

/* The previous shell's rows as channel planes, a few at a time, for one thread: a row a' holds
 * 9 planes (C, t, medium, distance from the eye minus rad0) of cstride floats, the face's b range
 * plus RV_SOA_PAD vacuum columns before it and more after; points outside the face read vacuum.  Rows are kept by a' mod RV_SOA_SLOTS, so
 * that neighbouring rows (which share their stencils) transpose each row once per shell. */

typedef struct {
    long cstride;
    float *data;
    long key_m[RV_SOA_SLOTS], key_a[RV_SOA_SLOTS];
    const void *key_prev[RV_SOA_SLOTS];
    long used0[RV_SOA_SLOTS], used1[RV_SOA_SLOTS];   /* the columns not vacuum */
    int edges;               /* cubic: also the points across the octant's edges (soa_edges) */
} rv_subrow_soa;

/* Room for rows of up to wbmax points; 0, or -1 when out of memory. */
int rv_subrow_soa_init(rv_subrow_soa *s, long wbmax, int edges);
void rv_subrow_soa_free(rv_subrow_soa *s);

/* One octant's face array of the previous shell (rv_persp.h's rv_face, one parity), for the
 * points a block reads across an octant edge. */
typedef struct {
    const rv_cell *cells;
    const float *rad;
    long lo[3], hi[3], wb;
    int empty;
} rv_subface;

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
    const float *prev_rad;   /* and its distances */
    rv_subrow_soa *soa;      /* this thread's rows of it as channel planes */
    const rv_subface *faces; /* the previous shell's eight face arrays, by octant (bit k: sign k < 0) */
} rv_subrow_ctx;

/* Update the points b in [b0, b1] of the row (shell m > 4): medium, C and t, distance, and the
 * voxel outputs.  Returns how many points need the general path (octant edges, stencils across
 * octants), listed in fb_b (room for b1 - b0 + 1); those are computed anyway and must be redone. */
long rv_subrow_run(rv_job *j, const rv_subrow_ctx *c, long b0, long b1, long *fb_b);

#endif
