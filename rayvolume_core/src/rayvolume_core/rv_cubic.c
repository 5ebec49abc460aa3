/* Cubic shell update of the voxel lattice in shell order, a row at a time: the 4x4 Catmull-Rom
 * block (rv_cubic_block_weights) of the shell lattice around the crossing point, eight voxels of an
 * octant's run of a row at a time (stencil_group in rv_group.h), from the previous shell's rows of
 * that octant gathered once into channel planes (lattice_row), the points across the octant's
 * edges unfolded into them; only the voxels whose crossing is on the octant's edge (single-point
 * stencil) go to the caller's general path.  Cubic's block leans one point outward of the voxel, so the slab order
 * of the linear kernel (rv_row.c, rv_slab.c) does not apply.  Built with 256-bit vectors
 * preferred (build_config.py): stencil_group works in eight-float registers, and wider loops reading
 * what it stored stall on store forwarding. */
#include <limits.h>
#include <stdlib.h>
#include <string.h>

#include "rv_group.h"
#include "rv_row.h"

#if RV_ISA_LEVEL == 0
int rv_lattice_soa_init(rv_lattice_soa *s, long width)
{
    /* columns from the octant's first b inside the padded box (width of them at most); room for
     * the pad before them, and after them for the pad, the last group's extra lanes and its block */
    s->cstride = (width + 2 * RV_SOA_PAD + 16 + 15) / 16 * 16;
    s->data = rv_alloc_lines((size_t)RV_LAT_SLOTS * RV_SOA_PLANES * s->cstride * sizeof(float));
    if (s->data) memset(s->data, 0, (size_t)RV_LAT_SLOTS * RV_SOA_PLANES * s->cstride * sizeof(float));
    for (int k = 0; k < RV_LAT_SLOTS; k++) {
        s->key_n[k] = LONG_MIN;
        s->key_a[k] = 0;
        s->key_o[k] = -1;
        s->got0[k] = 0;
        s->got1[k] = -1;
    }
    return s->data ? 0 : -1;
}

void rv_lattice_soa_free(rv_lattice_soa *s)
{
    rv_free_lines(s->data);
    s->data = NULL;
}
#endif

/* Columns col = b - borg, [b0, b1], of row a (octant signs s) of shell N as planes: the lattice
 * point (a, b, N - a - b), unfolded across an edge where one coordinate is negative; vacuum where
 * that fails or the point lies outside the padded box (as the general path decides). */
static void lattice_columns_general(const rv_job *j, const rv_row_ctx *c, const int s[3], long N, long a, long borg,
                                    long b0, long b1, float *row0, long cs)
{
    for (long col = b0; col <= b1; col++) {
        long b = col + borg;
        long p[3] = {a, b, N - a - b};
        int so[3] = {s[0], s[1], s[2]};
        int ok = rv_unfold(&p[0], &p[1], &p[2], so);
        long x = c->e0[0] + so[0] * p[0], y = c->e0[1] + so[1] * p[1], z = c->e0[2] + so[2] * p[2];
        ok = ok && rv_in_pad(j, x, y, z);
        size_t q = ok ? rv_idx(j, x, y, z) : 0;
        plane_column(row0, cs, col, ok ? &j->cells[q] : NULL, ok ? j->rad[q] : 0.0f);
    }
}

/* The same, the points inside the octant and the padded box (most of them) by transposes of
 * cells at a constant stride, the others by lattice_columns_general. */
static void lattice_columns(const rv_job *j, const rv_row_ctx *c, const int s[3], long N, long a, long borg, long b0,
                            long b1, float *row0, long cs)
{
    /* b in [0, N - a] with y = e0 + s1 b in [-1, ny] and z = e0 + s2 (N - a - b) in [-1, nz] */
    long lo = b0 + borg, hi = b1 + borg;
    const long x = c->e0[0] + s[0] * a, e1 = c->e0[1], e2 = c->e0[2], M = N - a;
    if (a < 0 || M < 0 || x < -1 || x > j->nx) {
        lattice_columns_general(j, c, s, N, a, borg, b0, b1, row0, cs);
        return;
    }
    long ylo = s[1] > 0 ? -1 - e1 : e1 - j->ny, yhi = s[1] > 0 ? j->ny - e1 : e1 + 1;
    long clo = s[2] > 0 ? -1 - e2 : e2 - j->nz, chi = s[2] > 0 ? j->nz - e2 : e2 + 1;
    long i0 = lo, i1 = hi;
    if (i0 < 0) i0 = 0;
    if (i0 < ylo) i0 = ylo;
    if (i0 < M - chi) i0 = M - chi;
    if (i1 > M) i1 = M;
    if (i1 > yhi) i1 = yhi;
    if (i1 > M - clo) i1 = M - clo;
    if (i1 < i0) {
        lattice_columns_general(j, c, s, N, a, borg, b0, b1, row0, cs);
        return;
    }
    if (i0 > lo) lattice_columns_general(j, c, s, N, a, borg, b0, i0 - 1 - borg, row0, cs);
    if (i1 < hi) lattice_columns_general(j, c, s, N, a, borg, i1 + 1 - borg, b1, row0, cs);
    const rv_cell *cells = j->cells;
    const long step = (long)s[1] * j->pz - s[2];
    const long q0 = (long)rv_idx(j, x, e1 + s[1] * i0, e2 + s[2] * (M - i0));
    float *dst0 = row0 + (i0 - borg);
    long n = i1 - i0 + 1, q = 0;
    for (; q + 8 <= n; q += 8) {
        const float *sp[8];
        float *dp[8];
        for (int p = 0; p < 8; p++) sp[p] = (const float *)&cells[q0 + (q + p) * step];
        for (int ch = 0; ch < 8; ch++) dp[ch] = dst0 + ch * cs + q;
        rv_transpose8(sp, dp);
    }
    for (; q < n; q++) {
        const float *sp = (const float *)&cells[q0 + q * step];
        for (int ch = 0; ch < 8; ch++) dst0[ch * cs + q] = sp[ch];
    }
    for (q = 0; q < n; q++) dst0[8 * cs + q] = j->rad[q0 + q * step];
}

/* Row a of shell n - 1 in octant o (signs s), with at least columns [b0, b1] filled: the pointer
 * to column 0 of its first plane. */
static const float *lattice_row(const rv_job *j, const rv_row_ctx *c, long n, int o, const int s[3], long a,
                                long borg, long b0, long b1)
{
    rv_lattice_soa *S = c->soa;
    const long cs = S->cstride;
    /* (the four octants of a row take turns: each keeps its own rows) */
    const int k = (int)(a & (RV_LAT_ROWS - 1)) + RV_LAT_ROWS * ((o >> 1) & 3);
    float *row0 = S->data + (size_t)k * RV_SOA_PLANES * cs + RV_SOA_PAD;
    if (b0 < -RV_SOA_PAD) b0 = -RV_SOA_PAD;
    if (b1 > cs - RV_SOA_PAD - 1) b1 = cs - RV_SOA_PAD - 1;
    if (S->key_n[k] != n || S->key_a[k] != a || S->key_o[k] != o) {
        S->key_n[k] = n;
        S->key_a[k] = a;
        S->key_o[k] = o;
        S->got0[k] = 0;
        S->got1[k] = -1;
    }
    long g0 = S->got0[k], g1 = S->got1[k];
    if (g1 < g0) {
        lattice_columns(j, c, s, n - 1, a, borg, b0, b1, row0, cs);
        S->got0[k] = b0;
        S->got1[k] = b1;
        return row0;
    }
    /* extend the filled range to cover [b0, b1] (and what lies between) */
    if (b0 < g0) lattice_columns(j, c, s, n - 1, a, borg, b0, g0 - 1, row0, cs);
    if (b1 > g1) lattice_columns(j, c, s, n - 1, a, borg, g1 + 1, b1, row0, cs);
    S->got0[k] = b0 < g0 ? b0 : g0;
    S->got1[k] = b1 > g1 ? b1 : g1;
    return row0;
}

/* One octant's run of a row (signs s0, s1, s2; |dy| ascending): the points whose crossing is on the
 * octant's edge (A + B >= n - 1, the single-point stencil) are returned to the caller. */
RV_LEVELS(long, cubic_chunk, (rv_job *j, const rv_row_ctx *c, long n, const long *dy, const long *dz, int cnt,
                              int s1, int s2, long *fb_dy, long *fb_dz));

long RV_ISA(cubic_chunk)(rv_job *j, const rv_row_ctx *c, long n, const long *dy, const long *dz, int cnt,
                         int s1, int s2, long *fb_dy, long *fb_dz)
{
    const int32_t py = j->py, pz = j->pz;
    const int32_t xo = (int32_t)(c->e0[0] + c->dx) + 1;
    double rv[RV_ROW], rp[RV_ROW], u0[RV_ROW], u1[RV_ROW];
    int32_t A[RV_ROW], B[RV_ROW], own[RV_ROW], nocub[RV_ROW], fbf[RV_ROW];   /* A, B: relative to |dx|, |dy| */
    float w16[16][RV_ROW], dstep[RV_ROW], rpo[RV_ROW], dnf[RV_ROW], wt1[RV_ROW], wt2[RV_ROW];
    const long N = n - 1, adx = labs(c->dx);
    /* columns are b - borg, borg the octant's first b inside the padded box (the eye may be 1e11
     * voxels away: everything stays relative) */
    const long borg = s1 > 0 ? (-1 - c->e0[1] > 0 ? -1 - c->e0[1] : 0) : (c->e0[1] - j->ny > 0 ? c->e0[1] - j->ny : 0);
    double yd[RV_ROW], zd[RV_ROW];
    rv_crossings(j, c, n, dy, dz, cnt, yd, zd, u0, u1, rv, rp, NULL, NULL);
    long nfb = 0;
    /* (in double and float alone, the loop-invariant choices outside: this loop vectorizes) */
    const double adxd = (double)adx, Nd = (double)N, rad0 = j->rad0;
    for (int i = 0; i < cnt; i++) {
        double fa = floor(u0[i]), fb = floor(u1[i]);
        /* the crossing's lattice cell in the octant's coordinates (u0, u1 are relative to |dx|,
         * |dy|; integers, exact in double) */
        double Aa = adxd + fa, Ba = fabs(yd[i]) + fb;
        A[i] = (int32_t)fa;
        B[i] = (int32_t)fb;
        float al = (float)(u0[i] - fa), be = (float)(u1[i] - fb);
        cubic_weights_at(al, be, 1, w16, i);
        float fd = al + be > 1.0f ? 1.0f : 0.0f;
        dnf[i] = fd;
        wt1[i] = al + fd * (1.0f - be - al);
        wt2[i] = be + fd * (1.0f - al - be);
        rpo[i] = (float)(rp[i] - rad0);
        /* a block point with two negative coordinates, or whose unfolding leaves the lattice: no
         * cubic (the pair sums of the block's coordinates; the third is N - a - b) */
        nocub[i] = (Aa + Ba - 2.0 < 0.0) | (Ba + 2.0 > Nd) | (Aa + 2.0 > Nd);
        /* on the octant's edge the linear stencil is a single point: computed anyway (only the own
         * cell's C and t are written) and redone by the caller's general path */
        fbf[i] = Aa + Ba >= Nd;
    }
    rv_step_lengths(j, cnt, rp, rv, dstep);
    for (int i = 0; i < cnt; i++) {
        int32_t y = (int32_t)(c->e0[1] + dy[i]) + 1, z = (int32_t)(c->e0[2] + dz[i]) + 1;
        own[i] = ((xo * py + y) * pz + z) * 8;
    }
    /* the points' own cells are read (medium) and written at the end, with their distances: ask
     * for them now */
    for (int i = 0; i < cnt; i++) {
        __builtin_prefetch((const float *)j->cells + own[i], 1, 3);
        __builtin_prefetch(j->rad + own[i] / 8, 1, 3);
    }
    /* the block's rows a = A - 1 + ia: those of the points kept must fit the row cache */
    long Rlo = LONG_MAX, Rhi = LONG_MIN;        /* relative to |dx| */
    for (int i = 0; i < cnt; i++)
        if (!fbf[i]) Rlo = A[i] - 1 < Rlo ? A[i] - 1 : Rlo;
    if (Rlo == LONG_MAX) Rlo = -1;
    for (int i = 0; i < cnt; i++) {
        if (!fbf[i] && A[i] - 1 - Rlo > RV_LAT_ROWS - 4) fbf[i] = 1;
        if (!fbf[i]) Rhi = A[i] - 1 > Rhi ? A[i] - 1 : Rhi;
    }
    if (Rhi < Rlo) Rhi = Rlo;
    for (int i = 0; i < cnt; i++)
        if (fbf[i]) {
            fb_dy[nfb] = dy[i];
            fb_dz[nfb++] = dz[i];
        }

    /* the block of point i: rows rows[rr[i] + ia], columns cb[i] + ib (points handed back take
     * their neighbour's, so as not to break up its group; the last group is filled up with the
     * columns after the last point) */
    const rv_lattice_soa *S = c->soa;
    const long cs = S->cstride;
    int32_t rr[RV_ROW], cb[RV_ROW];
    int32_t rlast = 0, clast = 0;
    int first = 1;
    for (int i = 0; i < cnt; i++) {
        if (!fbf[i]) {
            rlast = (int32_t)(A[i] - 1 - Rlo);
            long col = labs(dy[i]) - borg + B[i] - 1;
            clast = (int32_t)(col < -RV_SOA_PAD ? -RV_SOA_PAD : (col > INT32_MAX / 2 ? INT32_MAX / 2 : col));
            if (first)
                for (int q = 0; q < i; q++) cb[q] = clast - (i - q);
            first = 0;
        } else if (!first) {
            clast++;
        }
        rr[i] = rlast;
        cb[i] = clast;
    }
    if (first)
        for (int i = 0; i < cnt; i++) cb[i] = i;
    const int cnt8 = (cnt + 7) & ~7;
    for (int i = cnt; i < cnt8; i++) {
        rr[i] = rr[cnt - 1];
        cb[i] = cb[cnt - 1] + (i - cnt + 1);
    }
    int32_t cmin = INT32_MAX, cmax = INT32_MIN;
    /* (the extra lanes read past the columns asked for: whatever is there, in bounds) */
    for (int i = 0; i < cnt; i++) {
        cmin = cb[i] < cmin ? cb[i] : cmin;
        cmax = cb[i] > cmax ? cb[i] : cmax;
    }
    /* (in range of the planes: a point far outside reads vacuum at the clamp, as beyond it) */
    const int32_t clo = -RV_SOA_PAD + 1, chi = (int32_t)(cs - RV_SOA_PAD - 4);
    for (int i = 0; i < cnt8; i++) cb[i] = cb[i] < clo ? clo : (cb[i] > chi ? chi : cb[i]);
    cmin = cmin < clo ? clo : (cmin > chi ? chi : cmin);
    cmax = cmax < clo ? clo : (cmax > chi ? chi : cmax);
    const int sg[3] = {(int)c->s0, s1, s2};
    const int o = (sg[0] < 0) | ((s1 < 0) << 1) | ((s2 < 0) << 2);
    const float *rows[RV_LAT_ROWS];
    for (long k = 0; k <= Rhi - Rlo + 3; k++) rows[k] = lattice_row(j, c, n, o, sg, adx + Rlo + k, borg, cmin - 1, cmax + 3);
    unsigned char uni[RV_ROW / 8];
    group_kinds(rr, cb, cnt8, uni);
    for (int i = cnt; i < cnt8; i++) {
        rpo[i] = dnf[i] = wt1[i] = wt2[i] = 0.0f;
        nocub[i] = 0;
        for (int k = 0; k < 16; k++) w16[k][i] = 0.0f;
    }
    const float corr = j->correct ? 1.0f : 0.0f;
    /* a clipped view shifts by clipped lengths (in world distance, as rv_batch.c does) */
    float dclip[16][RV_ROW];
    if (j->clipped) {
        const double cs_ = j->clip_start, ce = j->clip_end;
        for (int k = 0; k < 16; k++)
            for (int i = 0; i < cnt8; i++) {
                double rq = (double)rows[rr[i] + (k >> 2)][8 * cs + cb[i] + (k & 3)] + j->rad0;
                float d = rq >= rp[i < cnt ? i : 0] ? rv_clip_len(rp[i < cnt ? i : 0], rq, cs_, ce)
                                                    : -rv_clip_len(rq, rp[i < cnt ? i : 0], cs_, ce);
                dclip[k][i] = i < cnt ? corr * d : 0.0f;
            }
    }
    float (*dc)[RV_ROW] = j->clipped ? dclip : NULL;
    float lin[8][RV_ROW];
    for (int i0 = 0; i0 < cnt8; i0 += 8) {
        const int kind = uni[i0 >> 3];
#define RV_GROUP(K, EX) stencil_group(rows, cs, i0, rr, cb, K, 1, 1, EX, dnf, wt1, wt2, w16, rpo, corr, dc, nocub, lin)
#define RV_GROUP_OF_KIND(EX) (kind == 1 ? RV_GROUP(1, EX) : (kind == 2 ? RV_GROUP(2, EX) : RV_GROUP(0, EX)))
        /* thick media (a group in 14 in the bench's cloud): redone with exp where the series
         * would not do, with the group's own loads (a point-by-point redo cost cubic 10%) */
        if (RV_GROUP_OF_KIND(0)) RV_GROUP_OF_KIND(1);
#undef RV_GROUP_OF_KIND
#undef RV_GROUP
    }

    /* the step from the crossing point to the voxel through the trapezoid medium */
    const float *cf = (const float *)j->cells;
    float *cw = (float *)j->cells;
    float ov[4][RV_ROW], res[4][RV_ROW];
    for (int i = 0; i < cnt; i++) {
        const float *q = cf + own[i];
        for (int ch = 0; ch < 4; ch++) ov[ch][i] = q[4 + ch];
    }
    rv_step_rows(cnt, lin, ov, dstep, res);
    for (int i = 0; i < cnt; i++) {
        float *q = cw + own[i];
        for (int ch = 0; ch < 4; ch++) q[ch] = res[ch][i];
        j->rad[own[i] / 8] = (float)(rv[i] - rad0);
    }
    return nfb;
}

#if RV_ISA_LEVEL == 0
long rv_row_run_cubic(rv_job *j, const rv_row_ctx *c, long n, long y0, long y1, long zlo, long zhi, long *fb_dy,
                      long *fb_dz)
{
    long dy[RV_ROW], dz[RV_ROW], nfb = 0;
    long rem = n - labs(c->dx);
    const int sy0 = c->f[1] < 0.0 ? -1 : 1, sz0 = c->f[2] < 0.0 ? -1 : 1;
    /* octant by octant, |dy| ascending, so that neighbouring points have neighbouring stencils; a
     * zero coordinate belongs to the eye's side */
    for (int s2 = 1; s2 >= -1; s2 -= 2)
        for (int s1 = 1; s1 >= -1; s1 -= 2) {
            int cnt = 0;
            /* b >= 0 with y = s1 b in [y0, y1], c = rem - b >= 0 with z = s2 c in [zlo, zhi] */
            long b0 = s1 == sy0 ? 0 : 1, b1 = rem - (s2 == sz0 ? 0 : 1);
            long ya = s1 > 0 ? y0 : -y1, yb = s1 > 0 ? y1 : -y0;
            long za = s2 > 0 ? rem - zhi : rem + zlo, zb = s2 > 0 ? rem - zlo : rem + zhi;
            if (b0 < ya) b0 = ya;
            if (b0 < za) b0 = za;
            if (b1 > yb) b1 = yb;
            if (b1 > zb) b1 = zb;
            for (long b = b0; b <= b1; b++) {
                long y = s1 * b, z = s2 * (rem - b);
                dy[cnt] = y;
                dz[cnt++] = z;
                if (cnt == RV_ROW) {
                    nfb += RV_PICK(cubic_chunk)(j, c, n, dy, dz, cnt, s1, s2, fb_dy + nfb, fb_dz + nfb);
                    cnt = 0;
                }
            }
            if (cnt) nfb += RV_PICK(cubic_chunk)(j, c, n, dy, dz, cnt, s1, s2, fb_dy + nfb, fb_dz + nfb);
        }
    return nfb;
}
#endif
