/* Linear perspective build in slab order.
 *
 * With linear interpolation a voxel at octant coordinate a >= 1 along x takes its stencil from
 * a' <= a (the crossing point lies strictly nearer the eye's plane), so the shells need not be
 * swept across the whole grid at once: each x slab can run its shells in order as soon as the
 * slab before it (towards the eye) is that far.  A slab touches only itself and its neighbour,
 * which stay in cache, where a whole shell does not.  The one exception is the plane through
 * the eye's nearest lattice point, whose crossing points lean a little into the next slab on
 * the eye's side (the octant sign of a zero offset follows the eye): those two slabs run
 * together, shell by shell.  Slabs on the two sides of the eye are independent chains, and
 * threads take slabs in order, each waiting on its predecessor's progress: the result does not
 * depend on the number of threads. */
#include <limits.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

#include "rv_row.h"
#include "rv_slab.h"

typedef struct {
    long dx[2];              /* one slab, or the two around the eye's plane (dx[1] != LONG_MIN) */
    int pred;                /* unit this one reads from, -1 for none */
} rv_unit;

struct rv_slab_plan {
    rv_unit *units;
    int count;
    atomic_long *done;       /* per unit: last shell finished (LONG_MAX when all) */
    atomic_int next;
};

static inline int in_range(long dx, long lo, long hi)
{
    return dx >= lo && dx <= hi;
}

static void wait_for(const rv_slab_plan *p, int u, long n)
{
    if (u < 0) return;
    unsigned spins = 0;
    while (atomic_load_explicit(&p->done[u], memory_order_acquire) < n)
        if (++spins > 200u) rv_yield();
}

static void copy_slab(rv_job *j, long x)
{
    if (x >= 0 && x < j->nx) rv_copy_out(j, x, x + 1);
}

void rv_slab_task(rv_job *j, const rv_slab_geo *g, rv_slab_plan *p, rv_exact_row_fn exact_row)
{
    const long lo[3] = {-1 - g->e0[0], -1 - g->e0[1], -1 - g->e0[2]};
    const long hi[3] = {j->nx - g->e0[0], j->ny - g->e0[1], j->nz - g->e0[2]};
    /* range of |dy| + |dz| over the (y, z) box */
    long l1min = 0, l1max = 0;
    for (int a = 1; a < 3; a++) {
        l1min += lo[a] > 0 ? lo[a] : (hi[a] < 0 ? -hi[a] : 0);
        l1max += labs(lo[a]) > labs(hi[a]) ? labs(lo[a]) : labs(hi[a]);
    }
    for (;;) {
        int u = atomic_fetch_add_explicit(&p->next, 1, memory_order_relaxed);
        if (u >= p->count) break;
        const rv_unit *un = &p->units[u];
        int two = un->dx[1] != LONG_MIN;
        if (j->slab_fill) {
            int which;
            for (int s = 0; s < 1 + two; s++) {
                long x = g->e0[0] + un->dx[s];
                if (labs(un->dx[s]) > RV_PREFILL && rv_fill(j, j->src_ext, j->src_emi, x, x + 1, 1, &which) >= 0)
                    atomic_store(&j->input_bad, 1);
            }
        }
        long n0 = LONG_MAX, n1 = LONG_MIN;
        for (int s = 0; s < 1 + two; s++) {
            long a = labs(un->dx[s]);
            if (a + l1min < n0) n0 = a + l1min;
            if (a + l1max > n1) n1 = a + l1max;
        }
        for (long n = n0; n <= n1; n++) {
            wait_for(p, un->pred, n);
            for (int s = 0; s < 1 + two; s++) {
                long dx = un->dx[s];
                long rem = n - labs(dx);
                if (rem < 0) continue;
                long y0 = lo[1] > -rem ? lo[1] : -rem, y1 = hi[1] < rem ? hi[1] : rem;
                if (n <= RV_EXACT_SHELLS) {
                    exact_row(j, g, n, dx, y0, y1, lo[2], hi[2]);
                    continue;
                }
                rv_row_ctx rc = {{g->e0[0], g->e0[1], g->e0[2]}, {g->f[0], g->f[1], g->f[2]}, dx,
                                 dx > 0 ? 1.0 : (dx < 0 ? -1.0 : (g->f[0] < 0.0 ? -1.0 : 1.0)), NULL};
                rv_row_run(j, &rc, n, y0, y1, lo[2], hi[2]);
            }
            atomic_store_explicit(&p->done[u], n, memory_order_release);
        }
        atomic_store_explicit(&p->done[u], LONG_MAX, memory_order_release);
        for (int s = 0; s < 1 + two; s++) copy_slab(j, g->e0[0] + un->dx[s]);
    }
}

void rv_slab_prefill(rv_job *j, const rv_slab_geo *g)
{
    if (!j->slab_fill) return;
    long x0 = g->e0[0] - RV_PREFILL, x1 = g->e0[0] + RV_PREFILL + 1;
    if (x0 < -1) x0 = -1;
    if (x1 > j->nx + 1) x1 = j->nx + 1;
    int which;
    if (x0 < x1 && rv_fill(j, j->src_ext, j->src_emi, x0, x1, 1, &which) >= 0) atomic_store(&j->input_bad, 1);
}

rv_slab_plan *rv_slab_plan_new(const rv_job *j, const rv_slab_geo *g)
{
    long lo = -1 - g->e0[0], hi = j->nx - g->e0[0];
    long h = g->f[0] < 0.0 ? -1 : 1;              /* the eye's side of its plane */
    long len = hi - lo + 3;
    rv_slab_plan *p = calloc(1, sizeof *p);
    if (!p) return NULL;
    p->units = calloc((size_t)len, sizeof *p->units);
    p->done = calloc((size_t)len, sizeof *p->done);
    if (!p->units || !p->done) {
        rv_slab_plan_free(p);
        return NULL;
    }
    /* unit 0: the eye's plane and its neighbour on the eye's side; then the two chains,
     * interleaved so that both sides make progress with any number of threads */
    int c = 0;
    p->units[c++] = (rv_unit){{in_range(0, lo, hi) ? 0 : LONG_MIN, in_range(h, lo, hi) ? h : LONG_MIN}, -1};
    if (p->units[0].dx[0] == LONG_MIN) {
        p->units[0].dx[0] = p->units[0].dx[1];
        p->units[0].dx[1] = LONG_MIN;
    }
    int empty0 = p->units[0].dx[0] == LONG_MIN;
    int last[2] = {empty0 ? -1 : 0, empty0 ? -1 : 0};
    /* the slabs of each side in order of distance from the eye's plane, only those in the box
     * (the eye may be 1e11 voxels away): home side 2h, 3h, ..., far side -h, -2h, ...; merged so
     * that home slab k + 1 comes just before far slab k */
    long home[2] = {LONG_MAX, LONG_MIN}, far[2] = {LONG_MAX, LONG_MIN};   /* ranges of |dx| */
    for (int side = 0; side < 2; side++) {
        long sg = side == 0 ? h : -h, first = side == 0 ? 2 : 1;
        /* sg * t in [lo, hi] for t >= first */
        long t0 = sg > 0 ? lo : -hi, t1 = sg > 0 ? hi : -lo;
        if (t0 < first) t0 = first;
        long *r = side == 0 ? home : far;
        if (t0 <= t1) { r[0] = t0; r[1] = t1; }
    }
    long th = home[0], tf = far[0];
    while (th <= home[1] || tf <= far[1]) {
        int take_home = th <= home[1] && (tf > far[1] || th - 1 <= tf);
        int side = take_home ? 0 : 1;
        long dx = take_home ? h * th++ : -h * tf++;
        p->units[c] = (rv_unit){{dx, LONG_MIN}, last[side]};
        last[side] = c++;
    }
    if (empty0) {
        /* nothing on the eye's plane: drop unit 0 by marking it finished */
        atomic_init(&p->done[0], LONG_MAX);
    }
    p->count = c;
    for (int u = empty0 ? 1 : 0; u < c; u++) atomic_init(&p->done[u], LONG_MIN);
    atomic_init(&p->next, empty0 ? 1 : 0);
    return p;
}

void rv_slab_plan_free(rv_slab_plan *p)
{
    if (!p) return;
    free(p->units);
    free(p->done);
    free(p);
}
