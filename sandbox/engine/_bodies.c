/* sandbox.engine._bodies: the World's per-tick force write and state read, one C loop over the cars' bodies.
 *
 * Engine glue (sandbox/engine/world.py is its only caller). pymunk's batch API (pymunk.batch) visits every body of
 * the space through a callback and copies each value through an array it pops from (about 8 ns a body for a force
 * write); these loops call Chipmunk's own accessors, cpBodySetForce, cpBodyGetPosition and cpBodyGetVelocity, on
 * the cars' bodies in row order, through the function addresses pymunk's cffi module gives
 * (ffi.addressof(lib, name)), with the signatures it declares for them:
 *
 *   void   cpBodySetForce(cpBody *body, cpVect force)
 *   cpVect cpBodyGetPosition(const cpBody *body), cpVect cpBodyGetVelocity(const cpBody *body)
 *
 * where cpVect is a struct of two doubles (cpFloat is double in pymunk). No field of a body is read or written
 * here except through those functions, so Chipmunk's struct layout does not matter. The values are the very
 * ones the batch calls move: a force is mass * acceleration, one IEEE product (built with -ffp-contract=off, as
 * numpy's np.multiply), positions and velocities are copied.
 *
 * The bodies come in as their addresses (int(ffi.cast("uintptr_t", body._body))), kept valid by the World, which
 * holds every body it names; a call with buffers of the wrong kinds or lengths writes nothing and returns False
 * (the caller then uses the batch API).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

typedef struct {
    double x, y;
} Vect; /* cpVect */

typedef void (*SetVect)(void *body, Vect v);
typedef Vect (*GetVect)(void *body);

/* One C-contiguous buffer (writable when asked) whose items are of `kind` ('d': double, 'u': an unsigned integer as
 * wide as a pointer), one-dimensional unless `any_ndim`; 0 (no error left set, nothing held) otherwise. */
static int take(PyObject *obj, Py_buffer *view, char kind, int writable, int any_ndim) {
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0)) != 0) {
        PyErr_Clear();
        return 0;
    }
    const char *f = view->format ? view->format : "B";
    if (*f == '<' || *f == '=' || *f == '@') {
        f++;
    }
    int ok = (any_ndim || view->ndim <= 1) && f[0] != '\0' && f[1] == '\0';
    if (kind == 'd') {
        ok = ok && f[0] == 'd' && view->itemsize == 8;
    } else {
        ok = ok && (f[0] == 'L' || f[0] == 'Q' || f[0] == 'N') && view->itemsize == (Py_ssize_t)sizeof(void *);
    }
    if (!ok) {
        PyBuffer_Release(view);
    }
    return ok;
}

/* The function address in obj (a Python int), or NULL with no error left set. */
static void *address(PyObject *obj) {
    void *p = PyLong_AsVoidPtr(obj);
    if (p == NULL) {
        PyErr_Clear();
    }
    return p;
}

PyDoc_STRVAR(set_forces_doc,
"set_forces(fn, bodies, ax, ay, mass) -> bool\n"
"--\n\n"
"cpBodySetForce(bodies[i], (mass_i * ax[i], mass_i * ay[i])) for every i, in order. fn: cpBodySetForce's address;\n"
"bodies: the bodies' addresses (uintp); ax, ay: float64 of the same length; mass: a float (every body) or float64 of\n"
"that length. False, nothing written, when an argument is not of these kinds and lengths.");

static PyObject *set_forces(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 5) {
        PyErr_Format(PyExc_TypeError, "set_forces: 5 arguments expected, %zd given", nargs);
        return NULL;
    }
    SetVect fn = (SetVect)address(args[0]);
    Py_buffer b, x, y, m;
    int have_b = 0, have_x = 0, have_y = 0, have_m = 0;
    double scalar = 0.0;
    int per_body = !PyFloat_Check(args[4]);
    if (!per_body) {
        scalar = PyFloat_AS_DOUBLE(args[4]);
    }
    int ok = fn != NULL && (have_b = take(args[1], &b, 'u', 0, 0)) && (have_x = take(args[2], &x, 'd', 0, 0))
             && (have_y = take(args[3], &y, 'd', 0, 0)) && (!per_body || (have_m = take(args[4], &m, 'd', 0, 0)));
    Py_ssize_t n = ok ? b.len / b.itemsize : 0;
    ok = ok && x.len / 8 == n && y.len / 8 == n && (!per_body || m.len / 8 == n);
    if (ok) {
        void *const *bodies = (void *const *)b.buf;
        const double *ax = (const double *)x.buf, *ay = (const double *)y.buf;
        if (per_body) {
            const double *ms = (const double *)m.buf;
            for (Py_ssize_t i = 0; i < n; i++) {
                fn(bodies[i], (Vect){ax[i] * ms[i], ay[i] * ms[i]});
            }
        } else {
            for (Py_ssize_t i = 0; i < n; i++) {
                fn(bodies[i], (Vect){ax[i] * scalar, ay[i] * scalar});
            }
        }
    }
    if (have_b) PyBuffer_Release(&b);
    if (have_x) PyBuffer_Release(&x);
    if (have_y) PyBuffer_Release(&y);
    if (have_m) PyBuffer_Release(&m);
    return PyBool_FromLong(ok);
}

PyDoc_STRVAR(get_states_doc,
"get_states(position_fn, velocity_fn, bodies, out) -> bool\n"
"--\n\n"
"Positions and velocities of the bodies into out (C-contiguous float64 of 4 n values: the rows x, y, vx, vy of a\n"
"(4, n) array).\n"
"position_fn, velocity_fn: cpBodyGetPosition's and cpBodyGetVelocity's addresses; bodies: the bodies' addresses\n"
"(uintp, n of them). False, nothing written, when an argument is not of these kinds and lengths.");

static PyObject *get_states(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 4) {
        PyErr_Format(PyExc_TypeError, "get_states: 4 arguments expected, %zd given", nargs);
        return NULL;
    }
    GetVect pos = (GetVect)address(args[0]), vel = (GetVect)address(args[1]);
    Py_buffer b, o;
    int have_b = 0, have_o = 0;
    int ok = pos != NULL && vel != NULL && (have_b = take(args[2], &b, 'u', 0, 0)) && (have_o = take(args[3], &o, 'd', 1, 1));
    Py_ssize_t n = ok ? b.len / b.itemsize : 0;
    ok = ok && o.len / 8 == 4 * n;
    if (ok) {
        void *const *bodies = (void *const *)b.buf;
        double *px = (double *)o.buf, *py = px + n, *vx = px + 2 * n, *vy = px + 3 * n;
        for (Py_ssize_t i = 0; i < n; i++) {
            Vect p = pos(bodies[i]), v = vel(bodies[i]);
            px[i] = p.x;
            py[i] = p.y;
            vx[i] = v.x;
            vy[i] = v.y;
        }
    }
    if (have_b) PyBuffer_Release(&b);
    if (have_o) PyBuffer_Release(&o);
    return PyBool_FromLong(ok);
}

static PyMethodDef methods[] = {
    {"set_forces", (PyCFunction)(void (*)(void))set_forces, METH_FASTCALL, set_forces_doc},
    {"get_states", (PyCFunction)(void (*)(void))get_states, METH_FASTCALL, get_states_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "sandbox.engine._bodies",
    "The World's force write and state read through Chipmunk's body accessors (see sandbox/engine/world.py).",
    -1, methods,
};

PyMODINIT_FUNC PyInit__bodies(void) { return PyModule_Create(&module); }
