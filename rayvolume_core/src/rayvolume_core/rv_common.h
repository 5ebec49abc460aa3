/* Shared types and small numerical helpers of the ray-volume propagator. */
#ifndef RV_COMMON_H
#define RV_COMMON_H

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <stdatomic.h>

#include "rv_platform.h"

enum { RV_LINEAR = 0, RV_CUBIC = 1 };

/* build()'s subgrid="adaptive" (j->subgrid while it is planned; rv_job_run then runs it as 1, 3 or
 * a mix of both) */
enum { RV_SUB_ADAPTIVE = 2 };

/* One padded voxel: propagated state (C, t) next to the medium (phi, psi), so that a
 * stencil fetch touches a single 32-byte block. */
typedef struct {
    float c[3], t;
    float phi, psi[3];
} rv_cell;

/* rv_adapt.c: what an adaptive build refines.  The settings and what was done. */
struct rv_adapt_info {
    double tolerance;
    const unsigned char *force;   /* tests and studies: 0/1 per shell from the first one the build visits,
                                   * instead of the criterion (NULL: none) */
    long nforce;
    long shells, refined_shells;  /* shells of the wavefront that meet the grid, and refined ones */
    long voxels, refined_voxels;  /* voxels of the grid, and those on refined shells */
    int mode;                     /* what runs: 1 (nothing refined), 3 (everything), RV_SUB_ADAPTIVE (a mix) */
};

typedef struct rv_adapt_info rv_adapt_info;

typedef struct {
    int nx, ny, nz;          /* grid size */
    int px, py, pz;          /* padded size: one zero-medium layer on every side */
    rv_cell *cells;          /* px*py*pz, index of voxel (i,j,k) with i in [-1, nx] */
    float *rad;              /* per padded voxel: distance from the eye minus rad0 (perspective) */
    double rad0;
    int clipped;             /* clip range narrower than [0, inf) */
    double m[9];             /* index -> world, row major */
    double g[9];             /* m^T m: world length^2 of an index displacement */
    int ortho;
    double eye[3];           /* perspective eye, index space */
    double dir[3];           /* orthographic direction, index space */
    int interp, subgrid, correct, nthreads;
    double clip_start, clip_end;   /* world distances from the eye (perspective), or depths from the
                                    * camera plane (orthographic with plane_clip) */
    int plane_clip;          /* orthographic: clip by depth from the camera plane */
    double plane[4];         /* orthographic: world depth of index point x = plane[0..2] . x + plane[3] */
    float *out_c, *out_t;    /* unpadded outputs */
    const float *src_ext, *src_emi;   /* the inputs (validated before any kernel runs) */
    float *med;              /* perspective sub-grid: the medium alone, 4 floats (phi, psi) per padded
                              * voxel, in the cells' memory (the sub-grid keeps C and t in its face
                              * arrays; half the bytes per voxel for its trilinear samples) */
    float *stage;            /* perspective sub-grid: each voxel's (C, t) as 4 floats in output order, in
                              * the cells' other half, written where its octant reaches it and copied
                              * to the outputs at the end (one scattered cache line per voxel, not two) */
    int adapt;               /* adaptive build with refined and unrefined shells: refined shells' voxels
                              * are staged (j->stage, its own array), unrefined ones stay in the cells */
    const unsigned char *refine;   /* adaptive: per shell n (perspective: L1 distance from the lattice
                                    * point nearest the eye; orthographic: slice along the sweep, the
                                    * padding slice first), 1 where it runs on the sub-grid */
    long nrefine;
    rv_adapt_info *ainfo;    /* adaptive: its settings and counts (NULL otherwise) */
    int slab_fill;           /* cells are filled slab by slab by the kernel, not beforehand */
    atomic_int input_bad;    /* slab fill met an invalid input (then the outputs are discarded) */
} rv_job;

/* The result of output voxel v (unpadded, flat). */
static inline void rv_put_voxel(rv_job *j, long v, const float c[3], float t)
{
    float *o = j->stage ? j->stage + 4 * v : NULL;
    if (o) {
        memcpy(o, c, 3 * sizeof(float));
        o[3] = t;
        return;
    }
    memcpy(&j->out_c[3 * v], c, 3 * sizeof(float));
    j->out_t[v] = t;
}

/* n voxels' (C, t), four floats every stride floats of src, into the outputs oc (3 floats each) and
 * ot: one 16-byte store per voxel, its fourth float overwritten by the next voxel's C (the last
 * voxel's three floats alone, so that nothing past the run is touched). */
static inline void rv_put_run(float *oc, float *ot, const float *src, long stride, long n)
{
    if (n < 1) return;
    long z = 0;
    for (; z + 1 < n; z++) {
        memcpy(oc + 3 * z, src + stride * z, 4 * sizeof(float));
        ot[z] = src[stride * z + 3];
    }
    memcpy(oc + 3 * z, src + stride * z, 3 * sizeof(float));
    ot[z] = src[stride * z + 3];
}

static inline size_t rv_idx(const rv_job *j, long i, long y, long k)
{
    return ((size_t)(i + 1) * (size_t)j->py + (size_t)(y + 1)) * (size_t)j->pz + (size_t)(k + 1);
}

/* Cache-line aligned memory for the big arrays (rv_free_lines releases it): malloc's 16-byte
 * alignment would leave every other 32-byte cell straddling two cache lines. */
static inline void *rv_alloc_lines(size_t size)
{
#if defined(__linux__)
    /* Arrays of several megabytes are read at scattered places (a shell's stencils): 2 MB pages
     * where the system grants them, so that address translation does not miss on every row. */
    const size_t huge = (size_t)2 << 20;
    if (size >= 2 * huge) {
        size_t n = (size + huge - 1) / huge * huge;
        void *p = rv_aligned_alloc(huge, n);
        rv_hint_huge_pages(p, n);
        return p;
    }
#endif
    return rv_aligned_alloc(64, (size + 63) / 64 * 64);
}

static inline void rv_free_lines(void *p)
{
    rv_aligned_free(p);
}

/* The medium (phi, psi[3]) of padded voxel q. */
static inline const float *rv_medium(const rv_job *j, size_t q)
{
    return j->med ? j->med + 4 * q : &j->cells[q].phi;
}

/* Unfold a formal lattice point of an octant's plane that fell outside the octant (one negative
 * coordinate) onto the neighbouring octant across that edge (signs s flipped there); 1 for a
 * point inside the octant, 0 when it cannot be unfolded (near a vertex). */
static inline int rv_unfold(long *a, long *b, long *c, int s[3])
{
    int neg = (*a < 0) + (*b < 0) + (*c < 0);
    if (neg == 0) return 1;
    if (neg > 1) return 0;
    if (*a < 0) { *b += *a; *c += *a; *a = -*a; s[0] = -s[0]; }
    else if (*b < 0) { *a += *b; *c += *b; *b = -*b; s[1] = -s[1]; }
    else { *a += *c; *b += *c; *c = -*c; s[2] = -s[2]; }
    return *a >= 0 && *b >= 0 && *c >= 0;
}

static inline int rv_in_pad(const rv_job *j, long i, long y, long k)
{
    return i >= -1 && i <= j->nx && y >= -1 && y <= j->ny && k >= -1 && k <= j->nz;
}

/* World length of an index-space displacement w. */
static inline double rv_len(const rv_job *j, const double w[3])
{
    const double *g = j->g;
    double q = w[0] * (g[0] * w[0] + 2.0 * g[1] * w[1] + 2.0 * g[2] * w[2])
             + w[1] * (g[4] * w[1] + 2.0 * g[5] * w[2])
             + w[2] * g[8] * w[2];
    return q > 0.0 ? sqrt(q) : 0.0;
}

/* Orthographic with a camera plane: the world depth of index point x in front of that plane. */
static inline double rv_plane_depth(const rv_job *j, const double x[3])
{
    return j->plane[0] * x[0] + j->plane[1] * x[1] + j->plane[2] * x[2] + j->plane[3];
}

/* Orthographic: the part of a step of world length `step` ending at depth `dep` inside the clip range
 * (all of it without a camera plane). */
static inline float rv_plane_step(const rv_job *j, double dep, float step)
{
    double lo = dep - step, hi = dep;
    if (lo < j->clip_start) lo = j->clip_start;
    if (hi > j->clip_end) hi = j->clip_end;
    return hi > lo ? (float)(hi - lo) : 0.0f;
}

/* Length of the part of the world interval [a, b] (distances from the eye) inside the clip range. */
static inline double rv_clipped(const rv_job *j, double a, double b)
{
    double lo = a > j->clip_start ? a : j->clip_start;
    double hi = b < j->clip_end ? b : j->clip_end;
    return hi > lo ? hi - lo : 0.0;
}

/* exp for the kernels: inlined, about 2e-7 relative error, 0 below -87 and capped at exp(88). */
static inline float rv_exp(float x)
{
    if (x < -87.0f) return 0.0f;
    if (x > 88.0f) x = 88.0f;
    float t = x * 1.44269504088896341f;
    float r = (t + 12582912.0f) - 12582912.0f;   /* round to nearest */
    float f = t - r;
    float p = 1.0f + f * (0.693147181f + f * (0.240226507f + f * (0.0555041087f +
              f * (0.00961812911f + f * (0.00133335581f + f * 0.000154035304f)))));
    union { float f; int32_t i; } u;
    u.i = ((int32_t)r + 127) << 23;
    return p * u.f;
}

static inline float rv_fin(float x)
{
    return x < FLT_MAX ? x : FLT_MAX;
}

/* One propagation step over world length delta through a medium averaged to (phi, psi). */
static inline void rv_step(const float in[4], float phi, const float psi[3], float delta, rv_cell *out)
{
    float y = phi * delta;
    float et, gl;                       /* exp(-y) and (1 - exp(-y)) / phi */
    if (y < 1e-3f) {
        et = 1.0f - y * (1.0f - 0.5f * y);
        gl = delta * (1.0f - y * (0.5f - y * (1.0f / 6.0f)));
    } else {
        et = rv_exp(-y);
        gl = (1.0f - et) / phi;
    }
    float tw = in[3] * gl;
    for (int ch = 0; ch < 3; ch++) out->c[ch] = rv_fin(in[ch] + tw * psi[ch]);
    out->t = in[3] * et;
}

/* Catmull-Rom weights for a fraction f in [0, 1): stencil points -1, 0, 1, 2. */
static inline void rv_cubic_weights(float f, float w[4])
{
    float f2 = f * f, f3 = f2 * f;
    w[0] = 0.5f * (-f3 + 2.0f * f2 - f);
    w[1] = 0.5f * (3.0f * f3 - 5.0f * f2 + 2.0f);
    w[2] = 0.5f * (-3.0f * f3 + 4.0f * f2 + f);
    w[3] = 0.5f * (f3 - f2);
}

/* The cubic block's weights, point (ia, ib) at w[4 ia + ib], for fractions fa, fb in [0, 1).
 * corners 1: the 4x4 Catmull-Rom tensor (the voxel lattice's cubic).  corners 0 (the sub-grid's):
 * the Boolean sum of Catmull-Rom across a with linear across b and of linear across a with
 * Catmull-Rom across b, less bilinear (both counted it), which reproduces quadratics as the tensor
 * does but weighs its four corners 0: twelve points to shift and sum, not sixteen.  On the voxel
 * lattice that costs 2-12% more error (1.3 dB in the demo against Cycles), on the three times
 * denser sub-lattice 0-4%. */
static inline int rv_cubic_corner(int ia, int ib)
{
    return (ia == 0 || ia == 3) && (ib == 0 || ib == 3);
}

static inline void rv_cubic_block_weights(float fa, float fb, int corners, float w[16])
{
    float ca[4], cb[4];
    rv_cubic_weights(fa, ca);
    rv_cubic_weights(fb, cb);
    const float la[4] = {0.0f, 1.0f - fa, fa, 0.0f}, lb[4] = {0.0f, 1.0f - fb, fb, 0.0f};
    for (int ia = 0; ia < 4; ia++)
        for (int ib = 0; ib < 4; ib++)
            w[4 * ia + ib] = corners ? ca[ia] * cb[ib] : ca[ia] * lb[ib] + la[ia] * (cb[ib] - lb[ib]);
}

/* Limiter: blend from the linear to the cubic value with one factor for all four channels,
 * so that every channel stays inside the range [lo, hi] of the cell around the point.  One
 * common factor keeps C = S (1 - t) exact when emission is proportional to extinction. */
static inline void rv_limit(float lin[4], const float cub[4], const float lo[4], const float hi[4])
{
    float th = 1.0f;
    for (int ch = 0; ch < 4; ch++) {
        float d = cub[ch] - lin[ch];
        if (d > 0.0f && cub[ch] > hi[ch]) {
            float a = (hi[ch] - lin[ch]) / d;
            if (a < th) th = a;
        } else if (d < 0.0f && cub[ch] < lo[ch]) {
            float a = (lo[ch] - lin[ch]) / d;
            if (a < th) th = a;
        }
    }
    if (th < 0.0f) th = 0.0f;
    for (int ch = 0; ch < 4; ch++) {
        float v = lin[ch] + th * (cub[ch] - lin[ch]);
        /* rounding of the blend must not leave the range either (C >= 0, t <= 1) */
        lin[ch] = v < lo[ch] ? lo[ch] : (v > hi[ch] ? hi[ch] : v);
    }
}

/* Trilinear medium at an index-space point (zero outside the padded box). */
void rv_sample_medium(const rv_job *j, const double x[3], float *phi, float psi[3]);

/* Exact (long-characteristics) C and t at point b, ray from a (world distance measured from a). */
void rv_march(const rv_job *j, const double a[3], const double b[3], int clip, float out[4]);

/* Thread pool: run fn(job, tid, nthreads, arg) on every thread; fn calls rv_barrier itself. */
typedef struct rv_barrier rv_barrier;
void rv_barrier_wait(rv_barrier *b);
typedef void (*rv_task)(rv_job *job, int tid, int nth, rv_barrier *bar, void *arg);
int rv_parallel(rv_job *job, int nth, rv_task fn, void *arg);

/* Copy the medium of x-slabs [x0, x1) into the padded cells (when write), resetting C and t; returns
 * the flat index of the first invalid input voxel (which: 1 extinction, 2 emission), or -1. */
long rv_fill(rv_job *j, const float *ext, const float *emi, long x0, long x1, int write, int *which);

/* rv_job.c: a whole build.  rv_job_setup fills the job from the arguments (j->m set before);
 * rv_job_buffers attaches the working arrays (the shared ones where free; -1: no memory) until
 * rv_job_release; rv_job_run fills the cells from j->src_* and runs the kernel: 0, or -1 out of
 * memory; *bad is the flat index of the first invalid input voxel (which: 1 extinction,
 * 2 emission) or -1. */
void rv_job_setup(rv_job *j, const long shape[3], const double view[3], int ortho, int interp, int subgrid,
                  int correct, int threads, double clip_start, double clip_end, int exact);
int rv_job_buffers(rv_job *j, int exact);
void rv_job_release(rv_job *j, int held);
int rv_job_run(rv_job *j, int exact, const int64_t *points, long npts, long *bad, int *which);

/* Decides the refined shells of an adaptive job (cells filled); sets j->refine / nrefine (freed by
 * rv_adapt_free) and the counts in info: 0, or -1 out of memory. */
int rv_adapt_plan(rv_job *j, rv_adapt_info *info);
void rv_adapt_free(rv_job *j);

/* Unpadded outputs from the padded cells' C and t, for the x-slab [x0, x1). */
void rv_copy_out(rv_job *j, long x0, long x1);

/* Whether rv_run_persp will run in slab order (linear, voxel lattice). */
int rv_persp_slab_order(const rv_job *j);

/* Kernels. Return 0 on success, -1 on allocation failure. */
int rv_run_exact(rv_job *job);
int rv_run_exact_at(rv_job *job, const int64_t *points, long count);   /* outputs (count, 3), (count) */
int rv_run_persp(rv_job *job);        /* the voxel lattice (rv_persp.c) */
int rv_persp_subgrid(rv_job *job);    /* the 3x sub-grid, or the adaptive mix (rv_psub.c) */
int rv_run_ortho(rv_job *job);

#endif
