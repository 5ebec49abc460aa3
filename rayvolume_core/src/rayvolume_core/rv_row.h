/* Shell update of the voxel lattice, a row at a time: linear (rv_row.c) and cubic (rv_cubic.c). */
#ifndef RV_ROW_H
#define RV_ROW_H

#include "rv_batch.h"
#include "rv_common.h"
#include <string.h>

#define RV_ROW 64

/* Rows of the previous shell in channel planes (rv_group.h): RV_SOA_PAD columns before a row's
 * first point, rows kept by row index mod RV_SOA_SLOTS. */
#define RV_SOA_PAD 8
#define RV_SOA_SLOTS 16

/* The voxel lattice's: rows of one octant of the previous shell, the points across the octant's
 * edges unfolded onto the neighbouring octant (rv_unfold) so that a block that
 * crosses an edge reads them in place; columns filled as asked (got0..got1), for one thread. */
#define RV_LAT_ROWS 8            /* rows kept per (y, z) octant pair, by row index mod 8 */
#define RV_LAT_SLOTS (4 * RV_LAT_ROWS)
typedef struct {
    long cstride;
    float *data;
    long key_n[RV_LAT_SLOTS], key_a[RV_LAT_SLOTS], got0[RV_LAT_SLOTS], got1[RV_LAT_SLOTS];
    int key_o[RV_LAT_SLOTS];
} rv_lattice_soa;

/* Room for rows of up to width columns (the padded grid's py); 0, or -1 when out of memory. */
int rv_lattice_soa_init(rv_lattice_soa *s, long width);
void rv_lattice_soa_free(rv_lattice_soa *s);

typedef struct {
    long e0[3];              /* lattice point nearest the eye */
    double f[3];             /* eye - e0 */
    long dx;                 /* the row's x offset from e0 */
    double s0;               /* its octant sign along x */
    rv_lattice_soa *soa;     /* cubic: this thread's rows of the previous shell */
} rv_row_ctx;

/* Shared by the row kernels (rv_row.c, rv_cubic.c, rv_subrow.c). */
static inline double rv_len_g(const double *g, double w0, double w1, double w2)
{
    double q = w0 * (g[0] * w0 + 2.0 * g[1] * w1 + 2.0 * g[2] * w2) + w1 * (g[4] * w1 + 2.0 * g[5] * w2) +
               w2 * g[8] * w2;
    return sqrt(q > 0.0 ? q : 0.0);
}

static inline float rv_clip_len(double a, double b, double cs, double ce)
{
    double lo = a > cs ? a : cs, hi = b < ce ? b : ce;
    return hi > lo ? (float)(hi - lo) : 0.0f;
}

/* The steps' world lengths, from the crossing points (rp) to the points (rv), clipped where the
 * view is; the choice outside the loops, which then vectorize. */
static inline __attribute__((always_inline)) void rv_step_lengths(const rv_job *j, int cnt, const double *rp,
                                                                 const double *rv, float *dstep)
{
    if (!j->clipped)
        for (int i = 0; i < cnt; i++) dstep[i] = (float)(rv[i] - rp[i]);
    else
        for (int i = 0; i < cnt; i++) dstep[i] = rv_clip_len(rp[i], rv[i], j->clip_start, j->clip_end);
}

/* (e^x - 1) / x for |x| < 0.25, to float rounding. */
static inline float rv_expm1_series(float x)
{
    return 1.0f + x * (0.5f + x * (1.0f / 6 + x * (1.0f / 24 + x * (1.0f / 120 + x * (1.0f / 720 +
           x * (1.0f / 5040))))));
}

/* (e^x - 1) / x and e^x, accurate to float rounding for any x <= 80. */
static inline void rv_expm1_div(float x, float *e, float *g)
{
    float ge = rv_exp_v(x > 80.0f ? 80.0f : x);
    float xs = x == 0.0f ? 1.0f : x;
    float es = rv_expm1_series(x);
    int small = fabsf(x) < 0.25f;
    *e = small ? es : (ge - 1.0f) / xs;
    *g = small ? 1.0f + x * es : ge;
}

/* rv_step_rows with the choice made: big, some optical depth y >= 0.25 (exp there). */
static inline __attribute__((always_inline)) void rv_step_rows_as(int cnt, float lin[8][RV_ROW],
                                                                 float own[4][RV_ROW], const float *dstep,
                                                                 const float *y, int big, float res[4][RV_ROW])
{
    for (int i = 0; i < cnt; i++) {
        float d = dstep[i], yi = y[i];
        float f = rv_expm1_series(-yi);      /* (1 - e^-y) / y */
        float et, gl;
        if (big) {
            float phi = 0.5f * (lin[4][i] + own[0][i]);
            float et_big = rv_exp_v(-yi);
            int small = yi < 0.25f;
            float phs = small ? 1.0f : phi;
            et = small ? 1.0f - yi * f : et_big;
            gl = small ? d * f : (1.0f - et_big) / phs;
        } else {
            et = 1.0f - yi * f;
            gl = d * f;
        }
        float tw = lin[3][i] * gl;
        float r0 = lin[0][i] + tw * 0.5f * (lin[5][i] + own[1][i]);
        float r1 = lin[1][i] + tw * 0.5f * (lin[6][i] + own[2][i]);
        float r2 = lin[2][i] + tw * 0.5f * (lin[7][i] + own[3][i]);
        res[0][i] = r0 < FLT_MAX ? r0 : FLT_MAX;
        res[1][i] = r1 < FLT_MAX ? r1 : FLT_MAX;
        res[2][i] = r2 < FLT_MAX ? r2 : FLT_MAX;
        res[3][i] = lin[3][i] * et;
    }
}

/* The step from the crossing point to the voxel through the trapezoid medium: lin holds the
 * interpolated (C, t) and medium at the crossing point (clamped >= 0), own the voxel's medium.
 * Thin chunks (every optical depth < 0.25, the common case) take the series alone: two copies of
 * the loop, as a test inside it keeps the compiler from vectorizing it. */
static inline __attribute__((always_inline)) void rv_step_rows(int cnt, float lin[8][RV_ROW],
                                                              float own[4][RV_ROW], const float *dstep,
                                                              float res[4][RV_ROW])
{
    float y[RV_ROW];
    int big = 0;
    for (int i = 0; i < cnt; i++) {
        y[i] = 0.5f * (lin[4][i] + own[0][i]) * dstep[i];
        big |= y[i] >= 0.25f;
    }
    if (big) rv_step_rows_as(cnt, lin, own, dstep, y, 1, res);
    else rv_step_rows_as(cnt, lin, own, dstep, y, 0, res);
}

/* Crossing points of a chunk of voxels of row dx on shell n, in the octant's coordinates, then
 * relative to each voxel's own (|dx|, |dy|, |dz|): the eye may be 1e11 voxels away, but the stencil
 * is always within a few voxels.  Also the voxels' distances rv and the crossing points' rp.  The
 * ray's parameter lam = (n - 1 - sf) / (n - sf) at the shell before depends only on the octant signs,
 * so the four sign pairs' values are computed once, rp = lam rv needs no division per voxel, and the
 * rescale onto the octant's edge (u0 + u1 > n - 1, rare) runs only when a point needs it.  The
 * offsets are converted to double first (yd, zd, also the caller's), as AVX2 has no vector
 * conversion from 64-bit integers.  The octant signs go to s1r, s2r where given (not NULL). */
static inline __attribute__((always_inline)) void rv_crossings(const rv_job *j, const rv_row_ctx *c, long n,
                                                               const long *dy, const long *dz, int cnt,
                                                               double *yd, double *zd, double *u0r,
                                                               double *u1r, double *rvr, double *rpr,
                                                               double *s1r, double *s2r)
{
    const double *g = j->g;
    const double f0 = c->f[0], f1 = c->f[1], f2 = c->f[2];
    const double s0 = c->s0, w0c = (double)c->dx - f0, adx = (double)labs(c->dx);
    const double dm = (double)(n - 1), dn = (double)n;
    const double sy0 = f1 < 0.0 ? -1.0 : 1.0, sz0 = f2 < 0.0 ? -1.0 : 1.0;
    /* by the signs of (s1, s2); scalars, not a table, which the vectorizer would gather from */
    const double sx = s0 * f0;
    const double lpp = (dm - (sx + f1 + f2)) / (dn - (sx + f1 + f2));
    const double lmp = (dm - (sx - f1 + f2)) / (dn - (sx - f1 + f2));
    const double lpm = (dm - (sx + f1 - f2)) / (dn - (sx + f1 - f2));
    const double lmm = (dm - (sx - f1 - f2)) / (dn - (sx - f1 - f2));
    for (int i = 0; i < cnt; i++) {
        yd[i] = (double)dy[i];
        zd[i] = (double)dz[i];
    }
    double sumax = 0.0;
    for (int i = 0; i < cnt; i++) {
        double y = yd[i], z = zd[i];
        double s1 = y > 0 ? 1.0 : (y < 0 ? -1.0 : sy0);
        double s2 = z > 0 ? 1.0 : (z < 0 ? -1.0 : sz0);
        if (s1r) {
            s1r[i] = s1;
            s2r[i] = s2;
        }
        double lam = s2 > 0.0 ? (s1 > 0.0 ? lpp : lmp) : (s1 > 0.0 ? lpm : lmm);
        double w1 = y - f1, w2 = z - f2;
        double rv = rv_len_g(g, w0c, w1, w2);
        double u0 = s0 * (f0 + lam * w0c), u1 = s1 * (f1 + lam * w1);
        u0 = u0 > 0.0 ? u0 : 0.0;
        u1 = u1 > 0.0 ? u1 : 0.0;
        sumax = u0 + u1 > sumax ? u0 + u1 : sumax;
        u0r[i] = u0;
        u1r[i] = u1;
        rvr[i] = rv;
        rpr[i] = lam * rv;
    }
    if (sumax > dm)
        for (int i = 0; i < cnt; i++) {
            double su = u0r[i] + u1r[i];
            double sc = su > dm ? dm / su : 1.0;
            u0r[i] *= sc;
            u1r[i] *= sc;
        }
    for (int i = 0; i < cnt; i++) {
        u0r[i] -= adx;
        u1r[i] -= fabs(yd[i]);
    }
}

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
