/* The vectorizable half of the voxel-lattice shell update (see rv_batch.h). */
#include <string.h>

#include "rv_batch.h"

typedef struct {
    float c0[RV_BATCH], c1[RV_BATCH], c2[RV_BATCH], t[RV_BATCH];
} rv_soa4;

typedef struct {
    float phi[RV_BATCH], p0[RV_BATCH], p1[RV_BATCH], p2[RV_BATCH];
} rv_soa_med;

/* Gather stencil point k of every voxel, shifted to the crossing point's distance. */
static inline __attribute__((always_inline)) void gather_shifted(const rv_job *j, const rv_batch *b, int k, rv_soa4 *v, rv_soa_med *m)
{
    const int n = b->cnt;
    float delta[RV_BATCH];
    int i0 = 0;
    for (; i0 + 8 <= n; i0 += 8) {
        const float *src[8];
        int full = 1;
        for (int p = 0; p < 8; p++) {
            src[p] = (const float *)b->q[k][i0 + p];
            full &= src[p] != NULL;
        }
        if (!full) break;
        float *const dst[8] = {&v->c0[i0], &v->c1[i0], &v->c2[i0], &v->t[i0],
                               &m->phi[i0], &m->p0[i0], &m->p1[i0], &m->p2[i0]};
        rv_transpose8(src, dst);
    }
    for (int i = 0; i < n; i++) {
        const rv_cell *c = b->q[k][i];
        if (i < i0) {
            /* values already in place */
        } else if (!c) {
            v->c0[i] = v->c1[i] = v->c2[i] = 0.0f;
            v->t[i] = 1.0f;
            m->phi[i] = m->p0[i] = m->p1[i] = m->p2[i] = 0.0f;
            delta[i] = 0.0f;
            continue;
        } else {
            v->c0[i] = c->c[0];
            v->c1[i] = c->c[1];
            v->c2[i] = c->c[2];
            v->t[i] = c->t;
            m->phi[i] = c->phi;
            m->p0[i] = c->psi[0];
            m->p1[i] = c->psi[1];
            m->p2[i] = c->psi[2];
        }
        if (!j->correct) delta[i] = 0.0f;
        else if (j->clipped) {
            double rq = *b->qr[k][i] + j->rad0, rp = b->rp[i];
            delta[i] = rq >= rp ? (float)rv_clipped(j, rp, rq) : -(float)rv_clipped(j, rq, rp);
        } else {
            delta[i] = *b->qr[k][i] - b->rpo[i];
        }
    }
    if (!j->correct) return;
    float x[RV_BATCH], xmax = 0.0f;
    for (int i = 0; i < n; i++) {
        x[i] = m->phi[i] * delta[i];
        float a = fabsf(x[i]);
        xmax = a > xmax ? a : xmax;
    }
    if (xmax < 0.25f) {
        /* thin media, the common case: (e^x - 1) / x as a series, no exp and no division */
        for (int i = 0; i < n; i++) {
            float xi = x[i];
            float e = 1.0f + xi * (0.5f + xi * (1.0f / 6 + xi * (1.0f / 24 + xi * (1.0f / 120 + xi * (1.0f / 720 +
                      xi * (1.0f / 5040))))));
            float g = 1.0f + xi * e;
            float k2 = v->t[i] * delta[i] * e;
            float t = v->t[i] * g;
            v->t[i] = t > 1.0f ? 1.0f : t;
            float a0 = v->c0[i] - k2 * m->p0[i], a1 = v->c1[i] - k2 * m->p1[i], a2 = v->c2[i] - k2 * m->p2[i];
            v->c0[i] = a0 > 0.0f ? (a0 < FLT_MAX ? a0 : FLT_MAX) : 0.0f;
            v->c1[i] = a1 > 0.0f ? (a1 < FLT_MAX ? a1 : FLT_MAX) : 0.0f;
            v->c2[i] = a2 > 0.0f ? (a2 < FLT_MAX ? a2 : FLT_MAX) : 0.0f;
        }
        return;
    }
    for (int i = 0; i < n; i++) {
        float x = m->phi[i] * delta[i];
        float small = fabsf(x) < 1e-3f ? 1.0f : 0.0f;
        float xs = small > 0.0f ? 1.0f : x;
        float ge = rv_exp_v(x > 80.0f ? 80.0f : x);
        float g = small > 0.0f ? 1.0f + x * (1.0f + 0.5f * x) : ge;
        float e = small > 0.0f ? 1.0f + x * (0.5f + x * (1.0f / 6.0f)) : (ge - 1.0f) / xs;
        float k2 = v->t[i] * delta[i] * e;
        float t = v->t[i] * g;
        v->t[i] = t > 1.0f ? 1.0f : t;
        float a0 = v->c0[i] - k2 * m->p0[i], a1 = v->c1[i] - k2 * m->p1[i], a2 = v->c2[i] - k2 * m->p2[i];
        v->c0[i] = a0 > 0.0f ? (a0 < FLT_MAX ? a0 : FLT_MAX) : 0.0f;
        v->c1[i] = a1 > 0.0f ? (a1 < FLT_MAX ? a1 : FLT_MAX) : 0.0f;
        v->c2[i] = a2 > 0.0f ? (a2 < FLT_MAX ? a2 : FLT_MAX) : 0.0f;
    }
}

void RV_ISA(rv_batch_run)(rv_job *j, rv_batch *b)
{
    const int n = b->cnt;
    if (n == 0) return;
    rv_soa4 v0, v, lin, lo, hi;
    rv_soa_med m0, m, med;

    gather_shifted(j, b, 0, &v0, &m0);
    lin = v0;
    lo = v0;
    hi = v0;
    /* the medium as a sum of non-negative terms: a lerp from a dense point with a weight near 1
     * cancels, and loses the ratio of emission to extinction (C = S (1 - t)) to rounding */
    for (int i = 0; i < n; i++) {
        float w0 = 1.0f - b->w[1][i] - b->w[2][i];
        w0 = w0 > 0.0f ? w0 : 0.0f;
        med.phi[i] = w0 * m0.phi[i];
        med.p0[i] = w0 * m0.p0[i];
        med.p1[i] = w0 * m0.p1[i];
        med.p2[i] = w0 * m0.p2[i];
    }
    for (int k = 1; k < 3; k++) {
        gather_shifted(j, b, k, &v, &m);
        const float *w = b->w[k];
        for (int i = 0; i < n; i++) {
            /* v0 + w1 (v1 - v0) + w2 (v2 - v0): equal inputs give that value exactly */
            lin.c0[i] += w[i] * (v.c0[i] - v0.c0[i]);
            lin.c1[i] += w[i] * (v.c1[i] - v0.c1[i]);
            lin.c2[i] += w[i] * (v.c2[i] - v0.c2[i]);
            lin.t[i] += w[i] * (v.t[i] - v0.t[i]);
            med.phi[i] += w[i] * m.phi[i];
            med.p0[i] += w[i] * m.p0[i];
            med.p1[i] += w[i] * m.p1[i];
            med.p2[i] += w[i] * m.p2[i];
            lo.c0[i] = v.c0[i] < lo.c0[i] ? v.c0[i] : lo.c0[i];
            lo.c1[i] = v.c1[i] < lo.c1[i] ? v.c1[i] : lo.c1[i];
            lo.c2[i] = v.c2[i] < lo.c2[i] ? v.c2[i] : lo.c2[i];
            lo.t[i] = v.t[i] < lo.t[i] ? v.t[i] : lo.t[i];
            hi.c0[i] = v.c0[i] > hi.c0[i] ? v.c0[i] : hi.c0[i];
            hi.c1[i] = v.c1[i] > hi.c1[i] ? v.c1[i] : hi.c1[i];
            hi.c2[i] = v.c2[i] > hi.c2[i] ? v.c2[i] : hi.c2[i];
            hi.t[i] = v.t[i] > hi.t[i] ? v.t[i] : hi.t[i];
        }
    }
    for (int i = 0; i < n; i++) {
        lin.c0[i] = lin.c0[i] > 0.0f ? lin.c0[i] : 0.0f;
        lin.c1[i] = lin.c1[i] > 0.0f ? lin.c1[i] : 0.0f;
        lin.c2[i] = lin.c2[i] > 0.0f ? lin.c2[i] : 0.0f;
        lin.t[i] = lin.t[i] > 0.0f ? lin.t[i] : 0.0f;
        med.phi[i] = med.phi[i] > 0.0f ? med.phi[i] : 0.0f;
        med.p0[i] = med.p0[i] > 0.0f ? med.p0[i] : 0.0f;
        med.p1[i] = med.p1[i] > 0.0f ? med.p1[i] : 0.0f;
        med.p2[i] = med.p2[i] > 0.0f ? med.p2[i] : 0.0f;
    }

    if (b->nq > 3) {
        rv_soa4 cub;
        memset(&cub, 0, sizeof cub);
        for (int k = 3; k < b->nq; k++) {
            gather_shifted(j, b, k, &v, &m);
            const float *w = b->w[k];
            for (int i = 0; i < n; i++) {
                /* relative to the linear value: values close together lose less to rounding */
                cub.c0[i] += w[i] * (v.c0[i] - lin.c0[i]);
                cub.c1[i] += w[i] * (v.c1[i] - lin.c1[i]);
                cub.c2[i] += w[i] * (v.c2[i] - lin.c2[i]);
                cub.t[i] += w[i] * (v.t[i] - lin.t[i]);
            }
        }
        for (int i = 0; i < n; i++) {
            if (!b->cubic[i]) continue;
            float l4[4] = {lin.c0[i], lin.c1[i], lin.c2[i], lin.t[i]};
            const float c4[4] = {l4[0] + cub.c0[i], l4[1] + cub.c1[i], l4[2] + cub.c2[i], l4[3] + cub.t[i]};
            const float lo4[4] = {lo.c0[i], lo.c1[i], lo.c2[i], lo.t[i]};
            const float hi4[4] = {hi.c0[i], hi.c1[i], hi.c2[i], hi.t[i]};
            rv_limit(l4, c4, lo4, hi4);
            lin.c0[i] = l4[0];
            lin.c1[i] = l4[1];
            lin.c2[i] = l4[2];
            lin.t[i] = l4[3];
        }
    }

    /* step from the crossing point to the voxel, trapezoid medium */
    rv_soa_med own;
    for (int i = 0; i < n; i++) {
        const rv_cell *c = b->own[i];
        own.phi[i] = c->phi;
        own.p0[i] = c->psi[0];
        own.p1[i] = c->psi[1];
        own.p2[i] = c->psi[2];
    }
    rv_soa4 res;
    float ymax = 0.0f;
    for (int i = 0; i < n; i++) {
        float y = 0.5f * (med.phi[i] + own.phi[i]) * b->dstep[i];
        ymax = y > ymax ? y : ymax;
    }
    if (ymax < 0.25f) {
        /* thin media: series for exp(-y) and (1 - exp(-y)) / y */
        for (int i = 0; i < n; i++) {
            float d = b->dstep[i];
            float y = 0.5f * (med.phi[i] + own.phi[i]) * d;
            float f = 1.0f - y * (0.5f - y * (1.0f / 6 - y * (1.0f / 24 - y * (1.0f / 120 - y * (1.0f / 720 -
                      y * (1.0f / 5040))))));
            float tw = lin.t[i] * d * f;
            float a0 = lin.c0[i] + tw * 0.5f * (med.p0[i] + own.p0[i]);
            float a1 = lin.c1[i] + tw * 0.5f * (med.p1[i] + own.p1[i]);
            float a2 = lin.c2[i] + tw * 0.5f * (med.p2[i] + own.p2[i]);
            res.c0[i] = a0 < FLT_MAX ? a0 : FLT_MAX;
            res.c1[i] = a1 < FLT_MAX ? a1 : FLT_MAX;
            res.c2[i] = a2 < FLT_MAX ? a2 : FLT_MAX;
            res.t[i] = lin.t[i] * (1.0f - y * f);
        }
    } else for (int i = 0; i < n; i++) {
        float phi = 0.5f * (med.phi[i] + own.phi[i]);
        float d = b->dstep[i];
        float y = phi * d;
        float small = y < 1e-3f ? 1.0f : 0.0f;
        float et_big = rv_exp_v(-y);
        float phs = small > 0.0f ? 1.0f : phi;
        float et = small > 0.0f ? 1.0f - y * (1.0f - 0.5f * y) : et_big;
        float gl = small > 0.0f ? d * (1.0f - y * (0.5f - y * (1.0f / 6.0f))) : (1.0f - et_big) / phs;
        float tw = lin.t[i] * gl;
        float a0 = lin.c0[i] + tw * 0.5f * (med.p0[i] + own.p0[i]);
        float a1 = lin.c1[i] + tw * 0.5f * (med.p1[i] + own.p1[i]);
        float a2 = lin.c2[i] + tw * 0.5f * (med.p2[i] + own.p2[i]);
        res.c0[i] = a0 < FLT_MAX ? a0 : FLT_MAX;
        res.c1[i] = a1 < FLT_MAX ? a1 : FLT_MAX;
        res.c2[i] = a2 < FLT_MAX ? a2 : FLT_MAX;
        res.t[i] = lin.t[i] * et;
    }
    for (int i = 0; i < n; i++) {
        rv_cell *c = b->own[i];
        c->c[0] = res.c0[i];
        c->c[1] = res.c1[i];
        c->c[2] = res.c2[i];
        c->t = res.t[i];
        long o = b->outv[i];
        if (o >= 0) {
            rv_put_voxel(j, o, c->c, c->t);
        }
    }
}
