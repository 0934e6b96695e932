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
 *
 * step_start and step_finish run a whole control period (the force write before each substep, then
 * cpSpaceStep(space, h), the very calls World.step makes) on a thread of their own, so that the run's Python (the
 * observers, the recorder) goes on beside the physics on the machine's other core: pymunk's Space.step releases the
 * GIL only inside cpSpaceStep, and its Python before and after it would wait for the main thread's (see
 * benchmarks/threaded_step.py). The thread only calls Chipmunk; a collision handler that it meets is pymunk's cffi
 * callback, which takes the GIL itself. One step is in flight at most; the caller touches nothing of the space
 * until step_finish has returned (World.step_start's contract).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdint.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

typedef struct {
    double x, y;
} Vect; /* cpVect */

typedef void (*SetVect)(void *body, Vect v);
typedef Vect (*GetVect)(void *body);
typedef void (*StepSpace)(void *space, double dt);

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

/* cpBodySetForce(bodies[i], (m_i ax[i], m_i ay[i])) in order, m_i = ms[i] (or `scalar` when ms is NULL). */
static void put_forces(SetVect fn, void *const *bodies, Py_ssize_t n, const double *ax, const double *ay,
                       const double *ms, double scalar) {
    if (ms != NULL) {
        for (Py_ssize_t i = 0; i < n; i++) {
            fn(bodies[i], (Vect){ax[i] * ms[i], ay[i] * ms[i]});
        }
    } else {
        for (Py_ssize_t i = 0; i < n; i++) {
            fn(bodies[i], (Vect){ax[i] * scalar, ay[i] * scalar});
        }
    }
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
        put_forces(fn, (void *const *)b.buf, n, (const double *)x.buf, (const double *)y.buf,
                   per_body ? (const double *)m.buf : NULL, scalar);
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

/* -- the physics thread ----------------------------------------------------------------------------------------- */

/* The one physics thread of the process and the step it is given. `job` and `done` change under `mu`; `done` is
 * also read without it (the caller's short spin); `busy` (a step started and not yet finished) and the buffers are
 * the caller's, under the GIL. */
static struct {
    pthread_mutex_t mu;
    pthread_cond_t go, finished;
    int running, job, busy;
    atomic_int done;
    StepSpace step;
    SetVect set;
    void *space;
    void *const *bodies;
    const double *ax, *ay, *ms;
    double scalar, h;
    Py_ssize_t n;
    long substeps;
    Py_buffer views[4];
    int held[4];
} P = {.mu = PTHREAD_MUTEX_INITIALIZER, .go = PTHREAD_COND_INITIALIZER, .finished = PTHREAD_COND_INITIALIZER, .done = 1};

static void *physics(void *arg) {
    (void)arg;
    for (;;) {
        pthread_mutex_lock(&P.mu);
        while (!P.job) {
            pthread_cond_wait(&P.go, &P.mu);
        }
        P.job = 0;
        pthread_mutex_unlock(&P.mu);
        /* World.step's calls: the force (pymunk clears it after every step) before each substep, then the step */
        for (long k = 0; k < P.substeps; k++) {
            put_forces(P.set, P.bodies, P.n, P.ax, P.ay, P.ms, P.scalar);
            P.step(P.space, P.h);
        }
        pthread_mutex_lock(&P.mu);
        atomic_store(&P.done, 1);
        pthread_cond_signal(&P.finished);
        pthread_mutex_unlock(&P.mu);
    }
    return NULL;
}

/* A forked child has no physics thread (only the forking one survives a fork): it makes its own. */
static void after_fork_in_child(void) {
    pthread_mutex_init(&P.mu, NULL);
    pthread_cond_init(&P.go, NULL);
    pthread_cond_init(&P.finished, NULL);
    P.running = P.job = P.busy = 0;
    atomic_store(&P.done, 1);
    memset(P.held, 0, sizeof P.held);  /* (a step in flight at the fork: its buffers are the parent's) */
}

static void release_job(void) {
    for (int i = 0; i < 4; i++) {
        if (P.held[i]) {
            PyBuffer_Release(&P.views[i]);
            P.held[i] = 0;
        }
    }
}

PyDoc_STRVAR(step_start_doc,
"step_start(step_fn, space, set_fn, bodies, ax, ay, mass, h, substeps) -> bool\n"
"--\n\n"
"Start, on the physics thread, `substeps` times: set_forces(set_fn, bodies, ax, ay, mass), then step_fn(space, h)\n"
"(cpSpaceStep's address and the cpSpace's). The arrays are held (and must not be written) until step_finish, which\n"
"must be called before anything else reads or changes the space or its bodies. False, nothing started, when an\n"
"argument is not of set_forces' kinds and lengths or the thread cannot be made; RuntimeError when a step is in\n"
"flight.");

static PyObject *step_start(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 9) {
        PyErr_Format(PyExc_TypeError, "step_start: 9 arguments expected, %zd given", nargs);
        return NULL;
    }
    if (P.busy) {
        PyErr_SetString(PyExc_RuntimeError, "step_start: a step is in flight (step_finish first)");
        return NULL;
    }
    StepSpace step = (StepSpace)address(args[0]);
    void *space = address(args[1]);
    SetVect set = (SetVect)address(args[2]);
    double h = PyFloat_AsDouble(args[7]);
    long substeps = PyLong_AsLong(args[8]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    int per_body = !PyFloat_Check(args[6]);
    double scalar = per_body ? 0.0 : PyFloat_AS_DOUBLE(args[6]);
    memset(P.held, 0, sizeof P.held);
    int ok = step != NULL && space != NULL && set != NULL && substeps >= 1
             && (P.held[0] = take(args[3], &P.views[0], 'u', 0, 0)) && (P.held[1] = take(args[4], &P.views[1], 'd', 0, 0))
             && (P.held[2] = take(args[5], &P.views[2], 'd', 0, 0))
             && (!per_body || (P.held[3] = take(args[6], &P.views[3], 'd', 0, 0)));
    Py_ssize_t n = ok ? P.views[0].len / P.views[0].itemsize : 0;
    ok = ok && P.views[1].len / 8 == n && P.views[2].len / 8 == n && (!per_body || P.views[3].len / 8 == n);
    if (ok && !P.running) {
        /* the thread takes no signal (they stay the main thread's, as Python expects) */
        sigset_t all, old;
        sigfillset(&all);
        pthread_sigmask(SIG_BLOCK, &all, &old);
        pthread_t t;
        ok = pthread_create(&t, NULL, physics, NULL) == 0;
        pthread_sigmask(SIG_SETMASK, &old, NULL);
        if (ok) {
            pthread_detach(t);
            P.running = 1;
        }
    }
    if (!ok) {
        release_job();
        Py_RETURN_FALSE;
    }
    P.step = step;
    P.space = space;
    P.set = set;
    P.h = h;
    P.substeps = substeps;
    P.n = n;
    P.bodies = (void *const *)P.views[0].buf;
    P.ax = (const double *)P.views[1].buf;
    P.ay = (const double *)P.views[2].buf;
    P.ms = per_body ? (const double *)P.views[3].buf : NULL;
    P.scalar = scalar;
    P.busy = 1;
    pthread_mutex_lock(&P.mu);
    atomic_store(&P.done, 0);
    P.job = 1;
    pthread_cond_signal(&P.go);
    pthread_mutex_unlock(&P.mu);
    Py_RETURN_TRUE;
}

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* How long step_finish polls before it sleeps on the condition (a wake-up costs tens of us on a virtual machine). */
#define SPIN_S 2e-4

PyDoc_STRVAR(step_finish_doc,
"step_finish() -> bool\n"
"--\n\n"
"Wait (the GIL released) for the step step_start began, then let its arrays go. False when no step is in flight.");

static PyObject *step_finish(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    (void)args;
    if (nargs != 0) {
        PyErr_Format(PyExc_TypeError, "step_finish: no arguments expected, %zd given", nargs);
        return NULL;
    }
    if (!P.busy) {
        Py_RETURN_FALSE;
    }
    Py_BEGIN_ALLOW_THREADS
    if (!atomic_load(&P.done)) {
        double until = now_s() + SPIN_S;
        while (!atomic_load(&P.done) && now_s() < until) {
        }
        pthread_mutex_lock(&P.mu);
        while (!atomic_load(&P.done)) {
            pthread_cond_wait(&P.finished, &P.mu);
        }
        pthread_mutex_unlock(&P.mu);
    }
    Py_END_ALLOW_THREADS
    P.busy = 0;
    release_job();
    Py_RETURN_TRUE;
}

static PyMethodDef methods[] = {
    {"set_forces", (PyCFunction)(void (*)(void))set_forces, METH_FASTCALL, set_forces_doc},
    {"get_states", (PyCFunction)(void (*)(void))get_states, METH_FASTCALL, get_states_doc},
    {"step_start", (PyCFunction)(void (*)(void))step_start, METH_FASTCALL, step_start_doc},
    {"step_finish", (PyCFunction)(void (*)(void))step_finish, METH_FASTCALL, step_finish_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "sandbox.engine._bodies",
    "The World's force write and state read through Chipmunk's body accessors (see sandbox/engine/world.py).",
    -1, methods,
};

PyMODINIT_FUNC PyInit__bodies(void) {
    static int registered = 0;
    if (!registered) {
        if (pthread_atfork(NULL, NULL, after_fork_in_child) != 0) {
            return PyErr_Format(PyExc_OSError, "pthread_atfork failed");
        }
        registered = 1;
    }
    return PyModule_Create(&module);
}
