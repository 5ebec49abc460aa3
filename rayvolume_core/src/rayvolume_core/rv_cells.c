/* The padded cells every kernel works in: filled from the inputs before a build, copied out to
 * the outputs after it.  A file of its own below the kernels and the job, which all use it. */
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "rv_common.h"

/* Copy the medium into the padded cells, and reset the zero-medium padding (t = 1, C = 0);
 * returns the flat index of the first invalid voxel and which input it was in (1: extinction,
 * 2: emission), or -1. */
static const rv_cell empty_cell = {{0.0f, 0.0f, 0.0f}, 1.0f, 0.0f, {0.0f, 0.0f, 0.0f}};

/* A voxel's medium (extinction, emission RGB) as one 16-byte vector: emission's three floats
 * loaded with the one before them, whose place the extinction takes (z >= 1 of a row, so that the
 * load stays inside the array); one vector store instead of four scalar ones. */
static inline rv_v4 medium_of(const float *ext, const float *emi, long v)
{
    rv_v4 m;
    memcpy(&m, emi + 3 * v - 1, sizeof m);
    m[0] = ext[v];
    return m;
}

/* First invalid value of one row (nz voxels), or -1; which = 1: extinction, 2: emission. */
static long row_first_bad(const float *ext, const float *emi, long nz, int *which)
{
    int ok = 1;
    for (long z = 0; z < nz; z++) ok &= ext[z] >= 0.0f && ext[z] <= FLT_MAX;
    for (long z = 0; z < 3 * nz; z++) ok &= emi[z] >= 0.0f && emi[z] <= FLT_MAX;
    if (ok) return -1;
    for (long z = 0; z < nz; z++) {
        if (!(ext[z] >= 0.0f && ext[z] <= FLT_MAX)) { *which = 1; return z; }
        for (int ch = 0; ch < 3; ch++)
            if (!(emi[3 * z + ch] >= 0.0f && emi[3 * z + ch] <= FLT_MAX)) { *which = 2; return z; }
    }
    return -1;
}

long rv_fill(rv_job *j, const float *ext, const float *emi, long x0, long x1, int write, int *which)
{
    for (long x = x0; x < x1; x++)
        for (long y = -1; y <= j->ny; y++) {
            rv_cell *row = &j->cells[rv_idx(j, x, y, -1)];
            float *mrow = j->med ? j->med + 4 * rv_idx(j, x, y, -1) : NULL;
            if (x < 0 || y < 0 || x == j->nx || y == j->ny) {
                if (write && mrow)
                    memset(mrow, 0, 4 * sizeof(float) * (size_t)j->pz);
                else if (write)
                    for (long z = 0; z < j->pz; z++) row[z] = empty_cell;
                continue;
            }
            long v = ((long)x * j->ny + y) * j->nz;
            long bad = row_first_bad(ext + v, emi + 3 * v, j->nz, which);
            if (bad >= 0) return v + bad;
            if (!write) continue;
            if (mrow) {
                memset(mrow, 0, 4 * sizeof(float));
                memset(mrow + 4 * (j->pz - 1), 0, 4 * sizeof(float));
                mrow += 4;
                mrow[0] = ext[v];
                memcpy(mrow + 1, emi + 3 * v, 3 * sizeof(float));
                for (long z = 1; z < j->nz; z++) {
                    rv_v4 m = medium_of(ext, emi, v + z);
                    memcpy(mrow + 4 * z, &m, sizeof m);
                }
                continue;
            }
            row[0] = empty_cell;
            row[j->pz - 1] = empty_cell;
            row++;
            row[0] = empty_cell;
            row[0].phi = ext[v];
            memcpy(row[0].psi, emi + 3 * v, 3 * sizeof(float));
            const rv_v4 start = {0.0f, 0.0f, 0.0f, 1.0f};     /* C = 0, t = 1 */
            for (long z = 1; z < j->nz; z++) {
                rv_v4 m = medium_of(ext, emi, v + z);
                memcpy(row[z].c, &start, sizeof start);
                memcpy(&row[z].phi, &m, sizeof m);
            }
        }
    return -1;
}

/* The cells' C and t into the output arrays, rows x0 .. x1 - 1. */
void rv_copy_out(rv_job *j, long x0, long x1)
{
    for (long x = x0; x < x1; x++)
        for (long y = 0; y < j->ny; y++) {
            const rv_cell *row = &j->cells[rv_idx(j, x, y, 0)];
            size_t v = ((size_t)x * j->ny + y) * j->nz;
            _Static_assert(offsetof(rv_cell, t) == 3 * sizeof(float), "a cell starts with c[3], t");
            rv_put_run(&j->out_c[3 * v], &j->out_t[v], (const float *)row, sizeof(rv_cell) / sizeof(float), j->nz);
        }
}
