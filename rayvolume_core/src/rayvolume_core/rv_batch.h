/* Batched shell update: the voxels of one shell are independent, so their arithmetic is done
 * in structure-of-arrays form over a batch, where the compiler vectorizes it.  Geometry and
 * memory gathers stay scalar; shifts, blends, limiter and step run across the batch. */
#ifndef RV_BATCH_H
#define RV_BATCH_H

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
    float w[RV_MAXQ][RV_BATCH];  /* 0..2: barycentric (w0 unused), 3..18: Catmull-Rom */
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

void rv_batch_run(rv_job *j, rv_batch *b);

#endif
