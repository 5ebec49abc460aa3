/* Buffer-protocol inputs of the Python glue (_core.c, rv_atlas.c): a C-contiguous float32 view or a
 * ValueError / TypeError naming the argument.  Include after Python.h. */
#ifndef RV_PYBUF_H
#define RV_PYBUF_H

static inline int rv_float32_buffer(PyObject *obj, Py_buffer *view, int writable, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) != 0) {
        PyErr_Clear();
        PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous%s float32 array", name,
                     writable ? " writable" : "");
        return -1;
    }
    const char *f = view->format ? view->format : "B";
    if (*f == '<' || *f == '=' || *f == '@') f++;
    if (view->itemsize != 4 || f[0] != 'f' || f[1] != '\0') {
        PyErr_Format(PyExc_TypeError, "%s must have dtype float32", name);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

#endif
