/* Python glue of the ray-volume core: buffer-protocol inputs checked here, kernels run with the
 * GIL released, one exit path releasing every buffer.  Limited API 3.11: one abi3 wheel. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stdlib.h>
#include <string.h>
#include <pthread.h>
#include <unistd.h>

#include "rv_common.h"
#include "rv_pybuf.h"

typedef struct {
    Py_buffer ext, emi, col, tra;
    int have_ext, have_emi, have_col, have_tra;
} rv_buffers;

static void release(rv_buffers *b)
{
    if (b->have_ext) PyBuffer_Release(&b->ext);
    if (b->have_emi) PyBuffer_Release(&b->emi);
    if (b->have_col) PyBuffer_Release(&b->col);
    if (b->have_tra) PyBuffer_Release(&b->tra);
}

static int get_buffer(PyObject *obj, Py_buffer *view, int writable, const char *name, int ndim,
                      const Py_ssize_t *shape, int last)
{
    if (rv_float32_buffer(obj, view, writable, name) != 0) return -1;
    if (view->ndim != ndim || (last && view->shape[ndim - 1] != last)) {
        PyErr_Format(PyExc_ValueError, "%s must have %d dimensions%s", name, ndim,
                     last ? " with the last of size 3" : "");
        PyBuffer_Release(view);
        return -1;
    }
    if (shape) {
        for (int a = 0; a < 3; a++) {
            if (view->shape[a] != shape[a]) {
                PyErr_Format(PyExc_ValueError, "%s shape does not match extinction's (%zd, %zd, %zd)", name,
                             shape[0], shape[1], shape[2]);
                PyBuffer_Release(view);
                return -1;
            }
        }
    }
    return 0;
}

static int read_doubles(PyObject *seq, double *out, Py_ssize_t n, const char *name)
{
    if (!PySequence_Check(seq) || PySequence_Size(seq) != n) {
        PyErr_Clear();
        PyErr_Format(PyExc_ValueError, "%s must be a sequence of %zd numbers", name, n);
        return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = PySequence_GetItem(seq, i);
        out[i] = item ? PyFloat_AsDouble(item) : -1.0;
        Py_XDECREF(item);
        if (out[i] == -1.0 && PyErr_Occurred()) {
            PyErr_Clear();
            PyErr_Format(PyExc_TypeError, "%s must contain numbers", name);
            return -1;
        }
        if (!isfinite(out[i])) {
            PyErr_Format(PyExc_ValueError, "%s must be finite", name);
            return -1;
        }
    }
    return 0;
}

/* Copy the medium into the padded cells, and reset the zero-medium padding (t = 1, C = 0);
 * returns the flat index of the first invalid voxel and which input it was in (1: extinction,
 * 2: emission), or -1. */
static const rv_cell empty_cell = {{0.0f, 0.0f, 0.0f}, 1.0f, 0.0f, {0.0f, 0.0f, 0.0f}};

/* A voxel's medium (extinction, emission RGB) as one 16-byte vector: emission's three floats
 * loaded with the one before them, whose place the extinction takes (z >= 1 of a row, so that the
 * load stays inside the array); one vector store instead of four scalar ones. */
typedef float rv_v4 __attribute__((vector_size(16)));
static inline rv_v4 medium_of(const float *ext, const float *emi, long v)
{
    rv_v4 m;
    memcpy(&m, emi + 3 * v - 1, sizeof m);
    m[0] = ext[v];
    return m;
}

/* First invalid value of one row (nz voxels), or -1; which = 1: extinction, 2: emission. */
static long row_first_bad(const float *ext, const float *emi, long nz, int *which)
{
    int ok = 1;
    for (long z = 0; z < nz; z++) ok &= ext[z] >= 0.0f && ext[z] <= FLT_MAX;
    for (long z = 0; z < 3 * nz; z++) ok &= emi[z] >= 0.0f && emi[z] <= FLT_MAX;
    if (ok) return -1;
    for (long z = 0; z < nz; z++) {
        if (!(ext[z] >= 0.0f && ext[z] <= FLT_MAX)) { *which = 1; return z; }
        for (int ch = 0; ch < 3; ch++)
            if (!(emi[3 * z + ch] >= 0.0f && emi[3 * z + ch] <= FLT_MAX)) { *which = 2; return z; }
    }
    return -1;
}

long rv_fill(rv_job *j, const float *ext, const float *emi, long x0, long x1, int write, int *which)
{
    for (long x = x0; x < x1; x++)
        for (long y = -1; y <= j->ny; y++) {
            rv_cell *row = &j->cells[rv_idx(j, x, y, -1)];
            float *mrow = j->med ? j->med + 4 * rv_idx(j, x, y, -1) : NULL;
            if (x < 0 || y < 0 || x == j->nx || y == j->ny) {
                if (write && mrow)
                    memset(mrow, 0, 4 * sizeof(float) * (size_t)j->pz);
                else if (write)
                    for (long z = 0; z < j->pz; z++) row[z] = empty_cell;
                continue;
            }
            long v = ((long)x * j->ny + y) * j->nz;
            long bad = row_first_bad(ext + v, emi + 3 * v, j->nz, which);
            if (bad >= 0) return v + bad;
            if (!write) continue;
            if (mrow) {
                memset(mrow, 0, 4 * sizeof(float));
                memset(mrow + 4 * (j->pz - 1), 0, 4 * sizeof(float));
                mrow += 4;
                mrow[0] = ext[v];
                memcpy(mrow + 1, emi + 3 * v, 3 * sizeof(float));
                for (long z = 1; z < j->nz; z++) {
                    rv_v4 m = medium_of(ext, emi, v + z);
                    memcpy(mrow + 4 * z, &m, sizeof m);
                }
                continue;
            }
            row[0] = empty_cell;
            row[j->pz - 1] = empty_cell;
            row++;
            row[0] = empty_cell;
            row[0].phi = ext[v];
            memcpy(row[0].psi, emi + 3 * v, 3 * sizeof(float));
            const rv_v4 start = {0.0f, 0.0f, 0.0f, 1.0f};     /* C = 0, t = 1 */
            for (long z = 1; z < j->nz; z++) {
                rv_v4 m = medium_of(ext, emi, v + z);
                memcpy(row[z].c, &start, sizeof start);
                memcpy(&row[z].phi, &m, sizeof m);
            }
        }
    return -1;
}

typedef struct {
    const float *ext, *emi;
    long bad[256];
    int which[256];
} fill_arg;

static void fill_task(rv_job *j, int tid, int nth, rv_barrier *bar, void *argp)
{
    (void)bar;
    fill_arg *a = argp;
    long span = j->nx + 2;
    long x0 = -1 + span * tid / nth, x1 = -1 + span * (tid + 1) / nth;
    a->which[tid] = 0;
    a->bad[tid] = rv_fill(j, a->ext, a->emi, x0, x1, 1, &a->which[tid]);
}

/* Parallel fill; the first invalid voxel in memory order is the one reported. */
static long fill_all(rv_job *j, const float *ext, const float *emi, int *which)
{
    fill_arg a;
    a.ext = ext;
    a.emi = emi;
    int nth = j->nthreads > 256 ? 256 : j->nthreads;
    if (j->nx + 2 < nth) nth = 1;
    for (int t = 0; t < nth; t++) a.bad[t] = -1;
    if (rv_parallel(j, nth, fill_task, &a) != 0) return rv_fill(j, ext, emi, -1, j->nx + 1, 1, which);
    for (int t = 0; t < nth; t++)
        if (a.bad[t] >= 0) {
            *which = a.which[t];
            return a.bad[t];
        }
    return -1;
}

/* The padded working arrays are kept between builds: a fly-through rebuilds the same grid every
 * frame, and fresh pages cost the kernel a zeroing pass and a fault per 4 KiB. */
static struct {
    pthread_mutex_t lock;
    void *cells, *rad;
    size_t ncell;
} cache = {PTHREAD_MUTEX_INITIALIZER, NULL, NULL, 0};

static int take_buffers(rv_job *j, size_t ncell)
{
    if (pthread_mutex_trylock(&cache.lock) == 0) {
        if (cache.ncell < ncell || cache.ncell > 4 * ncell) {
            free(cache.cells);
            free(cache.rad);
            cache.cells = rv_alloc_lines(ncell * sizeof(rv_cell));
            cache.rad = malloc(ncell * sizeof(float));
            cache.ncell = (cache.cells && cache.rad) ? ncell : 0;
            if (!cache.ncell) {
                free(cache.cells);
                free(cache.rad);
                cache.cells = cache.rad = NULL;
                pthread_mutex_unlock(&cache.lock);
                return -1;
            }
        }
        j->cells = cache.cells;
        j->rad = cache.rad;
        return 1;   /* holds the lock until give_buffers */
    }
    /* another build (another Python thread) has the cache: work on private arrays */
    j->cells = rv_alloc_lines(ncell * sizeof(rv_cell));
    j->rad = malloc(ncell * sizeof(float));
    if (!j->cells || !j->rad) {
        free(j->cells);
        free(j->rad);
        j->cells = NULL;
        j->rad = NULL;
        return -1;
    }
    return 0;
}

static void give_buffers(rv_job *j, int cached)
{
    if (cached == 1) pthread_mutex_unlock(&cache.lock);
    else if (cached == 0) {
        free(j->cells);
        free(j->rad);
    }
    j->cells = NULL;
    j->rad = NULL;
}

static int default_threads(void)
{
    long n = 1;
#ifdef _SC_NPROCESSORS_ONLN
    n = sysconf(_SC_NPROCESSORS_ONLN);
#endif
    return n < 1 ? 1 : (n > 256 ? 256 : (int)n);
}

static const char build_doc[] =
    "_build(extinction, emission, color_out, transmittance_out, view, ortho, index_to_world, "
    "interpolation, subgrid, correct, threads, clip_start, clip_end, exact)\n"
    "Low-level entry; use rayvolume_core.build().";

static PyObject *py_build(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *ext_o, *emi_o, *col_o, *tra_o, *view_o, *m_o;
    int ortho, interp, subgrid, correct, threads, exact;
    double clip_start, clip_end;
    PyObject *pts_o = Py_None;
    if (!PyArg_ParseTuple(args, "OOOOOpOiipiddp|O", &ext_o, &emi_o, &col_o, &tra_o, &view_o, &ortho, &m_o,
                          &interp, &subgrid, &correct, &threads, &clip_start, &clip_end, &exact, &pts_o))
        return NULL;
    Py_buffer pts;
    int have_pts = 0;
    long npts = 0;

    rv_buffers b;
    memset(&b, 0, sizeof b);
    rv_job j;
    memset(&j, 0, sizeof j);
    PyObject *result = NULL;
    double view[3];
    int held = -1;

    if (interp != RV_LINEAR && interp != RV_CUBIC) {
        PyErr_SetString(PyExc_ValueError, "interpolation must be linear or cubic");
        goto done;
    }
    if (subgrid != 1 && subgrid != 3) {
        PyErr_SetString(PyExc_ValueError, "subgrid must be 1 or 3");
        goto done;
    }
    if (read_doubles(view_o, view, 3, ortho ? "direction" : "eye") != 0) goto done;
    if (read_doubles(m_o, j.m, 9, "index_to_world") != 0) goto done;
    if (!(clip_start >= 0.0) || !(clip_end > clip_start) || isnan(clip_end)) {
        PyErr_SetString(PyExc_ValueError, "clip_start must be >= 0 and below clip_end");
        goto done;
    }
    if (ortho && view[0] == 0.0 && view[1] == 0.0 && view[2] == 0.0) {
        PyErr_SetString(PyExc_ValueError, "direction must not be zero");
        goto done;
    }
    if (get_buffer(ext_o, &b.ext, 0, "extinction", 3, NULL, 0) != 0) goto done;
    b.have_ext = 1;
    const Py_ssize_t *shape = b.ext.shape;
    if (get_buffer(emi_o, &b.emi, 0, "emission", 4, shape, 3) != 0) goto done;
    b.have_emi = 1;
    if (pts_o != Py_None) {
        if (!exact) {
            PyErr_SetString(PyExc_ValueError, "points is only for the exact reference");
            goto done;
        }
        if (PyObject_GetBuffer(pts_o, &pts, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) != 0) {
            PyErr_Clear();
            PyErr_SetString(PyExc_ValueError, "points must be a C-contiguous int64 array of shape (k, 3)");
            goto done;
        }
        have_pts = 1;
        const char *f = pts.format ? pts.format : "B";
        if (*f == '<' || *f == '=' || *f == '@') f++;
        if (pts.itemsize != 8 || !(f[0] == 'q' || f[0] == 'l') || f[1] || pts.ndim != 2 || pts.shape[1] != 3) {
            PyErr_SetString(PyExc_ValueError, "points must be a C-contiguous int64 array of shape (k, 3)");
            goto done;
        }
        npts = (long)pts.shape[0];
        const int64_t *pp = pts.buf;
        for (long i = 0; i < npts; i++)
            for (int a = 0; a < 3; a++)
                if (pp[3 * i + a] < 0 || pp[3 * i + a] >= shape[a]) {
                    PyErr_Format(PyExc_ValueError, "points[%ld] is outside the grid", i);
                    goto done;
                }
        Py_ssize_t cs[3] = {npts, 3, 0};
        if (get_buffer(col_o, &b.col, 1, "color_out", 2, NULL, 3) != 0) goto done;
        b.have_col = 1;
        if (b.col.shape[0] != cs[0]) {
            PyErr_SetString(PyExc_ValueError, "color_out must have one row per point");
            goto done;
        }
        if (get_buffer(tra_o, &b.tra, 1, "transmittance_out", 1, NULL, 0) != 0) goto done;
        b.have_tra = 1;
        if (b.tra.shape[0] != cs[0]) {
            PyErr_SetString(PyExc_ValueError, "transmittance_out must have one value per point");
            goto done;
        }
    } else {
        if (get_buffer(col_o, &b.col, 1, "color_out", 4, shape, 3) != 0) goto done;
        b.have_col = 1;
        if (get_buffer(tra_o, &b.tra, 1, "transmittance_out", 3, shape, 0) != 0) goto done;
        b.have_tra = 1;
    }
    for (int a = 0; a < 3; a++) {
        if (shape[a] < 1 || shape[a] > (1 << 20)) {
            PyErr_SetString(PyExc_ValueError, "extinction must have between 1 and 2**20 voxels per axis");
            goto done;
        }
    }

    double *m = j.m;
    double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6])
               + m[2] * (m[3] * m[7] - m[4] * m[6]);
    double scale = 0.0;
    for (int i = 0; i < 9; i++) scale = fmax(scale, fabs(m[i]));
    if (!(fabs(det) > 1e-12 * scale * scale * scale) || !isfinite(det)) {
        PyErr_SetString(PyExc_ValueError, "index_to_world must be an invertible 3x3 matrix");
        goto done;
    }
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            j.g[3 * r + c] = m[r] * m[c] + m[3 + r] * m[3 + c] + m[6 + r] * m[6 + c];

    j.nx = (int)shape[0];
    j.ny = (int)shape[1];
    j.nz = (int)shape[2];
    j.px = j.nx + 2;
    j.py = j.ny + 2;
    j.pz = j.nz + 2;
    j.ortho = ortho;
    memcpy(ortho ? j.dir : j.eye, view, sizeof view);
    if (!ortho) {
        for (int a = 0; a < 3; a++) {
            if (fabs(view[a]) > 1e12) {
                PyErr_SetString(PyExc_ValueError, "eye is too far from the grid (over 1e12 voxels): use direction");
                goto done;
            }
        }
    }
    j.interp = interp;
    j.subgrid = subgrid;
    j.correct = correct;
    j.nthreads = threads > 0 ? (threads > 256 ? 256 : threads) : default_threads();
    j.clip_start = clip_start;
    j.clip_end = clip_end;
    j.clipped = clip_start > 0.0 || clip_end < 1e300;
    j.out_c = b.col.buf;
    j.out_t = b.tra.buf;
    j.src_ext = b.ext.buf;
    j.src_emi = b.emi.buf;
    /* the slab-order kernel fills each slab just before it runs, while it is in cache */
    j.slab_fill = !exact && !ortho && rv_persp_slab_order(&j);

    size_t ncell = (size_t)j.px * j.py * j.pz;
    int cached = -1;
    Py_BEGIN_ALLOW_THREADS
    cached = take_buffers(&j, ncell);
    Py_END_ALLOW_THREADS
    if (cached < 0) {
        PyErr_NoMemory();
        goto done;
    }
    held = cached;
    /* the perspective sub-grid reads only the medium from the voxels */
    j.med = !exact && !ortho && subgrid == 3 ? (float *)j.cells : NULL;
    j.stage = j.med ? j.med + 4 * ncell : NULL;     /* 4 floats per voxel of the 8 of a cell */

    int which = 0, rc = 0;
    long bad;
    Py_BEGIN_ALLOW_THREADS
    if (j.slab_fill) {
        /* the kernel fills and checks each slab as it goes; a bad input is located afterwards */
        atomic_init(&j.input_bad, 0);
        rc = rv_run_persp(&j);
        bad = atomic_load(&j.input_bad) ? rv_fill(&j, b.ext.buf, b.emi.buf, 0, j.nx, 0, &which) : -1;
    } else {
        bad = fill_all(&j, b.ext.buf, b.emi.buf, &which);
        if (bad < 0) {
            if (exact && have_pts) rc = rv_run_exact_at(&j, pts.buf, npts);
            else if (exact) rc = rv_run_exact(&j);
            else if (ortho) rc = rv_run_ortho(&j);
            else rc = rv_run_persp(&j);
        }
    }
    Py_END_ALLOW_THREADS
    if (bad >= 0) {
        long z = bad % j.nz, y = (bad / j.nz) % j.ny, x = bad / ((long)j.ny * j.nz);
        PyErr_Format(PyExc_ValueError, "%s must be finite and >= 0 (voxel (%ld, %ld, %ld))",
                     which == 1 ? "extinction" : "emission", x, y, z);
        goto done;
    }
    if (rc != 0) {
        PyErr_NoMemory();
        goto done;
    }
    result = Py_NewRef(Py_None);

done:
    if (held >= 0) give_buffers(&j, held);
    if (have_pts) PyBuffer_Release(&pts);
    release(&b);
    return result;
}

static PyObject *py_cpu_count(PyObject *self, PyObject *noargs)
{
    (void)self;
    (void)noargs;
    return PyLong_FromLong(default_threads());
}

PyObject *rv_py_pack_atlas(PyObject *self, PyObject *args);   /* rv_atlas.c */

static PyMethodDef methods[] = {
    {"_build", py_build, METH_VARARGS, build_doc},
    {"_pack_atlas", rv_py_pack_atlas, METH_VARARGS, "Colour + transmittance -> RGBA atlas (rv_atlas.c)."},
    {"cpu_count", py_cpu_count, METH_NOARGS, "Threads used when threads=0."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_core", "Ray-volume propagator (C core).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__core(void)
{
    return PyModule_Create(&module);
}
