/* A build without Python: the inputs checked and copied into the cells (rv_cells.c), the working
 * arrays (kept between builds), and the kernel that fits the job.  _core.c is the Python glue
 * around these; the platform test driver (tests/platform/driver.c) calls them directly. */
#include <stdlib.h>
#include <string.h>

#include "rv_common.h"

typedef struct {
    const float *ext, *emi;
    long bad[256];
    int which[256];
} fill_arg;

static void fill_task(rv_job *j, int tid, int nth, rv_barrier *bar, void *argp)
{
    (void)bar;
    fill_arg *a = argp;
    long span = j->nx + 2;
    long x0 = -1 + span * tid / nth, x1 = -1 + span * (tid + 1) / nth;
    a->which[tid] = 0;
    a->bad[tid] = rv_fill(j, a->ext, a->emi, x0, x1, 1, &a->which[tid]);
}

/* Parallel fill; the first invalid voxel in memory order is the one reported. */
static long fill_all(rv_job *j, const float *ext, const float *emi, int *which)
{
    fill_arg a;
    a.ext = ext;
    a.emi = emi;
    int nth = j->nthreads > 256 ? 256 : j->nthreads;
    if (j->nx + 2 < nth) nth = 1;
    for (int t = 0; t < nth; t++) a.bad[t] = -1;
    if (rv_parallel(j, nth, fill_task, &a) != 0) return rv_fill(j, ext, emi, -1, j->nx + 1, 1, which);
    for (int t = 0; t < nth; t++)
        if (a.bad[t] >= 0) {
            *which = a.which[t];
            return a.bad[t];
        }
    return -1;
}

/* The padded working arrays are kept between builds: a fly-through rebuilds the same grid every
 * frame, and fresh pages cost the kernel a zeroing pass and a fault per 4 KiB. */
static struct {
    rv_mutex lock;
    void *cells, *rad;
    size_t ncell;
} cache = {RV_MUTEX_INIT, NULL, NULL, 0};

static int take_buffers(rv_job *j, size_t ncell)
{
    if (rv_mutex_trylock(&cache.lock)) {
        if (cache.ncell < ncell || cache.ncell > 4 * ncell) {
            rv_free_lines(cache.cells);
            free(cache.rad);
            cache.cells = rv_alloc_lines(ncell * sizeof(rv_cell));
            cache.rad = malloc(ncell * sizeof(float));
            cache.ncell = (cache.cells && cache.rad) ? ncell : 0;
            if (!cache.ncell) {
                rv_free_lines(cache.cells);
                free(cache.rad);
                cache.cells = cache.rad = NULL;
                rv_mutex_unlock(&cache.lock);
                return -1;
            }
        }
        j->cells = cache.cells;
        j->rad = cache.rad;
        return 1;   /* holds the lock until give_buffers */
    }
    /* another build (another Python thread) has the cache: work on private arrays */
    j->cells = rv_alloc_lines(ncell * sizeof(rv_cell));
    j->rad = malloc(ncell * sizeof(float));
    if (!j->cells || !j->rad) {
        rv_free_lines(j->cells);
        free(j->rad);
        j->cells = NULL;
        j->rad = NULL;
        return -1;
    }
    return 0;
}

static void give_buffers(rv_job *j, int cached)
{
    if (cached == 1) rv_mutex_unlock(&cache.lock);
    else if (cached == 0) {
        rv_free_lines(j->cells);
        free(j->rad);
    }
    j->cells = NULL;
    j->rad = NULL;
}

void rv_job_setup(rv_job *j, const long shape[3], const double view[3], int ortho, int interp, int subgrid,
                  int correct, int threads, double clip_start, double clip_end, int exact)
{
    const double *m = j->m;
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            j->g[3 * r + c] = m[r] * m[c] + m[3 + r] * m[3 + c] + m[6 + r] * m[6 + c];

    j->nx = (int)shape[0];
    j->ny = (int)shape[1];
    j->nz = (int)shape[2];
    j->px = j->nx + 2;
    j->py = j->ny + 2;
    j->pz = j->nz + 2;
    j->ortho = ortho;
    memcpy(ortho ? j->dir : j->eye, view, 3 * sizeof(double));
    j->interp = interp;
    j->subgrid = subgrid;
    j->correct = correct;
    j->nthreads = threads > 0 ? (threads > 256 ? 256 : threads) : rv_cpu_count();
    j->clip_start = clip_start;
    j->clip_end = clip_end;
    j->clipped = clip_start > 0.0 || clip_end < 1e300;
    /* the slab-order kernel fills each slab just before it runs, while it is in cache */
    j->slab_fill = !exact && !ortho && rv_persp_slab_order(j);
}

int rv_job_buffers(rv_job *j, int exact)
{
    size_t ncell = (size_t)j->px * j->py * j->pz;
    int held = take_buffers(j, ncell);
    if (held < 0) return -1;
    /* the perspective sub-grid reads only the medium from the voxels */
    j->med = !exact && !j->ortho && j->subgrid == 3 ? (float *)j->cells : NULL;
    j->stage = j->med ? j->med + 4 * ncell : NULL;     /* 4 floats per voxel of the 8 of a cell */
    return held;
}

void rv_job_release(rv_job *j, int held)
{
    give_buffers(j, held);
}

/* A perspective build on its lattice: chosen here, not in rv_run_persp, because rv_psub.c's
 * adaptive mix builds on rv_persp.c's voxel shells (one way only: no loop between the files). */
static int run_persp(rv_job *j)
{
    return j->subgrid == 3 || j->adapt ? rv_persp_subgrid(j) : rv_run_persp(j);
}

/* An adaptive build (cells filled): planned, then run as sub-grid 1 where nothing is refined, as
 * sub-grid 3 where everything is (the same kernels, so the same results as those modes), else as
 * the mix.  The sub-grid kernels read the medium from its own 16-byte array, copied here. */
static int run_adaptive(rv_job *j)
{
    rv_adapt_info *info = j->ainfo;
    if (rv_adapt_plan(j, info) != 0) return -1;
    int rc = 0;
    float *med = NULL, *stage = NULL;
    if (info->mode != 1 && !j->ortho) {
        size_t ncell = (size_t)j->px * j->py * j->pz;
        med = rv_alloc_lines(ncell * 4 * sizeof(float));
        /* a mix stages its refined voxels (rv_put_voxel) in an array of their own */
        if (info->mode == RV_SUB_ADAPTIVE) stage = rv_alloc_lines((size_t)j->nx * j->ny * j->nz * 4 * sizeof(float));
        if (!med || (info->mode == RV_SUB_ADAPTIVE && !stage)) {
            rv_free_lines(med);
            rv_free_lines(stage);
            rv_adapt_free(j);
            return -1;
        }
        for (size_t q = 0; q < ncell; q++) memcpy(med + 4 * q, &j->cells[q].phi, 4 * sizeof(float));
    }
    j->med = med;
    j->stage = stage;
    j->subgrid = info->mode == RV_SUB_ADAPTIVE ? 3 : info->mode;
    j->adapt = info->mode == RV_SUB_ADAPTIVE;
    rc = j->ortho ? rv_run_ortho(j) : run_persp(j);
    j->adapt = 0;
    j->med = NULL;
    j->stage = NULL;
    j->subgrid = RV_SUB_ADAPTIVE;
    rv_free_lines(med);
    rv_free_lines(stage);
    rv_adapt_free(j);
    return rc;
}

int rv_job_run(rv_job *j, int exact, const int64_t *points, long npts, long *bad, int *which)
{
    int rc = 0;
    *which = 0;
    if (j->slab_fill) {
        /* the kernel fills and checks each slab as it goes; a bad input is located afterwards */
        atomic_init(&j->input_bad, 0);
        rc = run_persp(j);
        *bad = atomic_load(&j->input_bad) ? rv_fill(j, j->src_ext, j->src_emi, 0, j->nx, 0, which) : -1;
    } else {
        *bad = fill_all(j, j->src_ext, j->src_emi, which);
        if (*bad < 0 && !exact && j->subgrid == RV_SUB_ADAPTIVE) {
            rc = run_adaptive(j);
        } else if (*bad < 0) {
            if (exact && points) rc = rv_run_exact_at(j, points, npts);
            else if (exact) rc = rv_run_exact(j);
            else if (j->ortho) rc = rv_run_ortho(j);
            else rc = run_persp(j);
        }
    }
    return rc;
}
