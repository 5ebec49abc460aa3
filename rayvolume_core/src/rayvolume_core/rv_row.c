/* Linear shell update of the voxel lattice, one row of a shell at a time.
 *
 * A row is the shell's voxels with one x offset from e0 (both z signs).  Every stage runs over the
 * whole row in structure-of-arrays form: geometry in double, stencil gathers by 32-bit index, then
 * the shifts, blend and step in float, so the compiler vectorizes each loop, and a build for a CPU
 * with AVX2 or AVX-512 uses them (this file is built per CPU level, one picked at load time:
 * rv_platform.h).
 *
 * Same scheme as rv_batch.c's general path (the reference for cubic and the sub-grid), with
 * differences that change only rounding: the linear kernel computes the distances of its stencil
 * points from the eye (in double) where the cubic one reads them from the per-voxel distance
 * array as the general path does (sixteen double square roots per voxel cost more than the
 * reads), and the series/exp choice is made per voxel rather than per batch. */
#include <limits.h>
#include <stdlib.h>
#include <string.h>

#include "rv_row.h"


typedef struct {
    double w1[RV_ROW], w2[RV_ROW];               /* voxel - eye along y and z (x: per row) */
    double s1[RV_ROW], s2[RV_ROW];               /* octant signs along y and z */
    /* u0, u1: crossing point in octant coordinates minus the voxel's |dx|, |dy| */
    double rv[RV_ROW], rp[RV_ROW];               /* distance of the voxel and of its crossing point */
    double u0[RV_ROW], u1[RV_ROW];
    int32_t a[3][RV_ROW], b[3][RV_ROW];          /* stencil points, octant coordinates minus the voxel's */
    int32_t idx[3][RV_ROW], own[RV_ROW];         /* cell indices (x 8 floats) */
    int32_t py_[RV_ROW], pz_[RV_ROW];            /* the voxel's padded y and z */
    float valid[3][RV_ROW];
    float wt1[RV_ROW], wt2[RV_ROW], dstep[RV_ROW], delta[3][RV_ROW];
} rv_row_geo;

/* The three stencils' values (sv[k]: C, t, medium) shifted by delta to the crossing point's
 * distance through each point's own medium; points outside the box (valid 0) read as vacuum.
 * thick: some |phi delta| >= 0.25, where the series alone would not do. */
static inline __attribute__((always_inline)) void shift_stencils(float sv[3][8][RV_ROW], float valid[3][RV_ROW],
                                                                float delta[3][RV_ROW], int cnt, int thick)
{
    for (int k = 0; k < 3; k++)
        for (int i = 0; i < cnt; i++) {
            /* selects, not products: a point outside the box read cell 0, which may not be filled yet */
            int ok = valid[k][i] > 0.0f;
            float t = ok ? sv[k][3][i] : 1.0f;
            float phi = ok ? sv[k][4][i] : 0.0f, p0 = ok ? sv[k][5][i] : 0.0f;
            float p1 = ok ? sv[k][6][i] : 0.0f, p2 = ok ? sv[k][7][i] : 0.0f;
            float c0 = ok ? sv[k][0][i] : 0.0f, c1 = ok ? sv[k][1][i] : 0.0f, c2 = ok ? sv[k][2][i] : 0.0f;
            float d = delta[k][i], x = phi * d;
            float e, gg;
            if (thick) {
                rv_expm1_div(x, &e, &gg);
            } else {
                e = rv_expm1_series(x);
                gg = 1.0f + x * e;
            }
            float k2 = t * d * e;
            float ts = t * gg;
            float a0 = c0 - k2 * p0, a1 = c1 - k2 * p1, a2 = c2 - k2 * p2;
            sv[k][0][i] = a0 > 0.0f ? (a0 < FLT_MAX ? a0 : FLT_MAX) : 0.0f;
            sv[k][1][i] = a1 > 0.0f ? (a1 < FLT_MAX ? a1 : FLT_MAX) : 0.0f;
            sv[k][2][i] = a2 > 0.0f ? (a2 < FLT_MAX ? a2 : FLT_MAX) : 0.0f;
            sv[k][3][i] = ts > 1.0f ? 1.0f : ts;
            sv[k][4][i] = phi;
            sv[k][5][i] = p0;
            sv[k][6][i] = p1;
            sv[k][7][i] = p2;
        }
}

RV_LEVELS(void, row_chunk, (rv_job *j, const rv_row_ctx *c, long n, const long *dy, const long *dz, int cnt));

void RV_ISA(row_chunk)(rv_job *j, const rv_row_ctx *c, long n, const long *dy, const long *dz, int cnt)
{
    rv_row_geo G;
    const double *g = j->g;
    const double f0 = c->f[0], f1 = c->f[1], f2 = c->f[2];
    const double s0 = c->s0, w0c = (double)c->dx - f0;

    double yd[RV_ROW], zd[RV_ROW];
    rv_crossings(j, c, n, dy, dz, cnt, yd, zd, G.u0, G.u1, G.rv, G.rp, G.s1, G.s2);
    for (int i = 0; i < cnt; i++) {
        G.w1[i] = yd[i] - f1;
        G.w2[i] = zd[i] - f2;
    }
    /* The triangle around the crossing point, branch-free (see triangle() in rv_persp.c): up
     * (A, B), (A+1, B), (A, B+1); down (A+1, B+1), (A+1, B), (A, B+1); on the octant's edge
     * (A + B >= n - 1) the single point (A, n - 1 - A, 0).  Here A, B are relative to |dx|, |dy|,
     * so the edge test reads A + B >= |dz| - 1. */
    for (int i = 0; i < cnt; i++) {
        double fa = floor(G.u0[i]), fb = floor(G.u1[i]);
        int32_t A = (int32_t)fa, B = (int32_t)fb;
        float al = (float)(G.u0[i] - fa), be = (float)(G.u1[i] - fb);
        int32_t adz = (int32_t)(dz[i] < 0 ? -dz[i] : dz[i]);
        int32_t sg = A + B >= adz - 1, dn = al + be > 1.0f, bs = adz - 1 - A;
        G.a[0][i] = A + (1 - sg) * dn;
        G.b[0][i] = sg * bs + (1 - sg) * (B + dn);
        G.a[1][i] = A + (1 - sg);
        G.b[1][i] = sg * bs + (1 - sg) * B;
        G.a[2][i] = A;
        G.b[2][i] = sg * bs + (1 - sg) * (B + 1);
        float keep = (float)(1 - sg), fd = (float)dn;
        G.wt1[i] = keep * (al + fd * (1.0f - be - al));
        G.wt2[i] = keep * (be + fd * (1.0f - al - be));
    }
    const int32_t px = j->px, py = j->py, pz = j->pz;
    const int32_t xo = (int32_t)(c->e0[0] + c->dx) + 1;     /* padded x of the row */
    const int32_t is0 = (int32_t)c->s0;
    double dist[3][RV_ROW];
    for (int i = 0; i < cnt; i++) {
        int32_t y = (int32_t)(c->e0[1] + dy[i]) + 1, z = (int32_t)(c->e0[2] + dz[i]) + 1;
        G.own[i] = ((xo * py + y) * pz + z) * 8;
        G.py_[i] = y;
        G.pz_[i] = z;
    }
    rv_step_lengths(j, cnt, G.rp, G.rv, G.dstep);
    /* the voxels' own cells are read (medium) and written at the end: ask for them now (4%) */
    for (int i = 0; i < cnt; i++) __builtin_prefetch((const float *)j->cells + G.own[i], 1, 3);
    for (int k = 0; k < 3; k++)
        for (int i = 0; i < cnt; i++) {
            /* offsets from the voxel; the third makes the stencil's coordinates sum to one less */
            int32_t ra = G.a[k][i], rb = G.b[k][i], rc = -1 - ra - rb;
            int32_t is1 = G.s1[i] > 0 ? 1 : -1, is2 = G.s2[i] > 0 ? 1 : -1;
            int32_t x = xo + is0 * ra, yy = G.py_[i] + is1 * rb, zz = G.pz_[i] + is2 * rc;
            int in = x >= 0 && x < px && yy >= 0 && yy < py && zz >= 0 && zz < pz;
            G.valid[k][i] = in ? 1.0f : 0.0f;
            G.idx[k][i] = in ? ((x * py + yy) * pz + zz) * 8 : 0;
            double q0 = w0c + s0 * ra, q1 = G.w1[i] + G.s1[i] * rb, q2 = G.w2[i] + G.s2[i] * rc;
            dist[k][i] = rv_len_g(g, q0, q1, q2);
        }
    for (int k = 0; k < 3; k++)
        for (int i = 0; i < cnt; i++) {
            double rq = dist[k][i], rp = G.rp[i];
            float d = j->clipped ? (rq >= rp ? rv_clip_len(rp, rq, j->clip_start, j->clip_end)
                                             : -rv_clip_len(rq, rp, j->clip_start, j->clip_end))
                                 : (float)(rq - rp);
            G.delta[k][i] = j->correct ? d : 0.0f;
        }

    /* Gather first, in a loop that does nothing else, so that many loads are in flight; points
     * outside the padded box read cell 0 and are replaced by vacuum below. */
    const float *cf = (const float *)j->cells;
    float sv[3][8][RV_ROW], ov[4][RV_ROW];
    for (int k = 0; k < 3; k++) {
        int i = 0;
        for (; i + 8 <= cnt; i += 8) {
            const float *src[8];
            float *dst[8];
            for (int p = 0; p < 8; p++) src[p] = cf + G.idx[k][i + p];
            for (int ch = 0; ch < 8; ch++) dst[ch] = &sv[k][ch][i];
            rv_transpose8(src, dst);
        }
        for (; i < cnt; i++) {
            const float *q = cf + G.idx[k][i];
            for (int ch = 0; ch < 8; ch++) sv[k][ch][i] = q[ch];
        }
    }
    for (int i = 0; i < cnt; i++) {
        const float *q = cf + G.own[i];
        for (int ch = 0; ch < 4; ch++) ov[ch][i] = q[4 + ch];
    }
    /* stencil values shifted to the crossing point's distance; exp only where a chunk needs it */
    int thick = 0;
    for (int k = 0; k < 3; k++)
        for (int i = 0; i < cnt; i++)
            thick |= (G.valid[k][i] > 0.0f) & (fabsf(sv[k][4][i] * G.delta[k][i]) >= 0.25f);
    if (thick) shift_stencils(sv, G.valid, G.delta, cnt, 1);
    else shift_stencils(sv, G.valid, G.delta, cnt, 0);
    /* blend as v0 + w1 (v1 - v0) + w2 (v2 - v0): equal inputs give that value exactly; then the
     * step from the crossing point to the voxel through the trapezoid medium */
    float lin[8][RV_ROW], res[4][RV_ROW];
    for (int i = 0; i < cnt; i++) {
        float w1 = G.wt1[i], w2 = G.wt2[i], w0 = 1.0f - w1 - w2;
        w0 = w0 > 0.0f ? w0 : 0.0f;
        /* (channels written out: loops over them keep the compiler from vectorizing over i) */
#define RV_LERP(ch) sv[0][ch][i] + w1 * (sv[1][ch][i] - sv[0][ch][i]) + w2 * (sv[2][ch][i] - sv[0][ch][i])
        float v0 = RV_LERP(0), v1 = RV_LERP(1), v2 = RV_LERP(2), v3 = RV_LERP(3);
#undef RV_LERP
        lin[0][i] = v0 > 0.0f ? v0 : 0.0f;
        lin[1][i] = v1 > 0.0f ? v1 : 0.0f;
        lin[2][i] = v2 > 0.0f ? v2 : 0.0f;
        lin[3][i] = v3 > 0.0f ? v3 : 0.0f;
        /* the medium as a sum of non-negative terms (a lerp from a dense point with a weight near 1
         * cancels, and loses the ratio of emission to extinction, C = S (1 - t), to rounding) */
#define RV_SUM(ch) w0 * sv[0][ch][i] + w1 * sv[1][ch][i] + w2 * sv[2][ch][i]
        lin[4][i] = RV_SUM(4);
        lin[5][i] = RV_SUM(5);
        lin[6][i] = RV_SUM(6);
        lin[7][i] = RV_SUM(7);
#undef RV_SUM
    }
    rv_step_rows(cnt, lin, ov, G.dstep, res);
    float *cw = (float *)j->cells;
    for (int i = 0; i < cnt; i++) {
        float *o = cw + G.own[i];
        for (int ch = 0; ch < 4; ch++) o[ch] = res[ch][i];
    }
}

#if RV_ISA_LEVEL == 0
void rv_row_run(rv_job *j, const rv_row_ctx *c, long n, long y0, long y1, long zlo, long zhi)
{
    long dy[RV_ROW], dz[RV_ROW];
    int cnt = 0;
    long rem = n - labs(c->dx);
    /* z = +-(rem - |y|) must lie in [zlo, zhi]: only |y| in [ymin, ymax] can give a voxel */
    long zfar = zhi > -zlo ? zhi : -zlo;
    long ymin = rem - zfar > 0 ? rem - zfar : 0;
    long ymax = rem - (zlo > 0 ? zlo : 0);
    for (int part = 0; part < 2; part++) {
        /* y ascending: [-ymax, -ymin], then [ymin, ymax] (0 only once) */
        long ya = part == 0 ? -ymax : (ymin > 0 ? ymin : 1);
        long yb = part == 0 ? -ymin : ymax;
        if (ya < y0) ya = y0;
        if (yb > y1) yb = y1;
        for (long y = ya; y <= yb; y++) {
            long rz = rem - labs(y);
            if (rz <= zhi && rz >= zlo) {
                dy[cnt] = y;
                dz[cnt++] = rz;
                if (cnt == RV_ROW) { RV_PICK(row_chunk)(j, c, n, dy, dz, cnt); cnt = 0; }
            }
            if (rz > 0 && -rz >= zlo && -rz <= zhi) {
                dy[cnt] = y;
                dz[cnt++] = -rz;
                if (cnt == RV_ROW) { RV_PICK(row_chunk)(j, c, n, dy, dz, cnt); cnt = 0; }
            }
        }
    }
    if (cnt) RV_PICK(row_chunk)(j, c, n, dy, dz, cnt);
}
#endif
