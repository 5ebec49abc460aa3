/* Stencils of shell rows in channel planes, eight points of a row at a time in vector registers
 * (rv_subrow.c, rv_cubic.c).  A row of the previous shell is stored as RV_SOA_PLANES planes (C, t,
 * medium, distance from the eye minus rad0) of cs floats, one column per lattice point, so that the
 * stencil point (ia, ib) of eight neighbouring points is one load per plane: rows[rr + ia] + cb + ib
 * (kind 1), the same with one column back from where the crossing points fell a lattice step
 * behind (kind 2), or point by point (kind 0). */
#ifndef RV_GROUP_H
#define RV_GROUP_H

#include <stdint.h>
#include <string.h>

#include "rv_row.h"

#define RV_SOA_PLANES 9

#define RV_SEL8(m, a, b) ((rv_v8)(((rv_i8)(a) & (m)) | ((rv_i8)(b) & ~(m))))
#define RV_MAX0(x) ((rv_v8)((rv_i8)(x) & ((x) > 0.0f)))    /* x > 0 ? x : 0, NaN to 0 */

/* Column col of a row's planes: a lattice point's cell (C, t, medium) and distance, or vacuum
 * (cell NULL). */
static inline void plane_column(float *row0, long cs, long col, const rv_cell *cell, float rad)
{
    if (!cell) {
        for (int ch = 0; ch < RV_SOA_PLANES; ch++) row0[ch * cs + col] = ch == 3 ? 1.0f : 0.0f;
        return;
    }
    const float *f = (const float *)cell;
    for (int ch = 0; ch < 8; ch++) row0[ch * cs + col] = f[ch];
    row0[8 * cs + col] = rad;
}

/* The kind of each group of eight points (uni[i / 8], for cnt8 points): 1 where their blocks are
 * in one row at neighbouring columns, 2 where also one column back from some point on, the last
 * among them (never before the planes' first column), 0 otherwise. */
static inline int rv_all8(rv_i8 m)
{
    uint64_t w[4];
    memcpy(w, &m, sizeof w);
    return (w[0] & w[1] & w[2] & w[3]) == ~(uint64_t)0;
}

static inline void group_kinds(const int32_t *rr, const int32_t *cb, int cnt8, unsigned char *uni)
{
    const rv_i8 lane = {0, 1, 2, 3, 4, 5, 6, 7};
    for (int i = 0; i + 8 <= cnt8; i += 8) {
        rv_i8 c, r;
        memcpy(&c, &cb[i], sizeof c);
        memcpy(&r, &rr[i], sizeof r);
        const rv_i8 d = c - cb[i] - lane;
        int row = rv_all8(r == rr[i]), next = rv_all8(d == 0), back = rv_all8((d == 0) | (d == -1)) && d[7] == -1;
        back &= cb[i] > -RV_SOA_PAD;
        uni[i >> 3] = (unsigned char)(!row ? 0 : (next ? 1 : (back ? 2 : 0)));
    }
}

/* The cubic block's weights for fractions fa, fb into w[4 ia + ib][i], without the corners unless
 * corners (rv_cubic_block_weights, written out so that the callers' loops over i vectorize). */
RV_AI void cubic_weights_at(float fa, float fb, int corners, float w[16][RV_ROW], int i)
{
    float ca[4], cb[4];
    float a2 = fa * fa, a3 = a2 * fa, b2 = fb * fb, b3 = b2 * fb;
    ca[0] = 0.5f * (-a3 + 2.0f * a2 - fa);
    ca[1] = 0.5f * (3.0f * a3 - 5.0f * a2 + 2.0f);
    ca[2] = 0.5f * (-3.0f * a3 + 4.0f * a2 + fa);
    ca[3] = 0.5f * (a3 - a2);
    cb[0] = 0.5f * (-b3 + 2.0f * b2 - fb);
    cb[1] = 0.5f * (3.0f * b3 - 5.0f * b2 + 2.0f);
    cb[2] = 0.5f * (-3.0f * b3 + 4.0f * b2 + fb);
    cb[3] = 0.5f * (b3 - b2);
    const float la[4] = {0.0f, 1.0f - fa, fa, 0.0f}, lb[4] = {0.0f, 1.0f - fb, fb, 0.0f};
    for (int ia = 0; ia < 4; ia++)
        for (int ib = 0; ib < 4; ib++)
            if (corners) w[4 * ia + ib][i] = ca[ia] * cb[ib];
            else if (!rv_cubic_corner(ia, ib)) w[4 * ia + ib][i] = ca[ia] * lb[ib] + la[ia] * (cb[ib] - lb[ib]);
}

/* Stencil point (ia, ib) of the 4x4 blocks of eight points (from i0), all planes: neighbouring
 * columns of one row (kind 1); the same but one column back where back is set, after the
 * crossing points fell behind by a lattice step (kind 2); point by point (kind 0). */
RV_AI void load8(const float *const *rows, long cs, const int32_t *rr, const int32_t *cb, int i0, int kind,
                 const rv_i8 *back, int ia, int ib, rv_v8 v[RV_SOA_PLANES])
{
    const float *src = rows[rr[i0] + ia] + cb[i0] + ib;
    /* (unrolled: GCC otherwise keeps v in memory, copies the planes in 16-byte halves, and each
     * 32-byte read of them stalls on store forwarding: cubic 27%, sub-grid 13-29% slower) */
    if (kind == 1) {
#pragma GCC unroll 16
        for (int ch = 0; ch < RV_SOA_PLANES; ch++) memcpy(&v[ch], src + ch * cs, sizeof v[ch]);
    } else if (kind == 2) {
        /* one load from a column back, its lanes moved (back[p]: p, or p + 1 for the points
         * that did not fall back; the last one did), not two loads and a select */
#pragma GCC unroll 16
        for (int ch = 0; ch < RV_SOA_PLANES; ch++) {
            rv_v8 y;
            memcpy(&y, src + ch * cs - 1, sizeof y);
            v[ch] = rv_permute8(y, *back);
        }
    } else {
        float tile[RV_SOA_PLANES][8];
        for (int p = 0; p < 8; p++) {
            const float *sp = rows[rr[i0 + p] + ia] + cb[i0 + p] + ib;
            for (int ch = 0; ch < RV_SOA_PLANES; ch++) tile[ch][p] = sp[ch * cs];
        }
        for (int ch = 0; ch < RV_SOA_PLANES; ch++) memcpy(&v[ch], tile[ch], sizeof v[ch]);
    }
}

/* Stencil planes v shifted by d to the crossing point's distance, through the stencil point's
 * own medium (C - t d e psi, t e^(phi d), e = (e^(phi d) - 1) / (phi d)): the shifted (C, t) into s.  Thin media take the series alone
 * (exact 0), and flag in *big the lanes that needed exp (the caller then redoes the group with
 * exact 1, which gives the same for the others). */
RV_AI void shift8(const rv_v8 v[RV_SOA_PLANES], const rv_v8 *dp, rv_v8 s[4], int exact, rv_i8 *big)
{
    const rv_v8 d = *dp;
    rv_v8 x = v[4] * d, e, gg;
    if (exact) {
        for (int p = 0; p < 8; p++) {
            float ep, gp;
            rv_expm1_div(x[p], &ep, &gp);
            e[p] = ep;
            gg[p] = gp;
        }
    } else {
        /* |x| >= 0.25 */
        *big |= ((rv_i8)x & 0x7fffffff) >= 0x3e800000;
        e = 1.0f + x * (0.5f + x * (1.0f / 6 + x * (1.0f / 24 + x * (1.0f / 120 + x * (1.0f / 720 +
            x * (1.0f / 5040))))));
        gg = 1.0f + x * e;
    }
    rv_v8 k2 = v[3] * d * e, ts = v[3] * gg;
    const rv_v8 one = {1, 1, 1, 1, 1, 1, 1, 1}, fmax = one * FLT_MAX;
    for (int ch = 0; ch < 3; ch++) {
        rv_v8 a = v[ch] - k2 * v[5 + ch];
        a = RV_SEL8(a < fmax, a, fmax);
        s[ch] = RV_MAX0(a);
    }
    s[3] = RV_SEL8(ts > one, one, ts);
}

/* The shifts of stencil point k = 4 ia + ib (planes v) of the eight points from i0, to their
 * crossing points' distances r0: from the distances the previous shell stored (plane 8), unless a
 * clipped view gives them (dclip). */
RV_AI void shift_of(const rv_v8 v[RV_SOA_PLANES], int k, float dclip[16][RV_ROW], int i0, float corr,
                    const rv_v8 *r0, rv_v8 *d)
{
    if (dclip) memcpy(d, &dclip[k][i0], sizeof *d);
    else *d = corr * (v[8] - *r0);
}

/* Eight points (from i0) of a row, from their stencils to the interpolated (C, t) and medium at
 * their crossing points (lin[0-3], lin[4-7]); cubic: the block's sixteen points (corners) or
 * twelve (rv_cubic_block_weights) relative to the linear value, limited to the triangle's range by one
 * blend factor for all four channels, except where nocub (if given) is set.  All in registers.
 * Returns whether a lane needed exp (exact 0): the caller then redoes the group with exact 1. */
RV_AI int stencil_group(const float *const *rows, long cs, int i0, const int32_t *rr, const int32_t *cb, int kind,
                        int cubic, int corners, int exact, const float *dnf, const float *wt1, const float *wt2,
                        float w16[16][RV_ROW], const float *rpo, float corr,
                        float dclip[16][RV_ROW], const int32_t *nocub, float lin[8][RV_ROW])
{
    rv_i8 big = {0};
    rv_i8 back = {0};
    if (kind == 2) {
        memcpy(&back, &cb[i0], sizeof back);
        const rv_i8 lane = {0, 1, 2, 3, 4, 5, 6, 7};
        back = lane + 1 + (back != cb[i0] + lane);
    }
    rv_v8 r0, dn, w1, w2, v[RV_SOA_PLANES];
    memcpy(&r0, &rpo[i0], sizeof r0);
    memcpy(&dn, &dnf[i0], sizeof dn);
    memcpy(&w1, &wt1[i0], sizeof w1);
    memcpy(&w2, &wt2[i0], sizeof w2);
    const rv_i8 down = dn > 0.0f;
    /* the triangle: up (A, B), (A+1, B), (A, B+1); down (A+1, B+1), (A+1, B), (A, B+1), as
     * blocks (1, 1) or (2, 2), (2, 1), (1, 2); cubic shifts the central 2x2, which holds both */
    /* S: shifted (C, t) of blocks (1, 1), (2, 1), (1, 2), (2, 2); V0, Md[0]: the triangle's first
     * point's, Md[1], Md[2]: the other two's medium */
    rv_v8 S[4][4], Md[4][4], V0[4], d, d3;
    if (cubic) {
        for (int q = 0; q < 4; q++) {
            int ia = 1 + (q & 1), ib = 1 + (q >> 1);
            load8(rows, cs, rr, cb, i0, kind, &back, ia, ib, v);
            shift_of(v, 4 * ia + ib, dclip, i0, corr, &r0, &d);
            shift8(v, &d, S[q], exact, &big);
            for (int ch = 0; ch < 4; ch++) Md[q][ch] = v[4 + ch];
        }
        for (int ch = 0; ch < 4; ch++) {
            V0[ch] = RV_SEL8(down, S[3][ch], S[0][ch]);
            Md[0][ch] = RV_SEL8(down, Md[3][ch], Md[0][ch]);
        }
    } else {
        /* (the triangles of a group mostly point one way: then one of the two blocks is read) */
        uint64_t dw[4], uw[4];
        const rv_i8 up = ~down;
        memcpy(dw, &down, sizeof dw);
        memcpy(uw, &up, sizeof uw);
        if ((dw[0] | dw[1] | dw[2] | dw[3]) == 0) {
            load8(rows, cs, rr, cb, i0, kind, &back, 1, 1, v);
            shift_of(v, 5, dclip, i0, corr, &r0, &d);
        } else if ((uw[0] | uw[1] | uw[2] | uw[3]) == 0) {
            load8(rows, cs, rr, cb, i0, kind, &back, 2, 2, v);
            shift_of(v, 10, dclip, i0, corr, &r0, &d);
        } else {
            rv_v8 u[RV_SOA_PLANES];
            load8(rows, cs, rr, cb, i0, kind, &back, 1, 1, v);
            load8(rows, cs, rr, cb, i0, kind, &back, 2, 2, u);
            for (int ch = 0; ch < RV_SOA_PLANES; ch++) v[ch] = RV_SEL8(down, u[ch], v[ch]);
            shift_of(v, 5, dclip, i0, corr, &r0, &d);
            shift_of(v, 10, dclip, i0, corr, &r0, &d3);
            d = RV_SEL8(down, d3, d);
        }
        shift8(v, &d, V0, exact, &big);
        for (int ch = 0; ch < 4; ch++) Md[0][ch] = v[4 + ch];
        load8(rows, cs, rr, cb, i0, kind, &back, 2, 1, v);
        shift_of(v, 9, dclip, i0, corr, &r0, &d);
        shift8(v, &d, S[1], exact, &big);
        for (int ch = 0; ch < 4; ch++) Md[1][ch] = v[4 + ch];
        load8(rows, cs, rr, cb, i0, kind, &back, 1, 2, v);
        shift_of(v, 6, dclip, i0, corr, &r0, &d);
        shift8(v, &d, S[2], exact, &big);
        for (int ch = 0; ch < 4; ch++) Md[2][ch] = v[4 + ch];
    }
    /* v0 + w1 (v1 - v0) + w2 (v2 - v0): equal inputs give that value exactly; the medium as a
     * sum of non-negative terms (see row_chunk in rv_row.c) */
    rv_v8 L[4], w0 = 1.0f - w1 - w2;
    w0 = RV_MAX0(w0);
    for (int ch = 0; ch < 4; ch++) {
        rv_v8 x = V0[ch] + w1 * (S[1][ch] - V0[ch]) + w2 * (S[2][ch] - V0[ch]);
        L[ch] = RV_MAX0(x);
        rv_v8 m = w0 * Md[0][ch] + w1 * Md[1][ch] + w2 * Md[2][ch];
        m = RV_MAX0(m);
        memcpy(&lin[4 + ch][i0], &m, sizeof m);
    }
    uint64_t bw[4];
    if (!cubic) {
        for (int ch = 0; ch < 4; ch++) memcpy(&lin[ch][i0], &L[ch], sizeof L[ch]);
        memcpy(bw, &big, sizeof bw);
        return (bw[0] | bw[1] | bw[2] | bw[3]) != 0;
    }
    rv_v8 lo[4], hi[4], acc[4] = {{0}, {0}, {0}, {0}};
    for (int ch = 0; ch < 4; ch++) {
        rv_v8 x = S[1][ch], y = S[2][ch], v0 = V0[ch];
        rv_v8 l = RV_SEL8(x < y, x, y), h = RV_SEL8(x > y, x, y);
        lo[ch] = RV_SEL8(v0 < l, v0, l);
        hi[ch] = RV_SEL8(v0 > h, v0, h);
    }
    /* the block's points, relative to the linear value: values close together lose less to
     * rounding (in this order: the sums round the same as ever); kept a loop, which runs 5-10%
     * faster than GCC's unrolled copies of it */
#pragma GCC unroll 1
    for (int k = 0; k < 16; k++) {
        const int ia = k >> 2, ib = k & 3;
        if (!corners && rv_cubic_corner(ia, ib)) continue;
        rv_v8 w, s[4];
        memcpy(&w, &w16[k][i0], sizeof w);
        if (k == 5 || k == 6 || k == 9 || k == 10) {
            const int q = (ia - 1) + 2 * (ib - 1);
            for (int ch = 0; ch < 4; ch++) acc[ch] += w * (S[q][ch] - L[ch]);
            continue;
        }
        load8(rows, cs, rr, cb, i0, kind, &back, ia, ib, v);
        shift_of(v, k, dclip, i0, corr, &r0, &d);
        shift8(v, &d, s, exact, &big);
        for (int ch = 0; ch < 4; ch++) acc[ch] += w * (s[ch] - L[ch]);
    }
    /* the limiter: one blend factor towards the cubic value for all four channels */
    const rv_v8 one = {1, 1, 1, 1, 1, 1, 1, 1};
    rv_v8 th = one;
    for (int ch = 0; ch < 4; ch++) {
        rv_v8 d = acc[ch], cv = L[ch] + d;
        rv_i8 pos = d > 0.0f, neg = d < 0.0f;
        rv_v8 ds = RV_SEL8(pos | neg, d, one);
        rv_v8 bound = RV_SEL8(pos, hi[ch], lo[ch]);
        rv_v8 f = (bound - L[ch]) / ds;
        rv_i8 over = (pos & (cv > hi[ch])) | (neg & (cv < lo[ch]));
        rv_v8 a = RV_SEL8(over, f, one);
        th = RV_SEL8(a < th, a, th);
    }
    th = RV_MAX0(th);
    rv_i8 keep = {0};
    if (nocub) {
        memcpy(&keep, &nocub[i0], sizeof keep);
        keep = keep != 0;
    }
    for (int ch = 0; ch < 4; ch++) {
        rv_v8 x = L[ch] + th * acc[ch];
        x = RV_SEL8(x < lo[ch], lo[ch], RV_SEL8(x > hi[ch], hi[ch], x));
        x = RV_SEL8(keep, L[ch], x);
        memcpy(&lin[ch][i0], &x, sizeof x);
    }
    memcpy(bw, &big, sizeof bw);
    return (bw[0] | bw[1] | bw[2] | bw[3]) != 0;
}

#endif
