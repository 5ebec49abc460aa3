/* 3x sub-grid shell update, one row of an octant's face array at a time.
 *
 * The same scheme as the batched general path (batch_add_sub + rv_batch_run in rv_persp.c), in
 * structure-of-arrays stages that vectorize: geometry in double, the point's own medium sampled
 * trilinearly at thirds of a voxel (eight corners gathered by 8x8 transposes), the stencil on the
 * previous shell's face array addressed relative to the point, then shifts, blend, limiter and
 * step in float.  Points whose stencil leaves their octant (on the planes through the eye, or
 * needing the cubic block unfolded across an octant edge) are handed back to the general path. */
#include <math.h>
#include <string.h>

#include "rv_row.h"
#include "rv_subrow.h"

RV_CLONES
static long sub_chunk(rv_job *j, const rv_subrow_ctx *c, const long *bs, int cnt, long *fb_b)
{
    const double *g = j->g;
    const double f0 = c->f[0], f1 = c->f[1], f2 = c->f[2];
    const double fs0 = c->fs[0], fs1 = c->fs[1], fs2 = c->fs[2];
    const long M = 3 * c->m, a = c->a;
    const double dm = (double)(c->m - 1), dn = (double)c->m, Mp = (double)(M - 3);
    const int cubic = j->interp == RV_CUBIC;
    const int32_t wb = (int32_t)c->wb;
    /* the stencil's first coordinate a + ra must lie in the face's range */
    const long ral = c->lo[0] - a, rah = c->hi[0] - a;
    const int32_t ra_lo = (int32_t)(ral < -1024 ? -1024 : ral), ra_hi = (int32_t)(rah > 1024 ? 1024 : rah);
    const int32_t cr = (int32_t)(c->hi[2] - c->lo[2]);

    double w0[RV_ROW], w1[RV_ROW], w2[RV_ROW], rv[RV_ROW], rp[RV_ROW], u0[RV_ROW], u1[RV_ROW];
    int32_t A[RV_ROW], B[RV_ROW], pidx[RV_ROW], bl[RV_ROW], bh[RV_ROW], cl[RV_ROW];
    float dstep[RV_ROW], dnf[RV_ROW], wt1[RV_ROW], wt2[RV_ROW], wa[4][RV_ROW], wb4[4][RV_ROW];
    double fA[RV_ROW], fB[RV_ROW];
    const long lo0 = c->lo[0], lo1 = c->lo[1], lo2 = c->lo[2], hi1 = c->hi[1], wbl = c->wb;
    const double rad0 = j->rad0;
    /* a zero coordinate takes the eye's side; another side than the face's: general path */
    const double x0 = fs0 * (double)a / 3.0 - f0;
    const double s0 = a != 0 ? fs0 : (f0 < 0.0 ? -1.0 : 1.0);
    const int other0 = s0 != fs0;
    const double ey1 = f1 < 0.0 ? -1.0 : 1.0, ey2 = f2 < 0.0 ? -1.0 : 1.0;
    const double da = (double)a;
    /* Every point the kernel keeps has its octant's signs (the others are redone by the general
     * path), so sum s f, the crossing's parameter and the first crossing coordinate are the row's. */
    const double sf = s0 * f0 + fs1 * f1 + fs2 * f2;
    const double lam = (dm - sf) / (dn - sf), inv = 1.0 / (dn - sf);
    double v0r = 3.0 * s0 * (f0 + lam * x0);
    v0r = v0r > 0.0 ? v0r : 0.0;
    for (int i = 0; i < cnt; i++) {
        /* (branch-free, no loop invariants in selects: this loop vectorizes) */
        long b = bs[i], cc = M - a - b;
        double U1 = (double)b, U2 = (double)cc;
        double x1 = fs1 * U1 / 3.0 - f1, x2 = fs2 * U2 / 3.0 - f2;
        double r = rv_len_g(g, x0, x1, x2);
        double v1 = 3.0 * fs1 * (f1 + lam * x1);
        v1 = v1 > 0.0 ? v1 : 0.0;
        double sc = v0r + v1 > Mp ? Mp / (v0r + v1) : 1.0;
        double v0 = v0r * sc;
        v1 *= sc;
        double fa = floor(v0), fb = floor(v1);
        fA[i] = fa;
        fB[i] = fb;
        w0[i] = x0;
        w1[i] = x1;
        w2[i] = x2;
        rv[i] = r;
        rp[i] = r - r * inv;
        u0[i] = v0 - fa;
        u1[i] = v1 - fb;
        /* relative to the point, clamped: beyond that only "outside the face" matters */
        double ar = fa - da, br = fb - U1;
        A[i] = (int32_t)(ar < -1024.0 ? -1024.0 : (ar > 1024.0 ? 1024.0 : ar));
        B[i] = (int32_t)(br < -1024.0 ? -1024.0 : (br > 1024.0 ? 1024.0 : br));
        pidx[i] = (int32_t)((a - lo0) * wbl + (b - lo1));
        bl[i] = (int32_t)(lo1 - b);
        bh[i] = (int32_t)(hi1 - b);
        cl[i] = (int32_t)(cc - lo2);
    }
    for (int i = 0; i < cnt; i++) c->cur_rad[bs[i] - lo1] = (float)(rv[i] - rad0);
    long nfb = 0;
    int32_t fbf[RV_ROW], anyfb = 0;
    const int zy = ey1 != fs1, zz = ey2 != fs2;
    for (int i = 0; i < cnt; i++) {
        long b = bs[i], cc = M - a - b;
        /* a zero coordinate on another side than the face's, the triangle's single-point edge, or
         * (cubic) a block not wholly in the octant */
        int other = other0 | ((b == 0) & zy) | ((cc == 0) & zz);
        int edge = fA[i] + fB[i] >= Mp;
        int out = cubic & ((fA[i] < 1.0) | (fB[i] < 1.0) | (Mp - fA[i] - fB[i] - 4.0 < 0.0));
        fbf[i] = other | edge | out;
        anyfb |= fbf[i];
    }
    if (anyfb)
        for (int i = 0; i < cnt; i++)
            if (fbf[i]) fb_b[nfb++] = bs[i];
    for (int i = 0; i < cnt; i++) {
        float al = (float)u0[i], be = (float)u1[i];
        float fd = al + be > 1.0f ? 1.0f : 0.0f;
        dnf[i] = fd;
        wt1[i] = al + fd * (1.0f - be - al);
        wt2[i] = be + fd * (1.0f - al - be);
    }
    if (!j->clipped)
        for (int i = 0; i < cnt; i++) dstep[i] = (float)(rv[i] - rp[i]);
    else
        for (int i = 0; i < cnt; i++) dstep[i] = rv_clip_len(rp[i], rv[i], j->clip_start, j->clip_end);
    if (cubic)
        for (int i = 0; i < cnt; i++) {
            float al = (float)u0[i], be = (float)u1[i];
            float a2 = al * al, a3 = a2 * al, b2 = be * be, b3 = b2 * be;
            /* rv_cubic_weights, written out so that the loop vectorizes */
            wa[0][i] = 0.5f * (-a3 + 2.0f * a2 - al);
            wa[1][i] = 0.5f * (3.0f * a3 - 5.0f * a2 + 2.0f);
            wa[2][i] = 0.5f * (-3.0f * a3 + 4.0f * a2 + al);
            wa[3][i] = 0.5f * (a3 - a2);
            wb4[0][i] = 0.5f * (-b3 + 2.0f * b2 - be);
            wb4[1][i] = 0.5f * (3.0f * b3 - 5.0f * b2 + 2.0f);
            wb4[2][i] = 0.5f * (-3.0f * b3 + 4.0f * b2 + be);
            wb4[3][i] = 0.5f * (b3 - b2);
        }

    /* the point's own medium: trilinear at thirds of a voxel, zero outside the padded box */
    const int32_t py = j->py, pz = j->pz;
    const int32_t nx3 = 3 * j->nx, ny3 = 3 * j->ny, nz3 = 3 * j->nz;
    const int32_t xa = (int32_t)(3 * c->e0[0] + c->fs[0] * a);
    /* floor(x3 / 3) as floorf(x3 * 0.33333334f): the factor is rounded up, so multiples of 3
     * stay exact (|x3| < 2^22) */
    int32_t qx = (int32_t)floorf((float)xa * 0.33333334f);
    int32_t rx = xa - 3 * qx;
    const float wx = rx == 0 ? 1.0f : (rx == 1 ? 2.0f / 3.0f : 1.0f / 3.0f);
    const int insx = xa > -3 && xa < nx3;
    const int32_t pyz = py * pz;
    int32_t cbase[RV_ROW];
    float wy[RV_ROW], wz[RV_ROW], ins[RV_ROW];
    const int32_t y3a = (int32_t)(3 * c->e0[1] + c->fs[1] * bs[0]);
    const int32_t z3a = (int32_t)(3 * c->e0[2] + c->fs[2] * (M - a - bs[0]));
    for (int i = 0; i < cnt; i++) {
        /* consecutive b: y3 steps by fs[1], z3 by -fs[2] */
        int32_t st = (int32_t)(bs[i] - bs[0]);
        int32_t y3 = y3a + c->fs[1] * st, z3 = z3a - c->fs[2] * st;
        int32_t qy = (int32_t)floorf((float)y3 * 0.33333334f), qz = (int32_t)floorf((float)z3 * 0.33333334f);
        int32_t ry = y3 - 3 * qy, rz = z3 - 3 * qz;
        wy[i] = ry == 0 ? 1.0f : (ry == 1 ? 2.0f / 3.0f : 1.0f / 3.0f);
        wz[i] = rz == 0 ? 1.0f : (rz == 1 ? 2.0f / 3.0f : 1.0f / 3.0f);
        int in = insx & (y3 > -3) & (y3 < ny3) & (z3 > -3) & (z3 < nz3);
        ins[i] = in ? 1.0f : 0.0f;
        cbase[i] = in ? (((qx + 1) * py + (qy + 1)) * pz + (qz + 1)) * 4 : 0;
    }
    int32_t cidx[8][RV_ROW];
    float cw[8][RV_ROW];
    /* on a voxel plane (x3 a multiple of 3) the far corners have weight 0: four corners do */
    const int ncorner = rx == 0 ? 4 : 8;
    for (int k = 0; k < ncorner; k++) {
        int dx = k >> 2, dy = (k >> 1) & 1, dz = k & 1;
        int32_t off = (dx * pyz + dy * pz + dz) * 4;
        float fx = dx ? 1.0f - wx : wx;
        for (int i = 0; i < cnt; i++) {
            float w = fx * (dy ? 1.0f - wy[i] : wy[i]) * (dz ? 1.0f - wz[i] : wz[i]);
            cw[k][i] = ins[i] > 0.0f ? w : 0.0f;
            cidx[k][i] = ins[i] > 0.0f ? cbase[i] + off : 0;
        }
    }
    float om[4][RV_ROW];
    memset(om, 0, sizeof om);
    {
        /* the medium alone, 4 floats per voxel (rv_job.med), summed in registers eight points
         * at a time */
        const float *cf = j->med;
        int i = 0;
        for (; i + 8 <= cnt; i += 8) {
            rv_v8 acc[4] = {{0}, {0}, {0}, {0}};
            for (int k = 0; k < ncorner; k++) {
                const float *src[8];
                for (int p = 0; p < 8; p++) src[p] = cf + cidx[k][i + p];
                rv_v8 v[4], w;
                rv_transpose4x8v(src, v);
                memcpy(&w, &cw[k][i], sizeof w);
                for (int ch = 0; ch < 4; ch++) acc[ch] += w * v[ch];
            }
            for (int ch = 0; ch < 4; ch++) memcpy(&om[ch][i], &acc[ch], sizeof acc[ch]);
        }
        for (; i < cnt; i++)
            for (int k = 0; k < ncorner; k++)
                for (int ch = 0; ch < 4; ch++) om[ch][i] += cw[k][i] * cf[cidx[k][i] + ch];
    }

    /* one stencil point (ra, rb) of every point, relative: index in the previous face array, and
     * its shift; a point outside the face's ranges is vacuum */
    const float *pf = (const float *)c->prev;
    const int clipped = j->clipped;
    const float corr = j->correct ? 1.0f : 0.0f;
    const double cs = j->clip_start, ce = j->clip_end;
    int32_t idx[RV_ROW];
    float delta[RV_ROW], valid[RV_ROW];
    /* Unclipped, the shift rq - rp = (rv - rp) + (rq - rv) is computed in float as
     * rq - rv = num / (rv (1 + rq / rv)), num = 2 w.G.o + o.G.o with o the stencil point's offset
     * from the point w: no cancellation and no double square root per stencil point.  o is linear
     * in the stencil's (ra, rb), o = ra ea + rb eb + oc, so num is a quadratic in them. */
    float n0[RV_ROW], na[RV_ROW], nb[RV_ROW], irv2[RV_ROW], rvf[RV_ROW], dsf[RV_ROW];
    const double ea[3] = {fs0 / 3.0, 0.0, -fs2 / 3.0}, eb[3] = {0.0, fs1 / 3.0, -fs2 / 3.0}, oc[3] = {0.0, 0.0, -fs2};
    double Gea[3], Geb[3], Goc[3];
    for (int r = 0; r < 3; r++) {
        Gea[r] = g[3 * r] * ea[0] + g[3 * r + 1] * ea[1] + g[3 * r + 2] * ea[2];
        Geb[r] = g[3 * r] * eb[0] + g[3 * r + 1] * eb[1] + g[3 * r + 2] * eb[2];
        Goc[r] = g[3 * r] * oc[0] + g[3 * r + 1] * oc[1] + g[3 * r + 2] * oc[2];
    }
    const float naa = (float)(ea[0] * Gea[0] + ea[1] * Gea[1] + ea[2] * Gea[2]);
    const float nab = (float)(2.0 * (ea[0] * Geb[0] + ea[1] * Geb[1] + ea[2] * Geb[2]));
    const float nbb = (float)(eb[0] * Geb[0] + eb[1] * Geb[1] + eb[2] * Geb[2]);
    const double eoa = 2.0 * (ea[0] * Goc[0] + ea[1] * Goc[1] + ea[2] * Goc[2]);
    const double eob = 2.0 * (eb[0] * Goc[0] + eb[1] * Goc[1] + eb[2] * Goc[2]);
    const double ooc = oc[0] * Goc[0] + oc[1] * Goc[1] + oc[2] * Goc[2];
    int allv = 1;
    for (int i = 0; i < cnt; i++) {
        /* G w . v = w . G v (G symmetric) */
        double wa_ = w0[i] * Gea[0] + w1[i] * Gea[1] + w2[i] * Gea[2];
        double wb_ = w0[i] * Geb[0] + w1[i] * Geb[1] + w2[i] * Geb[2];
        double wo_ = w0[i] * Goc[0] + w1[i] * Goc[1] + w2[i] * Goc[2];
        n0[i] = (float)(2.0 * wo_ + ooc);
        na[i] = (float)(2.0 * wa_ + eoa);
        nb[i] = (float)(2.0 * wb_ + eob);
        float rf = (float)rv[i];
        irv2[i] = 1.0f / (rf * rf);      /* 0 beyond 1e19 voxels: the shift is then linear in num */
        rvf[i] = (float)rv[i];
        dsf[i] = (float)(rv[i] - rp[i]);
        /* the whole 4x4 block (which holds the triangle) inside the face's ranges */
        int32_t s2 = A[i] + B[i];
        allv &= (A[i] - 1 >= ra_lo) & (A[i] + 2 <= ra_hi) & (B[i] - 1 >= bl[i]) & (B[i] + 2 <= bh[i]) &
                (cl[i] - 7 - s2 >= 0) & (cl[i] - 1 - s2 <= cr);
    }
    const float *vmask = allv ? NULL : valid;
#define RV_SUBPOINT(RA, RB)                                                                                   \
    if (!allv)                                                                                                \
        for (int i = 0; i < cnt; i++) {                                                                       \
            int32_t ra = (RA), rb = (RB), rc = -3 - ra - rb;                                                  \
            int32_t cq = cl[i] + rc;                                                                          \
            int in = (ra >= ra_lo) & (ra <= ra_hi) & (rb >= bl[i]) & (rb <= bh[i]) & (cq >= 0) & (cq <= cr);   \
            valid[i] = in ? 1.0f : 0.0f;                                                                      \
            idx[i] = in ? (pidx[i] + ra * wb + rb) * 8 : 0;                                                   \
        }                                                                                                     \
    else                                                                                                      \
        for (int i = 0; i < cnt; i++) {                                                                       \
            int32_t ra = (RA), rb = (RB);                                                                     \
            idx[i] = (pidx[i] + ra * wb + rb) * 8;                                                            \
        }                                                                                                     \
    if (!clipped)                                                                                             \
        for (int i = 0; i < cnt; i++) {                                                                       \
            float ra = (float)(RA), rb = (float)(RB);                                                         \
            float num = n0[i] + ra * (na[i] + naa * ra + nab * rb) + rb * (nb[i] + nbb * rb);                \
            float q = 1.0f + num * irv2[i];                                                                   \
            float sq = sqrtf(q > 0.0f ? q : 0.0f);                                                            \
            delta[i] = corr * (dsf[i] + num / (rvf[i] * (1.0f + sq)));                                        \
        }                                                                                                     \
    else                                                                                                      \
        for (int i = 0; i < cnt; i++) {                                                                       \
            int32_t ra = (RA), rb = (RB), rc = -3 - ra - rb;                                                  \
            double rq = rv_len_g(g, w0[i] + fs0 * ra * (1.0 / 3.0), w1[i] + fs1 * rb * (1.0 / 3.0),            \
                                 w2[i] + fs2 * rc * (1.0 / 3.0));                                             \
            delta[i] = corr * (rq >= rp[i] ? rv_clip_len(rp[i], rq, cs, ce) : -rv_clip_len(rq, rp[i], cs, ce)); \
        }

    /* the linear triangle: up (A, B), (A+1, B), (A, B+1); down (A+1, B+1), (A+1, B), (A, B+1).
     * Cubic gathers the block's central 2x2 first, which holds both halves. */
    float p[4][8][RV_ROW], lin[8][RV_ROW], lo[4][RV_ROW], hi[4][RV_ROW];
    if (cubic) {
        for (int q = 0; q < 4; q++) {
            int ia = q & 1, ib = q >> 1;
            RV_SUBPOINT(A[i] + ia, B[i] + ib)
            rv_gather_shift(pf, idx, vmask, delta, cnt, p[q]);
        }
    } else {
        RV_SUBPOINT(A[i] + (int32_t)dnf[i], B[i] + (int32_t)dnf[i])
        rv_gather_shift(pf, idx, vmask, delta, cnt, p[0]);
        RV_SUBPOINT(A[i] + 1, B[i])
        rv_gather_shift(pf, idx, vmask, delta, cnt, p[1]);
        RV_SUBPOINT(A[i], B[i] + 1)
        rv_gather_shift(pf, idx, vmask, delta, cnt, p[2]);
    }
    /* v0 + w1 (v1 - v0) + w2 (v2 - v0): equal inputs give that value exactly */
    for (int ch = 0; ch < 8; ch++)
        for (int i = 0; i < cnt; i++) {
            float v0 = cubic && dnf[i] > 0.0f ? p[3][ch][i] : p[0][ch][i];
            float w0 = 1.0f - wt1[i] - wt2[i];
            /* the medium as a sum of non-negative terms (see cubic_chunk in rv_row.c) */
            float x = ch < 4 ? v0 + wt1[i] * (p[1][ch][i] - v0) + wt2[i] * (p[2][ch][i] - v0)
                             : (w0 > 0.0f ? w0 : 0.0f) * v0 + wt1[i] * p[1][ch][i] + wt2[i] * p[2][ch][i];
            lin[ch][i] = x > 0.0f ? x : 0.0f;
        }
    if (cubic) {
        for (int ch = 0; ch < 4; ch++)
            for (int i = 0; i < cnt; i++) {
                float v0 = dnf[i] > 0.0f ? p[3][ch][i] : p[0][ch][i], x = p[1][ch][i], y = p[2][ch][i];
                float l = x < y ? x : y, h = x > y ? x : y;
                lo[ch][i] = v0 < l ? v0 : l;
                hi[ch][i] = v0 > h ? v0 : h;
            }
        /* the 4x4 block, relative to the linear value: values close together lose less to rounding */
        float cub[4][RV_ROW], v[8][RV_ROW];
        memset(cub, 0, sizeof cub);
        for (int ia = 0; ia < 4; ia++)
            for (int ib = 0; ib < 4; ib++) {
                float (*pv)[RV_ROW];
                if (ia >= 1 && ia <= 2 && ib >= 1 && ib <= 2) {
                    pv = p[(ia - 1) + 2 * (ib - 1)];
                } else {
                    RV_SUBPOINT(A[i] - 1 + ia, B[i] - 1 + ib)
                    rv_gather_shift(pf, idx, vmask, delta, cnt, v);
                    pv = v;
                }
                float wq[RV_ROW];
                for (int i = 0; i < cnt; i++) wq[i] = wa[ia][i] * wb4[ib][i];
                for (int ch = 0; ch < 4; ch++)
                    for (int i = 0; i < cnt; i++) cub[ch][i] += wq[i] * (pv[ch][i] - lin[ch][i]);
            }
        rv_limit_rows(cnt, lin, cub, lo, hi, NULL);
    }
#undef RV_SUBPOINT

    /* the step from the crossing point to the point through the trapezoid medium */
    float res[4][RV_ROW];
    rv_step_rows(cnt, lin, om, dstep, res);
    int i = 0;
    for (; i + 8 <= cnt; i += 8) {
        /* channel rows into eight cells: the same transpose, the other way */
        const float *src[8] = {&res[0][i], &res[1][i], &res[2][i], &res[3][i], &om[0][i], &om[1][i], &om[2][i],
                               &om[3][i]};
        float *dst[8];
        for (int p = 0; p < 8; p++) dst[p] = (float *)&c->cur[bs[i + p] - c->lo[1]];
        rv_transpose8(src, dst);
    }
    for (; i < cnt; i++) {
        rv_cell *o = &c->cur[bs[i] - c->lo[1]];
        o->c[0] = res[0][i];
        o->c[1] = res[1][i];
        o->c[2] = res[2][i];
        o->t = res[3][i];
        o->phi = om[0][i];
        o->psi[0] = om[1][i];
        o->psi[1] = om[2][i];
        o->psi[2] = om[3][i];
    }
    return nfb;
}

long rv_subrow_run(rv_job *j, const rv_subrow_ctx *c, long b0, long b1, long *fb_b)
{
    long bs[RV_ROW], nfb = 0;
    const long M = 3 * c->m, a = c->a;
    for (long b = b0; b <= b1;) {
        int cnt = 0;
        for (; b <= b1 && cnt < RV_ROW; b++) bs[cnt++] = b;
        nfb += sub_chunk(j, c, bs, cnt, fb_b + nfb);
        /* voxels: written once, from the octant that owns them (+ on zero axes); in a row with a
         * a multiple of 3, every third b is one, and then so is c = 3 m - a - b */
        if (a % 3 || (a == 0 && c->fs[0] < 0)) continue;
        for (int i = (int)(((-bs[0]) % 3 + 3) % 3); i < cnt; i += 3) {
            long bb = bs[i], cc = M - a - bb;
            if ((bb == 0 && c->fs[1] < 0) || (cc == 0 && c->fs[2] < 0)) continue;
            long x = c->e0[0] + c->fs[0] * a / 3, y = c->e0[1] + c->fs[1] * bb / 3, z = c->e0[2] + c->fs[2] * cc / 3;
            if (x < 0 || y < 0 || z < 0 || x >= j->nx || y >= j->ny || z >= j->nz) continue;
            size_t v = ((size_t)x * j->ny + y) * j->nz + z;
            const rv_cell *o = &c->cur[bb - c->lo[1]];
            memcpy(&j->out_c[3 * v], o->c, 3 * sizeof(float));
            j->out_t[v] = o->t;
        }
    }
    return nfb;
}
