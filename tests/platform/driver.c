/* The core's kernels without Python, for platforms where no Python runs here (Windows under Wine):
 * builds the test volumes (the same numbers as tests/platform/cases.py makes with numpy), runs every
 * method and projection with 1, 2 and 4 threads, checks that the thread counts agree bit for bit,
 * and writes the 1-thread results to OUT for tools/platform_test.py to compare with Linux x86-64's.
 *     driver OUT            (RAYVOLUME_ISA lowers the CPU level as for the module)
 * Built from the core's own sources (all but the Python glue) by tools/platform_test.py. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "rv_common.h"

enum { NX = 24, NY = 22, NZ = 20, NV = NX * NY * NZ };

/* Only +, -, *, / and comparisons (no libm), in double, rounded once to float: every platform makes
 * the same bits, and numpy makes them too. */
static void volume(int kind, float *ext, float *emi)
{
    for (int x = 0; x < NX; x++)
        for (int y = 0; y < NY; y++)
            for (int z = 0; z < NZ; z++) {
                long v = ((long)x * NY + y) * NZ + z;
                double e, c[3];
                if (kind == 0) {            /* smooth: two soft blobs, coloured emission */
                    double dx = x - 10.5, dy = y - 11.0, dz = z - 9.0;
                    double q1 = 1.0 - (dx * dx + dy * dy + dz * dz) / 49.0;
                    dx = x - 15.5; dy = y - 8.5; dz = z - 12.0;
                    double q2 = 1.0 - (dx * dx + dy * dy + dz * dz) / 16.0;
                    q1 = q1 > 0.0 ? q1 * q1 : 0.0;
                    q2 = q2 > 0.0 ? q2 * q2 : 0.0;
                    e = 0.25 * q1 + 0.4 * q2;
                    c[0] = 0.5 * q1 + 0.1;
                    c[1] = 0.3 * q2;
                    c[2] = 0.2 * q1 * q2 + 0.05;
                } else {                    /* sharp: an absorbing box, an emitting slab through it */
                    int in = x >= NX / 4 && x < 3 * NX / 4 && y >= NY / 4 && y < 3 * NY / 4 && z >= NZ / 4 &&
                             z < 3 * NZ / 4;
                    int slab = x >= NX / 2 - 1 && x < NX / 2 + 2 && y >= 2 && y < NY - 2 && z >= 3 && z < NZ - 3;
                    e = in ? 0.3 : 0.0;
                    c[0] = slab ? 1.0 : 0.0;
                    c[1] = slab ? 0.6 : 0.0;
                    c[2] = slab ? 0.2 : 0.0;
                }
                ext[v] = (float)e;
                for (int ch = 0; ch < 3; ch++) emi[3 * v + ch] = (float)c[ch];
            }
}

static int build(const float *ext, const float *emi, const double view[3], int ortho, int interp, int sub,
                 int threads, float *oc, float *ot)
{
    rv_job j;
    memset(&j, 0, sizeof j);
    for (int i = 0; i < 9; i++) j.m[i] = i % 4 == 0 ? 1.0 : 0.0;
    const long shape[3] = {NX, NY, NZ};
    rv_job_setup(&j, shape, view, ortho, interp, sub, 1, threads, 0.0, 1e300, 0);
    j.out_c = oc;
    j.out_t = ot;
    j.src_ext = ext;
    j.src_emi = emi;
    int held = rv_job_buffers(&j, 0);
    if (held < 0) return -1;
    long bad;
    int which;
    int rc = rv_job_run(&j, 0, NULL, 0, &bad, &which);
    rv_job_release(&j, held);
    return rc == 0 && bad < 0 ? 0 : -1;
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: driver OUT\n");
        return 2;
    }
    rv_isa_init();
    printf("isa %s (best %s)\n", rv_isa_name(rv_isa), rv_isa_name(rv_isa_supported()));
    FILE *out = fopen(argv[1], "wb");
    if (!out) {
        perror(argv[1]);
        return 2;
    }
    static float ext[NV], emi[3 * NV], oc[3][3 * NV], ot[3][NV];
    static const double views[3][3] = {{10.3, 11.1, 9.7}, {-9.5, 30.2, 14.1}, {0.3, -0.8, 0.5}};
    static const char *vnames[3] = {"inside", "outside", "ortho"};
    static const int threads[3] = {1, 2, 4};
    int failed = 0, runs = 0;
    for (int kind = 0; kind < 2; kind++) {
        volume(kind, ext, emi);
        for (int w = 0; w < 3; w++)
            for (int interp = 0; interp < 2; interp++)
                for (int sub = 1; sub <= 3; sub += 2) {
                    int same = 1;
                    for (int t = 0; t < 3; t++) {
                        if (build(ext, emi, views[w], w == 2, interp, sub, threads[t], oc[t], ot[t]) != 0) {
                            printf("FAIL %s %s %s%d: build failed\n", kind ? "sharp" : "smooth", vnames[w],
                                   interp ? "cubic" : "linear", sub);
                            return 1;
                        }
                        runs++;
                        if (t > 0)
                            same &= !memcmp(oc[t], oc[0], sizeof oc[0]) && !memcmp(ot[t], ot[0], sizeof ot[0]);
                    }
                    printf("%s %s %s %s%d\n", same ? "ok  " : "FAIL", kind ? "sharp" : "smooth", vnames[w],
                           interp ? "cubic" : "linear", sub);
                    failed += !same;
                    fwrite(oc[0], sizeof(float), 3 * NV, out);
                    fwrite(ot[0], sizeof(float), NV, out);
                }
    }
    fclose(out);
    printf("%d builds, %d cases where thread counts differ\n", runs, failed);
    return failed ? 1 : 0;
}
