/* Orthographic ray-volume: a planar wavefront swept slice by slice along the axis closest to the
 * view direction.  Every voxel's ray crosses the previous slice at the same offset, so the
 * interpolation weights are the same for the whole build. */
#include <stdlib.h>
#include <string.h>

#include "rv_common.h"

typedef struct {
    int k, a0, a1;           /* sweep axis and the two slice axes */
    int sg;                  /* sweep direction along k */
    int n[3];
    double off[2];           /* crossing point on the previous slice, relative to the voxel */
    float step;              /* world length between slices along a ray */
    int sub;
    /* sub-grid slices: (3 n[a0] + 4) x (3 n[a1] + 4) cells, two of them */
    long sa, sb;
    rv_cell *slice[2];
} rv_ortho_geo;

static void geo_init(const rv_job *j, rv_ortho_geo *g)
{
    const double *d = j->dir;
    g->n[0] = j->nx;
    g->n[1] = j->ny;
    g->n[2] = j->nz;
    g->k = 0;
    for (int a = 1; a < 3; a++) if (fabs(d[a]) > fabs(d[g->k])) g->k = a;
    g->a0 = g->k == 0 ? 1 : 0;
    g->a1 = g->k == 2 ? 1 : 2;
    g->sg = d[g->k] > 0 ? 1 : -1;
    double dk = fabs(d[g->k]);
    g->off[0] = -d[g->a0] / dk;
    g->off[1] = -d[g->a1] / dk;
    double w[3] = {d[0] / dk, d[1] / dk, d[2] / dk};
    g->step = (float)rv_len(j, w);
}

static inline size_t cell_at(const rv_job *j, const rv_ortho_geo *g, long a, long b, long kk, int *inside)
{
    long c[3];
    c[g->a0] = a;
    c[g->a1] = b;
    c[g->k] = kk;
    *inside = rv_in_pad(j, c[0], c[1], c[2]);
    return *inside ? rv_idx(j, c[0], c[1], c[2]) : 0;
}

/* Value and medium of lattice point (a, b): from the padded cells or a sub-grid slice. */
static inline const rv_cell *lattice(const rv_job *j, const rv_ortho_geo *g, const rv_cell *prev, long a, long b,
                                     long kk)
{
    if (prev) {
        long ia = a + 3, ib = b + 3;
        if (ia < 0 || ib < 0 || ia >= g->sa || ib >= g->sb) return NULL;
        return &prev[ia * g->sb + ib];
    }
    int inside;
    size_t i = cell_at(j, g, a, b, kk, &inside);
    return inside ? &j->cells[i] : NULL;
}

/* Interpolate the previous slice at (A + fa, B + fb); cubic: block weights w16
 * (rv_cubic_block_weights, corners as it was given). */
static void interpolate(const rv_job *j, const rv_ortho_geo *g, const rv_cell *prev, long A, long B, float fa,
                        float fb, long kk, float val[4], float *phi, float psi[3], const float w16[16],
                        int corners)
{
    float lo[4] = {FLT_MAX, FLT_MAX, FLT_MAX, FLT_MAX}, hi[4] = {0, 0, 0, 0};
    const float bw[4] = {(1 - fa) * (1 - fb), fa * (1 - fb), (1 - fa) * fb, fa * fb};
    memset(val, 0, 4 * sizeof(float));
    *phi = 0.0f;
    psi[0] = psi[1] = psi[2] = 0.0f;
    float v[4][8];   /* C, t, phi, psi of the four corners */
    for (int q = 0; q < 4; q++) {
        const rv_cell *c = lattice(j, g, prev, A + (q & 1), B + (q >> 1), kk);
        if (c) {
            v[q][0] = c->c[0]; v[q][1] = c->c[1]; v[q][2] = c->c[2]; v[q][3] = c->t;
            v[q][4] = c->phi; v[q][5] = c->psi[0]; v[q][6] = c->psi[1]; v[q][7] = c->psi[2];
        } else {
            for (int ch = 0; ch < 8; ch++) v[q][ch] = ch == 3 ? 1.0f : 0.0f;
        }
        for (int ch = 0; ch < 4; ch++) {
            if (bw[q] > 0.0f || q == 0) {
                if (v[q][ch] < lo[ch]) lo[ch] = v[q][ch];
                if (v[q][ch] > hi[ch]) hi[ch] = v[q][ch];
            }
        }
    }
    float r[8];
    for (int ch = 0; ch < 4; ch++) {
        /* nested lerps: equal corners give that value exactly */
        float a = v[0][ch] + fa * (v[1][ch] - v[0][ch]), b = v[2][ch] + fa * (v[3][ch] - v[2][ch]);
        r[ch] = a + fb * (b - a);
    }
    /* The medium as a sum of non-negative terms: a lerp from a dense corner with a weight near 1
     * cancels, and loses the ratio of emission to extinction (C = S (1 - t)) to rounding. */
    for (int ch = 4; ch < 8; ch++) r[ch] = bw[0] * v[0][ch] + bw[1] * v[1][ch] + bw[2] * v[2][ch] + bw[3] * v[3][ch];
    memcpy(val, r, 4 * sizeof(float));
    *phi = r[4];
    memcpy(psi, r + 5, 3 * sizeof(float));
    if (j->interp != RV_CUBIC) return;
    float cub[4] = {0, 0, 0, 0};
    for (int ia = 0; ia < 4; ia++)
        for (int ib = 0; ib < 4; ib++) {
            if (!corners && rv_cubic_corner(ia, ib)) continue;
            float w = w16[4 * ia + ib];
            const rv_cell *c = lattice(j, g, prev, A - 1 + ia, B - 1 + ib, kk);
            /* relative to the bilinear value: values close together lose less to rounding */
            if (c) {
                cub[0] += w * (c->c[0] - val[0]); cub[1] += w * (c->c[1] - val[1]);
                cub[2] += w * (c->c[2] - val[2]); cub[3] += w * (c->t - val[3]);
            } else {
                cub[0] -= w * val[0]; cub[1] -= w * val[1]; cub[2] -= w * val[2]; cub[3] += w * (1.0f - val[3]);
            }
        }
    for (int ch = 0; ch < 4; ch++) cub[ch] += val[ch];
    rv_limit(val, cub, lo, hi);
}

typedef struct {
    rv_ortho_geo geo;
} ortho_arg;

/* The voxel lattice's crossing offset (floor fl, fraction f) and cubic block weights. */
typedef struct {
    double fl0, fl1;
    float fa, fb, w16[16];
} ortho_weights;

static void weights_init(const rv_ortho_geo *g, double scale, int corners, ortho_weights *w)
{
    double o0 = scale * g->off[0], o1 = scale * g->off[1];
    w->fl0 = floor(o0);
    w->fl1 = floor(o1);
    w->fa = (float)(o0 - w->fl0);
    w->fb = (float)(o1 - w->fl1);
    rv_cubic_block_weights(w->fa, w->fb, corners, w->w16);
}

/* This thread's rows of voxel slice kk, from the cells of slice kk - sg. */
static void voxel_slice(rv_job *j, const rv_ortho_geo *g, const ortho_weights *ow, long kk, int tid, int nth)
{
    /* contiguous rows per thread: interleaved ones would share every stencil's cache lines */
    long span = g->n[g->a0] + 2, a_lo = -1 + span * tid / nth, a_hi = -1 + span * (tid + 1) / nth;
    for (long a = a_lo; a < a_hi; a++) {
        for (long b = -1; b <= g->n[g->a1]; b++) {
            int inside;
            rv_cell *out = &j->cells[cell_at(j, g, a, b, kk, &inside)];
            float val[4], phi, psi[3];
            interpolate(j, g, NULL, a + (long)ow->fl0, b + (long)ow->fl1, ow->fa, ow->fb, kk - g->sg, val, &phi, psi,
                        ow->w16, 1);
            float qb[3] = {0.5f * (psi[0] + out->psi[0]), 0.5f * (psi[1] + out->psi[1]),
                           0.5f * (psi[2] + out->psi[2])};
            float step = g->step;
            if (j->plane_clip) {    /* rays start at the camera plane moved by clip_start */
                double x[3];
                x[g->a0] = (double)a;
                x[g->a1] = (double)b;
                x[g->k] = (double)kk;
                step = rv_plane_step(j, rv_plane_depth(j, x), g->step);
            }
            rv_step(val, 0.5f * (phi + out->phi), qb, step, out);
        }
    }
}

/* The unpadded outputs of this thread's x-slab, from the cells. */
static void copy_out(rv_job *j, int tid, int nth)
{
    for (long x = (long)j->nx * tid / nth; x < (long)j->nx * (tid + 1) / nth; x++)
        for (long y = 0; y < j->ny; y++) {
            const rv_cell *row = &j->cells[rv_idx(j, x, y, 0)];
            size_t v = ((size_t)x * j->ny + y) * j->nz;
            for (long z = 0; z < j->nz; z++, v++) {
                memcpy(&j->out_c[3 * v], row[z].c, 3 * sizeof(float));
                j->out_t[v] = row[z].t;
            }
        }
}

static void voxel_task(rv_job *j, int tid, int nth, rv_barrier *bar, void *argp)
{
    const rv_ortho_geo *g = &((ortho_arg *)argp)->geo;
    ortho_weights ow;
    weights_init(g, 1.0, 1, &ow);
    long nk = g->n[g->k];
    long first = g->sg > 0 ? -1 : nk, last = g->sg > 0 ? nk : -1;
    for (long kk = first;; kk += g->sg) {
        voxel_slice(j, g, &ow, kk, tid, nth);
        rv_barrier_wait(bar);
        if (kk == last) break;
    }
    copy_out(j, tid, nth);
}

/* This thread's rows of sub-grid slice kk into dst, from prev (NULL: vacuum before the first
 * slice); voxels go to the outputs, or in an adaptive build to the cells (padding included). */
static void sub_slice(rv_job *j, const rv_ortho_geo *g, const ortho_weights *ow, long kk, const rv_cell *prev,
                      rv_cell *dst, int tid, int nth)
{
    long nk = g->n[g->k];
    for (long ia = g->sa * tid / nth; ia < g->sa * (tid + 1) / nth; ia++) {
        long A = ia - 3;
        for (long ib = 0; ib < g->sb; ib++) {
            long B = ib - 3;
            rv_cell *out = &dst[ia * g->sb + ib];
            double x[3];
            x[g->a0] = A / 3.0;
            x[g->a1] = B / 3.0;
            x[g->k] = (double)kk;
            rv_sample_medium(j, x, &out->phi, out->psi);
            float val[4] = {0, 0, 0, 1}, phi = 0.0f, psi[3] = {0, 0, 0};
            if (prev) interpolate(j, g, prev, A + (long)ow->fl0, B + (long)ow->fl1, ow->fa, ow->fb, 0, val, &phi, psi,
                                  ow->w16, 0);
            float qb[3] = {0.5f * (psi[0] + out->psi[0]), 0.5f * (psi[1] + out->psi[1]),
                           0.5f * (psi[2] + out->psi[2])};
            float step = j->plane_clip ? rv_plane_step(j, rv_plane_depth(j, x), g->step) : g->step;
            rv_step(val, 0.5f * (phi + out->phi), qb, step, out);
            if (j->adapt) {
                if (A % 3 == 0 && B % 3 == 0) {
                    int inside;
                    size_t q = cell_at(j, g, A / 3, B / 3, kk, &inside);
                    if (inside) {
                        memcpy(j->cells[q].c, out->c, 3 * sizeof(float));
                        j->cells[q].t = out->t;
                    }
                }
                continue;
            }
            if (A % 3 == 0 && B % 3 == 0 && A >= 0 && B >= 0 && kk >= 0 && kk < nk) {
                long c[3];
                c[g->a0] = A / 3;
                c[g->a1] = B / 3;
                c[g->k] = kk;
                if (c[g->a0] < g->n[g->a0] && c[g->a1] < g->n[g->a1]) {
                    size_t v = ((size_t)c[0] * j->ny + c[1]) * j->nz + c[2];
                    memcpy(&j->out_c[3 * v], out->c, 3 * sizeof(float));
                    j->out_t[v] = out->t;
                }
            }
        }
    }
}

static void subgrid_task(rv_job *j, int tid, int nth, rv_barrier *bar, void *argp)
{
    rv_ortho_geo *g = &((ortho_arg *)argp)->geo;
    ortho_weights ow;
    weights_init(g, 3.0, 0, &ow);
    long nk = g->n[g->k];
    long first = g->sg > 0 ? -1 : nk, last = g->sg > 0 ? nk : -1;
    int cur = 0;
    for (long kk = first;; kk += g->sg) {
        sub_slice(j, g, &ow, kk, kk == first ? NULL : g->slice[cur ^ 1], g->slice[cur], tid, nth);
        rv_barrier_wait(bar);
        cur ^= 1;
        if (kk == last) break;
    }
}

/* ---- adaptive refinement (docs/method.md, section 5): slices flagged in j->refine (padding
 * slice first, in sweep order) run on the sub-grid's lattice, the others on the voxel lattice.  A
 * sub-grid slice writes its voxels into the cells; before a sub-grid slice that follows a voxel
 * one, that slice's sub-lattice points are interpolated from its voxels by the voxel method's own
 * stencil (what it would have used). */
static void fill_slice(rv_job *j, const rv_ortho_geo *g, long kk, rv_cell *dst, int tid, int nth)
{
    float w16[9][16];
    for (int r = 0; r < 9; r++) rv_cubic_block_weights((float)(r / 3) / 3.0f, (float)(r % 3) / 3.0f, 1, w16[r]);
    for (long ia = g->sa * tid / nth; ia < g->sa * (tid + 1) / nth; ia++) {
        long A = ia - 3, qa = A >= 0 ? A / 3 : -((-A + 2) / 3), ra = A - 3 * qa;
        for (long ib = 0; ib < g->sb; ib++) {
            long B = ib - 3, qb = B >= 0 ? B / 3 : -((-B + 2) / 3), rb = B - 3 * qb;
            rv_cell *out = &dst[ia * g->sb + ib];
            double x[3];
            x[g->a0] = A / 3.0;
            x[g->a1] = B / 3.0;
            x[g->k] = (double)kk;
            rv_sample_medium(j, x, &out->phi, out->psi);
            float val[4], phi, psi[3];
            interpolate(j, g, NULL, qa, qb, (float)ra / 3.0f, (float)rb / 3.0f, kk, val, &phi, psi,
                        w16[3 * ra + rb], 1);
            memcpy(out->c, val, 3 * sizeof(float));
            out->t = val[3];
        }
    }
}

static inline int slice_refined(const rv_job *j, const rv_ortho_geo *g, long kk)
{
    long s = g->sg > 0 ? kk + 1 : g->n[g->k] - kk;
    return s >= 0 && s < j->nrefine && j->refine[s];
}

static void adaptive_task(rv_job *j, int tid, int nth, rv_barrier *bar, void *argp)
{
    rv_ortho_geo *g = &((ortho_arg *)argp)->geo;
    ortho_weights ov, os;
    weights_init(g, 1.0, 1, &ov);
    weights_init(g, 3.0, 0, &os);
    long nk = g->n[g->k];
    long first = g->sg > 0 ? -1 : nk, last = g->sg > 0 ? nk : -1;
    int cur = 0;
    for (long kk = first;; kk += g->sg) {
        if (!slice_refined(j, g, kk)) {
            voxel_slice(j, g, &ov, kk, tid, nth);
        } else {
            if (kk != first && !slice_refined(j, g, kk - g->sg)) {
                fill_slice(j, g, kk - g->sg, g->slice[cur ^ 1], tid, nth);
                rv_barrier_wait(bar);
            }
            sub_slice(j, g, &os, kk, kk == first ? NULL : g->slice[cur ^ 1], g->slice[cur], tid, nth);
            cur ^= 1;
        }
        rv_barrier_wait(bar);
        if (kk == last) break;
    }
    copy_out(j, tid, nth);
}

int rv_run_ortho(rv_job *j)
{
    ortho_arg arg;
    memset(&arg, 0, sizeof arg);
    geo_init(j, &arg.geo);
    rv_ortho_geo *g = &arg.geo;
    if (j->subgrid != 3 && !j->adapt) return rv_parallel(j, j->nthreads, voxel_task, &arg);
    g->sa = 3L * g->n[g->a0] + 4;
    g->sb = 3L * g->n[g->a1] + 4;
    g->slice[0] = rv_alloc_lines((size_t)g->sa * g->sb * sizeof(rv_cell));
    g->slice[1] = rv_alloc_lines((size_t)g->sa * g->sb * sizeof(rv_cell));
    int rc = -1;
    if (g->slice[0] && g->slice[1]) rc = rv_parallel(j, j->nthreads, j->adapt ? adaptive_task : subgrid_task, &arg);
    rv_free_lines(g->slice[0]);
    rv_free_lines(g->slice[1]);
    return rc;
}
