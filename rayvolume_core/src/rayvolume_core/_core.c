/* Python glue of the ray-volume core: buffer-protocol inputs checked here, kernels run with the
 * GIL released, one exit path releasing every buffer.  Limited API 3.11: one abi3 wheel. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <limits.h>
#include <stdlib.h>
#include <string.h>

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

static const char build_doc[] =
    "_build(extinction, emission, color_out, transmittance_out, view, ortho, index_to_world, "
    "interpolation, subgrid, correct, threads, clip_start, clip_end, exact[, points[, plane[, tolerance[, "
    "force]]]])\n"
    "subgrid 2 is adaptive: returns (shells, refined shells, voxels, voxels on refined shells).\n"
    "Low-level entry; use rayvolume_core.build().";

/* What one _build call asked for, parsed and checked; the buffers it holds are released by
 * release_build(), whatever step failed. */
typedef struct {
    int ortho, interp, subgrid, correct, threads, exact;
    double clip_start, clip_end, tolerance;
    double view[3], m[9], plane[4];
    int plane_clip;
    rv_buffers b;
    Py_buffer pts, force;
    int have_pts, have_force;
    long npts;
} build_args;

static void release_build(build_args *a)
{
    if (a->have_force) PyBuffer_Release(&a->force);
    if (a->have_pts) PyBuffer_Release(&a->pts);
    release(&a->b);
}

/* The points of the exact reference at some voxels: int64 (k, 3) inside the grid, and outputs
 * with one row per point. */
static int parse_points(build_args *a, PyObject *pts_o, PyObject *col_o, PyObject *tra_o, const Py_ssize_t *shape)
{
    if (!a->exact) {
        PyErr_SetString(PyExc_ValueError, "points is only for the exact reference");
        return -1;
    }
    if (PyObject_GetBuffer(pts_o, &a->pts, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) != 0) {
        PyErr_Clear();
        PyErr_SetString(PyExc_ValueError, "points must be a C-contiguous int64 array of shape (k, 3)");
        return -1;
    }
    a->have_pts = 1;
    const char *f = a->pts.format ? a->pts.format : "B";
    if (*f == '<' || *f == '=' || *f == '@') f++;
    if (a->pts.itemsize != 8 || !(f[0] == 'q' || f[0] == 'l') || f[1] || a->pts.ndim != 2 || a->pts.shape[1] != 3) {
        PyErr_SetString(PyExc_ValueError, "points must be a C-contiguous int64 array of shape (k, 3)");
        return -1;
    }
    a->npts = (long)a->pts.shape[0];
    const int64_t *pp = a->pts.buf;
    for (long i = 0; i < a->npts; i++)
        for (int k = 0; k < 3; k++)
            if (pp[3 * i + k] < 0 || pp[3 * i + k] >= shape[k]) {
                PyErr_Format(PyExc_ValueError, "points[%ld] is outside the grid", i);
                return -1;
            }
    if (get_buffer(col_o, &a->b.col, 1, "color_out", 2, NULL, 3) != 0) return -1;
    a->b.have_col = 1;
    if (a->b.col.shape[0] != a->npts) {
        PyErr_SetString(PyExc_ValueError, "color_out must have one row per point");
        return -1;
    }
    if (get_buffer(tra_o, &a->b.tra, 1, "transmittance_out", 1, NULL, 0) != 0) return -1;
    a->b.have_tra = 1;
    if (a->b.tra.shape[0] != a->npts) {
        PyErr_SetString(PyExc_ValueError, "transmittance_out must have one value per point");
        return -1;
    }
    return 0;
}

/* Step 1: the arguments, each checked with an error naming it; -1 with the exception set. */
static int parse_build(PyObject *args, build_args *a)
{
    PyObject *ext_o, *emi_o, *col_o, *tra_o, *view_o, *m_o;
    PyObject *pts_o = Py_None, *plane_o = Py_None, *force_o = Py_None;
    if (!PyArg_ParseTuple(args, "OOOOOpOiipiddp|OOdO", &ext_o, &emi_o, &col_o, &tra_o, &view_o, &a->ortho, &m_o,
                          &a->interp, &a->subgrid, &a->correct, &a->threads, &a->clip_start, &a->clip_end,
                          &a->exact, &pts_o, &plane_o, &a->tolerance, &force_o))
        return -1;
    if (a->interp != RV_LINEAR && a->interp != RV_CUBIC) {
        PyErr_SetString(PyExc_ValueError, "interpolation must be linear or cubic");
        return -1;
    }
    if (a->subgrid != 1 && a->subgrid != 3 && a->subgrid != RV_SUB_ADAPTIVE) {
        PyErr_SetString(PyExc_ValueError, "subgrid must be 1, 3 or adaptive (2)");
        return -1;
    }
    if (a->subgrid == RV_SUB_ADAPTIVE && a->exact) {
        PyErr_SetString(PyExc_ValueError, "subgrid must be 1 for the exact reference");
        return -1;
    }
    if (!(a->tolerance >= 0.0)) {
        PyErr_SetString(PyExc_ValueError, "tolerance must be a number >= 0");
        return -1;
    }
    if (force_o != Py_None) {
        if (PyObject_GetBuffer(force_o, &a->force, PyBUF_C_CONTIGUOUS) != 0) {
            PyErr_Clear();
            PyErr_SetString(PyExc_ValueError, "force must be a contiguous bytes-like object");
            return -1;
        }
        a->have_force = 1;
    }
    if (read_doubles(view_o, a->view, 3, a->ortho ? "direction" : "eye") != 0) return -1;
    if (read_doubles(m_o, a->m, 9, "index_to_world") != 0) return -1;
    a->plane_clip = plane_o != Py_None;
    if (a->plane_clip) {
        if (!a->ortho) {
            PyErr_SetString(PyExc_ValueError, "a camera plane is for orthographic views only");
            return -1;
        }
        if (read_doubles(plane_o, a->plane, 4, "plane") != 0) return -1;
    }
    if (!(a->clip_start >= 0.0) || !(a->clip_end > a->clip_start) || isnan(a->clip_end)) {
        PyErr_SetString(PyExc_ValueError, "clip_start must be >= 0 and below clip_end");
        return -1;
    }
    if (a->ortho && a->view[0] == 0.0 && a->view[1] == 0.0 && a->view[2] == 0.0) {
        PyErr_SetString(PyExc_ValueError, "direction must not be zero");
        return -1;
    }
    if (get_buffer(ext_o, &a->b.ext, 0, "extinction", 3, NULL, 0) != 0) return -1;
    a->b.have_ext = 1;
    const Py_ssize_t *shape = a->b.ext.shape;
    if (get_buffer(emi_o, &a->b.emi, 0, "emission", 4, shape, 3) != 0) return -1;
    a->b.have_emi = 1;
    if (pts_o != Py_None) {
        if (parse_points(a, pts_o, col_o, tra_o, shape) != 0) return -1;
    } else {
        if (get_buffer(col_o, &a->b.col, 1, "color_out", 4, shape, 3) != 0) return -1;
        a->b.have_col = 1;
        if (get_buffer(tra_o, &a->b.tra, 1, "transmittance_out", 3, shape, 0) != 0) return -1;
        a->b.have_tra = 1;
    }
    for (int k = 0; k < 3; k++) {
        if (shape[k] < 1 || shape[k] > (1 << 20)) {
            PyErr_SetString(PyExc_ValueError, "extinction must have between 1 and 2**20 voxels per axis");
            return -1;
        }
    }
#if LONG_MAX < 0x7fffffffffffL
    /* (Windows: long is 32 bits, and the kernels index voxels' floats with it) */
    if ((double)(shape[0] + 2) * (double)(shape[1] + 2) * (double)(shape[2] + 2) * 8.0 > (double)LONG_MAX) {
        PyErr_SetString(PyExc_ValueError, "extinction has too many voxels for this platform (2**28 at most)");
        return -1;
    }
#endif
    const double *m = a->m;
    double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6])
               + m[2] * (m[3] * m[7] - m[4] * m[6]);
    double scale = 0.0;
    for (int i = 0; i < 9; i++) scale = fmax(scale, fabs(m[i]));
    if (!(fabs(det) > 1e-12 * scale * scale * scale) || !isfinite(det)) {
        PyErr_SetString(PyExc_ValueError, "index_to_world must be an invertible 3x3 matrix");
        return -1;
    }
    if (!a->ortho) {
        for (int k = 0; k < 3; k++) {
            if (fabs(a->view[k]) > 1e12) {
                PyErr_SetString(PyExc_ValueError, "eye is too far from the grid (over 1e12 voxels): use direction");
                return -1;
            }
        }
    }
    return 0;
}

/* Step 2: the job, from the checked arguments (no Python, nothing allocated). */
static void setup_job(rv_job *j, build_args *a, rv_adapt_info *ainfo)
{
    const Py_ssize_t *shape = a->b.ext.shape;
    const long dims[3] = {(long)shape[0], (long)shape[1], (long)shape[2]};
    memcpy(j->m, a->m, sizeof a->m);
    rv_job_setup(j, dims, a->view, a->ortho, a->interp, a->subgrid, a->correct, a->threads, a->clip_start,
                 a->clip_end, a->exact);
    j->plane_clip = a->plane_clip;
    memcpy(j->plane, a->plane, sizeof a->plane);
    j->out_c = a->b.col.buf;
    j->out_t = a->b.tra.buf;
    j->src_ext = a->b.ext.buf;
    j->src_emi = a->b.emi.buf;
    ainfo->tolerance = a->tolerance;
    if (a->have_force) {
        ainfo->force = a->force.buf;
        ainfo->nforce = (long)a->force.len;
    }
    j->ainfo = a->subgrid == RV_SUB_ADAPTIVE ? ainfo : NULL;
}

/* Step 3: working arrays and the kernel, with the GIL released. -> the result, or NULL with the
 * exception set; *held: the arrays' slot for rv_job_release, or -1. */
static PyObject *dispatch_job(rv_job *j, build_args *a, rv_adapt_info *ainfo, int *held)
{
    int cached = -1;
    Py_BEGIN_ALLOW_THREADS
    cached = rv_job_buffers(j, a->exact);
    Py_END_ALLOW_THREADS
    if (cached < 0) return PyErr_NoMemory();
    *held = cached;
    int which = 0, rc = 0;
    long bad;
    Py_BEGIN_ALLOW_THREADS
    rc = rv_job_run(j, a->exact, a->have_pts ? a->pts.buf : NULL, a->npts, &bad, &which);
    Py_END_ALLOW_THREADS
    if (bad >= 0) {
        long z = bad % j->nz, y = (bad / j->nz) % j->ny, x = bad / ((long)j->ny * j->nz);
        PyErr_Format(PyExc_ValueError, "%s must be finite and >= 0 (voxel (%ld, %ld, %ld))",
                     which == 1 ? "extinction" : "emission", x, y, z);
        return NULL;
    }
    if (rc != 0) return PyErr_NoMemory();
    if (a->subgrid == RV_SUB_ADAPTIVE)
        return Py_BuildValue("(llll)", ainfo->shells, ainfo->refined_shells, ainfo->voxels, ainfo->refined_voxels);
    return Py_NewRef(Py_None);
}

static PyObject *py_build(PyObject *self, PyObject *args)
{
    (void)self;
    build_args a;
    memset(&a, 0, sizeof a);
    rv_job j;
    memset(&j, 0, sizeof j);
    rv_adapt_info ainfo;
    memset(&ainfo, 0, sizeof ainfo);
    PyObject *result = NULL;
    int held = -1;
    if (parse_build(args, &a) == 0) {
        setup_job(&j, &a, &ainfo);
        result = dispatch_job(&j, &a, &ainfo, &held);
    }
    if (held >= 0) rv_job_release(&j, held);
    release_build(&a);
    return result;
}

static PyObject *py_cpu_count(PyObject *self, PyObject *noargs)
{
    (void)self;
    (void)noargs;
    return PyLong_FromLong(rv_cpu_count());
}

static PyObject *py_isa(PyObject *self, PyObject *noargs)
{
    (void)self;
    (void)noargs;
    return Py_BuildValue("(ss)", rv_isa_name(rv_isa), rv_isa_name(rv_isa_supported()));
}

/* Tests: run the kernels at a lower level from now on (0, 3, 4; clamped to what this CPU has). */
static PyObject *py_set_isa(PyObject *self, PyObject *arg)
{
    (void)self;
    long level = PyLong_AsLong(arg);
    if (level == -1 && PyErr_Occurred()) return NULL;
    if (level != RV_ISA_BASE && level != RV_ISA_V3 && level != RV_ISA_V4) {
        PyErr_SetString(PyExc_ValueError, "level must be 0, 3 or 4");
        return NULL;
    }
    int best = rv_isa_supported();
    rv_isa = level < best ? (int)level : best;
    return PyUnicode_FromString(rv_isa_name(rv_isa));
}

PyObject *rv_py_pack_atlas(PyObject *self, PyObject *args);   /* rv_atlas.c */

static PyMethodDef methods[] = {
    {"_build", py_build, METH_VARARGS, build_doc},
    {"_pack_atlas", rv_py_pack_atlas, METH_VARARGS, "Colour + transmittance -> RGBA atlas (rv_atlas.c)."},
    {"cpu_count", py_cpu_count, METH_NOARGS, "Threads used when threads=0."},
    {"_set_isa", py_set_isa, METH_O, "Tests: use level 0, 3 or 4 (at most this CPU's) from now on."},
    {"isa", py_isa, METH_NOARGS, "(level in use, best level of this CPU): the kernels' instruction set."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_core", "Ray-volume propagator (C core).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__core(void)
{
    rv_isa_init();
    return PyModule_Create(&module);
}
