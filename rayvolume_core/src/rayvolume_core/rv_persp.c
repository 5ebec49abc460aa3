/* Perspective ray-volume: the paper's octahedral wavefront.  Shell n holds the lattice points at
 * L1 distance n from e0, the lattice point nearest the eye; each point takes C and t from where
 * its ray (from the true eye) crossed shell n - 1.  Within one octant the shell is the triangle
 * s.x = n with s the octant's signs, and its lattice points are the integer (a, b, c) >= 0 with
 * a + b + c = n, placed at e0 + s * (a, b, c).  This file: the voxel lattice (sub-grid 1), and
 * the stencils both lattices use; the 3x sub-grid and the adaptive mix are in rv_psub.c. */
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

#include "rv_persp.h"
#include "rv_slab.h"

/* Shells n <= RV_EXACT_SHELLS (rv_slab.h) are marched exactly: there the eye may lie outside
 * shell n - 1, and the octant of the crossing point may differ from the voxel's. */
#define RV_PREFETCH 6

void rv_geo_init(rv_job *j, rv_geo *g)
{
    double near[3];
    for (int a = 0; a < 3; a++) {
        double lo = -1.0, hi = a == 0 ? j->nx : (a == 1 ? j->ny : j->nz);
        double e = j->eye[a];
        near[a] = e < lo ? lo - e : (e > hi ? hi - e : 0.0);
    }
    j->rad0 = rv_len(j, near);
    const int n[3] = {j->nx, j->ny, j->nz};
    g->nmin = 0;
    g->nmax = 0;
    for (int a = 0; a < 3; a++) {
        g->e0[a] = (long)llround(j->eye[a]);
        g->f[a] = j->eye[a] - (double)g->e0[a];
        long lo = -1, hi = n[a];
        long e = g->e0[a];
        g->nmin += e < lo ? lo - e : (e > hi ? e - hi : 0);
        long d1 = labs(e - lo), d2 = labs(e - hi);
        g->nmax += d1 > d2 ? d1 : d2;
    }
}

static inline int octant_sign(long d, double f)
{
    if (d > 0) return 1;
    if (d < 0) return -1;
    return f < 0.0 ? -1 : 1;
}

static inline void triangle(double u0, double u1, long m, rv_tri *t)
{
    long A = (long)u0, B = (long)u1;    /* u0, u1 >= 0 */
    float al = (float)(u0 - A), be = (float)(u1 - B);
    if (A + B >= m) {
        t->k = 1;
        t->a[0] = A; t->b[0] = m - A; t->w[0] = 1.0f;
        return;
    }
    t->k = 3;
    if (al + be <= 1.0f) {
        t->a[0] = A;     t->b[0] = B;     t->w[0] = 1.0f - al - be;
        t->a[1] = A + 1; t->b[1] = B;     t->w[1] = al;
        t->a[2] = A;     t->b[2] = B + 1; t->w[2] = be;
    } else {
        t->a[0] = A + 1; t->b[0] = B + 1; t->w[0] = al + be - 1.0f;
        t->a[1] = A + 1; t->b[1] = B;     t->w[1] = 1.0f - be;
        t->a[2] = A;     t->b[2] = B + 1; t->w[2] = 1.0f - al;
    }
}

/* Shells n <= 3 are marched exactly (see RV_EXACT_SHELLS); they also record their distance. */
static void exact_voxel(rv_job *j, const rv_geo *g, long dx, long dy, long dz)
{
    long x = g->e0[0] + dx, y = g->e0[1] + dy, z = g->e0[2] + dz;
    size_t oi = rv_idx(j, x, y, z);
    rv_cell *out = &j->cells[oi];
    double w[3] = {(double)dx - g->f[0], (double)dy - g->f[1], (double)dz - g->f[2]};
    j->rad[oi] = (float)(rv_len(j, w) - j->rad0);
    double b[3] = {(double)x, (double)y, (double)z};
    float o[4];
    rv_march(j, j->eye, b, 1, o);
    memcpy(out->c, o, 3 * sizeof(float));
    out->t = o[3];
}

static inline void cell_or_none(const rv_job *j, const rv_geo *g, const int s[3], long a, long b, long c,
                                rv_batch *bt, int k, int i)
{
    long x = g->e0[0] + s[0] * a, y = g->e0[1] + s[1] * b, z = g->e0[2] + s[2] * c;
    if (!rv_in_pad(j, x, y, z)) {
        bt->q[k][i] = NULL;
        bt->qr[k][i] = NULL;
        return;
    }
    size_t q = rv_idx(j, x, y, z);
    bt->q[k][i] = &j->cells[q];
    bt->qr[k][i] = &j->rad[q];
}

/* Point (a, b, c) of octant s in the sub-grid's face arrays (shell parity par), or NULL. */
static inline void sub_ptr(const sub_arg *sa, int par, const int s[3], long a, long b, long c, rv_batch *bt, int k,
                           int i)
{
    const rv_face *fc = &sa->face[face_index(s)];
    if (fc->empty || a < fc->lo[0] || a > fc->hi[0] || b < fc->lo[1] || b > fc->hi[1] || c < fc->lo[2] ||
        c > fc->hi[2]) {
        bt->q[k][i] = NULL;
        bt->qr[k][i] = NULL;
        return;
    }
    size_t q = (size_t)(a - fc->lo[0]) * fc->wb + (size_t)(b - fc->lo[1]);
    bt->q[k][i] = &fc->buf[par][q];
    bt->qr[k][i] = &fc->rad[par][q];
}

static inline void lattice_point(const rv_lattice *lat, const int s[3], long a, long b, long c, rv_batch *bt,
                                 int k, int i)
{
    if (lat->sa) sub_ptr(lat->sa, lat->par, s, a, b, c, bt, k, i);
    else cell_or_none(lat->j, lat->g, s, a, b, c, bt, k, i);
}

/* The step of entry i (crossing point at distance rp, the point at rv) and the linear stencil: the
 * triangle of the shell lattice (coordinate sum m) around the crossing point (u[0], u[1]). */
void rv_triangle_stencil(const rv_lattice *lat, const int s[3], const double u[3], long m, double rp, double rv,
                         rv_batch *bt, int i, rv_tri *tri)
{
    const rv_job *j = lat->j;
    bt->rp[i] = rp;
    bt->rpo[i] = (float)(rp - j->rad0);
    bt->dstep[i] = j->clipped ? (float)rv_clipped(j, rp, rv) : (float)(rv - rp);
    triangle(u[0], u[1], m, tri);
    int one = tri->k == 1;
    for (int k = 0; k < 3; k++) {
        int v = one ? 0 : k;
        lattice_point(lat, s, tri->a[v], tri->b[v], m - tri->a[v] - tri->b[v], bt, k, i);
    }
    bt->w[1][i] = one ? 0.0f : tri->w[1];
    bt->w[2][i] = one ? 0.0f : tri->w[2];
}

/* The cubic block (rv_cubic_block_weights; its corners weigh 0) point by point, unfolding across octant edges; near an octahedron
 * vertex, where no unfolding exists, the voxel falls back to linear (cubic flag 0). */
void rv_cubic_stencil_general(const rv_lattice *lat, const int s[3], long A, long B, long m, const float w16[16],
                              int ok, rv_batch *bt, int i)
{
    for (int ia = 0; ia < 4; ia++)
        for (int ib = 0; ib < 4; ib++) {
            int k = 3 + 4 * ia + ib;
            long a = A - 1 + ia, b = B - 1 + ib, c = m - a - b;
            int ss[3] = {s[0], s[1], s[2]};
            if (ok && rv_unfold(&a, &b, &c, ss)) {
                lattice_point(lat, ss, a, b, c, bt, k, i);
                bt->w[k][i] = w16[4 * ia + ib];
            } else {
                ok = 0;
                bt->q[k][i] = NULL;
                bt->qr[k][i] = NULL;
                bt->w[k][i] = 0.0f;
            }
        }
    bt->cubic[i] = (unsigned char)ok;
}

/* Scalar half of the batched update: geometry and stencil of one voxel of shell n > 3. */
static void batch_add(rv_job *j, const rv_geo *g, long n, long dx, long dy, long dz, rv_batch *bt)
{
    long d[3] = {dx, dy, dz};
    int i = bt->cnt++;
    size_t oi = rv_idx(j, g->e0[0] + dx, g->e0[1] + dy, g->e0[2] + dz);
    bt->own[i] = &j->cells[oi];
    bt->outv[i] = -1;
    double w[3], u[3];
    int s[3];
    double sf = 0.0;
    for (int a = 0; a < 3; a++) {
        w[a] = (double)d[a] - g->f[a];
        s[a] = octant_sign(d[a], g->f[a]);
        sf += s[a] * g->f[a];
    }
    double rv = rv_len(j, w);
    j->rad[oi] = (float)(rv - j->rad0);
    long m = n - 1;
    double lam = ((double)m - sf) / ((double)n - sf);
    for (int a = 0; a < 3; a++) {
        u[a] = s[a] * (g->f[a] + lam * w[a]);
        if (u[a] < 0.0) u[a] = 0.0;
    }
    if (u[0] + u[1] > (double)m) {
        double sc = (double)m / (u[0] + u[1]);
        u[0] *= sc;
        u[1] *= sc;
    }
    rv_voxel_stencil(j, g, s, u, m, lam * rv, rv, bt, i);
}

/* The stencil of batch entry i on the voxel lattice of shell m (coordinate sum m) around the point
 * (u[0], u[1]) of octant s: the triangle and, for cubic, the 4x4 block; rp is the point's distance
 * from the eye, rv the distance of the point the step ends at. */
void rv_voxel_stencil(rv_job *j, const rv_geo *g, const int s[3], const double u[3], long m, double rp,
                      double rv, rv_batch *bt, int i)
{
    rv_lattice lat = {j, g, NULL, 0};
    rv_tri tri;
    rv_triangle_stencil(&lat, s, u, m, rp, rv, bt, i, &tri);
    if (bt->nq <= 3) return;
    long A = (long)u[0], B = (long)u[1];
    float w16[16];
    rv_cubic_block_weights((float)(u[0] - A), (float)(u[1] - B), 1, w16);
    int ok = tri.k == 3;
    long x0 = g->e0[0] + s[0] * (A - 1), x1 = g->e0[0] + s[0] * (A + 2);
    long y0 = g->e0[1] + s[1] * (B - 1), y1 = g->e0[1] + s[1] * (B + 2);
    long z0 = g->e0[2] + s[2] * (m - A - B - 4), z1 = g->e0[2] + s[2] * (m - A - B + 2);
    if (ok && A >= 1 && B >= 1 && m - A - B - 4 >= 0 && rv_in_pad(j, x0, y0, z0) && rv_in_pad(j, x1, y1, z1)) {
        /* the whole 4x4 block lies in this octant and in the padded box: plain strides */
        long sa_ = s[0] * (long)j->py * j->pz, sb_ = s[1] * (long)j->pz, sc_ = s[2];
        long base = (long)rv_idx(j, g->e0[0] + s[0] * (A - 1), g->e0[1] + s[1] * (B - 1),
                                 g->e0[2] + s[2] * (m - A - B + 2));
        for (int ia = 0; ia < 4; ia++)
            for (int ib = 0; ib < 4; ib++) {
                int k = 3 + 4 * ia + ib;
                long q = base + ia * sa_ + ib * sb_ - (ia + ib) * sc_;
                bt->q[k][i] = &j->cells[q];
                bt->qr[k][i] = &j->rad[q];
                bt->w[k][i] = w16[4 * ia + ib];
            }
        bt->cubic[i] = 1;
        return;
    }
    rv_cubic_stencil_general(&lat, s, A, B, m, w16, ok, bt, i);
}

typedef struct {
    rv_geo geo;
    atomic_ullong *next;     /* per shell: rows taken from the front (high half) and back */
} voxel_arg;

void rv_voxel_work_init(rv_job *j, voxel_work *w)
{
    w->bt.cnt = 0;
    w->bt.nq = j->interp == RV_CUBIC ? RV_MAXQ : 3;
    /* cubic rows go through the row kernel; it hands back the voxels that need the general path */
    w->fb = w->bt.nq > 3 && rv_row_fits(j) ? malloc(4 * ((size_t)j->py + 2) * sizeof(long)) : NULL;
    if (w->fb && rv_lattice_soa_init(&w->soa, j->py) != 0) {
        /* (the general path does without) */
        free(w->fb);
        w->fb = NULL;
    }
    w->fb_dz = w->fb ? w->fb + 2 * ((size_t)j->py + 2) : NULL;
}

void rv_voxel_work_free(voxel_work *w)
{
    if (w->fb) rv_lattice_soa_free(&w->soa);
    free(w->fb);
}

/* This thread's part of voxel-lattice shell n (rows taken through next; no barrier). */
void rv_voxel_shell(rv_job *j, const rv_geo *g, long n, atomic_ullong *next, int tid, int nth, voxel_work *w)
{
    const long lo[3] = {-1 - g->e0[0], -1 - g->e0[1], -1 - g->e0[2]};
    const long hi[3] = {j->nx - g->e0[0], j->ny - g->e0[1], j->nz - g->e0[2]};
    rv_batch *bt = &w->bt;
    long *fb = w->fb, *fb_dz = w->fb_dz;
    long x0 = lo[0] > -n ? lo[0] : -n, x1 = hi[0] < n ? hi[0] : n;
    /* Threads take blocks of neighbouring rows as they come free (rows of one block share
     * their stencils' cache lines; a fixed split left one thread waiting up to a fifth of the
     * time), two threads from either end (take_rows). A row's result does not depend on
     * which thread computes it. */
    const long nrows = x1 - x0 + 1;
    for (;;) {
        long kk, r0 = take_rows(next, nrows, nth == 2 && tid == 1, &kk);
        if (r0 < 0) break;
        long d0 = x0 + r0, d1 = d0 + kk - 1;
        for (long dx = d0; dx <= d1; dx++) {
            long rem = n - labs(dx);
            long y0 = lo[1] > -rem ? lo[1] : -rem, y1 = hi[1] < rem ? hi[1] : rem;
            if (fb && n > RV_EXACT_SHELLS) {
                rv_row_ctx rc = {{g->e0[0], g->e0[1], g->e0[2]}, {g->f[0], g->f[1], g->f[2]}, dx,
                                 dx > 0 ? 1.0 : (dx < 0 ? -1.0 : (g->f[0] < 0.0 ? -1.0 : 1.0)), &w->soa};
                long nfb = rv_row_run_cubic(j, &rc, n, y0, y1, lo[2], hi[2], fb, fb_dz);
                for (long q = 0; q < nfb; q++) {
                    batch_add(j, g, n, dx, fb[q], fb_dz[q], bt);
                    if (bt->cnt == RV_BATCH) { RV_PICK(rv_batch_run)(j, bt); bt->cnt = 0; }
                }
                RV_PICK(rv_batch_run)(j, bt);
                bt->cnt = 0;
                continue;
            }
            for (long dy = y0; dy <= y1; dy++) {
                long rz = rem - labs(dy);
                /* Shell order visits a new cache line per voxel, too scattered for the hardware
                 * prefetcher: ask for the cells a few voxels ahead. */
                long ay = dy + RV_PREFETCH;
                if (ay <= y1) {
                    long pz = rem - labs(ay);
                    const rv_cell *row = &j->cells[rv_idx(j, g->e0[0] + dx, g->e0[1] + ay, g->e0[2])];
                    if (pz <= hi[2] && pz >= lo[2]) __builtin_prefetch(row + pz, 1, 3);
                    if (pz > 0 && -pz >= lo[2]) __builtin_prefetch(row - pz, 1, 3);
                }
                if (n <= RV_EXACT_SHELLS) {
                    if (rz <= hi[2] && rz >= lo[2]) exact_voxel(j, g, dx, dy, rz);
                    if (rz > 0 && -rz >= lo[2] && -rz <= hi[2]) exact_voxel(j, g, dx, dy, -rz);
                    continue;
                }
                if (rz <= hi[2] && rz >= lo[2]) {
                    batch_add(j, g, n, dx, dy, rz, bt);
                    if (bt->cnt == RV_BATCH) { RV_PICK(rv_batch_run)(j, bt); bt->cnt = 0; }
                }
                if (rz > 0 && -rz >= lo[2] && -rz <= hi[2]) {
                    batch_add(j, g, n, dx, dy, -rz, bt);
                    if (bt->cnt == RV_BATCH) { RV_PICK(rv_batch_run)(j, bt); bt->cnt = 0; }
                }
            }
            /* batches never span rows: their make-up, and so the result, is the same for any
             * number of threads */
            RV_PICK(rv_batch_run)(j, bt);
            bt->cnt = 0;
        }
    }
    RV_PICK(rv_batch_run)(j, bt);
    bt->cnt = 0;
}

static void voxel_task(rv_job *j, int tid, int nth, rv_barrier *bar, void *argp)
{
    voxel_arg *va = argp;
    const rv_geo *g = &va->geo;
    voxel_work w;
    rv_voxel_work_init(j, &w);
    for (long n = g->nmin; n <= g->nmax; n++) {
        rv_voxel_shell(j, g, n, &va->next[n - g->nmin], tid, nth, &w);
        rv_barrier_wait(bar);
    }
    rv_voxel_work_free(&w);
    rv_copy_out(j, (long)j->nx * tid / nth, (long)j->nx * (tid + 1) / nth);
}

static void exact_row(rv_job *j, const rv_slab_geo *sg, long n, long dx, long y0, long y1, long zlo, long zhi)
{
    rv_geo g;
    memcpy(g.e0, sg->e0, sizeof g.e0);
    memcpy(g.f, sg->f, sizeof g.f);
    long rem = n - labs(dx);
    for (long dy = y0; dy <= y1; dy++) {
        long rz = rem - labs(dy);
        if (rz <= zhi && rz >= zlo) exact_voxel(j, &g, dx, dy, rz);
        if (rz > 0 && -rz >= zlo && -rz <= zhi) exact_voxel(j, &g, dx, dy, -rz);
    }
}

typedef struct {
    rv_slab_geo geo;
    rv_slab_plan *plan;
} slab_arg;

static void slab_task(rv_job *j, int tid, int nth, rv_barrier *bar, void *argp)
{
    slab_arg *a = argp;
    rv_slab_task(j, &a->geo, a->plan, exact_row);
}

int rv_persp_slab_order(const rv_job *j)
{
    return j->subgrid == 1 && j->interp == RV_LINEAR && rv_row_fits(j);
}

int rv_run_persp(rv_job *j)
{
    if (rv_persp_slab_order(j)) {
        rv_geo g;
        rv_geo_init(j, &g);
        slab_arg a;
        memcpy(a.geo.e0, g.e0, sizeof g.e0);
        memcpy(a.geo.f, g.f, sizeof g.f);
        rv_slab_prefill(j, &a.geo);
        a.plan = rv_slab_plan_new(j, &a.geo);
        if (!a.plan) return -1;
        int rc = rv_parallel(j, j->nthreads, slab_task, &a);
        rv_slab_plan_free(a.plan);
        return rc;
    }
    voxel_arg arg;
    rv_geo_init(j, &arg.geo);
    arg.geo.sub = 1;
    arg.next = calloc((size_t)(arg.geo.nmax - arg.geo.nmin + 1), sizeof *arg.next);
    if (!arg.next) return -1;
    int rc = rv_parallel(j, j->nthreads, voxel_task, &arg);
    free(arg.next);
    return rc;
}
