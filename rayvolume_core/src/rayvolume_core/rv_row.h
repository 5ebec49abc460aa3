/* Linear shell update of the voxel lattice, a row at a time (see rv_row.c). */
#ifndef RV_ROW_H
#define RV_ROW_H

#include "rv_batch.h"
#include "rv_common.h"

#define RV_ROW 64

typedef struct {
    long e0[3];              /* lattice point nearest the eye */
    double f[3];             /* eye - e0 */
    long dx;                 /* the row's x offset from e0 */
    double s0;               /* its octant sign along x */
} rv_row_ctx;

/* Whether the row kernel can index this job's cells with 32-bit offsets. */
static inline int rv_row_fits(const rv_job *j)
{
    return (double)j->px * j->py * j->pz * 8.0 < 2147483647.0;
}

/* Update the voxels of shell n (> 3) in row dx with y offsets [y0, y1] and z offsets in [zlo, zhi]. */
void rv_row_run(rv_job *j, const rv_row_ctx *c, long n, long y0, long y1, long zlo, long zhi);

/* Cubic, shell order: updates the voxels of the row whose 4x4 block lies in their octant and in the
 * padded box, writes their distances, and returns the others in fb_dy / fb_dz (room for 2 (y1 - y0 + 1)). */
long rv_row_run_cubic(rv_job *j, const rv_row_ctx *c, long n, long y0, long y1, long zlo, long zhi, long *fb_dy,
                      long *fb_dz);

#endif
