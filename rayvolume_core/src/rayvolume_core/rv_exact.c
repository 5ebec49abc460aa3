/* The long-characteristics reference: each ray marched on its own through the trilinear medium.
 * Between two crossings of integer planes the trilinear medium is a cubic polynomial along the
 * ray, so four samples give it exactly; its optical depth is then integrated in closed form and
 * the emission integral by Gauss-Legendre on pieces of at most 0.5 optical depth. */
#include <string.h>

#include "rv_common.h"

/* Trilinear medium in double: the exact march fits cubics through these samples, and float
 * rounding (1e-7 of a 1e30 density) would leave spurious low-order terms. */
static void sample_medium_d(const rv_job *j, const double x[3], double out[4])
{
    out[0] = out[1] = out[2] = out[3] = 0.0;
    const int n[3] = {j->nx, j->ny, j->nz};
    long i0[3];
    double f[3];
    for (int a = 0; a < 3; a++) {
        if (!(x[a] > -1.0 && x[a] < (double)n[a])) return;
        double fl = floor(x[a]);
        i0[a] = (long)fl;
        f[a] = x[a] - fl;
    }
    for (int c = 0; c < 8; c++) {
        int dx = c >> 2, dy = (c >> 1) & 1, dz = c & 1;
        double w = (dx ? f[0] : 1.0 - f[0]) * (dy ? f[1] : 1.0 - f[1]) * (dz ? f[2] : 1.0 - f[2]);
        if (w == 0.0) continue;
        const float *q = rv_medium(j, rv_idx(j, i0[0] + dx, i0[1] + dy, i0[2] + dz));
        out[0] += w * q[0];
        out[1] += w * q[1];
        out[2] += w * q[2];
        out[3] += w * q[3];
    }
}

void rv_sample_medium(const rv_job *j, const double x[3], float *phi, float psi[3])
{
    double m[4];
    sample_medium_d(j, x, m);
    *phi = (float)m[0];
    for (int ch = 0; ch < 3; ch++) psi[ch] = (float)m[ch + 1];
}

static const double GL_X[5] = {0.04691007703066800, 0.23076534494715845, 0.5,
                               0.76923465505284155, 0.95308992296933200};
static const double GL_W[5] = {0.11846344252809454, 0.23931433524968324, 0.28444444444444444,
                               0.23931433524968324, 0.11846344252809454};

/* Monomial coefficients of the cubic through samples at 0, 1/3, 2/3, 1. */
static void cubic_fit(const double y[4], double c[4])
{
    c[0] = y[0];
    c[1] = (-11.0 * y[0] + 18.0 * y[1] - 9.0 * y[2] + 2.0 * y[3]) * 0.5;
    c[2] = 4.5 * (2.0 * y[0] - 5.0 * y[1] + 4.0 * y[2] - y[3]);
    c[3] = 4.5 * (-y[0] + 3.0 * y[1] - 3.0 * y[2] + y[3]);
}

static double poly(const double c[4], double s)
{
    return c[0] + s * (c[1] + s * (c[2] + s * c[3]));
}

/* Integral of the cubic from 0 to s. */
static double poly_int(const double c[4], double s)
{
    return s * (c[0] + s * (c[1] * 0.5 + s * (c[2] / 3.0 + s * c[3] * 0.25)));
}

/* Integrate one piece of world length h whose medium is given by its cubic coefficients. */
static void piece(double h, const double cp[4], const double cq[3][4], double *tau, double col[3])
{
    double total = h * poly_int(cp, 1.0);
    if (total < 0.0) total = 0.0;
    double t0 = exp(-*tau);
    double lo = 0.0, ilo = 0.0;
    if (t0 == 0.0) {
        *tau += total;
        return;
    }
    const double cap = 60.0;   /* beyond this optical depth the remaining emission is below 1e-26 */
    while (lo < 1.0) {
        double hi = 1.0, ihi = total;
        if (total - ilo > 0.5) {
            /* geometric bisection on the distance from lo: dense media reach depth 0.5 within
             * 1e-30 of the piece's start, far below what halving [lo, 1] resolves */
            double target = ilo + 0.5;
            double a = (1.0 - lo) * 1e-280, b = 1.0 - lo;
            if (h * poly_int(cp, lo + a) >= target) {
                /* opaque within float's resolution: the rest is local equilibrium psi / phi */
                double ph = poly(cp, lo);
                if (ph > 0.0) {
                    double e = exp(-ilo);
                    for (int ch = 0; ch < 3; ch++) {
                        double q = poly(cq[ch], lo);
                        if (q > 0.0) col[ch] += t0 * e * q / ph;
                    }
                }
                break;
            }
            for (int it = 0; it < 100; it++) {
                double m = sqrt(a * b);
                if (h * poly_int(cp, lo + m) < target) a = m; else b = m;
                if (b < a * (1.0 + 1e-12)) break;
            }
            hi = lo + b;
            ihi = h * poly_int(cp, hi);
        }
        double w = hi - lo;
        if (total > 50.0) {
            /* opaque piece: integrate in optical depth, C += (psi / phi) d(1 - e^-I); the ratio
             * stays well defined where both fall to rounding level at a ramp's foot */
            double wt = exp(-ilo) - exp(-ihi), ratio[3] = {0, 0, 0};
            int nr = 0;
            for (int k = 0; k < 2; k++) {
                double sm = k ? hi : lo + 0.5 * w, ph = poly(cp, sm);
                if (!(ph > 0.0)) continue;
                nr++;
                for (int ch = 0; ch < 3; ch++) {
                    double q = poly(cq[ch], sm);
                    if (q > 0.0) ratio[ch] += q / ph;
                }
            }
            for (int ch = 0; ch < 3 && nr; ch++) col[ch] += t0 * wt * ratio[ch] / nr;
            lo = hi;
            ilo = ihi;
            if (ilo > cap) break;
            continue;
        }
        /* Gauss-Legendre, with the same rule applied to phi e^-tau, whose integral is known
         * (e^-ilo - e^-ihi): their ratio removes the rule's error common to both, so that
         * emission proportional to extinction gives C = S (1 - t) exactly. */
        double add[3] = {0, 0, 0}, sphi = 0.0;
        for (int g = 0; g < 5; g++) {
            double s = lo + w * GL_X[g];
            double is = h * poly_int(cp, s);
            double e = exp(-(is > 0.0 ? is : 0.0));
            double ph = poly(cp, s);
            if (ph > 0.0) sphi += h * w * GL_W[g] * ph * e;
            for (int ch = 0; ch < 3; ch++) {
                double q = poly(cq[ch], s);
                if (q > 0.0) add[ch] += h * w * GL_W[g] * q * e;
            }
        }
        double di = ihi - ilo, kappa = 1.0;
        if (di > 1e-9 && sphi > 0.0) {
            double want = -exp(-ilo) * expm1(-di);
            kappa = want / sphi;
            if (!(kappa > 0.5 && kappa < 2.0)) kappa = 1.0;   /* phi's fit went negative: keep the rule */
        }
        for (int ch = 0; ch < 3; ch++) col[ch] += t0 * kappa * add[ch];
        lo = hi;
        ilo = ihi;
        if (ilo > cap) break;
    }
    *tau += total;
}

void rv_march(const rv_job *j, const double a[3], const double b[3], int clip, float out[4])
{
    double d[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    double len = rv_len(j, d);
    double lo = 0.0, hi = 1.0;
    const int n[3] = {j->nx, j->ny, j->nz};
    out[0] = out[1] = out[2] = 0.0f;
    out[3] = 1.0f;
    for (int ax = 0; ax < 3; ax++) {
        if (fabs(d[ax]) < 1e-300) {
            if (!(a[ax] > -1.0 && a[ax] < (double)n[ax])) return;
            continue;
        }
        double l1 = (-1.0 - a[ax]) / d[ax], l2 = ((double)n[ax] - a[ax]) / d[ax];
        if (l1 > l2) { double tmp = l1; l1 = l2; l2 = tmp; }
        if (l1 > lo) lo = l1;
        if (l2 < hi) hi = l2;
    }
    if (clip == 1 && len > 0.0) {
        if (j->clip_start / len > lo) lo = j->clip_start / len;
        if (j->clip_end / len < hi) hi = j->clip_end / len;
    } else if (clip == 2) {     /* orthographic: depths from the camera plane, linear along the ray */
        double da = rv_plane_depth(j, a), dd = rv_plane_depth(j, b) - da;
        if (dd > 0.0) {
            if ((j->clip_start - da) / dd > lo) lo = (j->clip_start - da) / dd;
            if ((j->clip_end - da) / dd < hi) hi = (j->clip_end - da) / dd;
        }
    }
    if (!(hi > lo) || len <= 0.0) return;

    double tau = 0.0, col[3] = {0, 0, 0};
    double next[3], step[3];
    for (int ax = 0; ax < 3; ax++) {
        if (fabs(d[ax]) < 1e-300) { next[ax] = INFINITY; step[ax] = INFINITY; continue; }
        double x0 = a[ax] + lo * d[ax];
        double k = d[ax] > 0 ? floor(x0) + 1.0 : ceil(x0) - 1.0;
        next[ax] = (k - a[ax]) / d[ax];
        step[ax] = 1.0 / fabs(d[ax]);
        while (next[ax] <= lo) next[ax] += step[ax];
    }
    double l0 = lo;
    double m0[4], x[3];
    for (int ax = 0; ax < 3; ax++) x[ax] = a[ax] + l0 * d[ax];
    sample_medium_d(j, x, m0);
    while (l0 < hi) {
        double l1 = hi;
        for (int ax = 0; ax < 3; ax++) if (next[ax] < l1) l1 = next[ax];
        for (int ax = 0; ax < 3; ax++) if (next[ax] <= l1) next[ax] += step[ax];
        if (l1 - l0 > 1e-12) {
            double y[4][4];   /* [channel: phi, psi0..2][sample] */
            for (int ch = 0; ch < 4; ch++) y[ch][0] = m0[ch];
            for (int s = 1; s <= 3; s++) {
                double ls = l0 + (l1 - l0) * s / 3.0, ms[4];
                for (int ax = 0; ax < 3; ax++) x[ax] = a[ax] + ls * d[ax];
                sample_medium_d(j, x, ms);
                for (int ch = 0; ch < 4; ch++) y[ch][s] = ms[ch];
                if (s == 3) memcpy(m0, ms, sizeof ms);
            }
            double cp[4], cq[3][4];
            cubic_fit(y[0], cp);
            for (int ch = 0; ch < 3; ch++) cubic_fit(y[ch + 1], cq[ch]);
            piece((l1 - l0) * len, cp, cq, &tau, col);
        }
        l0 = l1;
        if (tau > 120.0) break;   /* nothing beyond shows through, even at float's range */
    }
    for (int ch = 0; ch < 3; ch++) out[ch] = col[ch] < (double)FLT_MAX ? (float)col[ch] : FLT_MAX;
    out[3] = (float)exp(-tau);
}

typedef struct {
    long total;
    const int64_t *points;   /* optional (total, 3) voxel indices; NULL: every voxel in order */
} exact_arg;

static void exact_task(rv_job *j, int tid, int nth, rv_barrier *bar, void *argp)
{
    (void)bar;
    const exact_arg *arg = argp;
    double far = 4.0 * ((double)j->nx + j->ny + j->nz + 4.0);
    double un = sqrt(j->dir[0] * j->dir[0] + j->dir[1] * j->dir[1] + j->dir[2] * j->dir[2]);
    for (long v = tid; v < arg->total; v += nth) {
        long i, y, k;
        if (arg->points) {
            i = (long)arg->points[3 * v];
            y = (long)arg->points[3 * v + 1];
            k = (long)arg->points[3 * v + 2];
        } else {
            long rem = v % ((long)j->ny * j->nz);
            i = v / ((long)j->ny * j->nz);
            y = rem / j->nz;
            k = rem % j->nz;
        }
        double b[3] = {(double)i, (double)y, (double)k}, a[3];
        float o[4];
        if (j->ortho) {
            for (int ax = 0; ax < 3; ax++) a[ax] = b[ax] - j->dir[ax] / un * far;
            rv_march(j, a, b, j->plane_clip ? 2 : 0, o);
        } else {
            rv_march(j, j->eye, b, 1, o);
        }
        for (int ch = 0; ch < 3; ch++) j->out_c[3 * v + ch] = o[ch];
        j->out_t[v] = o[3];
    }
}

int rv_run_exact(rv_job *j)
{
    exact_arg arg = {(long)j->nx * j->ny * j->nz, NULL};
    return rv_parallel(j, j->nthreads, exact_task, &arg);
}

int rv_run_exact_at(rv_job *j, const int64_t *points, long count)
{
    exact_arg arg = {count, points};
    return rv_parallel(j, j->nthreads, exact_task, &arg);
}
