/* Atlas packing for the add-on: colour (nx, ny, nz, 3) + transmittance (nx, ny, nz) -> the RGBA
 * image of x-slices that its node tree samples (the layout of addon/logic/atlas.py: tile i at
 * column i % cols, row i // cols; inside a tile, texel (k, j) is voxel (i, j, k)).  One pass,
 * GIL released: numpy needs four strided passes for the same interleave (it runs every frame). */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <string.h>

#include "rv_pybuf.h"

static void pack(const float *color, const float *trans, float alpha, float *out,
                 Py_ssize_t nx, Py_ssize_t ny, Py_ssize_t nz, Py_ssize_t cols, Py_ssize_t tiles)
{
    for (Py_ssize_t i = 0; i < tiles; i++) {
        Py_ssize_t row = i / cols, col = i % cols;
        for (Py_ssize_t j = 0; j < ny; j++) {
            float *d = out + (((row * ny + j) * cols + col) * nz) * 4;
            if (i >= nx) {      /* unused tile: empty, fully transparent medium */
                for (Py_ssize_t k = 0; k < nz; k++) {
                    d[4 * k] = d[4 * k + 1] = d[4 * k + 2] = 0.0f;
                    d[4 * k + 3] = 1.0f;
                }
                continue;
            }
            const float *c = color + (i * ny + j) * nz * 3;
            const float *t = trans ? trans + (i * ny + j) * nz : NULL;
            for (Py_ssize_t k = 0; k < nz; k++) {
                d[4 * k] = c[3 * k];
                d[4 * k + 1] = c[3 * k + 1];
                d[4 * k + 2] = c[3 * k + 2];
                d[4 * k + 3] = t ? t[k] : alpha;
            }
        }
    }
}

/* _pack_atlas(color, transmittance or None, out, cols, alpha): transmittance None writes alpha
 * everywhere.  Single-threaded: memory-bound (two threads measured no faster). */
PyObject *rv_py_pack_atlas(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *col_o, *tra_o, *out_o;
    Py_ssize_t cols;
    double alpha;
    if (!PyArg_ParseTuple(args, "OOOnd", &col_o, &tra_o, &out_o, &cols, &alpha)) return NULL;
    Py_buffer c, t, o;
    int have_c = 0, have_t = 0, have_o = 0;
    PyObject *result = NULL;
    if (rv_float32_buffer(col_o, &c, 0, "color") != 0) goto done;
    have_c = 1;
    if (c.ndim != 4 || c.shape[3] != 3 || c.shape[0] < 1 || c.shape[1] < 1 || c.shape[2] < 1) {
        PyErr_SetString(PyExc_ValueError, "color must have shape (nx, ny, nz, 3)");
        goto done;
    }
    Py_ssize_t nx = c.shape[0], ny = c.shape[1], nz = c.shape[2];
    if (tra_o != Py_None) {
        if (rv_float32_buffer(tra_o, &t, 0, "transmittance") != 0) goto done;
        have_t = 1;
        if (t.ndim != 3 || t.shape[0] != nx || t.shape[1] != ny || t.shape[2] != nz) {
            PyErr_SetString(PyExc_ValueError, "transmittance must have shape (nx, ny, nz) like color");
            goto done;
        }
    }
    if (cols < 1 || cols > nx) {
        PyErr_SetString(PyExc_ValueError, "cols must be within 1..nx");
        goto done;
    }
    Py_ssize_t rows = (nx + cols - 1) / cols;
    if (rv_float32_buffer(out_o, &o, 1, "out") != 0) goto done;
    have_o = 1;
    if (o.len != rows * ny * cols * nz * 4 * (Py_ssize_t)sizeof(float)) {
        PyErr_SetString(PyExc_ValueError, "out must hold rows * ny x cols * nz RGBA texels");
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS
    pack((const float *)c.buf, have_t ? (const float *)t.buf : NULL, (float)alpha, (float *)o.buf,
         nx, ny, nz, cols, rows * cols);
    Py_END_ALLOW_THREADS
    result = Py_None;
    Py_INCREF(result);
done:
    if (have_c) PyBuffer_Release(&c);
    if (have_t) PyBuffer_Release(&t);
    if (have_o) PyBuffer_Release(&o);
    return result;
}
