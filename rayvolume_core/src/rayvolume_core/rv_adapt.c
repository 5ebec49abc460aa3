/* Adaptive refinement: which shells of the wavefront run on the sub-grid's lattice
 * (docs/method.md, section 5, "Adaptive refinement").
 *
 * A-priori, per voxel, from the medium alone (no pass of the propagator): the voxel-lattice
 * scheme's error comes from interpolating C and t across the lattice, and their curvature across
 * a shell follows the medium's.  The indicator of a voxel is the larger of
 *   |second difference of the extinction| x h    (change of optical depth per voxel, h the longest
 *                                                 index step in world units),
 *   |second difference of the emission| / max emission over the grid   (channels summed),
 * each the largest along the three axes.  At a face of the grid the zero medium outside counts
 * only where rays enter through that face (the eye beyond it, or the orthographic view going in
 * through it): elsewhere no ray crosses the drop before it reaches the voxels.  A shell's
 * indicator is the largest of its voxels', and it is refined when that reaches the tolerance,
 * together with the RV_ADAPT_TRAIL shells after it (the sharp image such a shell leaves in C and t
 * keeps diffusing on the shells right behind it).  Alternatives measured (per-shell means, an
 * a-posteriori indicator from a plain cubic pass, the shells nearest the eye first): docs/method.md. */
#include <stdlib.h>
#include <string.h>

#include "rv_common.h"

#define RV_ADAPT_TRAIL 2

typedef struct {
    int entry[3][2];         /* per axis: the low / high face is one rays enter through */
    long e0[3];
    int k, sg;               /* orthographic sweep axis and direction */
    double h, psimax;
    long nshell;
    float *ind;              /* per thread: nshell floats */
    long *count;             /* per thread: nshell voxel counts */
} plan_arg;

static inline long shell_of(const rv_job *j, const plan_arg *p, long x, long y, long z)
{
    if (!j->ortho) return labs(x - p->e0[0]) + labs(y - p->e0[1]) + labs(z - p->e0[2]);
    const long c[3] = {x, y, z};
    const long nk = p->k == 0 ? j->nx : (p->k == 1 ? j->ny : j->nz);
    return p->sg > 0 ? c[p->k] + 1 : nk - c[p->k];
}

static inline float lum(const rv_cell *c)
{
    return c->psi[0] + c->psi[1] + c->psi[2];
}

static void plan_task(rv_job *j, int tid, int nth, rv_barrier *bar, void *argp)
{
    (void)bar;
    plan_arg *p = argp;
    float *ind = p->ind + (size_t)tid * p->nshell;
    long *count = p->count + (size_t)tid * p->nshell;
    const float h = (float)p->h, inv_psi = p->psimax > 0.0 ? (float)(1.0 / p->psimax) : 0.0f;
    const size_t sx = (size_t)j->py * j->pz, sy = (size_t)j->pz;
    for (long x = (long)j->nx * tid / nth; x < (long)j->nx * (tid + 1) / nth; x++)
        for (long y = 0; y < j->ny; y++) {
            size_t q = rv_idx(j, x, y, 0);
            for (long z = 0; z < j->nz; z++, q++) {
                const rv_cell *c = &j->cells[q];
                const size_t st[3] = {sx, sy, 1};
                const long at[3] = {x, y, z}, na[3] = {j->nx, j->ny, j->nz};
                float d2p = 0.0f, d2e = 0.0f;
                for (int a = 0; a < 3; a++) {
                    if ((at[a] == 0 && !p->entry[a][0]) || (at[a] == na[a] - 1 && !p->entry[a][1])) continue;
                    const rv_cell *l = c - st[a], *r = c + st[a];
                    float dp = fabsf(l->phi + r->phi - 2.0f * c->phi);
                    float de = fabsf(lum(l) + lum(r) - 2.0f * lum(c));
                    d2p = dp > d2p ? dp : d2p;
                    d2e = de > d2e ? de : d2e;
                }
                float v = d2p * h;
                float e = d2e * inv_psi;
                v = e > v ? e : v;
                if (!(v < 1e30f)) v = 1e30f;
                long n = shell_of(j, p, x, y, z);
                if (n < 0 || n >= p->nshell) continue;
                if (v > ind[n]) ind[n] = v;
                count[n]++;
            }
        }
}

static void psimax_task(rv_job *j, int tid, int nth, rv_barrier *bar, void *argp)
{
    (void)bar;
    double *out = argp;
    float mx = 0.0f;
    for (long x = (long)j->nx * tid / nth; x < (long)j->nx * (tid + 1) / nth; x++)
        for (long y = 0; y < j->ny; y++) {
            const rv_cell *c = &j->cells[rv_idx(j, x, y, 0)];
            for (long z = 0; z < j->nz; z++) {
                float v = lum(&c[z]);
                mx = v > mx ? v : mx;
            }
        }
    out[tid] = mx;
}

int rv_adapt_plan(rv_job *j, rv_adapt_info *info)
{
    plan_arg p;
    memset(&p, 0, sizeof p);
    const int n[3] = {j->nx, j->ny, j->nz};
    if (j->ortho) {
        const double *d = j->dir;
        p.k = 0;
        for (int a = 1; a < 3; a++) if (fabs(d[a]) > fabs(d[p.k])) p.k = a;
        p.sg = d[p.k] > 0 ? 1 : -1;
        p.nshell = n[p.k] + 2;
    } else {
        p.nshell = 1;
        for (int a = 0; a < 3; a++) {
            p.e0[a] = (long)llround(j->eye[a]);
            long d1 = labs(p.e0[a] + 1), d2 = labs(p.e0[a] - n[a]);
            p.nshell += d1 > d2 ? d1 : d2;
        }
    }
    for (int a = 0; a < 3; a++) {
        if (j->ortho) {
            p.entry[a][0] = j->dir[a] > 0.0;
            p.entry[a][1] = j->dir[a] < 0.0;
        } else {
            p.entry[a][0] = j->eye[a] < 0.0;
            p.entry[a][1] = j->eye[a] > (double)(n[a] - 1);
        }
    }
    double hh = j->g[0] > j->g[4] ? j->g[0] : j->g[4];
    hh = j->g[8] > hh ? j->g[8] : hh;
    p.h = sqrt(hh);
    int nth = j->nthreads > 256 ? 256 : j->nthreads;
    if (j->nx < nth) nth = 1;
    unsigned char *mask = calloc((size_t)p.nshell, 1);
    p.ind = calloc((size_t)nth * p.nshell, sizeof(float));
    p.count = calloc((size_t)nth * p.nshell, sizeof(long));
    double pm[256];
    if (!mask || !p.ind || !p.count || rv_parallel(j, nth, psimax_task, pm) != 0) goto fail;
    p.psimax = 0.0;
    for (int t = 0; t < nth; t++) p.psimax = pm[t] > p.psimax ? pm[t] : p.psimax;
    if (rv_parallel(j, nth, plan_task, &p) != 0) goto fail;
    for (int t = 1; t < nth; t++)
        for (long s = 0; s < p.nshell; s++) {
            float v = p.ind[(size_t)t * p.nshell + s];
            p.ind[s] = v > p.ind[s] ? v : p.ind[s];
            p.count[s] += p.count[(size_t)t * p.nshell + s];
        }
    /* the shells the propagation visits: from the first that meets the padded box */
    long smin = 0;
    if (!j->ortho)
        for (int a = 0; a < 3; a++) smin += p.e0[a] < -1 ? -1 - p.e0[a] : (p.e0[a] > n[a] ? p.e0[a] - n[a] : 0);
    const double tol = info->tolerance;
    long trail = -1;
    for (long s = 0; s < p.nshell; s++) {
        int r;
        if (info->force) r = s >= smin && s - smin < info->nforce && info->force[s - smin];
        else if (tol <= 0.0) r = 1;
        else {
            r = p.ind[s] >= tol;
            if (r) trail = s + RV_ADAPT_TRAIL;
            else r = s <= trail;
        }
        mask[s] = (unsigned char)r;
    }
    int any = 0, all = 1;
    for (long s = smin; s < p.nshell; s++) {
        any |= mask[s];
        all &= mask[s];
    }
    info->mode = all ? 3 : (any ? RV_SUB_ADAPTIVE : 1);
    info->shells = info->refined_shells = info->voxels = info->refined_voxels = 0;
    for (long s = 0; s < p.nshell; s++) {
        if (p.count[s] == 0) continue;
        info->shells++;
        info->voxels += p.count[s];
        if (mask[s]) {
            info->refined_shells++;
            info->refined_voxels += p.count[s];
        }
    }
    free(p.ind);
    free(p.count);
    j->refine = mask;
    j->nrefine = p.nshell;
    return 0;
fail:
    free(mask);
    free(p.ind);
    free(p.count);
    return -1;
}

void rv_adapt_free(rv_job *j)
{
    free((void *)j->refine);
    j->refine = NULL;
    j->nrefine = 0;
}
