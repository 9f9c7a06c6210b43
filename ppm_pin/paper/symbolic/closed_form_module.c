/* Template of the compiled closed forms (ppm_pin.paper.symbolic.compiled fills in the generated part).
 *
 * Each checked entry point f(config, a, b[, c]) takes exact numpy.ndarray inputs of the float64
 * dtype (aligned, any strides), all of shape (2,) or all (N, 2) with N >= 1. Every state must
 * pass the position test of config (the widened actuator box, or 0 < d3 - d1 < 2 l: NaN fails
 * both), every other input be finite, every result finite: then new arrays are returned, else
 * None (the caller's Python path answers, with the precise error). Nothing is ever returned half
 * computed. config = [range mode, lo1, lo3, hi1, hi3, 2 l, k[0 .. N_COEFFS-1]].
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <math.h>

/* @GENERATED@ */

typedef int (*loop_fn)(const double *restrict, npy_intp, const char *const *, const npy_intp *,
                       const npy_intp *, double *const *);

static PyArray_Descr *f8_descr; /* the float64 singleton: inputs are compared with it by identity */

#define GIL_FREE_STATES 4096 /* batches at least this long run without the GIL */

static const double *config_of(PyObject *c)
{
    PyArrayObject *a = (PyArrayObject *)c;
    if (Py_TYPE(c) != &PyArray_Type || PyArray_DESCR(a) != f8_descr || !PyArray_IS_C_CONTIGUOUS(a)
        || PyArray_SIZE(a) != CONFIG_HEAD + N_COEFFS) {
        PyErr_Format(PyExc_TypeError, "config must be a C-contiguous float64 array of %d values",
                     CONFIG_HEAD + N_COEFFS);
        return NULL;
    }
    return (const double *)PyArray_DATA(a);
}

static inline __attribute__((always_inline)) PyObject *
run(PyObject *const *args, Py_ssize_t nargs, int n_in, loop_fn loop, int n_groups, const int *groups)
{
    if (nargs != 1 + n_in) {
        PyErr_Format(PyExc_TypeError, "expected %d arguments (config and %d arrays), got %zd", 1 + n_in,
                     n_in, nargs);
        return NULL;
    }
    const double *cfg = config_of(args[0]);
    if (cfg == NULL)
        return NULL;
    const char *base[3];
    npy_intp s0[3], s1[3], n = 0;
    int nd = 0;
    for (int i = 0; i < n_in; ++i) {
        PyObject *o = args[1 + i];
        if (Py_TYPE(o) != &PyArray_Type)
            Py_RETURN_NONE;
        PyArrayObject *a = (PyArrayObject *)o;
        if (PyArray_DESCR(a) != f8_descr || !PyArray_ISALIGNED(a))
            Py_RETURN_NONE;
        const int d = PyArray_NDIM(a);
        const npy_intp *dims = PyArray_DIMS(a), *st = PyArray_STRIDES(a);
        if (i == 0) {
            nd = d;
            if (d == 1 && dims[0] == 2)
                n = 1;
            else if (d == 2 && dims[1] == 2 && dims[0] >= 1)
                n = dims[0];
            else
                Py_RETURN_NONE;
        }
        else if (d != nd || (d == 1 ? dims[0] != 2 : (dims[0] != n || dims[1] != 2)))
            Py_RETURN_NONE;
        base[i] = PyArray_BYTES(a);
        s0[i] = d == 1 ? 0 : st[0];
        s1[i] = d == 1 ? st[0] : st[1];
    }
    PyObject *out[3] = {NULL, NULL, NULL};
    double *dst[3];
    for (int g = 0; g < n_groups; ++g) {
        npy_intp dims[3];
        int m = 0;
        if (nd == 2)
            dims[m++] = n;
        dims[m++] = 2;
        if (groups[g] == 4)
            dims[m++] = 2;
        out[g] = PyArray_EMPTY(m, dims, NPY_DOUBLE, 0);
        if (out[g] == NULL) {
            for (int h = 0; h < g; ++h)
                Py_DECREF(out[h]);
            return NULL;
        }
        dst[g] = (double *)PyArray_DATA((PyArrayObject *)out[g]);
    }
    int ok;
    if (n >= GIL_FREE_STATES) {
        Py_BEGIN_ALLOW_THREADS
        ok = loop(cfg, n, base, s0, s1, dst);
        Py_END_ALLOW_THREADS
    }
    else
        ok = loop(cfg, n, base, s0, s1, dst);
    if (!ok) {
        for (int g = 0; g < n_groups; ++g)
            Py_DECREF(out[g]);
        Py_RETURN_NONE;
    }
    if (n_groups == 1)
        return out[0];
    PyObject *t = PyTuple_New(n_groups);
    if (t == NULL) {
        for (int g = 0; g < n_groups; ++g)
            Py_DECREF(out[g]);
        return NULL;
    }
    for (int g = 0; g < n_groups; ++g)
        PyTuple_SET_ITEM(t, g, out[g]);
    return t;
}

static const int GROUPS_DYNAMICS[] = {4, 2}, GROUPS_VECTOR[] = {2}, GROUPS_DERIVATIVES[] = {4, 4, 4};

static PyObject *py_dynamics(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    return run(args, nargs, 2, loop_dynamics, 2, GROUPS_DYNAMICS);
}

static PyObject *py_forward(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    return run(args, nargs, 3, loop_forward, 1, GROUPS_VECTOR);
}

static PyObject *py_inverse(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    return run(args, nargs, 3, loop_inverse, 1, GROUPS_VECTOR);
}

static PyObject *py_forward_derivatives(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    return run(args, nargs, 3, loop_forward_derivatives, 3, GROUPS_DERIVATIVES);
}

static PyObject *py_inverse_derivatives(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    return run(args, nargs, 3, loop_inverse_derivatives, 3, GROUPS_DERIVATIVES);
}

/* coefficients(p) -> k: p a C-contiguous float64 array of the N_PARAMS values named by
 * PARAMETERS; None when a coefficient is not finite. */
static PyObject *py_coefficients(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 1) {
        PyErr_SetString(PyExc_TypeError, "coefficients(p) takes one array");
        return NULL;
    }
    PyArrayObject *p = (PyArrayObject *)args[0];
    if (Py_TYPE(args[0]) != &PyArray_Type || PyArray_DESCR(p) != f8_descr || !PyArray_IS_C_CONTIGUOUS(p)
        || PyArray_SIZE(p) != N_PARAMS) {
        PyErr_Format(PyExc_TypeError, "p must be a C-contiguous float64 array of %d values", N_PARAMS);
        return NULL;
    }
    npy_intp dims[1] = {N_COEFFS};
    PyObject *k = PyArray_EMPTY(1, dims, NPY_DOUBLE, 0);
    if (k == NULL)
        return NULL;
    double *kd = (double *)PyArray_DATA((PyArrayObject *)k);
    compute_coefficients((const double *)PyArray_DATA(p), kd);
    for (int i = 0; i < N_COEFFS; ++i)
        if (!isfinite(kd[i])) {
            Py_DECREF(k);
            Py_RETURN_NONE;
        }
    return k;
}

static PyMethodDef methods[] = {
    {"dynamics", (PyCFunction)(void (*)(void))py_dynamics, METH_FASTCALL,
     "dynamics(config, q, qd) -> (M, C) or None"},
    {"forward", (PyCFunction)(void (*)(void))py_forward, METH_FASTCALL,
     "forward(config, q, qd, F) -> qdd or None"},
    {"inverse", (PyCFunction)(void (*)(void))py_inverse, METH_FASTCALL,
     "inverse(config, q, qd, qdd) -> F or None"},
    {"forward_derivatives", (PyCFunction)(void (*)(void))py_forward_derivatives, METH_FASTCALL,
     "forward_derivatives(config, q, qd, F) -> (dqdd_dq, dqdd_dqd, dqdd_dF) or None"},
    {"inverse_derivatives", (PyCFunction)(void (*)(void))py_inverse_derivatives, METH_FASTCALL,
     "inverse_derivatives(config, q, qd, qdd) -> (dF_dq, dF_dqd, dF_dqdd) or None"},
    {"coefficients", (PyCFunction)(void (*)(void))py_coefficients, METH_FASTCALL,
     "coefficients(p) -> k or None"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module_def = {PyModuleDef_HEAD_INIT, MODULE_NAME_STR, NULL, -1, methods};

#define PYINIT_(name) PyInit_##name
#define PYINIT(name) PYINIT_(name)

PyMODINIT_FUNC PYINIT(MODULE_NAME)(void)
{
    import_array();
    PyObject *m = PyModule_Create(&module_def);
    if (m == NULL)
        return NULL;
    f8_descr = PyArray_DescrFromType(NPY_DOUBLE); /* a new reference, kept for the process */
    PyObject *names = PyTuple_New(N_PARAMS);
    if (f8_descr == NULL || names == NULL) {
        Py_XDECREF(names);
        Py_DECREF(m);
        return NULL;
    }
    for (int i = 0; i < N_PARAMS; ++i)
        PyTuple_SET_ITEM(names, i, PyUnicode_FromString(PARAMETER_NAMES[i]));
    if (PyModule_AddObject(m, "PARAMETERS", names) < 0 || PyModule_AddIntConstant(m, "ABI_VERSION", ABI_VERSION) < 0
        || PyModule_AddIntConstant(m, "N_COEFFS", N_COEFFS) < 0
        || PyModule_AddIntConstant(m, "CONFIG_HEAD", CONFIG_HEAD) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
