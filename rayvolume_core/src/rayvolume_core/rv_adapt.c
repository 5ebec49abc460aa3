/* Adaptive refinement: which shells of the wavefront run on the sub-grid's lattice
 * (docs/method.md, section 5, "Adaptive refinement").
 *
 * A-priori, per voxel, from the medium alone (no pass of the propagator): the voxel-lattice
 * scheme is exact in a homogeneous medium (the radial correction), and its error grows from where
 * the medium varies across the lattice.  The indicator of a voxel is the larger of
 *   |difference of the extinction to a neighbour| x h   (change of optical depth per voxel, h the
 *                                                        longest index step in world units),
 *   |difference of the emission to a neighbour| / max emission over the grid   (channels summed),
 * each the largest along the three axes.  At a face of the grid the zero medium outside counts
 * only where rays enter through that face (the eye beyond it, or the orthographic view going in
 * through it): elsewhere no ray crosses the drop before it reaches the voxels.  A shell's
 * indicator is the largest of its voxels'.  Refined: every shell from the first whose indicator
 * reaches the tolerance to the last.  Not only the flagged ones: a sharp feature leaves a sharp
 * image in C and t on every shell behind it, and a voxel-lattice shell re-interpolates that image
 * (measured: refining runs of flagged shells with two after each left 3-35x the sub-grid's
 * error, refining to the end 1.0-1.5x; second differences instead of first ones missed the
 * smooth gradients around an eye inside a cloud: 8x the sub-grid's error).  What the voxel
 * lattice keeps is the lead-in, the shells before the wavefront meets any variation of the
 * medium, where C and t vary only radially or not at all.  Alternatives
 * measured (per-shell means, an a-posteriori indicator from a plain cubic pass, the shells nearest
 * the eye first, runs with a trail): docs/method.md, section 5. */
#include <stdlib.h>
#include <string.h>

#include "rv_common.h"

typedef struct {
    int entry[3][2];         /* per axis: the low / high face is one rays enter through */
    long e0[3];
    int k, sg;               /* orthographic sweep axis and direction */
    long nshell;
    float *dp, *de;          /* per thread: nshell maxima of the two differences */
    long *count;             /* per thread: nshell voxel counts */
    float *psimax;           /* per thread */
} plan_arg;

/* The neighbour row of a voxel row along one axis: the row itself where it exists, zeros where
 * the face is one rays enter through, else the reflection 2 c - other (no difference of its own). */
static const float *side_row(const float *nb, int entry, const float *c, const float *other, float *tmp,
                             const float *zero, long nz)
{
    if (nb) return nb;
    if (entry) return zero;
    if (!other) return c;        /* (one voxel along the axis) */
    for (long z = 0; z < nz; z++) tmp[z] = 2.0f * c[z] - other[z];
    return tmp;
}

/* max(|l - c|, |r - c|) of one row along x or y, max into d; l, r rows as side_row gives them. */
static void d1_rows(const float *l, const float *r, const float *c, float *d, long nz)
{
    for (long z = 0; z < nz; z++) {
        float a = fabsf(l[z] - c[z]), b = fabsf(r[z] - c[z]);
        float v = a > b ? a : b;
        d[z] = v > d[z] ? v : d[z];
    }
}

/* The same along the row (z), with the row's ends as the faces. */
static void d1_along(const float *c, float *d, long nz, const int entry[2])
{
    for (long z = 0; z + 1 < nz; z++) {
        float v = fabsf(c[z + 1] - c[z]);
        d[z] = v > d[z] ? v : d[z];
        d[z + 1] = v > d[z + 1] ? v : d[z + 1];
    }
    /* an end: zero outside where rays enter there, else nothing */
    if (entry[0]) d[0] = fmaxf(d[0], c[0]);
    if (entry[1]) d[nz - 1] = fmaxf(d[nz - 1], c[nz - 1]);
}

static void plan_task(rv_job *j, int tid, int nth, rv_barrier *bar, void *argp)
{
    (void)bar;
    plan_arg *p = argp;
    float *dpm = p->dp + (size_t)tid * p->nshell, *dem = p->de + (size_t)tid * p->nshell;
    long *count = p->count + (size_t)tid * p->nshell;
    const long nx = j->nx, ny = j->ny, nz = j->nz;
    const float *ext = j->src_ext, *emi = j->src_emi;
    /* per row: the emission sums of the row and its four neighbours, the two maxima, scratch */
    float *buf = malloc(12 * (size_t)nz * sizeof(float));
    float psimax = 0.0f;
    if (!buf) {
        p->psimax[tid] = -1.0f;
        return;
    }
    float *zero = buf, *tmp = buf + nz, *dp = buf + 2 * nz, *de = buf + 3 * nz, *lc = buf + 4 * nz;
    float *lum[4] = {buf + 5 * nz, buf + 6 * nz, buf + 7 * nz, buf + 8 * nz};
    float *tmp2 = buf + 9 * nz;
    memset(zero, 0, (size_t)nz * sizeof(float));
    for (long x = nx * tid / nth; x < nx * (tid + 1) / nth; x++)
        for (long y = 0; y < ny; y++) {
            const long v = (x * ny + y) * nz;
            const float *c = ext + v;
            const float *xm = x > 0 ? c - ny * nz : NULL, *xp = x + 1 < nx ? c + ny * nz : NULL;
            const float *ym = y > 0 ? c - nz : NULL, *yp = y + 1 < ny ? c + nz : NULL;
            for (long z = 0; z < nz; z++) dp[z] = de[z] = 0.0f;
            /* extinction */
            d1_rows(side_row(xm, p->entry[0][0], c, xp, tmp, zero, nz), side_row(xp, p->entry[0][1], c, xm, tmp2, zero, nz),
                    c, dp, nz);
            d1_rows(side_row(ym, p->entry[1][0], c, yp, tmp, zero, nz), side_row(yp, p->entry[1][1], c, ym, tmp2, zero, nz),
                    c, dp, nz);
            d1_along(c, dp, nz, p->entry[2]);
            /* emission, channels summed */
            const long nb[4] = {x > 0 ? v - ny * nz : -1, x + 1 < nx ? v + ny * nz : -1, y > 0 ? v - nz : -1,
                                y + 1 < ny ? v + nz : -1};
            for (long z = 0; z < nz; z++) {
                lc[z] = emi[3 * (v + z)] + emi[3 * (v + z) + 1] + emi[3 * (v + z) + 2];
                psimax = lc[z] > psimax ? lc[z] : psimax;
            }
            for (int q = 0; q < 4; q++)
                if (nb[q] >= 0)
                    for (long z = 0; z < nz; z++)
                        lum[q][z] = emi[3 * (nb[q] + z)] + emi[3 * (nb[q] + z) + 1] + emi[3 * (nb[q] + z) + 2];
            const float *L[4];
            for (int q = 0; q < 4; q++) L[q] = nb[q] >= 0 ? lum[q] : NULL;
            d1_rows(side_row(L[0], p->entry[0][0], lc, L[1], tmp, zero, nz), side_row(L[1], p->entry[0][1], lc, L[0], tmp2, zero, nz),
                    lc, de, nz);
            d1_rows(side_row(L[2], p->entry[1][0], lc, L[3], tmp, zero, nz), side_row(L[3], p->entry[1][1], lc, L[2], tmp2, zero, nz),
                    lc, de, nz);
            d1_along(lc, de, nz, p->entry[2]);
            /* into the shells */
            for (long z = 0; z < nz; z++) {
                long n;
                if (!j->ortho) n = labs(x - p->e0[0]) + labs(y - p->e0[1]) + labs(z - p->e0[2]);
                else {
                    const long cc[3] = {x, y, z}, nk = p->k == 0 ? nx : (p->k == 1 ? ny : nz);
                    n = p->sg > 0 ? cc[p->k] + 1 : nk - cc[p->k];
                }
                if (n < 0 || n >= p->nshell) continue;
                dpm[n] = dp[z] > dpm[n] ? dp[z] : dpm[n];
                dem[n] = de[z] > dem[n] ? de[z] : dem[n];
                count[n]++;
            }
        }
    p->psimax[tid] = psimax;
    free(buf);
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
    const double h = sqrt(hh);
    int nth = j->nthreads > 256 ? 256 : j->nthreads;
    if (j->nx < nth) nth = 1;
    unsigned char *mask = calloc((size_t)p.nshell, 1);
    float *ind = calloc((size_t)p.nshell, sizeof(float));
    float pm[256];
    p.psimax = pm;
    p.dp = calloc((size_t)nth * p.nshell, sizeof(float));
    p.de = calloc((size_t)nth * p.nshell, sizeof(float));
    p.count = calloc((size_t)nth * p.nshell, sizeof(long));
    if (!mask || !ind || !p.dp || !p.de || !p.count || rv_parallel(j, nth, plan_task, &p) != 0) goto fail;
    double psimax = 0.0;
    for (int t = 0; t < nth; t++) {
        if (pm[t] < 0.0f) goto fail;
        psimax = pm[t] > psimax ? pm[t] : psimax;
    }
    for (int t = 1; t < nth; t++)
        for (long s = 0; s < p.nshell; s++) {
            size_t q = (size_t)t * p.nshell + s;
            p.dp[s] = p.dp[q] > p.dp[s] ? p.dp[q] : p.dp[s];
            p.de[s] = p.de[q] > p.de[s] ? p.de[q] : p.de[s];
            p.count[s] += p.count[q];
        }
    for (long s = 0; s < p.nshell; s++) {
        double v = p.dp[s] * h, e = psimax > 0.0 ? p.de[s] / psimax : 0.0;
        v = e > v ? e : v;
        ind[s] = v < 1e30 ? (float)v : 1e30f;
    }
    /* the shells the propagation visits: from the first that meets the padded box */
    long smin = 0;
    if (!j->ortho)
        for (int a = 0; a < 3; a++) smin += p.e0[a] < -1 ? -1 - p.e0[a] : (p.e0[a] > n[a] ? p.e0[a] - n[a] : 0);
    const double tol = info->tolerance;
    int on = 0;
    for (long s = 0; s < p.nshell; s++) {
        if (info->force) mask[s] = s >= smin && s - smin < info->nforce && info->force[s - smin];
        else {
            /* tolerance 0: every shell (also those without medium) */
            on |= s >= smin && (tol <= 0.0 || ind[s] >= tol);
            mask[s] = (unsigned char)on;
        }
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
    free(ind);
    free(p.dp);
    free(p.de);
    free(p.count);
    j->refine = mask;
    j->nrefine = p.nshell;
    return 0;
fail:
    free(mask);
    free(ind);
    free(p.dp);
    free(p.de);
    free(p.count);
    return -1;
}

void rv_adapt_free(rv_job *j)
{
    free((void *)j->refine);
    j->refine = NULL;
    j->nrefine = 0;
}
