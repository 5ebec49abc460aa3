/* Private to the perspective build's two files: rv_persp.c (the voxel lattice: geometry, the
 * stencils on either lattice, the voxel-lattice shells) and rv_psub.c (the 3x sub-grid and the
 * adaptive mix of both lattices), which builds on rv_persp.c's exported pieces below. */
#ifndef RV_PERSP_H
#define RV_PERSP_H

#include <stdatomic.h>

#include "rv_batch.h"
#include "rv_common.h"
#include "rv_row.h"

typedef struct {
    long e0[3];
    double f[3];             /* eye - e0, each in [-0.5, 0.5] */
    long nmin, nmax;         /* shells that meet the padded box */
    int sub;                 /* lattice refinement: 1 or 3 */
} rv_geo;

/* The sub-grid's face arrays: here because the stencils (rv_persp.c) read points from them. */
typedef struct {
    long lo[3], hi[3];       /* sub-lattice coordinate ranges inside the padded box */
    int empty;
    long wa, wb;             /* array extents along a and b */
    rv_cell *buf[2];         /* by shell parity */
    float *rad[2];           /* distance from the eye minus rad0, by shell parity */
} rv_face;

typedef struct rv_sub_arg sub_arg;
struct rv_sub_arg {
    rv_geo geo;
    rv_face face[8];
    atomic_ullong *next;     /* two threads, per shell: rows taken from the front and back (take_rows) */
};

static inline int face_index(const int s[3])
{
    return (s[0] < 0) | ((s[1] < 0) << 1) | ((s[2] < 0) << 2);
}

/* Linear interpolation in the triangle of the lattice (sum m) that contains (u0, u1). */
typedef struct {
    long a[3], b[3];
    float w[3];
    int k;
} rv_tri;

/* Where the stencil points live: the padded voxel cells, or a sub-grid shell's octant arrays. */
typedef struct {
    rv_job *j;
    const rv_geo *g;
    const sub_arg *sa;       /* NULL: voxel lattice */
    int par;
} rv_lattice;

#define RV_ROWS_PER_TAKE 8

/* The first of the next *k rows of a shell's nrows, or -1 when all are taken: an eighth of the
 * rows left, from 8 down to 1, so that the last rows (the shell's middle, its longest) go one at a
 * time and neither thread waits at the barrier for more than a row (blocks of 8 to the end had
 * cubic waiting 4-5% of its time).  With two threads one takes from the front and the other from
 * the back, so that each keeps about the same rows from shell to shell (their stencils, the
 * previous shell's rows, stay in its own cache) while the meeting point balances the work.
 * Both lattices' shell loops take their rows here (inline, as it was in the one file). */
static inline long take_rows(atomic_ullong *st, long nrows, int back, long *k)
{
    unsigned long long cur = atomic_load_explicit(st, memory_order_relaxed);
    for (;;) {
        unsigned long long f = cur >> 32, b = cur & 0xffffffffULL;
        long rem = nrows - (long)(f + b);
        if (rem <= 0) return -1;
        long kk = rem / 8 > 1 ? rem / 8 : 1;
        if (kk > RV_ROWS_PER_TAKE) kk = RV_ROWS_PER_TAKE;
        unsigned long long nxt = back ? cur + (unsigned long long)kk : cur + ((unsigned long long)kk << 32);
        if (atomic_compare_exchange_weak_explicit(st, &cur, nxt, memory_order_relaxed, memory_order_relaxed)) {
            *k = kk;
            return back ? nrows - (long)b - kk : (long)f;
        }
    }
}

/* A thread's working memory for voxel-lattice shells: the batch, and for cubic the row kernel's
 * hand-back list and row planes (fb NULL: the general path alone). */
typedef struct {
    rv_batch bt;
    long *fb, *fb_dz;
    rv_lattice_soa soa;
} voxel_work;

/* rv_persp.c.  rv_geo_init: the eye's lattice point and the shells that meet the padded box (sub
 * left for the caller). */
void rv_geo_init(rv_job *j, rv_geo *g);
/* Batch entry i's step (crossing point at distance rp, the point at rv) and its linear stencil:
 * the triangle of lattice lat's shell m (coordinate sum m) around (u[0], u[1]) in octant s. */
void rv_triangle_stencil(const rv_lattice *lat, const int s[3], const double u[3], long m, double rp, double rv,
                         rv_batch *bt, int i, rv_tri *tri);
/* Entry i's cubic 4x4 block point by point (corner A - 1, B - 1; weights w16), unfolded across
 * octant edges; ok 0 or no unfolding: linear. */
void rv_cubic_stencil_general(const rv_lattice *lat, const int s[3], long A, long B, long m, const float w16[16],
                              int ok, rv_batch *bt, int i);
/* Entry i's stencil on the voxel lattice (triangle and, for cubic, the block). */
void rv_voxel_stencil(rv_job *j, const rv_geo *g, const int s[3], const double u[3], long m, double rp, double rv,
                      rv_batch *bt, int i);
void rv_voxel_work_init(rv_job *j, voxel_work *w);
void rv_voxel_work_free(voxel_work *w);
/* This thread's part of voxel-lattice shell n (rows taken through next; no barrier). */
void rv_voxel_shell(rv_job *j, const rv_geo *g, long n, atomic_ullong *next, int tid, int nth, voxel_work *w);

#endif
