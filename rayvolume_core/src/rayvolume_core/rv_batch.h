/* Batched shell update: the voxels of one shell are independent, so their arithmetic is done
 * in structure-of-arrays form over a batch, where the compiler vectorizes it.  Geometry and
 * memory gathers stay scalar; shifts, blends, limiter and step run across the batch. */
#ifndef RV_BATCH_H
#define RV_BATCH_H

#include <string.h>

#include "rv_common.h"

#define RV_BATCH 32
#define RV_MAXQ 19           /* 3 triangle points, then 16 cubic points */

typedef struct {
    int cnt, nq;
    rv_cell *own[RV_BATCH];  /* the cell written; its medium is already in place */
    long outv[RV_BATCH];     /* sub-grid: flat output voxel to copy the result to, or -1 */
    float rpo[RV_BATCH];     /* crossing point's distance from the eye, minus rad0 */
    double rp[RV_BATCH];
    float dstep[RV_BATCH];   /* world length of the step, clipped */
    const rv_cell *q[RV_MAXQ][RV_BATCH];   /* stencil cells, NULL outside the padded box */
    const float *qr[RV_MAXQ][RV_BATCH];    /* their distance from the eye, minus rad0 */
    float w[RV_MAXQ][RV_BATCH];  /* 0..2: barycentric (w0 unused), 3..18: the cubic block */
    unsigned char cubic[RV_BATCH];
} rv_batch;

/* exp without branches, for vector loops; same accuracy as rv_exp. */
static inline float rv_exp_v(float x)
{
    float xc = x < -87.0f ? -87.0f : (x > 88.0f ? 88.0f : x);
    float t = xc * 1.44269504088896341f;
    float r = (t + 12582912.0f) - 12582912.0f;
    float f = t - r;
    float p = 1.0f + f * (0.693147181f + f * (0.240226507f + f * (0.0555041087f +
              f * (0.00961812911f + f * (0.00133335581f + f * 0.000154035304f)))));
    union { float f; int32_t i; } u;
    u.i = ((int32_t)r + 127) << 23;
    return x < -87.0f ? 0.0f : p * u.f;
}


/* Eight 32-byte cells (src[p]: 8 floats each) into eight channel rows (dst[ch][p]): an 8x8
 * transpose, one load per cell and three rounds of shuffles, where element-wise copies would
 * cost a store per float. */
static inline void rv_transpose8(const float *const src[8], float *const dst[8])
{
    rv_v8 r[8], s[8], t[8];
    /* (unrolled, or GCC copies the cells through the stack in halves, and the reloads stall) */
#pragma GCC unroll 8
    for (int p = 0; p < 8; p++) memcpy(&r[p], src[p], sizeof r[p]);
    for (int p = 0; p < 8; p += 2) {
        s[p] = RV_SHUFFLE8(r[p], r[p + 1], 0, 8, 1, 9, 4, 12, 5, 13);
        s[p + 1] = RV_SHUFFLE8(r[p], r[p + 1], 2, 10, 3, 11, 6, 14, 7, 15);
    }
    for (int p = 0; p < 8; p += 4)
        for (int q = 0; q < 2; q++) {
            t[p + q] = RV_SHUFFLE8(s[p + q], s[p + q + 2], 0, 1, 8, 9, 4, 5, 12, 13);
            t[p + q + 2] = RV_SHUFFLE8(s[p + q], s[p + q + 2], 2, 3, 10, 11, 6, 7, 14, 15);
        }
    /* t[q] holds channels (c, c + 4) of points 0-3 in its halves, t[q + 4] those of points 4-7,
     * with c = 0, 2, 1, 3 for q = 0..3 */
    static const int chan_lo[4] = {0, 2, 1, 3};
#pragma GCC unroll 4
    for (int q = 0; q < 4; q++) {
        rv_v8 lo = RV_SHUFFLE8(t[q], t[q + 4], 0, 1, 2, 3, 8, 9, 10, 11);
        rv_v8 hi = RV_SHUFFLE8(t[q], t[q + 4], 4, 5, 6, 7, 12, 13, 14, 15);
        memcpy(dst[chan_lo[q]], &lo, sizeof lo);
        memcpy(dst[chan_lo[q] + 4], &hi, sizeof hi);
    }
}

/* Eight 16-byte entries (src[p]: 4 floats each) into four channel registers (c[ch][p]): two
 * entries per register (p and p + 4), then a 4x4 transpose within each half. */
static inline __attribute__((always_inline)) void rv_transpose4x8v(const float *const src[8], rv_v8 c[4])
{
    rv_v8 r[4];
    for (int p = 0; p < 4; p++) {
        rv_v4 a, b;
        memcpy(&a, src[p], sizeof a);
        memcpy(&b, src[p + 4], sizeof b);
#if RV_HAVE_CONCAT4
        r[p] = RV_CONCAT4(a, b);
#else
        /* (through memory: slower, a store-forwarding stall per register) */
        float both[8];
        memcpy(both, &a, sizeof a);
        memcpy(both + 4, &b, sizeof b);
        memcpy(&r[p], both, sizeof r[p]);
#endif
    }
    rv_v8 s0 = RV_SHUFFLE8(r[0], r[1], 0, 8, 1, 9, 4, 12, 5, 13);
    rv_v8 s1 = RV_SHUFFLE8(r[0], r[1], 2, 10, 3, 11, 6, 14, 7, 15);
    rv_v8 s2 = RV_SHUFFLE8(r[2], r[3], 0, 8, 1, 9, 4, 12, 5, 13);
    rv_v8 s3 = RV_SHUFFLE8(r[2], r[3], 2, 10, 3, 11, 6, 14, 7, 15);
    c[0] = RV_SHUFFLE8(s0, s2, 0, 1, 8, 9, 4, 5, 12, 13);
    c[1] = RV_SHUFFLE8(s0, s2, 2, 3, 10, 11, 6, 7, 14, 15);
    c[2] = RV_SHUFFLE8(s1, s3, 0, 1, 8, 9, 4, 5, 12, 13);
    c[3] = RV_SHUFFLE8(s1, s3, 2, 3, 10, 11, 6, 7, 14, 15);
}

/* (one per CPU level, rv_platform.h) */
RV_LEVELS(void, rv_batch_run, (rv_job *j, rv_batch *b));

#endif
