/* 3x sub-grid shell update, one row of an octant's face array at a time.
 *
 * The same scheme as the batched general path (batch_add_sub + rv_batch_run in rv_psub.c), in
 * structure-of-arrays stages that vectorize: geometry in double, the point's own medium sampled
 * trilinearly at thirds of a voxel (eight corners gathered by 8x8 transposes), then the stencil,
 * eight points at a time in registers (stencil_group): the previous shell's rows are transposed
 * once into channel planes (soa_row), where the crossing points of neighbouring points of a row
 * are neighbouring columns, so each stencil point of eight points is one load per plane; shifts,
 * blend and limiter follow; then the step in float.  Points whose stencil leaves their octant (on
 * the planes through the eye, or needing the cubic block unfolded across an octant edge) are
 * handed back to the general path. */
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "rv_group.h"
#include "rv_row.h"
#include "rv_subrow.h"

#if RV_ISA_LEVEL == 0
int rv_subrow_soa_init(rv_subrow_soa *s, long wbmax, int edges)
{
    s->edges = edges;
    /* whole cache lines per plane; room for the pad before the row, and after it for the pad
     * and a group of eight points whose last block starts at its last column */
    s->cstride = (wbmax + 2 * RV_SOA_PAD + 16 + 15) / 16 * 16;
    s->data = rv_alloc_lines((size_t)RV_SOA_SLOTS * RV_SOA_PLANES * s->cstride * sizeof(float));
    if (!s->data) return -1;
    for (int k = 0; k < RV_SOA_SLOTS; k++) {
        s->key_m[k] = LONG_MIN;
        s->key_a[k] = 0;
        s->key_prev[k] = NULL;
        s->used0[k] = 0;
        s->used1[k] = -1;
        for (int ch = 0; ch < RV_SOA_PLANES; ch++) {
            float *pl = s->data + ((size_t)k * RV_SOA_PLANES + ch) * s->cstride, v = ch == 3 ? 1.0f : 0.0f;
            for (long q = 0; q < s->cstride; q++) pl[q] = v;
        }
    }
    return 0;
}

void rv_subrow_soa_free(rv_subrow_soa *s)
{
    rv_free_lines(s->data);
    s->data = NULL;
}
#endif

/* Column col of a row's planes: the previous shell's point (ap, bp, Mq - ap - bp) with one
 * negative coordinate, unfolded onto the neighbouring octant's face (rv_unfold, as the general
 * path's lattice_point does), vacuum where that fails or it lies outside that face. */
static void soa_unfolded(const rv_subrow_ctx *c, long Mq, long ap, long bp, float *row0, long cs, long col)
{
    long p[3] = {ap, bp, Mq - ap - bp};
    int s[3] = {c->fs[0], c->fs[1], c->fs[2]};
    int ok = rv_unfold(&p[0], &p[1], &p[2], s);
    const rv_subface *f = &c->faces[(s[0] < 0) | ((s[1] < 0) << 1) | ((s[2] < 0) << 2)];
    ok = ok && !f->empty;
    for (int q = 0; q < 3; q++) ok = ok && p[q] >= f->lo[q] && p[q] <= f->hi[q];
    size_t q = ok ? (size_t)(p[0] - f->lo[0]) * f->wb + (size_t)(p[1] - f->lo[1]) : 0;
    plane_column(row0, cs, col, ok ? &f->cells[q] : NULL, ok ? f->rad[q] : 0.0f);
}

/* The columns of row ap that a block next to an octant edge reads across it: b < 0 (up to three
 * back), c < 0 (up to three on), and the whole of a row ap < 0; the slot's used range grows to
 * cover them. */
static void soa_edges(const rv_subrow_ctx *c, long Mq, long ap, float *row, int k)
{
    rv_subrow_soa *s = c->soa;
    const long cs = s->cstride, lo1 = c->lo[1];
    const long cmin = -RV_SOA_PAD, cmax = cs - RV_SOA_PAD - 1;
    long e0 = LONG_MAX, e1 = LONG_MIN;
#define RV_EDGE_COL(BP)                                                                              \
    do {                                                                                             \
        long col_ = (BP) - lo1;                                                                      \
        if (col_ >= cmin && col_ <= cmax) {                                                          \
            soa_unfolded(c, Mq, ap, (BP), row, cs, col_);                                            \
            e0 = col_ < e0 ? col_ : e0;                                                              \
            e1 = col_ > e1 ? col_ : e1;                                                              \
        }                                                                                            \
    } while (0)
    if (ap < 0) {
        if (ap >= -3)
            for (long bp = lo1 - 3; bp <= c->hi[1] + 3; bp++) RV_EDGE_COL(bp);
    } else {
        for (long bp = -3; bp <= -1; bp++) RV_EDGE_COL(bp);
        for (long bp = Mq - ap + 1; bp <= Mq - ap + 3; bp++) RV_EDGE_COL(bp);
    }
#undef RV_EDGE_COL
    if (e0 <= e1) {
        /* (the vacuum restored on the next fill covers one range: take the hull) */
        long u0 = s->used0[k], u1 = s->used1[k];
        if (u1 < u0) {
            u0 = e0;
            u1 = e1;
        }
        s->used0[k] = e0 < u0 ? e0 : u0;
        s->used1[k] = e1 > u1 ? e1 : u1;
    }
}

/* Row ap of the previous shell (3 (m - 1)) as channel planes: the pointer to column 0 (b = lo1)
 * of the first plane. */
static const float *soa_row(const rv_subrow_ctx *c, long ap)
{
    rv_subrow_soa *s = c->soa;
    const long cs = s->cstride;
    const int k = (int)(ap & (RV_SOA_SLOTS - 1));
    float *row = s->data + (size_t)k * RV_SOA_PLANES * cs + RV_SOA_PAD;
    if (s->key_m[k] == c->m && s->key_a[k] == ap && s->key_prev[k] == c->prev) return row;
    s->key_m[k] = c->m;
    s->key_a[k] = ap;
    s->key_prev[k] = c->prev;
    /* the points the previous shell computed in this row: b in the face's range, c = M' - ap - b too */
    const long Mq = 3 * (c->m - 1);
    long b0 = c->lo[1], b1 = c->hi[1];
    if (ap < c->lo[0] || ap > c->hi[0] || ap > Mq) {
        b0 = 1;
        b1 = 0;
    } else {
        if (Mq - ap - c->hi[2] > b0) b0 = Mq - ap - c->hi[2];
        if (Mq - ap - c->lo[2] < b1) b1 = Mq - ap - c->lo[2];
    }
    /* vacuum around them: the columns the slot's last row used and this one does not */
    const long v0 = b1 < b0 ? 0 : b0 - c->lo[1], v1 = b1 < b0 ? -1 : b1 - c->lo[1];
    const long u0 = s->used0[k], u1 = s->used1[k];
    for (int ch = 0; ch < RV_SOA_PLANES; ch++) {
        float *pl = row + ch * cs, v = ch == 3 ? 1.0f : 0.0f;
        const long e0 = u1 < v0 - 1 ? u1 : v0 - 1;
        for (long q = u0; q <= e0; q++) pl[q] = v;
        for (long q = v1 + 1 > u0 ? v1 + 1 : u0; q <= u1; q++) pl[q] = v;
    }
    s->used0[k] = v0;
    s->used1[k] = v1;
    if (b1 < b0) {
        if (s->edges) soa_edges(c, Mq, ap, row, k);
        return row;
    }
    const rv_cell *src = c->prev + (ap - c->lo[0]) * c->wb + (b0 - c->lo[1]);
    float *dst0 = row + (b0 - c->lo[1]);
    long n = b1 - b0 + 1, q = 0;
    for (; q + 8 <= n; q += 8) {
        const float *sp[8];
        float *dp[8];
        for (int p = 0; p < 8; p++) sp[p] = (const float *)&src[q + p];
        for (int ch = 0; ch < 8; ch++) dp[ch] = dst0 + ch * cs + q;
        rv_transpose8(sp, dp);
    }
    for (; q < n; q++) {
        const float *sp = (const float *)&src[q];
        for (int ch = 0; ch < 8; ch++) dst0[ch * cs + q] = sp[ch];
    }
    memcpy(dst0 + 8 * cs, c->prev_rad + (ap - c->lo[0]) * c->wb + (b0 - c->lo[1]), (size_t)n * sizeof(float));
    if (s->edges) soa_edges(c, Mq, ap, row, k);
    return row;
}

/* The points' own medium om, trilinear at thirds of a voxel from the medium array cf (rv_job.med,
 * 4 floats per voxel): corner k of point i is at cbase[i] + off[k], weighted fxk[k] times the
 * point's y and z weights, 0 outside the padded box (ins 0: the corners read there are those
 * of cbase 0, in bounds).  nc = 4 on a voxel plane, where the far corners weigh 0.  Summed in
 * registers eight points at a time (cnt a multiple of 8), one base pointer per point. */
RV_AI void own_medium(const float *cf, const int32_t *cbase, const float *wy, const float *wz, const float *ins,
                      int cnt, const int32_t off[8], const float fxk[8], int nc, float om[4][RV_ROW])
{
    const rv_v8 one = {1, 1, 1, 1, 1, 1, 1, 1}, zero = {0};
    for (int i = 0; i < cnt; i += 8) {
        rv_v8 wyv, wzv, insv;
        memcpy(&wyv, wy + i, sizeof wyv);
        memcpy(&wzv, wz + i, sizeof wzv);
        memcpy(&insv, ins + i, sizeof insv);
        const rv_i8 in = insv > zero;
        const float *bp[8];
        for (int p = 0; p < 8; p++) bp[p] = cf + cbase[i + p];
        rv_v8 acc[4] = {{0}, {0}, {0}, {0}};
        for (int k = 0; k < nc; k++) {
            const int dy = (k >> 1) & 1, dz = k & 1;
            const float *src[8];
            for (int p = 0; p < 8; p++) src[p] = bp[p] + off[k];
            rv_v8 v[4];
            rv_transpose4x8v(src, v);
            rv_v8 w = fxk[k] * (dy ? one - wyv : wyv) * (dz ? one - wzv : wzv);
            w = RV_SEL8(in, w, zero);
            for (int ch = 0; ch < 4; ch++) acc[ch] += w * v[ch];
        }
        for (int ch = 0; ch < 4; ch++) memcpy(&om[ch][i], &acc[ch], sizeof acc[ch]);
    }
}

RV_LEVELS(long, sub_chunk, (rv_job *j, const rv_subrow_ctx *c, long b0, int cnt, long *fb_b));

long RV_ISA(sub_chunk)(rv_job *j, const rv_subrow_ctx *c, long b0, int cnt, long *fb_b)
{
    const double *g = j->g;
    const double f0 = c->f[0], f1 = c->f[1], f2 = c->f[2];
    const double fs0 = c->fs[0], fs1 = c->fs[1], fs2 = c->fs[2];
    const long M = 3 * c->m, a = c->a;
    const double dm = (double)(c->m - 1), dn = (double)c->m, Mp = (double)(M - 3);
    const int cubic = j->interp == RV_CUBIC;

    double rv[RV_ROW], rp[RV_ROW], u0[RV_ROW], u1[RV_ROW];
    int32_t A[RV_ROW], B[RV_ROW];
    float dstep[RV_ROW], dnf[RV_ROW], wt1[RV_ROW], wt2[RV_ROW], w16[16][RV_ROW];
    double fA[RV_ROW], fB[RV_ROW];
    const long lo1 = c->lo[1];
    const double rad0 = j->rad0;
    /* The points' own medium: trilinear at thirds of a voxel, zero outside the padded box.  Its
     * corners are known from b alone and come from far away in memory (every shell passes over
     * the whole medium): located first and asked for, so that the geometry below overlaps the
     * fetches. */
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
    const int32_t y3a = (int32_t)(3 * c->e0[1] + c->fs[1] * b0);
    const int32_t z3a = (int32_t)(3 * c->e0[2] + c->fs[2] * (M - a - b0));
    for (int i = 0; i < cnt; i++) {
        /* consecutive b: y3 steps by fs[1], z3 by -fs[2] */
        int32_t y3 = y3a + c->fs[1] * i, z3 = z3a - c->fs[2] * i;
        int32_t qy = (int32_t)floorf((float)y3 * 0.33333334f), qz = (int32_t)floorf((float)z3 * 0.33333334f);
        int32_t ry = y3 - 3 * qy, rz = z3 - 3 * qz;
        wy[i] = ry == 0 ? 1.0f : (ry == 1 ? 2.0f / 3.0f : 1.0f / 3.0f);
        wz[i] = rz == 0 ? 1.0f : (rz == 1 ? 2.0f / 3.0f : 1.0f / 3.0f);
        int in = insx & (y3 > -3) & (y3 < ny3) & (z3 > -3) & (z3 < nz3);
        ins[i] = in ? 1.0f : 0.0f;
        cbase[i] = in ? (((qx + 1) * py + (qy + 1)) * pz + (qz + 1)) * 4 : 0;
    }
    /* the last group of eight filled up with points outside (weight 0), their results dropped */
    const int cnt8 = (cnt + 7) & ~7;
    for (int i = cnt; i < cnt8; i++) {
        wy[i] = wz[i] = ins[i] = 0.0f;
        cbase[i] = 0;
    }
    for (int i = 0; i < cnt; i++) {
        const float *p = j->med + cbase[i];
        __builtin_prefetch(p, 0, 3);
        __builtin_prefetch(p + 4 * pz, 0, 3);
        __builtin_prefetch(p + 4 * pyz, 0, 3);
        __builtin_prefetch(p + 4 * (pyz + pz), 0, 3);
    }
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
    /* the chunk's points are b = b0 + i: b as b0 + i in double (exact), as AVX2 has no vector
     * conversion from 64-bit integers */
    double bd[RV_ROW];
    const double ma = (double)(M - a), b0d = (double)b0;
    for (int i = 0; i < cnt; i++) bd[i] = b0d + (double)i;
    for (int i = 0; i < cnt; i++) {
        /* (branch-free, no loop invariants in selects: this loop vectorizes) */
        double U1 = bd[i], U2 = ma - U1;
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
        rv[i] = r;
        rp[i] = r - r * inv;
        u0[i] = v0 - fa;
        u1[i] = v1 - fb;
        /* relative to the point, clamped: beyond that only "outside the face" matters (cb) */
        double ar = fa - da, br = fb - U1;
        A[i] = (int32_t)(ar < -1024.0 ? -1024.0 : (ar > 1024.0 ? 1024.0 : ar));
        B[i] = (int32_t)(br < -1024.0 ? -1024.0 : (br > 1024.0 ? 1024.0 : br));
    }
    float *cur_rad = c->cur_rad + (b0 - lo1);
    for (int i = 0; i < cnt; i++) cur_rad[i] = (float)(rv[i] - rad0);
    long nfb = 0;
    int32_t fbf[RV_ROW], nocub[RV_ROW], anyfb = 0;
    const int zy = ey1 != fs1, zz = ey2 != fs2;
    for (int i = 0; i < cnt; i++) {
        /* to the general path: a zero coordinate on another side than the face's, or the
         * triangle's single-point edge */
        int other = other0 | ((bd[i] == 0.0) & zy) | ((ma - bd[i] == 0.0) & zz);
        int edge = fA[i] + fB[i] >= Mp;
        fbf[i] = other | edge;
        anyfb |= fbf[i];
    }
    /* A block across an octant edge reads the points there unfolded (soa_edges); no cubic where a
     * block point has two negative coordinates or its unfolding leaves the lattice, as the general
     * path decides: a pair of the block's coordinates sums below 0 (the third is Mp - a - b). */
    if (cubic)
        for (int i = 0; i < cnt; i++)
            nocub[i] = (fA[i] + fB[i] - 2.0 < 0.0) | (Mp - fB[i] - 2.0 < 0.0) | (Mp - fA[i] - 2.0 < 0.0);
    /* The stencil's rows: a + A - 1 + ia, ia in [0, 3] (cubic) or [1, 2] (linear), for the points
     * kept; a point whose rows would not fit the cache beside the others' goes to the general path
     * (none does: A varies by one or two along a row). */
    const int ia_min = cubic ? 0 : 1, ia_max = cubic ? 3 : 2;
    /* (in A, relative to the row, with selects, so that these loops vectorize; |A| <= 1024, so
     * +-4096 stands for none) */
    int32_t amin = 4096, amax = -4096;
    for (int i = 0; i < cnt; i++) {
        int32_t v = fbf[i] ? 4096 : A[i];
        amin = v < amin ? v : amin;
    }
    if (amin == 4096) amin = 0;
    const int32_t span = RV_SOA_SLOTS - 1 - ia_max;
    int32_t farany = 0;
    for (int i = 0; i < cnt; i++) {
        int32_t far = (fbf[i] == 0) & (A[i] - amin > span);
        farany |= far;
        fbf[i] |= far;
    }
    anyfb |= farany;
    for (int i = 0; i < cnt; i++) {
        int32_t v = fbf[i] ? -4096 : A[i];
        amax = v > amax ? v : amax;
    }
    const long Rlo = a + amin - 1;
    long Rhi = amax == -4096 ? Rlo : a + amax - 1;
    if (Rhi < Rlo) Rhi = Rlo;
    if (anyfb)
        for (int i = 0; i < cnt; i++)
            if (fbf[i]) fb_b[nfb++] = b0 + i;
    for (int i = 0; i < cnt; i++) {
        float al = (float)u0[i], be = (float)u1[i];
        float fd = al + be > 1.0f ? 1.0f : 0.0f;
        dnf[i] = fd;
        wt1[i] = al + fd * (1.0f - be - al);
        wt2[i] = be + fd * (1.0f - al - be);
    }
    rv_step_lengths(j, cnt, rp, rv, dstep);
    if (cubic)
        for (int i = 0; i < cnt; i++) {
            cubic_weights_at((float)u0[i], (float)u1[i], 0, w16, i);
        }

    /* on a voxel plane (x3 a multiple of 3) the far corners have weight 0: four corners do */
    int32_t off[8];
    float fxk[8];
    for (int k = 0; k < 8; k++) {
        int dx = k >> 2, dy = (k >> 1) & 1, dz = k & 1;
        off[k] = (dx * pyz + dy * pz + dz) * 4;
        fxk[k] = dx ? 1.0f - wx : wx;
    }
    float om[4][RV_ROW];
    if (rx == 0) own_medium(j->med, cbase, wy, wz, ins, cnt8, off, fxk, 4, om);
    else own_medium(j->med, cbase, wy, wz, ins, cnt8, off, fxk, 8, om);

    /* the stencil: block (ia, ib) of point i is row rows[rr[i] + ia], column cb[i] + ib (points
     * handed back read anywhere in bounds) */
    const long cs = c->soa->cstride;
    const float *rows[RV_SOA_SLOTS];
    for (long k = ia_min; k <= Rhi - Rlo + ia_max; k++) rows[k] = soa_row(c, Rlo + k);
    int32_t rr[RV_ROW], cb[RV_ROW];
    unsigned char uni[RV_ROW / 8];
    /* (a column past cbmax, at least wb, reads vacuum there as it would past it) */
    const int32_t cbmax = (int32_t)(cs - RV_SOA_PAD - 11);
    const int32_t col0 = (int32_t)(b0 - lo1) - 1;
    for (int i = 0; i < cnt; i++) {
        int32_t col = col0 + i + B[i];
        cb[i] = col < -RV_SOA_PAD ? -RV_SOA_PAD : (col > cbmax ? cbmax : col);
    }
    const int32_t r0 = (int32_t)(a - 1 - Rlo);
    for (int i = 0; i < cnt; i++) rr[i] = r0 + A[i];
    if (anyfb) {
        /* (a point handed back takes its neighbour's row, so as not to break up its group) */
        int32_t rlast = 0;
        for (int i = 0; i < cnt; i++) {
            rlast = fbf[i] ? rlast : rr[i];
            rr[i] = rlast;
        }
    }
    /* the last group filled up with the columns after the last point (within the plane) */
    for (int i = cnt; i < cnt8; i++) {
        rr[i] = rr[cnt - 1];
        cb[i] = cb[cnt - 1] + (i - cnt + 1);
    }
    group_kinds(rr, cb, cnt8, uni);
    const int clipped = j->clipped;
    const float corr = j->correct ? 1.0f : 0.0f;
    /* the last group's extra lanes computed from zeros, and dropped */
    float rpo[RV_ROW], lin[8][RV_ROW];
    for (int i = 0; i < cnt; i++) rpo[i] = (float)(rp[i] - rad0);
    for (int i = cnt; i < cnt8; i++) {
        rpo[i] = dnf[i] = wt1[i] = wt2[i] = 0.0f;
    }
    if (cubic)
        for (int i = cnt; i < cnt8; i++) {
            nocub[i] = 0;
            for (int k = 0; k < 16; k++) w16[k][i] = 0.0f;
        }
    /* A clipped view shifts by clipped lengths, from each stencil point's exact distance. */
    float dclip[16][RV_ROW];
    if (clipped) {
        const double cs_ = j->clip_start, ce = j->clip_end;
        for (int k = 0; k < 16; k++) {
            int ia = k >> 2, ib = k & 3;
            if (!cubic && !((ia == 1 || ia == 2) && (ib == 1 || ib == 2))) continue;
            if (rv_cubic_corner(ia, ib)) continue;
            for (int i = 0; i < cnt; i++) {
                /* the stored distance (of the point unfolded, across an edge), as rv_batch.c reads it */
                double rq = (double)rows[rr[i] + ia][8 * cs + cb[i] + ib] + rad0;
                dclip[k][i] = corr * (rq >= rp[i] ? rv_clip_len(rp[i], rq, cs_, ce) : -rv_clip_len(rq, rp[i], cs_, ce));
            }
            for (int i = cnt; i < cnt8; i++) dclip[k][i] = 0.0f;
        }
    }
    float (*dc)[RV_ROW] = clipped ? dclip : NULL;
    /* (a copy of stencil_group per method and kind of group, each unrolled for it) */
    for (int i0 = 0; i0 < cnt8; i0 += 8) {
        int kind = uni[i0 >> 3];
#define RV_GROUP(K, CUB, EX) stencil_group(rows, cs, i0, rr, cb, K, CUB, 0, EX, dnf, wt1, wt2, w16, rpo, corr, dc, cubic ? nocub : NULL, lin)
        int redo;
        if (cubic) {
            if (kind == 1) redo = RV_GROUP(1, 1, 0);
            else if (kind == 2) redo = RV_GROUP(2, 1, 0);
            else redo = RV_GROUP(0, 1, 0);
        } else {
            if (kind == 1) redo = RV_GROUP(1, 0, 0);
            else if (kind == 2) redo = RV_GROUP(2, 0, 0);
            else redo = RV_GROUP(0, 0, 0);
        }
        /* thick media: exp where the series would not do (one generic copy, kind 0) */
        if (redo) RV_GROUP(0, cubic, 1);
#undef RV_GROUP
    }

    /* the step from the crossing point to the point through the trapezoid medium */
    float res[4][RV_ROW];
    rv_step_rows(cnt, lin, om, dstep, res);
    rv_cell *cur = c->cur + (b0 - lo1);
    int i = 0;
    for (; i + 8 <= cnt; i += 8) {
        /* channel rows into eight cells: the same transpose, the other way */
        const float *src[8] = {&res[0][i], &res[1][i], &res[2][i], &res[3][i], &om[0][i], &om[1][i], &om[2][i],
                               &om[3][i]};
        float *dst[8];
        for (int p = 0; p < 8; p++) dst[p] = (float *)&cur[i + p];
        rv_transpose8(src, dst);
    }
    for (; i < cnt; i++) {
        rv_cell *o = &cur[i];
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

#if RV_ISA_LEVEL == 0
long rv_subrow_run(rv_job *j, const rv_subrow_ctx *c, long b0, long b1, long *fb_b)
{
    long nfb = 0;
    const long M = 3 * c->m, a = c->a;
    for (long bc = b0; bc <= b1; bc += RV_ROW) {
        int cnt = (int)(b1 - bc + 1 < RV_ROW ? b1 - bc + 1 : RV_ROW);
        nfb += RV_PICK(sub_chunk)(j, c, bc, cnt, fb_b + nfb);
        /* voxels: written once, from the octant that owns them (+ on zero axes); in a row with a
         * a multiple of 3, every third b is one, and then so is c = 3 m - a - b */
        if (a % 3 || (a == 0 && c->fs[0] < 0)) continue;
        for (int i = (int)(((-bc) % 3 + 3) % 3); i < cnt; i += 3) {
            long bb = bc + i, cc = M - a - bb;
            if ((bb == 0 && c->fs[1] < 0) || (cc == 0 && c->fs[2] < 0)) continue;
            long x = c->e0[0] + c->fs[0] * a / 3, y = c->e0[1] + c->fs[1] * bb / 3, z = c->e0[2] + c->fs[2] * cc / 3;
            if (x < 0 || y < 0 || z < 0 || x >= j->nx || y >= j->ny || z >= j->nz) continue;
            size_t v = ((size_t)x * j->ny + y) * j->nz + z;
            const rv_cell *o = &c->cur[bb - c->lo[1]];
            rv_put_voxel(j, (long)v, o->c, o->t);
        }
    }
    return nfb;
}
#endif
