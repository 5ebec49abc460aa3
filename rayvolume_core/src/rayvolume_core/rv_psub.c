/* Perspective ray-volume on the 3x sub-grid (rv_persp.c has the wavefront and the voxel lattice):
 * each shell's triangles carry a lattice three times denser (the paper's Figs. 7-8), so the
 * crossing points of diagonal rays, at the centroids of the voxel lattice's triangles, become
 * lattice points.  Sub-grid points sample the medium trilinearly; a shell's sub-grid lives in one
 * array per octant, two shells at a time.  Also the adaptive build, which mixes both lattices. */
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

#include "rv_batch.h"
#include "rv_common.h"
#include "rv_persp.h"
#include "rv_row.h"
#include "rv_subrow.h"

#define RV_EXACT_SUBSHELLS 4

static void face_init(const rv_job *j, const rv_geo *g, int fi, rv_face *fc)
{
    const int n[3] = {j->nx, j->ny, j->nz};
    fc->empty = 0;
    for (int a = 0; a < 3; a++) {
        int s = (fi >> a) & 1 ? -1 : 1;
        long e = g->e0[a];
        long lo = s > 0 ? 3 * (-1 - e) : 3 * (e - n[a]);
        long hi = s > 0 ? 3 * (n[a] - e) : 3 * (e + 1);
        if (lo < 0) lo = 0;
        fc->lo[a] = lo;
        fc->hi[a] = hi;
        if (hi < lo) fc->empty = 1;
    }
    fc->wa = fc->empty ? 0 : fc->hi[0] - fc->lo[0] + 1;
    fc->wb = fc->empty ? 0 : fc->hi[1] - fc->lo[1] + 1;
}

/* Trilinear medium at a sub-grid point, index coordinates x3 / 3: each axis has one or two
 * corners, with weights in thirds. */
static void sample_thirds(const rv_job *j, const long x3[3], rv_cell *out)
{
    const int n[3] = {j->nx, j->ny, j->nz};
    long i0[3];
    int cnt[3];
    float w[3][2];
    out->phi = out->psi[0] = out->psi[1] = out->psi[2] = 0.0f;
    for (int a = 0; a < 3; a++) {
        if (x3[a] <= -3 || x3[a] >= 3L * n[a]) return;
        long q = x3[a] >= 0 ? x3[a] / 3 : -((-x3[a] + 2) / 3);
        long r = x3[a] - 3 * q;
        i0[a] = q;
        cnt[a] = r ? 2 : 1;
        w[a][0] = r == 0 ? 1.0f : (r == 1 ? 2.0f / 3.0f : 1.0f / 3.0f);
        w[a][1] = 1.0f - w[a][0];
    }
    float acc[4] = {0, 0, 0, 0};
    for (int dx = 0; dx < cnt[0]; dx++)
        for (int dy = 0; dy < cnt[1]; dy++) {
            size_t q = rv_idx(j, i0[0] + dx, i0[1] + dy, i0[2]);
            float wxy = w[0][dx] * w[1][dy];
            for (int dz = 0; dz < cnt[2]; dz++) {
                float ww = wxy * w[2][dz];
                const float *m = rv_medium(j, q + (size_t)dz);
                acc[0] += ww * m[0];
                acc[1] += ww * m[1];
                acc[2] += ww * m[2];
                acc[3] += ww * m[3];
            }
        }
    out->phi = acc[0];
    out->psi[0] = acc[1];
    out->psi[1] = acc[2];
    out->psi[2] = acc[3];
}

/* Scalar half of the batched update of one sub-grid point of shell m > 4. */
static void batch_add_sub(rv_job *j, const rv_geo *g, const sub_arg *sa, long m, const int fs[3], long ua, long ub,
                          long uc, rv_cell *out, float *out_rad, long outv, rv_batch *bt)
{
    int i = bt->cnt++;
    long U[3] = {ua, ub, uc}, x3[3];
    double w[3], u[3];
    int s[3];
    double sf = 0.0;
    for (int a = 0; a < 3; a++) {
        x3[a] = 3 * g->e0[a] + fs[a] * U[a];
        w[a] = fs[a] * U[a] / 3.0 - g->f[a];
        s[a] = U[a] != 0 ? fs[a] : (g->f[a] < 0.0 ? -1 : 1);
        sf += s[a] * g->f[a];
    }
    sample_thirds(j, x3, out);
    bt->own[i] = out;
    bt->outv[i] = outv;
    double rv = rv_len(j, w);
    *out_rad = (float)(rv - j->rad0);
    long M = 3 * (m - 1);
    double lam = ((double)(m - 1) - sf) / ((double)m - sf);
    for (int a = 0; a < 3; a++) {
        u[a] = 3.0 * s[a] * (g->f[a] + lam * w[a]);
        if (u[a] < 0.0) u[a] = 0.0;
    }
    if (u[0] + u[1] > (double)M) {
        double sc = (double)M / (u[0] + u[1]);
        u[0] *= sc;
        u[1] *= sc;
    }
    int par = (int)((m - 1) & 1);
    rv_lattice lat = {j, g, sa, par};
    rv_tri tri;
    rv_triangle_stencil(&lat, s, u, M, lam * rv, rv, bt, i, &tri);
    if (bt->nq <= 3) return;
    long A = (long)u[0], B = (long)u[1];
    float w16[16];
    rv_cubic_block_weights((float)(u[0] - A), (float)(u[1] - B), 0, w16);
    int ok = tri.k == 3;
    const rv_face *fc = &sa->face[face_index(s)];
    if (ok && !fc->empty && A - 1 >= fc->lo[0] && A + 2 <= fc->hi[0] && B - 1 >= fc->lo[1] && B + 2 <= fc->hi[1] &&
        M - A - B - 4 >= fc->lo[2] && M - A - B + 2 <= fc->hi[2] && M - A - B - 4 >= 0) {
        /* the whole 4x4 block lies in this octant's array: plain offsets */
        size_t base = (size_t)(A - 1 - fc->lo[0]) * fc->wb + (size_t)(B - 1 - fc->lo[1]);
        for (int ia = 0; ia < 4; ia++)
            for (int ib = 0; ib < 4; ib++) {
                int k = 3 + 4 * ia + ib;
                size_t q = base + (size_t)ia * fc->wb + ib;
                bt->q[k][i] = &fc->buf[par][q];
                bt->qr[k][i] = &fc->rad[par][q];
                bt->w[k][i] = w16[4 * ia + ib];
            }
        bt->cubic[i] = 1;
        return;
    }
    rv_cubic_stencil_general(&lat, s, A, B, M, w16, ok, bt, i);
}

/* Sub-grid shells m <= 4 are marched exactly (see RV_EXACT_SUBSHELLS). */
static void exact_sub_point(rv_job *j, const rv_geo *g, const int fs[3], long ua, long ub, long uc, rv_cell *out)
{
    long U[3] = {ua, ub, uc};
    double pos[3];
    for (int a = 0; a < 3; a++) pos[a] = (double)g->e0[a] + fs[a] * U[a] / 3.0;
    rv_sample_medium(j, pos, &out->phi, out->psi);
    float o[4];
    rv_march(j, j->eye, pos, 1, o);
    memcpy(out->c, o, 3 * sizeof(float));
    out->t = o[3];
}

/* Points of shell M's row a in the face: b in [lo1, hi1], b <= M - a, c = M - a - b in [lo2, hi2]. */
static inline long row_points(const rv_face *fc, long M, long a)
{
    long b0 = fc->lo[1], b1 = fc->hi[1] < M - a ? fc->hi[1] : M - a;
    if (M - a - fc->hi[2] > b0) b0 = M - a - fc->hi[2];
    if (M - a - fc->lo[2] < b1) b1 = M - a - fc->lo[2];
    return b1 >= b0 ? b1 - b0 + 1 : 0;
}

/* The output voxel at sub-lattice point (a, b, c) of octant fs, or -1: a voxel is written once,
 * from the octant that owns it (+ on zero axes). */
static inline long sub_voxel(const rv_job *j, const rv_geo *g, const int fs[3], long a, long b, long c)
{
    if (a % 3 || b % 3 || c % 3 || (a == 0 && fs[0] < 0) || (b == 0 && fs[1] < 0) || (c == 0 && fs[2] < 0))
        return -1;
    long x = g->e0[0] + fs[0] * a / 3, y = g->e0[1] + fs[1] * b / 3, z = g->e0[2] + fs[2] * c / 3;
    if (x < 0 || y < 0 || z < 0 || x >= j->nx || y >= j->ny || z >= j->nz) return -1;
    return ((long)x * j->ny + y) * j->nz + z;
}

/* Row a of face fi of shell m (sub-lattice coordinates summing to 3 m): the row kernel where it
 * applies, then the general path for the points it hands back; else the general path, or the
 * exact one on the first shells. */
static void sub_row(rv_job *j, const sub_arg *sa, long m, int fi, long a, long *fb, rv_subrow_soa *soa,
                    const rv_subface *prevf, rv_batch *bt)
{
    const rv_geo *g = &sa->geo;
    const rv_face *fc = &sa->face[fi];
    const long M = 3 * m;
    const int par = (int)(m & 1);
    int fs[3] = {fi & 1 ? -1 : 1, fi & 2 ? -1 : 1, fi & 4 ? -1 : 1};
    long b0 = fc->lo[1], b1 = fc->hi[1] < M - a ? fc->hi[1] : M - a;
    /* c = M - a - b must lie in [lo2, hi2] */
    if (M - a - fc->hi[2] > b0) b0 = M - a - fc->hi[2];
    if (M - a - fc->lo[2] < b1) b1 = M - a - fc->lo[2];
    rv_cell *row_cells = &fc->buf[par][(a - fc->lo[0]) * fc->wb];
    float *row_rad = &fc->rad[par][(a - fc->lo[0]) * fc->wb];
    if (fb && m > RV_EXACT_SUBSHELLS && b0 <= b1) {
        /* the row kernel, then the general path for the points it hands back */
        rv_subrow_ctx rc = {{g->e0[0], g->e0[1], g->e0[2]}, {g->f[0], g->f[1], g->f[2]},
                            {fs[0], fs[1], fs[2]}, m, a,
                            {fc->lo[0], fc->lo[1], fc->lo[2]}, {fc->hi[0], fc->hi[1], fc->hi[2]},
                            fc->wb, row_cells, row_rad, fc->buf[par ^ 1], fc->rad[par ^ 1], soa, prevf};
        long nfb = rv_subrow_run(j, &rc, b0, b1, fb);
        for (long q = 0; q < nfb; q++) {
            long b = fb[q], c = M - a - b;
            batch_add_sub(j, g, sa, m, fs, a, b, c, &row_cells[b - fc->lo[1]], &row_rad[b - fc->lo[1]],
                          sub_voxel(j, g, fs, a, b, c), bt);
            if (bt->cnt == RV_BATCH) { RV_PICK(rv_batch_run)(j, bt); bt->cnt = 0; }
        }
        RV_PICK(rv_batch_run)(j, bt);
        bt->cnt = 0;
        return;
    }
    for (long b = b0; b <= b1; b++) {
        long c = M - a - b;
        rv_cell *out = &row_cells[b - fc->lo[1]];
        const long outv = sub_voxel(j, g, fs, a, b, c);
        if (m > RV_EXACT_SUBSHELLS) {
            batch_add_sub(j, g, sa, m, fs, a, b, c, out, &row_rad[b - fc->lo[1]], outv, bt);
            if (bt->cnt == RV_BATCH) { RV_PICK(rv_batch_run)(j, bt); bt->cnt = 0; }
            continue;
        }
        exact_sub_point(j, g, fs, a, b, c, out);
        double w[3];
        for (int ax = 0; ax < 3; ax++) w[ax] = fs[ax] * (ax == 0 ? a : ax == 1 ? b : c) / 3.0 - g->f[ax];
        row_rad[b - fc->lo[1]] = (float)(rv_len(j, w) - j->rad0);
        if (outv >= 0) {
            rv_put_voxel(j, outv, out->c, out->t);
        }
    }
    /* batches never span rows: same result for any number of threads */
    RV_PICK(rv_batch_run)(j, bt);
    bt->cnt = 0;
}

/* Row k of shell m in the order of the faces and, in each, of a: its face and a (rows per face
 * from prefix, nfaces + 1 entries). */
static inline void sub_row_at(const long prefix[9], const long first_a[8], long k, int *fi, long *a)
{
    int f = 0;
    while (k >= prefix[f + 1]) f++;
    *fi = f;
    *a = first_a[f] + (k - prefix[f]);
}

/* A thread's working memory for sub-grid shells: the batch, the row kernel's hand-back list and
 * its row planes (fb NULL: the general path alone). */
typedef struct {
    rv_batch bt;
    long *fb;
    rv_subrow_soa soa;
} sub_work;

static void sub_work_init(rv_job *j, const sub_arg *sa, sub_work *w)
{
    w->bt.cnt = 0;
    w->bt.nq = j->interp == RV_CUBIC ? RV_MAXQ : 3;
    long wbmax = 0;
    double cellmax = 0.0;
    for (int fi = 0; fi < 8; fi++) {
        wbmax = sa->face[fi].wb > wbmax ? sa->face[fi].wb : wbmax;
        double cnt = (double)sa->face[fi].wa * sa->face[fi].wb;
        cellmax = cnt > cellmax ? cnt : cellmax;
    }
    /* the row kernel indexes cells and face arrays with 32-bit offsets (x 8 floats) */
    w->fb = rv_row_fits(j) && cellmax * 8.0 < 2147483647.0
                ? malloc(((size_t)wbmax + 1) * sizeof(long)) : NULL;
    if (w->fb && rv_subrow_soa_init(&w->soa, wbmax, j->interp == RV_CUBIC) != 0) {
        /* (the general path does without) */
        free(w->fb);
        w->fb = NULL;
    }
}

static void sub_work_free(sub_work *w)
{
    if (w->fb) rv_subrow_soa_free(&w->soa);
    free(w->fb);
}

/* The rows of sub-grid shell m, face by face: a from the face's first to min(its last, 3 m);
 * prefix[f] counts the rows of the faces before f. */
static long shell_rows(const sub_arg *sa, long m, long prefix[9], long first_a[8])
{
    const long M = 3 * m;
    prefix[0] = 0;
    for (int fi = 0; fi < 8; fi++) {
        const rv_face *fc = &sa->face[fi];
        long a1 = fc->hi[0] < M ? fc->hi[0] : M;
        first_a[fi] = fc->lo[0];
        prefix[fi + 1] = prefix[fi] + (fc->empty || a1 < fc->lo[0] ? 0 : a1 - fc->lo[0] + 1);
    }
    return prefix[8];
}

/* This thread's part of sub-grid shell m (no barrier). */
static void sub_shell(rv_job *j, sub_arg *sa, long m, int tid, int nth, sub_work *w)
{
    const rv_geo *g = &sa->geo;
    rv_batch *bt = &w->bt;
    long *fb = w->fb;
    const long M = 3 * m;
    const int par = (int)(m & 1);
    long prefix[9], first_a[8];
    const long rows = shell_rows(sa, m, prefix, first_a);
    rv_subface prevf[8];
    for (int fi = 0; fi < 8; fi++) {
        const rv_face *fc = &sa->face[fi];
        prevf[fi] = (rv_subface){fc->buf[par ^ 1], fc->rad[par ^ 1], {fc->lo[0], fc->lo[1], fc->lo[2]},
                                 {fc->hi[0], fc->hi[1], fc->hi[2]}, fc->wb, fc->empty};
    }
    rv_subrow_soa *sp = fb ? &w->soa : NULL;
    int fi;
    long a;
    if (nth == 2) {
        /* Two threads take rows from the two ends of the shell's list until they meet
         * (take_rows), each going on in the direction it takes them in: each keeps a
         * contiguous run of rows (neighbouring rows share their stencils' rows, kept in its
         * row planes), and neither waits for the other longer than a row at the barrier,
         * however the rows' costs differ or a core is slowed.  Rows are independent within a
         * shell: results do not depend on who takes which. */
        atomic_ullong *next = &sa->next[m - g->nmin];
        long r0, k;
        while ((r0 = take_rows(next, rows, tid == 1, &k)) >= 0)
            for (long q = 0; q < k; q++) {
                sub_row_at(prefix, first_a, tid == 0 ? r0 + q : r0 + k - 1 - q, &fi, &a);
                sub_row(j, sa, m, fi, a, fb, sp, prevf, bt);
            }
    } else {
        /* contiguous runs of rows with equal numbers of points */
        long total = 0, acc = 0;
        for (long k = 0; k < rows; k++) {
            sub_row_at(prefix, first_a, k, &fi, &a);
            total += row_points(&sa->face[fi], M, a);
        }
        const long t0 = total * tid / nth, t1 = total * (tid + 1) / nth;
        for (long k = 0; k < rows; k++) {
            sub_row_at(prefix, first_a, k, &fi, &a);
            long before = acc;
            acc += row_points(&sa->face[fi], M, a);
            if (before >= t0 && before < t1) sub_row(j, sa, m, fi, a, fb, sp, prevf, bt);
        }
    }
}

static void sub_task(rv_job *j, int tid, int nth, rv_barrier *bar, void *argp)
{
    sub_arg *sa = argp;
    const rv_geo *g = &sa->geo;
    sub_work w;
    sub_work_init(j, sa, &w);
    for (long m = g->nmin; m <= g->nmax; m++) {
        sub_shell(j, sa, m, tid, nth, &w);
        rv_barrier_wait(bar);
    }
    sub_work_free(&w);
    if (j->stage) {
        /* (after the last shell's barrier: every voxel is staged) */
        size_t nv = (size_t)j->nx * j->ny * j->nz;
        size_t v0 = nv * (size_t)tid / (size_t)nth, v1 = nv * (size_t)(tid + 1) / (size_t)nth;
        rv_put_run(&j->out_c[3 * v0], &j->out_t[v0], j->stage + 4 * v0, 4, (long)(v1 - v0));
    }
}

/* ---- adaptive refinement (docs/method.md, section 5, "Adaptive"): shells flagged in j->refine
 * run on the sub-grid's lattice, the others on the voxel lattice, one wavefront carried across:
 * a refined shell's voxels are staged for the outputs as the sub-grid's are, and copied into the
 * cells (C, t, distance) where a voxel-lattice shell follows it; before a refined shell that follows a voxel-lattice one, the
 * previous shell's sub-lattice points are interpolated from its voxels on the voxel lattice
 * (the voxel method's own stencil, step length 0), which is what that method would have used. */

static inline int shell_refined(const rv_job *j, long n)
{
    return n >= 0 && n < j->nrefine && j->refine[n];
}

/* The voxels of refined shell m, from its face arrays into the cells: rows dx of the shell taken
 * in turn by the threads. */
static void copy_shell(rv_job *j, const sub_arg *sa, long m, int tid, int nth)
{
    const rv_geo *g = &sa->geo;
    const long lo[3] = {-1 - g->e0[0], -1 - g->e0[1], -1 - g->e0[2]};
    const long hi[3] = {j->nx - g->e0[0], j->ny - g->e0[1], j->nz - g->e0[2]};
    const int par = (int)(m & 1);
    long x0 = lo[0] > -m ? lo[0] : -m, x1 = hi[0] < m ? hi[0] : m;
    for (long dx = x0 + tid; dx <= x1; dx += nth) {
        long rem = m - labs(dx);
        long y0 = lo[1] > -rem ? lo[1] : -rem, y1 = hi[1] < rem ? hi[1] : rem;
        for (long dy = y0; dy <= y1; dy++) {
            long rz = rem - labs(dy);
            for (int side = 0; side < 2; side++) {
                long dz = side ? -rz : rz;
                if ((side && rz == 0) || dz < lo[2] || dz > hi[2]) continue;
                const long d[3] = {dx, dy, dz};
                int fs[3];
                long U[3];
                for (int ax = 0; ax < 3; ax++) {
                    fs[ax] = d[ax] < 0 ? -1 : 1;     /* + on zero axes, as sub_voxel */
                    U[ax] = 3 * labs(d[ax]);
                }
                const rv_face *fc = &sa->face[face_index(fs)];
                if (fc->empty || U[0] < fc->lo[0] || U[0] > fc->hi[0] || U[1] < fc->lo[1] || U[1] > fc->hi[1] ||
                    U[2] < fc->lo[2] || U[2] > fc->hi[2])
                    continue;
                size_t q = (size_t)(U[0] - fc->lo[0]) * fc->wb + (size_t)(U[1] - fc->lo[1]);
                size_t oi = rv_idx(j, g->e0[0] + dx, g->e0[1] + dy, g->e0[2] + dz);
                memcpy(j->cells[oi].c, fc->buf[par][q].c, 3 * sizeof(float));
                j->cells[oi].t = fc->buf[par][q].t;
                j->rad[oi] = fc->rad[par][q];
            }
        }
    }
}

/* The sub-lattice points of voxel-lattice shell mp, in its face arrays, for the refined shell after
 * it: voxels copied, the points between interpolated on the voxel lattice (step length 0); their
 * own medium and distance as the sub-grid computes them. */
static void fill_shell(rv_job *j, const sub_arg *sa, long mp, int tid, int nth, rv_batch *bt)
{
    const rv_geo *g = &sa->geo;
    long prefix[9], first_a[8];
    const long rows = shell_rows(sa, mp, prefix, first_a);
    const long M = 3 * mp;
    const int par = (int)(mp & 1);
    bt->cnt = 0;
    for (long k = tid; k < rows; k += nth) {
        int fi;
        long a;
        sub_row_at(prefix, first_a, k, &fi, &a);
        const rv_face *fc = &sa->face[fi];
        int fs[3] = {fi & 1 ? -1 : 1, fi & 2 ? -1 : 1, fi & 4 ? -1 : 1};
        long b0 = fc->lo[1], b1 = fc->hi[1] < M - a ? fc->hi[1] : M - a;
        if (M - a - fc->hi[2] > b0) b0 = M - a - fc->hi[2];
        if (M - a - fc->lo[2] < b1) b1 = M - a - fc->lo[2];
        for (long b = b0; b <= b1; b++) {
            const long U[3] = {a, b, M - a - b};
            size_t q = (size_t)(a - fc->lo[0]) * fc->wb + (size_t)(b - fc->lo[1]);
            rv_cell *cell = &fc->buf[par][q];
            float *radp = &fc->rad[par][q];
            long x3[3];
            double w[3], u[3];
            for (int ax = 0; ax < 3; ax++) {
                x3[ax] = 3 * g->e0[ax] + fs[ax] * U[ax];
                w[ax] = fs[ax] * U[ax] / 3.0 - g->f[ax];
                u[ax] = U[ax] / 3.0;
            }
            sample_thirds(j, x3, cell);
            if (U[0] % 3 == 0 && U[1] % 3 == 0 && U[2] % 3 == 0) {
                size_t oi = rv_idx(j, g->e0[0] + fs[0] * U[0] / 3, g->e0[1] + fs[1] * U[1] / 3,
                                   g->e0[2] + fs[2] * U[2] / 3);
                memcpy(cell->c, j->cells[oi].c, 3 * sizeof(float));
                cell->t = j->cells[oi].t;
                *radp = j->rad[oi];
                continue;
            }
            double rv = rv_len(j, w);
            *radp = (float)(rv - j->rad0);
            int i = bt->cnt++;
            bt->own[i] = cell;
            bt->outv[i] = -1;
            rv_voxel_stencil(j, g, fs, u, mp, rv, rv, bt, i);
            if (bt->cnt == RV_BATCH) { RV_PICK(rv_batch_run)(j, bt); bt->cnt = 0; }
        }
        RV_PICK(rv_batch_run)(j, bt);
        bt->cnt = 0;
    }
}

static void adaptive_task(rv_job *j, int tid, int nth, rv_barrier *bar, void *argp)
{
    sub_arg *sa = argp;
    const rv_geo *g = &sa->geo;
    sub_work sw;
    voxel_work vw;
    sub_work_init(j, sa, &sw);
    rv_voxel_work_init(j, &vw);
    for (long n = g->nmin; n <= g->nmax; n++) {
        if (!shell_refined(j, n)) {
            rv_voxel_shell(j, g, n, &sa->next[n - g->nmin], tid, nth, &vw);
            rv_barrier_wait(bar);
            continue;
        }
        if (n > g->nmin && !shell_refined(j, n - 1)) {
            fill_shell(j, sa, n - 1, tid, nth, &sw.bt);
            rv_barrier_wait(bar);
        }
        sub_shell(j, sa, n, tid, nth, &sw);
        rv_barrier_wait(bar);
        if (n < g->nmax && !shell_refined(j, n + 1)) {
            /* the voxel-lattice shell after it reads its voxels from the cells */
            copy_shell(j, sa, n, tid, nth);
            rv_barrier_wait(bar);
        }
    }
    sub_work_free(&sw);
    rv_voxel_work_free(&vw);
    /* the outputs: refined shells' voxels from the stage, the others' from the cells */
    for (long x = (long)j->nx * tid / nth; x < (long)j->nx * (tid + 1) / nth; x++)
        for (long y = 0; y < j->ny; y++) {
            const rv_cell *row = &j->cells[rv_idx(j, x, y, 0)];
            size_t v = ((size_t)x * j->ny + y) * j->nz;
            long nxy = labs(x - g->e0[0]) + labs(y - g->e0[1]);
            for (long z = 0; z < j->nz; z++) {
                const float *src = shell_refined(j, nxy + labs(z - g->e0[2])) ? j->stage + 4 * (v + z) : row[z].c;
                memcpy(&j->out_c[3 * (v + z)], src, 3 * sizeof(float));
                j->out_t[v + z] = src[3];
            }
        }
}

/* The face arrays are kept between builds, as the padded cells are (_core.c): fresh pages cost
 * a fault and a zeroing pass per 4 KiB, about a tenth of a sub-grid build. */
static struct {
    rv_mutex lock;
    void *block;
    size_t size;
} face_cache = {RV_MUTEX_INIT, NULL, 0};

int rv_persp_subgrid(rv_job *j)
{
    sub_arg sa;
    memset(&sa, 0, sizeof sa);
    rv_geo_init(j, &sa.geo);
    sa.geo.sub = 3;
    sa.next = calloc((size_t)(sa.geo.nmax - sa.geo.nmin + 1), sizeof *sa.next);
    if (!sa.next) return -1;
    size_t need = 0;
    for (int fi = 0; fi < 8; fi++) {
        face_init(j, &sa.geo, fi, &sa.face[fi]);
        need += 2 * (size_t)sa.face[fi].wa * sa.face[fi].wb * (sizeof(rv_cell) + sizeof(float));
    }
    void *block = NULL;
    int cached = rv_mutex_trylock(&face_cache.lock);
    if (cached) {
        if (face_cache.size < need || face_cache.size > 4 * need) {
            rv_free_lines(face_cache.block);
            face_cache.block = rv_alloc_lines(need ? need : 1);
            face_cache.size = face_cache.block ? need : 0;
        }
        block = face_cache.block;
    } else {
        /* another build (another Python thread) has the cache: private arrays */
        block = rv_alloc_lines(need ? need : 1);
    }
    int rc = block ? 0 : -1;
    if (rc == 0) {
        /* cells first (32-byte cells keep malloc's alignment), then the distances */
        char *at = block;
        for (int fi = 0; fi < 8; fi++) {
            rv_face *fc = &sa.face[fi];
            size_t n = (size_t)fc->wa * fc->wb;
            for (int p = 0; p < 2; p++) {
                fc->buf[p] = n ? (rv_cell *)at : NULL;
                at += n * sizeof(rv_cell);
            }
        }
        for (int fi = 0; fi < 8; fi++) {
            rv_face *fc = &sa.face[fi];
            size_t n = (size_t)fc->wa * fc->wb;
            for (int p = 0; p < 2; p++) {
                fc->rad[p] = n ? (float *)at : NULL;
                at += n * sizeof(float);
            }
        }
        rc = rv_parallel(j, j->nthreads, j->adapt ? adaptive_task : sub_task, &sa);
    }
    if (cached) rv_mutex_unlock(&face_cache.lock);
    else rv_free_lines(block);
    free(sa.next);
    return rc;
}
