/* sandbox.model._kernels: compiled loops of the theory's per-tick work, bit for bit the numpy code's.
 *
 * Pure math (no pymunk, no rerun, no numpy C API: the arrays come in through the buffer protocol).
 * Every value is the same IEEE operations on the same operands, in the same order, as the numpy code it stands
 * for (sandbox/model/ideal.py, sandbox/model/laws.py, sandbox/model/metrics.py, sandbox/run/string_monitor.py; the
 * certificate's rank repair in sandbox/model/analysis/incremental.py, integers only, step for step): double products
 * and sums, each rounded (built with -ffp-contract=off: no fused multiply-add), per-target sums from +0.0 in edge
 * order as np.bincount adds them. Where a NaN or an infinity appears, numpy's result can differ from a scalar loop's in
 * which NaN survives (numpy's SIMD body and tail keep different operands): a kernel then writes nothing and
 * returns False (or None), and the caller runs its numpy code for that tick. With +, - and * only, any non-finite
 * operand makes every result it reaches non-finite, so "every result finite" means "no NaN and no infinity
 * anywhere the result reads".
 *
 * The Python wrapper is sandbox/model/kernels.py; the numpy code stays the reference and the fallback
 * (tests/model/test_kernels_exact.py, test_law_kernel_exact.py and test_frame_errors_exact.py compare the two).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

/* One buffer: C-contiguous, its items as doubles or as 4- or 8-byte signed integers. */
typedef struct {
    Py_buffer view;
    int held;
} Buf;

static void release(Buf *b, int count) {
    for (int i = 0; i < count; i++) {
        if (b[i].held) {
            PyBuffer_Release(&b[i].view);
            b[i].held = 0;
        }
    }
}

/* 1 when a kernel got the count of arguments it takes; else 0 with a TypeError naming it. */
static int arity(Py_ssize_t nargs, Py_ssize_t want, const char *name) {
    if (nargs == want) {
        return 1;
    }
    PyErr_Format(PyExc_TypeError, "%s: %zd arguments expected, %zd given", name, want, nargs);
    return 0;
}

/* 1 when obj exports a C-contiguous buffer (writable when asked) of the kind ('d': float64, 'i': integers of
 * 4 or 8 bytes, '?': bool); 0 otherwise (no Python error left set). */
static int take(PyObject *obj, Buf *b, char kind, int writable) {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, &b->view, flags) != 0) {
        PyErr_Clear();
        return 0;
    }
    b->held = 1;
    const char *f = b->view.format ? b->view.format : "B";
    if (*f == '<' || *f == '=' || *f == '@') {
        f++;
    }
    if (b->view.ndim > 1) {
        return 0;
    }
    if (kind == 'd') {
        return f[0] == 'd' && f[1] == '\0' && b->view.itemsize == 8;
    }
    if (kind == '?') {
        return f[0] == '?' && f[1] == '\0' && b->view.itemsize == 1;
    }
    return (f[0] == 'i' || f[0] == 'l' || f[0] == 'q') && f[1] == '\0'
           && (b->view.itemsize == 4 || b->view.itemsize == 8);
}

static Py_ssize_t items(const Buf *b) { return b->view.len / b->view.itemsize; }

/* take() of count arguments, args[pos[i]] of kinds[i] (writable where "w" has a 1) into bufs[i], bufs zeroed
 * first; 1 when every one was taken (release(bufs, count) in every case). */
static int take_many(PyObject *const *args, const int *pos, const char *kinds, const char *w, int count, Buf *bufs) {
    memset(bufs, 0, (size_t)count * sizeof(Buf));
    int ok = 1;
    for (int i = 0; i < count && ok; i++) {
        ok = take(args[pos[i]], &bufs[i], kinds[i], w[i] == '1');
    }
    return ok;
}

/* Item i of an integer buffer (4 or 8 bytes). */
static Py_ssize_t index_of(const Buf *b, Py_ssize_t i) {
    return b->view.itemsize == 8 ? (Py_ssize_t)((const long long *)b->view.buf)[i]
                                 : (Py_ssize_t)((const int *)b->view.buf)[i];
}

/* 1 when v is an infinity or a NaN (its exponent bits all set): integer operations only, so a loop over an array
 * of them vectorises. */
static inline unsigned long long nonfinite(double v) {
    unsigned long long u;
    memcpy(&u, &v, sizeof u);
    return (u & 0x7ff0000000000000ULL) == 0x7ff0000000000000ULL;
}

/* s_t += (u_t - u_j) w_e over the edges, in edge order, u_j of every node (the cars' from the twin's state, kept in
 * u; another node's q_j k + p_j b of the node arrays, made where an edge reads it: the very expression, so the very
 * value, and no pass over the many boundary nodes no edge reads). A run of edges into one target adds into a register
 * (loaded from s_t at the run's start, stored at its end: the same additions in the same order, without a store and a
 * load between two of them). 0 when an index is out of range. IT: the index type. */
#define EDGE_SUMS(IT)                                                                                   \
    {                                                                                                   \
        const IT *ts = (const IT *)tgt->view.buf, *js = (const IT *)src->view.buf;                      \
        Py_ssize_t e = 0;                                                                               \
        while (e < edges) {                                                                             \
            IT t = ts[e];                                                                               \
            if ((size_t)(long long)t >= (size_t)n) {                                                    \
                return 0;                                                                               \
            }                                                                                           \
            double ut = u[t], acc = s[t];                                                               \
            for (; e < edges && ts[e] == t; e++) {                                                      \
                IT j = js[e];                                                                           \
                if ((size_t)(long long)j >= (size_t)size) {                                             \
                    return 0;                                                                           \
                }                                                                                       \
                double uj = (size_t)(long long)j < (size_t)n ? u[j] : qn[j] * k + pn[j] * b;            \
                acc += (ut - uj) * w[e];                                                                \
            }                                                                                           \
            s[t] = acc;                                                                                 \
        }                                                                                               \
    }

/* One axis of the held-command map (sandbox/model/ideal.py, AxisTwin.step without delays):
 *
 *   u_i = q_i k + p_i b                       (the cars: the twin's state; other nodes: the node arrays)
 *   s_t = sum over edges e into t, in edge order from +0.0, of (u_t - u_src(e)) w_e
 *   a_i = (h_i k) - s_i                       (h_i negated first when neg: -g_y)
 *   q_i' = (q_i + p_i dt) + a_i c,   p_i' = p_i + a_i dt
 *
 * in two calls: held_sums puts the cars' u and s into scratch (size + n values; 0 when an index is out of range), then
 * held_update either only says whether every a, q', p' is finite (write 0) or writes q', p' over z in place (write
 * 1: each i reads its own q_i, p_i before writing them). */
typedef struct {
    const double *qn, *pn, *w, *h;
    const Buf *src, *tgt;
    Py_ssize_t size, edges;
    double k, b, sign;
} HeldAxis;

static int held_sums(const HeldAxis *A, const double *z, Py_ssize_t n, double *scratch) {
    const double *q = z, *p = z + n, *qn = A->qn, *pn = A->pn, *w = A->w;
    const Buf *src = A->src, *tgt = A->tgt;
    Py_ssize_t size = A->size, edges = A->edges;
    double k = A->k, b = A->b, *u = scratch, *s = scratch + size;
    if (tgt->view.itemsize != src->view.itemsize || size < n) {
        return 0;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        u[i] = q[i] * k + p[i] * b;
        s[i] = 0.0;
    }
    if (tgt->view.itemsize == 8) {
        EDGE_SUMS(long long)
    } else {
        EDGE_SUMS(int)
    }
    return 1;
}

#if defined(__SSE2__)
/* All ones in the lanes of v that hold an infinity or a NaN (v - v is 0 for any finite value, NaN otherwise). */
static inline __m128d nonfinite2(__m128d v) {
    __m128d d = _mm_sub_pd(v, v);
    return _mm_cmpunord_pd(d, d);
}
#endif

static int held_update(const HeldAxis *A, double *z, Py_ssize_t n, const double *scratch, double dt, double c,
                       int write) {
    double *q = z, *p = z + n;
    const double *s = scratch + A->size, *h = A->h;
    const double k = A->k, sign = A->sign;  /* (h * -1 is -h exactly: a product by -1 only flips the sign) */
    Py_ssize_t i = 0;
    unsigned long long bad = 0;
#if defined(__SSE2__)
    /* two cars at a time: the same IEEE operations on each lane as the scalar loop's on each car */
    const __m128d vs = _mm_set1_pd(sign), vk = _mm_set1_pd(k), vdt = _mm_set1_pd(dt), vc = _mm_set1_pd(c);
    __m128d m = _mm_setzero_pd();
    for (; i + 2 <= n; i += 2) {
        __m128d qv = _mm_loadu_pd(q + i), pv = _mm_loadu_pd(p + i);
        __m128d a = _mm_sub_pd(_mm_mul_pd(_mm_mul_pd(_mm_loadu_pd(h + i), vs), vk), _mm_loadu_pd(s + i));
        __m128d qi = _mm_add_pd(_mm_add_pd(qv, _mm_mul_pd(pv, vdt)), _mm_mul_pd(a, vc));
        __m128d pi = _mm_add_pd(pv, _mm_mul_pd(a, vdt));
        if (write) {
            _mm_storeu_pd(q + i, qi);
            _mm_storeu_pd(p + i, pi);
        } else {
            m = _mm_or_pd(m, _mm_or_pd(nonfinite2(a), _mm_or_pd(nonfinite2(qi), nonfinite2(pi))));
        }
    }
    bad = _mm_movemask_pd(m) != 0;
#endif
    for (; i < n; i++) {
        double a = (h[i] * sign) * k - s[i];
        double qi = (q[i] + p[i] * dt) + a * c;
        double pi = p[i] + a * dt;
        if (write) {
            q[i] = qi;
            p[i] = pi;
        } else {
            bad |= nonfinite(a) | nonfinite(qi) | nonfinite(pi);
        }
    }
    return !bad;
}

/* The per-axis arguments of held_pair, in order. */
enum { AX_Z, AX_QN, AX_PN, AX_SRC, AX_TGT, AX_W, AX_H, AX_BUFS };

PyDoc_STRVAR(held_pair_doc,
"held_pair(zy, qy, py, srcy, tgty, wy, hy, negy, ky, by, zx, qx, px, srcx, tgtx, wx, hx, negx, kx, bx, dt, c, work,\n"
"          x, y)\n"
"--\n\n"
"One tick of the ideal twin's held-command map on both axes (sandbox/model/ideal.py), in place, and the largest\n"
"distance of the physical cars (x, y: n float64) from the twin before the step\n"
"(sqrt(max((x - q_x)^2 + (y - q_y)^2)), IdealTwin.max_gap_m).\n\n"
"Per axis: z (2n float64, written), the node arrays q and p (float64), the graph's src, tgt (integers) and w\n"
"(float64), h (n float64, negated first when neg), the gains k and b; then dt, c and work (float64, scratch: at least\n"
"as many values as both node arrays and 2n more). Returns that distance; None, with both z untouched, when an input is not of these kinds and\n"
"lengths, an index is out of range, or a result is not finite (the caller's numpy code then runs the tick).");

static PyObject *held_pair(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (!arity(nargs, 25, "held_pair")) {
        return NULL;
    }
    Buf bufs[2 * AX_BUFS + 3];
    memset(bufs, 0, sizeof bufs);
    double gains[4];
    int negs[2];
    const int at[2] = {0, 10};
    for (int ax = 0; ax < 2; ax++) {
        negs[ax] = PyObject_IsTrue(args[at[ax] + 7]);
        gains[2 * ax] = PyFloat_AsDouble(args[at[ax] + 8]);
        gains[2 * ax + 1] = PyFloat_AsDouble(args[at[ax] + 9]);
    }
    double dt = PyFloat_AsDouble(args[20]), c = PyFloat_AsDouble(args[21]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    int ok = negs[0] >= 0 && negs[1] >= 0;
    static const char kinds[AX_BUFS] = {'d', 'd', 'd', 'i', 'i', 'd', 'd'};
    for (int ax = 0; ax < 2 && ok; ax++) {
        for (int i = 0; i < AX_BUFS && ok; i++) {
            ok = take(args[at[ax] + i], &bufs[ax * AX_BUFS + i], kinds[i], i == AX_Z);
        }
    }
    ok = ok && take(args[22], &bufs[2 * AX_BUFS], 'd', 1) && take(args[23], &bufs[2 * AX_BUFS + 1], 'd', 0)
         && take(args[24], &bufs[2 * AX_BUFS + 2], 'd', 0);
    Py_ssize_t n = ok ? items(&bufs[AX_Z]) / 2 : 0;
    ok = ok && items(&bufs[2 * AX_BUFS + 1]) == n && items(&bufs[2 * AX_BUFS + 2]) == n;
    for (int ax = 0; ax < 2 && ok; ax++) {
        Buf *B = &bufs[ax * AX_BUFS];
        Py_ssize_t edges = items(&B[AX_SRC]);
        ok = items(&B[AX_Z]) == 2 * n && items(&B[AX_QN]) == items(&B[AX_PN]) && items(&B[AX_TGT]) == edges
             && items(&B[AX_W]) == edges && items(&B[AX_H]) == n;
    }
    HeldAxis axes[2];
    memset(axes, 0, sizeof axes);
    for (int ax = 0; ax < 2 && ok; ax++) {
        Buf *B = &bufs[ax * AX_BUFS];
        axes[ax] = (HeldAxis){(const double *)B[AX_QN].view.buf, (const double *)B[AX_PN].view.buf,
                              (const double *)B[AX_W].view.buf, (const double *)B[AX_H].view.buf, &B[AX_SRC],
                              &B[AX_TGT], items(&B[AX_QN]), items(&B[AX_SRC]), gains[2 * ax], gains[2 * ax + 1],
                              negs[ax] ? -1.0 : 1.0};
    }
    ok = ok && n > 0 && items(&bufs[2 * AX_BUFS]) >= axes[0].size + axes[1].size + 2 * n;
    double gap2 = 0.0;
    if (ok) {  /* the distances first, from the state before the step (dx * dx + dy * dy, as max_gap_m) */
        const double *xs = (const double *)bufs[2 * AX_BUFS + 1].view.buf;
        const double *ys = (const double *)bufs[2 * AX_BUFS + 2].view.buf;
        const double *qx = (const double *)bufs[AX_BUFS + AX_Z].view.buf, *qy = (const double *)bufs[AX_Z].view.buf;
        /* every d >= +0 (a sum of squares), so max(d) is the larger of two running maxima (the even cars', the odd
         * cars'): no chain of comparisons through one; a NaN anywhere is seen by the finiteness test */
        double m0 = 0.0, m1 = 0.0;
        unsigned long long bad = 0;
        Py_ssize_t i = 0;
#if defined(__SSE2__)
        __m128d vm = _mm_setzero_pd(), vbad = _mm_setzero_pd();
        for (; i + 2 <= n; i += 2) {
            __m128d dx = _mm_sub_pd(_mm_loadu_pd(xs + i), _mm_loadu_pd(qx + i));
            __m128d dy = _mm_sub_pd(_mm_loadu_pd(ys + i), _mm_loadu_pd(qy + i));
            __m128d d = _mm_add_pd(_mm_mul_pd(dx, dx), _mm_mul_pd(dy, dy));
            vbad = _mm_or_pd(vbad, nonfinite2(d));
            vm = _mm_max_pd(vm, d);
        }
        double lanes[2];
        _mm_storeu_pd(lanes, vm);
        m0 = lanes[0];
        m1 = lanes[1];
        bad = _mm_movemask_pd(vbad) != 0;
#endif
        for (; i < n; i++) {
            double dx = xs[i] - qx[i], dy = ys[i] - qy[i];
            double d = dx * dx + dy * dy;
            bad |= nonfinite(d);
            m0 = d > m0 ? d : m0;
        }
        gap2 = m1 > m0 ? m1 : m0;
        ok = !bad;
    }
    if (ok) {  /* both axes' sums, then whether both give finite values: only then is either state written */
        double *work = (double *)bufs[2 * AX_BUFS].view.buf;
        double *scratch[2] = {work, work + axes[0].size + n};
        double *zs[2] = {(double *)bufs[AX_Z].view.buf, (double *)bufs[AX_BUFS + AX_Z].view.buf};
        for (int ax = 0; ax < 2 && ok; ax++) {
            ok = held_sums(&axes[ax], zs[ax], n, scratch[ax]) && held_update(&axes[ax], zs[ax], n, scratch[ax], dt, c, 0);
        }
        for (int ax = 0; ax < 2 && ok; ax++) {
            held_update(&axes[ax], zs[ax], n, scratch[ax], dt, c, 1);
        }
    }
    release(bufs, 2 * AX_BUFS + 3);
    if (!ok) {
        Py_RETURN_NONE;
    }
    return PyFloat_FromDouble(sqrt(gap2));
}

/* Per-level sums of the cars' values in car order from +0.0 (np.bincount(lv, weights=v, minlength=size)), one pass
 * for two value arrays; levels at or beyond size are skipped (no row reads them). 0 when a level is negative. IT: the
 * index type. */
#define LEVEL_SUMS(IT)                                                                                  \
    {                                                                                                   \
        const IT *ls = (const IT *)lv.view.buf;                                                         \
        for (Py_ssize_t i = 0; i < n; i++) {                                                            \
            Py_ssize_t l = (Py_ssize_t)ls[i];                                                           \
            if (l < 0) {                                                                                \
                goto done;                                                                              \
            }                                                                                           \
            if (l < size) {                                                                             \
                sy[l] += y[i];                                                                          \
                sv[l] += vy[i];                                                                         \
            }                                                                                           \
        }                                                                                               \
    }

PyDoc_STRVAR(string_levels_doc,
"string_levels(lv, y, vy, size, idx, counts, target, leader_y, leader_vy, peak_gap, peak_speed, work)\n"
"--\n\n"
"One tick of the string monitor's level errors (sandbox/run/string_monitor.py), bit for bit its numpy code:\n"
"ybar = bincount(lv, y, minlength=size)[idx] / counts (and vbar of vy), the gap errors\n"
"|(ahead - ybar) - target| (ahead: leader_y, then the level before) and the speed errors |vbar - leader_vy|,\n"
"each level's peak raised to them (peak_gap[idx - 1], peak_speed[idx - 1], in place). lv, idx, counts: integers;\n"
"y, vy, target, the peaks, work (at least 2 size values): float64. Returns (first level's gap error, last\n"
"level's), or None, with nothing written, when an input is not of these kinds and lengths, a level or an index\n"
"is out of range, or a value read or made is not finite (the caller's numpy code then runs).");

static PyObject *string_levels(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (!arity(nargs, 12, "string_levels")) {
        return NULL;
    }
    Py_ssize_t size = PyLong_AsSsize_t(args[3]);
    double leader_y = PyFloat_AsDouble(args[7]), leader_vy = PyFloat_AsDouble(args[8]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    Buf bufs[9];
    enum { LV, Y, VY, IDX, CNT, TGT, PG, PS, WORK };
    static const int pos[9] = {0, 1, 2, 4, 5, 6, 9, 10, 11};
    PyObject *result = NULL;
    int ok = take_many(args, pos, "iddiidddd", "000000111", 9, bufs) && size > 0;
    Py_ssize_t n = ok ? items(&bufs[LV]) : 0, m = ok ? items(&bufs[IDX]) : 0;
    ok = ok && m > 0 && items(&bufs[Y]) == n && items(&bufs[VY]) == n && items(&bufs[CNT]) == m
         && items(&bufs[TGT]) == m && items(&bufs[PG]) == items(&bufs[PS]) && items(&bufs[WORK]) >= 2 * size
         && bufs[IDX].view.itemsize == 8 && bufs[CNT].view.itemsize == 8;
    if (!ok) {
        goto done;
    }
    {
        Buf lv = bufs[LV];
        const double *y = (const double *)bufs[Y].view.buf, *vy = (const double *)bufs[VY].view.buf;
        const long long *idx = (const long long *)bufs[IDX].view.buf, *cnt = (const long long *)bufs[CNT].view.buf;
        const double *target = (const double *)bufs[TGT].view.buf;
        double *pg = (double *)bufs[PG].view.buf, *ps = (double *)bufs[PS].view.buf;
        double *sy = (double *)bufs[WORK].view.buf, *sv = sy + size;
        Py_ssize_t peaks = items(&bufs[PG]);
        for (Py_ssize_t l = 0; l < size; l++) {
            sy[l] = 0.0;
            sv[l] = 0.0;
        }
        if (lv.view.itemsize == 8) {
            LEVEL_SUMS(long long)
        } else {
            LEVEL_SUMS(int)
        }
        /* First pass: every error and every peak read finite, every index in range (nothing written yet). The
         * errors go over the sums' slots of the levels read (each level is read once, idx increasing). */
        double ahead = leader_y;
        for (Py_ssize_t r = 0; r < m; r++) {
            Py_ssize_t L = (Py_ssize_t)idx[r];
            if (L < 1 || L >= size || L - 1 >= peaks || (r && L <= (Py_ssize_t)idx[r - 1])) {
                goto done;
            }
            double ybar = sy[L] / (double)cnt[r], vbar = sv[L] / (double)cnt[r];
            double err = fabs((ahead - ybar) - target[r]), verr = fabs(vbar - leader_vy);
            if (!(isfinite(ybar) && isfinite(err) && isfinite(verr) && isfinite(pg[L - 1]) && isfinite(ps[L - 1]))) {
                goto done;
            }
            ahead = ybar;
            sy[L] = err;
            sv[L] = verr;
        }
        double first = sy[idx[0]], last = sy[idx[m - 1]];
        for (Py_ssize_t r = 0; r < m; r++) {
            Py_ssize_t L = (Py_ssize_t)idx[r];
            if (sy[L] > pg[L - 1]) {
                pg[L - 1] = sy[L];
            }
            if (sv[L] > ps[L - 1]) {
                ps[L - 1] = sv[L];
            }
        }
        result = Py_BuildValue("(dd)", first, last);
    }
done:
    release(bufs, 9);
    if (result == NULL && !PyErr_Occurred()) {
        Py_RETURN_NONE;
    }
    return result;
}

/* The first position in the sorted keys u[0..m) at or above key (numpy's searchsorted, side left). */
static Py_ssize_t lower_bound(const long long *u, Py_ssize_t m, long long key) {
    Py_ssize_t lo = 0, hi = m;
    while (lo < hi) {
        Py_ssize_t mid = lo + (hi - lo) / 2;
        if (u[mid] < key) {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    return lo;
}

PyDoc_STRVAR(rank_repair_doc,
"rank_repair(rank, union, n, srcs, tgts, limit)\n"
"--\n\n"
"The certificate's rank repair (sandbox/model/analysis/incremental.py, CertificateTracker._repair), step for\n"
"step: for each new edge s -> t against the ranks, a depth-first walk from t (a stack, the children in key order)\n"
"raising each car it reaches to one above its parent. rank: int64 per car, written in place; union: the sorted\n"
"int64 keys src * n + tgt; srcs, tgts: the edges (integers). Returns True when every edge is repaired, False when\n"
"the walk came back to an edge's source (a cycle) or made more than limit visits (the caller then recounts, the\n"
"ranks as the walk left them, as the Python code does), None (nothing written) for inputs of another kind.");

static PyObject *rank_repair(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (!arity(nargs, 6, "rank_repair")) {
        return NULL;
    }
    Py_ssize_t n = PyLong_AsSsize_t(args[2]), limit = PyLong_AsSsize_t(args[5]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    Buf bufs[4];
    memset(bufs, 0, sizeof bufs);
    int ok = take(args[0], &bufs[0], 'i', 1) && take(args[1], &bufs[1], 'i', 0) && take(args[3], &bufs[2], 'i', 0)
             && take(args[4], &bufs[3], 'i', 0);
    ok = ok && bufs[0].view.itemsize == 8 && bufs[1].view.itemsize == 8 && items(&bufs[0]) == n
         && items(&bufs[2]) == items(&bufs[3]) && n > 0;
    Py_ssize_t k = ok ? items(&bufs[2]) : 0;
    for (Py_ssize_t i = 0; i < k && ok; i++) {  /* every edge's ends are cars */
        Py_ssize_t s0 = index_of(&bufs[2], i), t0 = index_of(&bufs[3], i);
        ok = s0 >= 0 && s0 < n && t0 >= 0 && t0 < n;
    }
    if (!ok) {
        release(bufs, 4);
        Py_RETURN_NONE;
    }
    long long *rank = (long long *)bufs[0].view.buf;
    const long long *u = (const long long *)bufs[1].view.buf;
    Py_ssize_t m = items(&bufs[1]);
    Py_ssize_t cap = 64, top = 0, visits = 0;
    long long *stack = (long long *)PyMem_Malloc((size_t)cap * 2 * sizeof(long long));
    if (stack == NULL) {
        release(bufs, 4);
        return PyErr_NoMemory();
    }
    int done = 1;
    for (Py_ssize_t i = 0; i < k && done; i++) {
        Py_ssize_t s0 = index_of(&bufs[2], i), t0 = index_of(&bufs[3], i);
        top = 0;
        stack[0] = t0;
        stack[1] = rank[s0] + 1;
        top = 1;
        while (top && done) {
            top--;
            long long v = stack[2 * top], r = stack[2 * top + 1];
            if (rank[v] >= r) {
                continue;
            }
            if (v == s0) {
                done = 0;
                break;
            }
            rank[v] = r;
            if (++visits > limit) {
                done = 0;
                break;
            }
            long long base = v * (long long)n;
            Py_ssize_t lo = lower_bound(u, m, base), hi = lower_bound(u, m, base + n);
            for (Py_ssize_t j = lo; j < hi; j++) {
                long long c = u[j] - base;
                if (c < 0 || c >= n) {  /* (a key of another car count: cannot come from a union of n cars) */
                    continue;
                }
                if (rank[c] <= r) {
                    if (top == cap) {
                        long long *grown = (long long *)PyMem_Realloc(stack, (size_t)cap * 4 * sizeof(long long));
                        if (grown == NULL) {
                            PyMem_Free(stack);
                            release(bufs, 4);
                            return PyErr_NoMemory();
                        }
                        stack = grown;
                        cap *= 2;
                    }
                    stack[2 * top] = c;
                    stack[2 * top + 1] = r + 1;
                    top++;
                }
            }
        }
    }
    PyMem_Free(stack);
    release(bufs, 4);
    return PyBool_FromLong(done);
}

/* A gain or a spacing given as a number: a float (np.float64 among them) as it is, an int when a double holds it
 * exactly (numpy converts a Python int operand of a float64 array to float64); 0 for anything else. */
static int number(PyObject *obj, double *v) {
    if (PyFloat_Check(obj)) {
        *v = PyFloat_AS_DOUBLE(obj);
        return 1;
    }
    if (PyLong_CheckExact(obj)) {
        int overflow = 0;
        long long i = PyLong_AsLongLongAndOverflow(obj, &overflow);
        if (overflow || (i == -1 && PyErr_Occurred()) || i > (1LL << 53) || i < -(1LL << 53)) {
            PyErr_Clear();
            return 0;
        }
        *v = (double)i;
        return 1;
    }
    return 0;
}

/* A per-car operand of the law (g_y, g_x, C): a float, or float64 values (0-d, or 1-d of 1 or n items: numpy's
 * broadcasts). *one holds it when it is one value (*many NULL), else *many the n values. 0 for anything else. */
static int per_car(PyObject *obj, Buf *b, Py_ssize_t n, double *one, const double **many) {
    *many = NULL;
    if (PyFloat_Check(obj)) {
        *one = PyFloat_AS_DOUBLE(obj);
        return 1;
    }
    if (!take(obj, b, 'd', 0)) {
        return 0;
    }
    const double *v = (const double *)b->view.buf;
    if (items(b) == 1) {
        *one = v[0];
        return 1;
    }
    if (items(b) == n) {
        *many = v;
        return 1;
    }
    return 0;
}

/* s_t += (u_t - u_j) w_e over the edges, in edge order (np.bincount's loop: the sum of a target in memory, each
 * edge's term added to it in turn; here a run of one target in a register costs more than it saves, the Y and X
 * graphs' runs being one or two edges long); every index in [0, size), the targets in [0, n) too. 0 when an
 * index is out of range. */
#define LAW_SUMS(IT)                                                                                    \
    {                                                                                                   \
        const IT *ts = (const IT *)tgt->view.buf, *js = (const IT *)src->view.buf;                      \
        for (Py_ssize_t e = 0; e < edges; e++) {                                                        \
            size_t t = (size_t)(Py_ssize_t)ts[e], j = (size_t)(Py_ssize_t)js[e];                        \
            if (t >= (size_t)n || t >= (size_t)size || j >= (size_t)size) {                             \
                return 0;                                                                               \
            }                                                                                           \
            s[t] += (u[t] - u[j]) * w[e];                                                               \
        }                                                                                               \
    }

/* The consensus law of one axis (sandbox/model/laws.py y_acceleration, x_acceleration), into s (n values):
 *
 *   u_j = q_j k + p_j b                       over every node (numpy's k * q + b * p), each one finite
 *   s_t = sum over edges e into t, in edge order from +0.0, of (u_t - u_src(e)) w_e   (laplacian_apply)
 *   Y (C absent):  a_i = (-s_i) - (k g_i)
 *   X:             a_i = (-s_i) + ((k g_i) C_i)
 *
 * u: scratch of size values. 1 when every u and every a is finite and every index in range. */
static int law_axis(const double *q, const double *p, Py_ssize_t size, const Buf *src, const Buf *tgt,
                    const double *w, Py_ssize_t edges, double k, double b, double g1, const double *gn, int has_c,
                    double c1, const double *cn, Py_ssize_t n, double *u, double *s) {
    int finite = 1;
    for (Py_ssize_t j = 0; j < size; j++) {
        double uj = q[j] * k + p[j] * b;
        u[j] = uj;
        finite &= isfinite(uj) != 0;
    }
    if (!finite) {
        return 0;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        s[i] = 0.0;
    }
    if (tgt->view.itemsize == 8) {
        LAW_SUMS(long long)
    } else {
        LAW_SUMS(int)
    }
    if (has_c) {
        double kg = k * g1, kgc = kg * c1;
        for (Py_ssize_t i = 0; i < n; i++) {
            double term = gn ? (cn ? (k * gn[i]) * cn[i] : (k * gn[i]) * c1) : (cn ? kg * cn[i] : kgc);
            double a = (-s[i]) + term;
            s[i] = a;
            finite &= isfinite(a) != 0;
        }
    } else {
        double kg = k * g1;
        for (Py_ssize_t i = 0; i < n; i++) {
            double a = (-s[i]) - (gn ? k * gn[i] : kg);
            s[i] = a;
            finite &= isfinite(a) != 0;
        }
    }
    return finite;
}

/* The arguments of consensus_law that are buffers, in order. */
enum { LW_OUT, LW_SRC, LW_TGT, LW_W, LW_Q, LW_P, LW_G, LW_C, LW_BUFS };

PyDoc_STRVAR(consensus_law_doc,
"consensus_law(out, src, tgt, w, q, p, k, b, g, C)\n"
"--\n\n"
"The paper's consensus law of one axis (sandbox/model/laws.py) into out (n float64, written).\n\n"
"src, tgt (integers of one width) and w (float64) are the graph's edges; q and p (float64, one length) the node\n"
"values; k and b the gains (numbers); g the spacing (a float, or float64 of one or n values); C None for the\n"
"longitudinal law (-L(k q + b p) - k g), else the formation term (as g) of the lateral law\n"
"(-L(k q + b p) + (k g) C). True when out holds the law's command; False (out is then scratch: keep nothing of\n"
"it) when an input is not of these kinds and lengths, an index is out of range, a node value k q + b p or a\n"
"result is not finite (the caller's numpy code then runs).");

static PyObject *consensus_law(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (!arity(nargs, 10, "consensus_law")) {
        return NULL;
    }
    Buf bufs[LW_BUFS];
    memset(bufs, 0, sizeof bufs);
    double k = 0.0, b = 0.0, g1 = 0.0, c1 = 0.0;
    const double *gn = NULL, *cn = NULL;
    int has_c = args[9] != Py_None;
    int ok = number(args[6], &k) && number(args[7], &b);
    static const char kinds[LW_G] = {'d', 'i', 'i', 'd', 'd', 'd'};
    for (int i = 0; i < LW_G && ok; i++) {
        ok = take(args[i], &bufs[i], kinds[i], i == LW_OUT);
    }
    Py_ssize_t n = ok ? items(&bufs[LW_OUT]) : 0, edges = ok ? items(&bufs[LW_SRC]) : 0;
    Py_ssize_t size = ok ? items(&bufs[LW_Q]) : 0;
    ok = ok && n > 0 && items(&bufs[LW_TGT]) == edges && items(&bufs[LW_W]) == edges
         && bufs[LW_TGT].view.itemsize == bufs[LW_SRC].view.itemsize && items(&bufs[LW_P]) == size;
    ok = ok && per_car(args[8], &bufs[LW_G], n, &g1, &gn) && (!has_c || per_car(args[9], &bufs[LW_C], n, &c1, &cn));
    double *u = NULL;
    if (ok) {
        u = (double *)PyMem_RawMalloc((size_t)(size > 0 ? size : 1) * sizeof(double));
        if (u == NULL) {
            release(bufs, LW_BUFS);
            return PyErr_NoMemory();
        }
        ok = law_axis((const double *)bufs[LW_Q].view.buf, (const double *)bufs[LW_P].view.buf, size,
                      &bufs[LW_SRC], &bufs[LW_TGT], (const double *)bufs[LW_W].view.buf, edges, k, b, g1, gn, has_c,
                      c1, cn, n, u, (double *)bufs[LW_OUT].view.buf);
        PyMem_RawFree(u);
    }
    release(bufs, LW_BUFS);
    return PyBool_FromLong(ok);
}

/* The IDM law of sandbox/model/idm.py (idm_y) into out (n float64, written):
 *
 *   lead_i = the source of the in-edge of car i whose dy = node_y[src] - node_y[i] is the smallest positive one (of
 *            equal ones the first in edge order: _nearest_ahead's stable sort), none when no source is ahead
 *   with a lead:  s = (node_y[lead] - y_i) - offset_i,   v = max(vy_i, 0),   dv = vy_i - node_vy[lead]
 *                 s* = s0 + max(0, v T + (v dv) / c),   a_i = a ((1 - pw_i) - (s* / max(s, min_gap))^2)
 *   without:      a_i = a (1 - pw_i)
 *
 * offset_i = the body length (one for every car), or with per-car lengths L (vehicle classes, bumper_offset_m)
 * 0.5 (L_i + L_lead), L_lead = L_i when the lead is not a car. pw_i = (max(vy_i, 0) / v0)^delta is given (numpy's
 * power, SIMD on some machines: its bits are numpy's own, so it is made there, never here); c = 2 sqrt(a b) is the
 * caller's Python float. Each max is np.maximum's (a NaN operand is the result); a zero's sign inside one cannot
 * reach a result (s0 is added to max(0, .), v only reaches it through max(0, .), and s* / max(s, min_gap) is
 * squared). 1 when every a_i is finite and every index in range: a NaN on the way reaches a_i (+, -, *, / and each
 * max propagate it); an infinity may not (max(0, -inf) is 0, a quotient by an infinite gap 0), and a_i is then what
 * IEEE arithmetic gives in numpy too. lead and best: n scratch values each. IT: the index type. */
#define IDM_LEADS(IT)                                                                                   \
    {                                                                                                   \
        const IT *ts = (const IT *)tgt->view.buf, *js = (const IT *)src->view.buf;                      \
        for (Py_ssize_t e = 0; e < edges; e++) {                                                        \
            Py_ssize_t t = (Py_ssize_t)ts[e], j = (Py_ssize_t)js[e];                                    \
            if ((size_t)t >= (size_t)n || (size_t)j >= (size_t)size) {                                  \
                return 0;                                                                               \
            }                                                                                           \
            double dy = ny[j] - ny[t];                                                                  \
            if (dy > 0.0 && (lead[t] < 0 || dy < best[t])) {                                            \
                lead[t] = j;                                                                            \
                best[t] = dy;                                                                           \
            }                                                                                           \
        }                                                                                               \
    }

static int idm_cars(const Buf *src, const Buf *tgt, Py_ssize_t edges, const double *ny, const double *nvy,
                    Py_ssize_t size, const double *y, const double *vy, const double *pw, const double *len,
                    Py_ssize_t n, const double *par, Py_ssize_t *lead, double *best, double *out) {
    const double offset = par[0], s0 = par[1], T = par[2], c = par[3], a = par[4], min_gap = par[5];
    for (Py_ssize_t i = 0; i < n; i++) {
        lead[i] = -1;
        best[i] = 0.0;
    }
    if (tgt->view.itemsize == 8) {
        IDM_LEADS(long long)
    } else {
        IDM_LEADS(int)
    }
    unsigned long long bad = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        Py_ssize_t j = lead[i];
        double ai;
        if (j < 0) {
            ai = a * (1.0 - pw[i]);
        } else {
            /* (each max as np.maximum: a NaN operand is the result) */
            double s = (ny[j] - y[i]) - (len ? 0.5 * (len[i] + (j < n ? len[j] : len[i])) : offset);
            double v = (vy[i] > 0.0 || isnan(vy[i])) ? vy[i] : 0.0;
            double dv = vy[i] - nvy[j];
            double m = v * T + (v * dv) / c;
            double sstar = s0 + ((0.0 >= m && !isnan(m)) ? 0.0 : m);
            double q = sstar / ((s >= min_gap || isnan(s)) ? s : min_gap);
            ai = a * ((1.0 - pw[i]) - q * q);
        }
        out[i] = ai;
        bad |= nonfinite(ai);
    }
    return !bad;
}

/* The arguments of idm_law that are buffers, in order. */
enum { ID_OUT, ID_SRC, ID_TGT, ID_NY, ID_NVY, ID_Y, ID_VY, ID_PW, ID_BUFS, ID_LEN = ID_BUFS };

PyDoc_STRVAR(idm_law_doc,
"idm_law(out, src, tgt, node_y, node_vy, y, vy, pw, offset, s0, T, c, a, min_gap, lengths)\n"
"--\n\n"
"The IDM law on the nearest node ahead in the Y graph (sandbox/model/idm.py idm_y) into out (n float64, written).\n\n"
"src, tgt (integers of one width): the graph's edges; node_y, node_vy (float64, one length): the node values; y, vy\n"
"and pw (n float64): the cars' positions and speeds and numpy's (max(vy, 0) / v0) ** delta; offset (the body\n"
"length), s0, T, c = 2 sqrt(a b), a and min_gap: numbers; lengths None (every body offset long) or n float64 (each\n"
"car's body, vehicle classes). True when out holds the law's command; False (out is then\n"
"scratch: keep nothing of it) when an input is not of these kinds and lengths, an index is out of range or a result\n"
"is not finite (the caller's numpy code then runs).");

static PyObject *idm_law(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (!arity(nargs, 15, "idm_law")) {
        return NULL;
    }
    Buf bufs[ID_BUFS + 1];
    double par[6];
    int ok = 1;
    for (int i = 0; i < 6 && ok; i++) {
        ok = number(args[ID_BUFS + i], &par[i]);
    }
    static const int pos[ID_BUFS] = {0, 1, 2, 3, 4, 5, 6, 7};
    ok = take_many(args, pos, "diiddddd", "10000000", ID_BUFS, bufs) && ok;
    int has_len = args[14] != Py_None;
    memset(&bufs[ID_LEN], 0, sizeof(Buf));
    ok = ok && (!has_len || take(args[14], &bufs[ID_LEN], 'd', 0));
    Py_ssize_t n = ok ? items(&bufs[ID_OUT]) : 0, edges = ok ? items(&bufs[ID_SRC]) : 0;
    Py_ssize_t size = ok ? items(&bufs[ID_NY]) : 0;
    ok = ok && n > 0 && items(&bufs[ID_TGT]) == edges && bufs[ID_TGT].view.itemsize == bufs[ID_SRC].view.itemsize
         && items(&bufs[ID_NVY]) == size && items(&bufs[ID_Y]) == n && items(&bufs[ID_VY]) == n
         && items(&bufs[ID_PW]) == n && (!has_len || items(&bufs[ID_LEN]) == n);
    if (ok) {
        void *work = PyMem_RawMalloc((size_t)n * (sizeof(Py_ssize_t) + sizeof(double)));
        if (work == NULL) {
            release(bufs, ID_BUFS + 1);
            return PyErr_NoMemory();
        }
        Py_ssize_t *lead = (Py_ssize_t *)work;
        ok = idm_cars(&bufs[ID_SRC], &bufs[ID_TGT], edges, (const double *)bufs[ID_NY].view.buf,
                      (const double *)bufs[ID_NVY].view.buf, size, (const double *)bufs[ID_Y].view.buf,
                      (const double *)bufs[ID_VY].view.buf, (const double *)bufs[ID_PW].view.buf,
                      has_len ? (const double *)bufs[ID_LEN].view.buf : NULL, n, par, lead,
                      (double *)(lead + n), (double *)bufs[ID_OUT].view.buf);
        PyMem_RawFree(work);
    }
    release(bufs, ID_BUFS + 1);
    return PyBool_FromLong(ok);
}

static int cmp_keys(const void *a, const void *b) {
    long long x = *(const long long *)a, y = *(const long long *)b;
    return (x > y) - (x < y);
}

/* keys[:k] sorted and made distinct in place; how many distinct. */
static Py_ssize_t distinct_sorted(long long *keys, Py_ssize_t k) {
    if (k == 0) {
        return 0;
    }
    qsort(keys, (size_t)k, sizeof(long long), cmp_keys);
    Py_ssize_t u = 1;
    for (Py_ssize_t i = 1; i < k; i++) {
        if (keys[i] != keys[u - 1]) {
            keys[u++] = keys[i];
        }
    }
    return u;
}

/* The sorted ends[:m] with the u sorted distinct keys (none of them in ends) merged into out (m + u values): the
 * runs of ends between the keys' places, one copy each. Returns m + u. */
static Py_ssize_t merge_keys(const long long *ends, Py_ssize_t m, const long long *keys, Py_ssize_t u,
                             long long *out) {
    Py_ssize_t lo = 0, w = 0;
    for (Py_ssize_t i = 0; i < u; i++) {
        Py_ssize_t p = lower_bound(ends + lo, m - lo, keys[i]) + lo;
        memcpy(out + w, ends + lo, (size_t)(p - lo) * sizeof(long long));
        w += p - lo;
        out[w++] = keys[i];
        lo = p;
    }
    memcpy(out + w, ends + lo, (size_t)(m - lo) * sizeof(long long));
    return w + (m - lo);
}

PyDoc_STRVAR(union_add_doc,
"union_add(ends, s, t, n, rank, out, against_s, against_t)\n"
"--\n\n"
"The certificate's union of car edges grown by a graph's car edges s -> t (sandbox/model/analysis/incremental.py,\n"
"CertificateTracker.add): ends holds the union's sorted keys src * n + tgt and one key above every edge; the\n"
"edges whose key it lacks are new; their distinct keys go into place, giving out[:length] (sorted, the key\n"
"above them last), and the new edges against the ranks (rank[s] >= rank[t], int64 per car), in edge order,\n"
"into against_s, against_t. out: int64, at least len(ends) + len(s) values; against_*: int64, at least len(s).\n"
"Returns (length, new edges, edges against the ranks), length 0 when no edge is new (out unused); None when an\n"
"input is not of these kinds and lengths or an end is not a car.");

static PyObject *union_add(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (!arity(nargs, 8, "union_add")) {
        return NULL;
    }
    Py_ssize_t n = PyLong_AsSsize_t(args[3]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    Buf bufs[7];
    static const int pos[7] = {0, 1, 2, 4, 5, 6, 7};
    int ok = take_many(args, pos, "iiiiiii", "0000111", 7, bufs) && n > 0;
    enum { ENDS, S, T, RANK, OUT, AS, AT };
    Py_ssize_t m = ok ? items(&bufs[ENDS]) : 0, e_n = ok ? items(&bufs[S]) : 0;
    ok = ok && m >= 1 && items(&bufs[T]) == e_n && items(&bufs[RANK]) == n && items(&bufs[OUT]) >= m + e_n
         && items(&bufs[AS]) >= e_n && items(&bufs[AT]) >= e_n && bufs[ENDS].view.itemsize == 8
         && bufs[RANK].view.itemsize == 8 && bufs[OUT].view.itemsize == 8 && bufs[AS].view.itemsize == 8
         && bufs[AT].view.itemsize == 8;
    for (Py_ssize_t e = 0; e < e_n && ok; e++) {
        Py_ssize_t a = index_of(&bufs[S], e), b = index_of(&bufs[T], e);
        ok = a >= 0 && a < n && b >= 0 && b < n;
    }
    if (!ok) {
        release(bufs, 7);
        Py_RETURN_NONE;
    }
    const long long *ends = (const long long *)bufs[ENDS].view.buf, *rank = (const long long *)bufs[RANK].view.buf;
    long long *out = (long long *)bufs[OUT].view.buf, *as = (long long *)bufs[AS].view.buf;
    long long *at = (long long *)bufs[AT].view.buf;
    /* The new edges' keys, in edge order (then sorted, made distinct and merged). */
    long long *fresh = e_n ? (long long *)PyMem_Malloc((size_t)e_n * sizeof(long long)) : NULL;
    if (e_n && fresh == NULL) {
        release(bufs, 7);
        return PyErr_NoMemory();
    }
    Py_ssize_t k = 0, against = 0;
    for (Py_ssize_t e = 0; e < e_n; e++) {
        long long a = (long long)index_of(&bufs[S], e), b = (long long)index_of(&bufs[T], e);
        long long key = a * (long long)n + b;
        Py_ssize_t p = lower_bound(ends, m, key);
        if (p < m && ends[p] == key) {
            continue;
        }
        fresh[k++] = key;
        if (rank[a] >= rank[b]) {
            as[against] = a;
            at[against] = b;
            against++;
        }
    }
    Py_ssize_t length = 0, new_edges = k;
    if (k) {
        length = merge_keys(ends, m, fresh, distinct_sorted(fresh, k), out);
    }
    PyMem_Free(fresh);
    release(bufs, 7);
    return Py_BuildValue("(nnn)", length, new_edges, against);
}

PyDoc_STRVAR(edges_into_doc,
"edges_into(changed, src, tgt, w, n, out_s, out_t, out_w)\n"
"--\n\n"
"The edges of a graph into the targets marked in changed (bool, one a node) from a car (src < n), in edge order,\n"
"into out_s, out_t (int64) and out_w (float64), each at least len(src) long: changed[tgt].nonzero() and the\n"
"gathers at it, the non-car sources left out (sandbox/model/analysis/incremental.py, CertificateTracker.add).\n"
"Returns how many; None when an input is not of these kinds and lengths or a target is not a node of changed.");

static PyObject *edges_into(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (!arity(nargs, 8, "edges_into")) {
        return NULL;
    }
    Py_ssize_t n = PyLong_AsSsize_t(args[4]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    Buf bufs[7];
    static const int pos[7] = {0, 1, 2, 3, 5, 6, 7};
    int ok = take_many(args, pos, "?iidiid", "0000111", 7, bufs);
    Py_ssize_t e_n = ok ? items(&bufs[1]) : 0, size = ok ? bufs[0].view.len : 0;
    ok = ok && items(&bufs[2]) == e_n && items(&bufs[3]) == e_n && items(&bufs[4]) >= e_n && items(&bufs[5]) >= e_n
         && items(&bufs[6]) >= e_n && bufs[4].view.itemsize == 8 && bufs[5].view.itemsize == 8;
    Py_ssize_t count = 0;
    if (ok) {
        const unsigned char *changed = (const unsigned char *)bufs[0].view.buf;
        const double *w = (const double *)bufs[3].view.buf;
        long long *os = (long long *)bufs[4].view.buf, *ot = (long long *)bufs[5].view.buf;
        double *ow = (double *)bufs[6].view.buf;
        for (Py_ssize_t e = 0; e < e_n; e++) {
            Py_ssize_t t = index_of(&bufs[2], e);
            if (t < 0 || t >= size) {
                ok = 0;
                break;
            }
            if (!changed[t]) {
                continue;
            }
            Py_ssize_t a = index_of(&bufs[1], e);
            if (a < n) {  /* (a car source; a negative index is numpy's from the end: not a car edge here) */
                if (a < 0) {
                    ok = 0;
                    break;
                }
                os[count] = a;
                ot[count] = t;
                ow[count] = w[e];
                count++;
            }
        }
    }
    release(bufs, 7);
    if (!ok) {
        Py_RETURN_NONE;
    }
    return PyLong_FromSsize_t(count);
}

/* Whether any of the 16 pairs a[j], b[j] compares unequal or unordered (a NaN): 0 means every a[j] != b[j] is false.
 * SSE2 where the compiler has it (every x86-64), else the scalar compares. */
static int block_differs(const double *a, const double *b) {
#if defined(__SSE2__)
    __m128d ne = _mm_cmpneq_pd(_mm_loadu_pd(a), _mm_loadu_pd(b));
    for (int j = 2; j < 16; j += 2) {
        ne = _mm_or_pd(ne, _mm_cmpneq_pd(_mm_loadu_pd(a + j), _mm_loadu_pd(b + j)));
    }
    return _mm_movemask_pd(ne) != 0;
#else
    int d = 0;
    for (int j = 0; j < 16; j++) {
        d |= a[j] != b[j];
    }
    return d;
#endif
}

/* changed[i] = a[i] != b[i] (IEEE: true when either is a NaN, -0.0 equal to +0.0) over size values, the indices
 * below n of the changed ones into idx in increasing order; their count. A block of 16 that block_differs clears is
 * written as zeros; any other by the compare itself. */
static Py_ssize_t changed_mask(const double *a, const double *b, unsigned char *changed, Py_ssize_t size,
                               Py_ssize_t n, long long *idx) {
    Py_ssize_t i = 0, count = 0;
    for (; i < size; i += 16) {
        Py_ssize_t end = i + 16 <= size ? i + 16 : size;
        if (end == i + 16 && !block_differs(a + i, b + i)) {
            memset(changed + i, 0, 16);
            continue;
        }
        for (Py_ssize_t j = i; j < end; j++) {
            changed[j] = a[j] != b[j];
            if (changed[j] && j < n) {
                idx[count++] = j;
            }
        }
    }
    return count;
}

/* An output array (axis_update, cert_switch): empty(count, dtype), its buffer taken writable (kind as take's). NULL,
 * with nothing held, when empty fails (its error left set) or the array is not of the kind and item size wanted. */
static PyObject *fresh(PyObject *empty, Py_ssize_t count, PyObject *dtype, Buf *b, char kind, Py_ssize_t itemsize) {
    PyObject *k = PyLong_FromSsize_t(count);
    if (k == NULL) {
        return NULL;
    }
    PyObject *argv[2] = {k, dtype};
    PyObject *a = PyObject_Vectorcall(empty, argv, 2, NULL);
    Py_DECREF(k);
    if (a == NULL) {
        return NULL;
    }
    if (!take(a, b, kind, 1) || items(b) != count || b->view.itemsize != itemsize) {
        release(b, 1);
        Py_DECREF(a);
        PyErr_SetString(PyExc_TypeError, "empty() gave an array of another kind");
        return NULL;
    }
    return a;
}

/* The arguments of axis_update that are buffers, in order. */
enum { AU_TS0, AU_TS1, AU_CHANGED, AU_SRC, AU_TGT, AU_W, AU_LEVELS, AU_TABLE, AU_WI, AU_BUFS };

PyDoc_STRVAR(axis_update_doc,
"axis_update(tsum0, tsum1, changed, src, tgt, w, levels, table, wi, y, empty, intp, src_dtype, tgt_dtype, w_dtype)\n"
"--\n\n"
"The common path of a switch in the theory monitor's per-axis state (sandbox/model/analysis/incremental.py,\n"
"AxisTracker.update: the targets' hash sums known, the levels unchanged, both graphs under the equal split),\n"
"bit for bit its numpy code:\n\n"
"  changed = tsum0 != tsum1 (into changed: size bools, written);  T = changed[:n].nonzero()[0]\n"
"  at = changed.take(tgt).nonzero()[0];  s, t, ws = src[at], tgt[at], w[at]\n"
"  wi_T = bincount(t, weights=ws, minlength=n)[T] (per target from +0.0 in edge order); moved = (wi_T != wi[T]).any()\n"
"  d = levels[t] - table[s] (int64, wrapping);  viol = d != 1 (y) or d as uint64 > 1 (x);  any = viol.any()\n\n"
"tsum0, tsum1 (size float64: size is changed's length), src, tgt (integers), w (float64), levels (n int64), table\n"
"(size int64: the per-node level table), wi (n float64): read only. empty makes the outputs (numpy.empty: T and\n"
"at of dtype intp, s, t, ws of the graph's dtypes src_dtype, tgt_dtype, w_dtype). Returns (T, at, s, t, ws, flags),\n"
"flags bit 0 moved and bit 1 any (at, s, t, ws None and flags 0 when T is empty: then the edges are not read; the\n"
"caller runs the numpy lines of the rare cases in flags on these outputs), or None, with changed as scratch and\n"
"nothing else written, when an input is not of these kinds and lengths, an index met is out of range (a target\n"
"not a node, a changed target's in-edge from no node or into no car), or a weight, a sum or an in-weight compared\n"
"is not finite (the caller's numpy code then runs).");

static PyObject *axis_update(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (!arity(nargs, 15, "axis_update")) {
        return NULL;
    }
    int y = PyObject_IsTrue(args[9]);
    if (y < 0) {
        return NULL;
    }
    PyObject *empty = args[10], *intp = args[11], *src_dtype = args[12], *tgt_dtype = args[13], *w_dtype = args[14];
    Buf bufs[AU_BUFS], outs[5];
    memset(bufs, 0, sizeof bufs);
    memset(outs, 0, sizeof outs);
    PyObject *arrays[5] = {NULL, NULL, NULL, NULL, NULL};  /* T, at, s, t, ws */
    PyObject *result = NULL;
    long long *idx = NULL;
    int ok = 1;
    for (int i = 0; i < AU_BUFS && ok; i++) {
        if (i == AU_CHANGED) {  /* bools: numpy's '?' */
            ok = PyObject_GetBuffer(args[i], &bufs[i].view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_WRITABLE) == 0;
            if (!ok) {
                PyErr_Clear();
                break;
            }
            bufs[i].held = 1;
            const char *f = bufs[i].view.format ? bufs[i].view.format : "B";
            ok = f[0] == '?' && f[1] == '\0' && bufs[i].view.itemsize == 1;
        } else {
            static const char kinds[AU_BUFS] = {'d', 'd', '?', 'i', 'i', 'd', 'i', 'i', 'd'};
            ok = take(args[i], &bufs[i], kinds[i], 0);
        }
        ok = ok && bufs[i].view.ndim == 1;
    }
    Py_ssize_t size = ok ? items(&bufs[AU_CHANGED]) : 0, n = ok ? items(&bufs[AU_WI]) : 0;
    Py_ssize_t edges = ok ? items(&bufs[AU_SRC]) : 0;
    ok = ok && items(&bufs[AU_TS0]) == size && items(&bufs[AU_TS1]) == size && items(&bufs[AU_TGT]) == edges
         && items(&bufs[AU_W]) == edges && items(&bufs[AU_LEVELS]) == n && items(&bufs[AU_TABLE]) == size
         && bufs[AU_LEVELS].view.itemsize == 8 && bufs[AU_TABLE].view.itemsize == 8 && n <= size;
    if (!ok) {
        goto done;
    }
    {
        unsigned char *changed = (unsigned char *)bufs[AU_CHANGED].view.buf;
        /* scratch: the changed cars (n), the positions of their in-edges (edges), per-car sums (n) */
        idx = (long long *)PyMem_RawMalloc((size_t)(2 * n + edges + 1) * sizeof(long long));
        if (idx == NULL) {
            PyErr_NoMemory();
            goto done;
        }
        Py_ssize_t *pos = (Py_ssize_t *)(idx + n);
        double *sums = (double *)(idx + n + edges);
        Py_ssize_t count = changed_mask((const double *)bufs[AU_TS0].view.buf, (const double *)bufs[AU_TS1].view.buf,
                                        changed, size, n, idx);
        long flags = 0;
        if (count == 0) {  /* no target changed: T empty, the edges not read (numpy's update returns there) */
            arrays[0] = fresh(empty, 0, intp, &outs[0], 'i', 8);
            if (arrays[0] == NULL) {
                goto done;
            }
            for (int j = 1; j < 5; j++) {
                Py_INCREF(Py_None);
                arrays[j] = Py_None;
            }
        } else {
            /* the changed targets' in-edges, in edge order (every target a node, as changed.take(tgt) asks) */
            Py_ssize_t m = 0;
            if (bufs[AU_TGT].view.itemsize == 8) {
                const long long *tg = (const long long *)bufs[AU_TGT].view.buf;
                for (Py_ssize_t e = 0; e < edges; e++) {
                    if ((unsigned long long)tg[e] >= (unsigned long long)size) {
                        goto done;
                    }
                    pos[m] = e;
                    m += changed[tg[e]];
                }
            } else {
                const int *tg = (const int *)bufs[AU_TGT].view.buf;
                for (Py_ssize_t e = 0; e < edges; e++) {
                    if ((size_t)(unsigned int)tg[e] >= (size_t)size) {
                        goto done;
                    }
                    pos[m] = e;
                    m += changed[tg[e]];
                }
            }
            Py_ssize_t si = bufs[AU_SRC].view.itemsize, ti = bufs[AU_TGT].view.itemsize;
            PyObject *dtypes[5] = {intp, intp, src_dtype, tgt_dtype, w_dtype};
            static const char okind[5] = {'i', 'i', 'i', 'i', 'd'};
            const Py_ssize_t osize[5] = {8, 8, si, ti, 8};
            const Py_ssize_t lengths[5] = {count, m, m, m, m};
            for (int j = 0; j < 5; j++) {
                arrays[j] = fresh(empty, lengths[j], dtypes[j], &outs[j], okind[j], osize[j]);
                if (arrays[j] == NULL) {
                    goto done;
                }
            }
            long long *T = (long long *)outs[0].view.buf;
            for (Py_ssize_t k = 0; k < count; k++) {
                T[k] = idx[k];
                sums[idx[k]] = 0.0;
            }
            const long long *lv = (const long long *)bufs[AU_LEVELS].view.buf;
            const long long *tab = (const long long *)bufs[AU_TABLE].view.buf;
            const double *w = (const double *)bufs[AU_W].view.buf, *wi = (const double *)bufs[AU_WI].view.buf;
            long long *at = (long long *)outs[1].view.buf;
            char *so = (char *)outs[2].view.buf, *to = (char *)outs[3].view.buf;
            double *wo = (double *)outs[4].view.buf;
            const char *sb = (const char *)bufs[AU_SRC].view.buf, *tb = (const char *)bufs[AU_TGT].view.buf;
            int any = 0;
            for (Py_ssize_t k = 0; k < m; k++) {
                Py_ssize_t e = pos[k];
                Py_ssize_t s = index_of(&bufs[AU_SRC], e), t = index_of(&bufs[AU_TGT], e);
                double we = w[e];
                if (t >= n || s < 0 || s >= size || !isfinite(we)) {  /* (t >= 0: checked above) */
                    goto done;
                }
                at[k] = e;
                memcpy(so + k * si, sb + e * si, (size_t)si);
                memcpy(to + k * ti, tb + e * ti, (size_t)ti);
                wo[k] = we;
                sums[t] += we;
                unsigned long long d = (unsigned long long)lv[t] - (unsigned long long)tab[s];
                any |= y ? d != 1 : d > 1;
            }
            int moved = 0;
            for (Py_ssize_t k = 0; k < count; k++) {
                double a = sums[T[k]], b = wi[T[k]];
                if (!isfinite(a) || !isfinite(b)) {
                    goto done;
                }
                moved |= a != b;
            }
            flags = moved | (any << 1);
        }
        PyObject *f = PyLong_FromLong(flags);
        result = f != NULL ? PyTuple_New(6) : NULL;
        if (result == NULL) {
            Py_XDECREF(f);
            goto done;
        }
        for (int j = 0; j < 5; j++) {
            PyTuple_SET_ITEM(result, j, arrays[j]);  /* (stolen) */
            arrays[j] = NULL;
        }
        PyTuple_SET_ITEM(result, 5, f);
    }
done:
    release(outs, 5);
    for (int j = 0; j < 5; j++) {
        Py_XDECREF(arrays[j]);
    }
    release(bufs, AU_BUFS);
    PyMem_RawFree(idx);
    if (result == NULL && !PyErr_Occurred()) {
        Py_RETURN_NONE;
    }
    return result;
}

/* The arguments of cert_switch that are buffers, in order, and their places among its arguments. */
enum { CS_ENDS, CS_S, CS_T, CS_W, CS_RANK, CS_AS, CS_AT, CS_CHANGED, CS_OSRC, CS_OTGT, CS_OW, CS_BS, CS_BT, CS_BW,
       CS_BUFS };

PyDoc_STRVAR(cert_switch_doc,
"cert_switch(ends, s, t, w, n, rank, against_s, against_t, changed, osrc, otgt, ow, bs, bt, bw, k, empty, int64)\n"
"--\n\n"
"The certificate's common switch in one call (sandbox/model/analysis/incremental.py, CertificateTracker._switch):\n"
"union_add of the car edges among s -> t (weights w: the changed targets' in-edges of the new graph, any source;\n"
"the non-car sources, s >= n, left out as add leaves them out), then edges_into of the old graph (osrc, otgt, ow)\n"
"for the targets changed marks, written into bs, bt, bw from k on, and the new car edges after them, in edge order.\n"
"ends, rank, against_*: as union_add's; bs, bt (int64), bw (float64): at least k + len(otgt) + len(s) values.\n"
"Returns (out, new edges, edges against the ranks, old edges written, new edges written): out the union's keys\n"
"grown (a new int64 array made by empty, the key above them last), None when no edge is new. None instead of the\n"
"tuple, with nothing written but the scratch (against_*, the buffers from k on), when an input is not of these\n"
"kinds and lengths or an index is out of range (the caller's other code then runs the switch).");

static PyObject *cert_switch(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (!arity(nargs, 18, "cert_switch")) {
        return NULL;
    }
    Py_ssize_t n = PyLong_AsSsize_t(args[4]), k = PyLong_AsSsize_t(args[15]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    Buf bufs[CS_BUFS];
    static const int pos[CS_BUFS] = {0, 1, 2, 3, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14};
    int ok = take_many(args, pos, "iiidiii?iidiid", "00000110000111", CS_BUFS, bufs) && n > 0 && k >= 0;
    Py_ssize_t m = ok ? items(&bufs[CS_ENDS]) : 0, e_n = ok ? items(&bufs[CS_S]) : 0;
    Py_ssize_t o_n = ok ? items(&bufs[CS_OSRC]) : 0, size = ok ? bufs[CS_CHANGED].view.len : 0;
    ok = ok && m >= 1 && items(&bufs[CS_T]) == e_n && items(&bufs[CS_W]) == e_n && items(&bufs[CS_RANK]) == n
         && items(&bufs[CS_AS]) >= e_n && items(&bufs[CS_AT]) >= e_n && items(&bufs[CS_OTGT]) == o_n
         && items(&bufs[CS_OW]) == o_n && items(&bufs[CS_BS]) >= k + o_n + e_n && items(&bufs[CS_BT]) >= k + o_n + e_n
         && items(&bufs[CS_BW]) >= k + o_n + e_n;
    static const int wide[6] = {CS_ENDS, CS_RANK, CS_AS, CS_AT, CS_BS, CS_BT};
    for (int i = 0; i < 6 && ok; i++) {
        ok = bufs[wide[i]].view.itemsize == 8;
    }
    long long *fresh_keys = NULL;
    if (ok && e_n) {
        fresh_keys = (long long *)PyMem_Malloc((size_t)e_n * sizeof(long long));
        if (fresh_keys == NULL) {
            release(bufs, CS_BUFS);
            return PyErr_NoMemory();
        }
    }
    Py_ssize_t new_edges = 0, against = 0, m0 = 0, m1 = 0;
    if (ok) {
        const long long *ends = (const long long *)bufs[CS_ENDS].view.buf;
        const long long *rank = (const long long *)bufs[CS_RANK].view.buf;
        long long *as = (long long *)bufs[CS_AS].view.buf, *at = (long long *)bufs[CS_AT].view.buf;
        long long *bs = (long long *)bufs[CS_BS].view.buf + k, *bt = (long long *)bufs[CS_BT].view.buf + k;
        double *bw = (double *)bufs[CS_BW].view.buf + k;
        /* union_add over the car edges: the keys the union lacks, and those against the ranks */
        for (Py_ssize_t e = 0; e < e_n && ok; e++) {
            Py_ssize_t a = index_of(&bufs[CS_S], e), b = index_of(&bufs[CS_T], e);
            if (a >= n) {
                continue;  /* (a non-car source: add leaves it out) */
            }
            ok = a >= 0 && b >= 0 && b < n;
            long long key = (long long)a * (long long)n + (long long)b;
            Py_ssize_t p = ok ? lower_bound(ends, m, key) : 0;
            if (!ok || (p < m && ends[p] == key)) {
                continue;
            }
            fresh_keys[new_edges++] = key;
            if (rank[a] >= rank[b]) {
                as[against] = a;
                at[against] = b;
                against++;
            }
        }
        /* edges_into of the old graph: the positions of its edges into changed targets first, branch-free (as
         * axis_update finds its in-edges), held in bs (the edge at a position is written, at or before it, only once
         * the position was read); then their car sources, in edge order; then the new car edges */
        const unsigned char *changed = (const unsigned char *)bufs[CS_CHANGED].view.buf;
        const double *ow = (const double *)bufs[CS_OW].view.buf, *w = (const double *)bufs[CS_W].view.buf;
        Py_ssize_t hits = 0;
        if (ok && bufs[CS_OTGT].view.itemsize == 8) {
            const long long *tg = (const long long *)bufs[CS_OTGT].view.buf;
            for (Py_ssize_t e = 0; e < o_n; e++) {
                if ((unsigned long long)tg[e] >= (unsigned long long)size) {
                    ok = 0;
                    break;
                }
                bs[hits] = e;
                hits += changed[tg[e]];
            }
        } else if (ok) {
            const int *tg = (const int *)bufs[CS_OTGT].view.buf;
            for (Py_ssize_t e = 0; e < o_n; e++) {
                if ((size_t)(unsigned int)tg[e] >= (size_t)size) {
                    ok = 0;
                    break;
                }
                bs[hits] = e;
                hits += changed[tg[e]];
            }
        }
        for (Py_ssize_t i = 0; i < hits && ok; i++) {
            Py_ssize_t e = (Py_ssize_t)bs[i], a = index_of(&bufs[CS_OSRC], e);
            if (a < n) {
                ok = a >= 0;
                bs[m0] = a;
                bt[m0] = index_of(&bufs[CS_OTGT], e);
                bw[m0] = ow[e];
                m0++;
            }
        }
        for (Py_ssize_t e = 0; e < e_n && ok; e++) {
            Py_ssize_t a = index_of(&bufs[CS_S], e);
            if (a < n) {
                bs[m0 + m1] = a;
                bt[m0 + m1] = index_of(&bufs[CS_T], e);
                bw[m0 + m1] = w[e];
                m1++;
            }
        }
    }
    PyObject *out = NULL;
    if (ok && new_edges) {
        Py_ssize_t u = distinct_sorted(fresh_keys, new_edges);
        Buf ob;
        memset(&ob, 0, sizeof ob);
        out = fresh(args[16], m + u, args[17], &ob, 'i', 8);
        if (out == NULL) {
            PyMem_Free(fresh_keys);
            release(bufs, CS_BUFS);
            return NULL;
        }
        merge_keys((const long long *)bufs[CS_ENDS].view.buf, m, fresh_keys, u, (long long *)ob.view.buf);
        release(&ob, 1);
    }
    PyMem_Free(fresh_keys);
    release(bufs, CS_BUFS);
    if (!ok) {
        Py_RETURN_NONE;
    }
    if (out == NULL) {
        out = Py_None;
        Py_INCREF(out);
    }
    return Py_BuildValue("(Nnnnn)", out, new_edges, against, m0, m1);
}

PyDoc_STRVAR(longest_levels_doc,
"longest_levels(src, tgt, n_cars, level)\n"
"--\n\n"
"The levels (A4) of the car edges src -> tgt (integers, car indices): a car no edge reaches is level 1, every other\n"
"one more than the highest level of the cars it sees, a car on a cycle or behind one 0, into level (int64, n_cars\n"
"values, written): sandbox/model/graphs.py, levels_from_edges, round for round (each round releases every car whose\n"
"in-edges all come from released cars). Returns True; None, with level untouched, when an input is not of these\n"
"kinds and lengths or an index is not a car.");

static PyObject *longest_levels(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (!arity(nargs, 4, "longest_levels")) {
        return NULL;
    }
    Py_ssize_t n = PyLong_AsSsize_t(args[2]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    Buf bufs[3];
    static const int pos[3] = {0, 1, 3};
    int ok = take_many(args, pos, "iii", "001", 3, bufs);
    Py_ssize_t m = ok ? items(&bufs[0]) : 0;
    ok = ok && n >= 0 && items(&bufs[1]) == m && items(&bufs[2]) == n && bufs[2].view.itemsize == 8;
    for (Py_ssize_t e = 0; e < m && ok; e++) {
        Py_ssize_t a = index_of(&bufs[0], e), b = index_of(&bufs[1], e);
        ok = a >= 0 && a < n && b >= 0 && b < n;
    }
    /* indeg (n), the out-edges' starts (n + 1) and targets (m) by source, two frontiers (n each) */
    Py_ssize_t *mem = ok ? PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)(4 * n + 1 + m + 1)) : NULL;
    if (ok && mem == NULL) {
        release(bufs, 3);
        return PyErr_NoMemory();
    }
    if (ok) {
        Py_ssize_t *indeg = mem, *start = mem + n, *adj = mem + 2 * n + 1, *front = adj + m, *next = front + n;
        long long *level = (long long *)bufs[2].view.buf;
        memset(indeg, 0, sizeof(Py_ssize_t) * (size_t)(2 * n + 1));
        for (Py_ssize_t e = 0; e < m; e++) {
            indeg[index_of(&bufs[1], e)]++;
            start[index_of(&bufs[0], e) + 1]++;
        }
        for (Py_ssize_t i = 0; i < n; i++) {
            start[i + 1] += start[i];
        }
        for (Py_ssize_t e = 0; e < m; e++) {  /* (start[a] moves to the end of a's run, then back) */
            Py_ssize_t a = index_of(&bufs[0], e);
            adj[start[a]++] = index_of(&bufs[1], e);
        }
        for (Py_ssize_t i = n; i > 0; i--) {
            start[i] = start[i - 1];
        }
        start[0] = 0;
        Py_ssize_t f = 0;
        for (Py_ssize_t i = 0; i < n; i++) {
            level[i] = 0;
            if (indeg[i] == 0) {
                front[f++] = i;
            }
        }
        long long depth = 1;
        while (f) {
            Py_ssize_t g = 0;
            for (Py_ssize_t k = 0; k < f; k++) {
                Py_ssize_t a = front[k];
                level[a] = depth;
                for (Py_ssize_t e = start[a]; e < start[a + 1]; e++) {
                    if (--indeg[adj[e]] == 0) {
                        next[g++] = adj[e];
                    }
                }
            }
            Py_ssize_t *tmp = front;
            front = next;
            next = tmp;
            f = g;
            depth++;
        }
        PyMem_Free(mem);
    }
    release(bufs, 3);
    if (!ok) {
        Py_RETURN_NONE;
    }
    Py_RETURN_TRUE;
}

PyDoc_STRVAR(x_residual_sums_doc,
"x_residual_sums(tgt, src, w, vals, node_x, n, lap, src_sum)\n"
"--\n\n"
"The two per-car sums of the X closed form's check (sandbox/model/analysis/incremental.py,\n"
"IncrementalAnalysis._x_residual), in one pass over the edges, each from +0.0 in edge order as np.bincount adds:\n"
"lap[t] = sum of (vals[t] - vals[s]) * w (graphs.laplacian_apply) and src_sum[t] = sum of w * node_x[s] over the\n"
"edges from a node that is not a car, s >= n (_x_inputs), into lap and src_sum (float64, n values, written).\n"
"tgt, src: integers; w, vals, node_x: float64, vals and node_x of one length. Returns True; None, with nothing\n"
"written, when an input is not of these kinds and lengths, a target is not a car, a source not a node, or a sum\n"
"is not finite.");

static PyObject *x_residual_sums(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (!arity(nargs, 8, "x_residual_sums")) {
        return NULL;
    }
    Py_ssize_t n = PyLong_AsSsize_t(args[5]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    Buf bufs[7];
    static const int pos[7] = {0, 1, 2, 3, 4, 6, 7};
    int ok = take_many(args, pos, "iiddddd", "0000011", 7, bufs);
    Py_ssize_t m = ok ? items(&bufs[0]) : 0, size = ok ? items(&bufs[3]) : 0;
    ok = ok && n >= 0 && size >= n && items(&bufs[1]) == m && items(&bufs[2]) == m && items(&bufs[4]) == size
         && items(&bufs[5]) == n && items(&bufs[6]) == n;
    double *scratch = ok ? PyMem_Malloc(sizeof(double) * (size_t)(2 * n + 1)) : NULL;
    if (ok && scratch == NULL) {
        release(bufs, 7);
        return PyErr_NoMemory();
    }
    if (ok) {
        const double *w = (const double *)bufs[2].view.buf, *vals = (const double *)bufs[3].view.buf;
        const double *nx = (const double *)bufs[4].view.buf;
        double *lap = scratch, *ss = scratch + n;
        memset(scratch, 0, sizeof(double) * (size_t)(2 * n));
        for (Py_ssize_t e = 0; e < m && ok; e++) {
            Py_ssize_t t = index_of(&bufs[0], e), j = index_of(&bufs[1], e);
            if ((size_t)t >= (size_t)n || (size_t)j >= (size_t)size) {
                ok = 0;
                break;
            }
            lap[t] += (vals[t] - vals[j]) * w[e];
            if (j >= n) {
                ss[t] += w[e] * nx[j];
            }
        }
        unsigned long long bad = 0;
        for (Py_ssize_t i = 0; i < 2 * n && ok; i++) {
            bad |= nonfinite(scratch[i]);
        }
        ok = ok && !bad;
        if (ok) {
            memcpy(bufs[5].view.buf, lap, sizeof(double) * (size_t)n);
            memcpy(bufs[6].view.buf, ss, sizeof(double) * (size_t)n);
        }
        PyMem_Free(scratch);
    }
    release(bufs, 7);
    if (!ok) {
        Py_RETURN_NONE;
    }
    Py_RETURN_TRUE;
}

PyDoc_STRVAR(coupling_flush_doc,
"coupling_flush(rq, rp, pk, s, t, w, lens, R)\n"
"--\n\n"
"The certificate's queued coupling deltas applied switch by switch, as CertificateTracker._couplings_delta applies\n"
"one (sandbox/model/analysis/incremental.py; _flush, _apply): per switch, its old edges (lens[2i] of them, their\n"
"weights' sign flipped) then its new ones (lens[2i + 1]), the next ones in s -> t, w. Each edge's terms are\n"
"pk[r n + t] * a, a = +-|w| (pk: the four rows of P0's terms one after the other, 4n float64), and per part each\n"
"row the switch touches gets\n"
"rq += (its terms as target (pk0 + pk1) summed in edge order from +0.0 + its terms as source (pk0 + pk2))\n"
"and rp += (pk2 + pk3 as target + pk1 + pk3 as source); after both parts the running maximum R takes those\n"
"rows' rq and rp. rq, rp (n float64) are written in place. Returns the new R; None, with nothing written, when an\n"
"input is not of these kinds and lengths, an end is not a car, or a value is not finite.");

static PyObject *coupling_flush(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (!arity(nargs, 8, "coupling_flush")) {
        return NULL;
    }
    double R = PyFloat_AsDouble(args[7]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    Buf bufs[7];
    static const int pos[7] = {0, 1, 2, 3, 4, 5, 6};
    int ok = take_many(args, pos, "dddiidi", "1100000", 7, bufs);
    Py_ssize_t n = ok ? items(&bufs[0]) : 0, parts = ok ? items(&bufs[6]) : 0, M = 0;
    ok = ok && items(&bufs[1]) == n && items(&bufs[2]) == 4 * n && parts % 2 == 0 && isfinite(R);
    for (Py_ssize_t i = 0; i < parts && ok; i++) {
        Py_ssize_t c = index_of(&bufs[6], i);
        ok = c >= 0;
        M += c;
    }
    ok = ok && items(&bufs[3]) >= M && items(&bufs[4]) >= M && items(&bufs[5]) >= M;
    /* rq and rp copied (written back only when every value stays finite), four accumulators a row, a stamp a row,
     * the rows a switch touches */
    double *mem = ok ? PyMem_Malloc(sizeof(double) * (size_t)(6 * n + 1)) : NULL;
    Py_ssize_t *imem = ok ? PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)(2 * n + 1)) : NULL;
    if (ok && (mem == NULL || imem == NULL)) {
        PyMem_Free(mem);
        PyMem_Free(imem);
        release(bufs, 7);
        return PyErr_NoMemory();
    }
    if (ok) {
        double *rq = mem, *rp = mem + n, *tq = mem + 2 * n, *sq = mem + 3 * n, *tp = mem + 4 * n, *sp = mem + 5 * n;
        Py_ssize_t *stamp = imem, *rows = imem + n;
        const double *pk = (const double *)bufs[2].view.buf, *w = (const double *)bufs[5].view.buf;
        const double *p0 = pk, *p1 = pk + n, *p2 = pk + 2 * n, *p3 = pk + 3 * n;
        memcpy(rq, bufs[0].view.buf, sizeof(double) * (size_t)n);
        memcpy(rp, bufs[1].view.buf, sizeof(double) * (size_t)n);
        memset(tq, 0, sizeof(double) * (size_t)(4 * n));
        for (Py_ssize_t i = 0; i < n; i++) {
            stamp[i] = -1;
        }
        Py_ssize_t at = 0;
        for (Py_ssize_t sw = 0; sw < parts / 2 && ok; sw++) {
            Py_ssize_t m0 = index_of(&bufs[6], 2 * sw), m1 = index_of(&bufs[6], 2 * sw + 1), k = 0;
            for (Py_ssize_t e = at; e < at + m0 + m1 && ok; e++) {  /* the switch's rows: every end, once */
                Py_ssize_t a = index_of(&bufs[3], e), b = index_of(&bufs[4], e);
                ok = (size_t)a < (size_t)n && (size_t)b < (size_t)n;
                if (ok && stamp[a] != sw) {
                    stamp[a] = sw;
                    rows[k++] = a;
                }
                if (ok && stamp[b] != sw) {
                    stamp[b] = sw;
                    rows[k++] = b;
                }
            }
            for (int part = 0; part < 2 && ok; part++) {
                Py_ssize_t lo = part ? at + m0 : at, hi = part ? at + m0 + m1 : at + m0;
                for (Py_ssize_t e = lo; e < hi; e++) {
                    Py_ssize_t a = index_of(&bufs[3], e), b = index_of(&bufs[4], e);
                    double aw = fabs(w[e]);
                    if (!part) {
                        aw *= -1.0;
                    }
                    double bqq = p0[b] * aw, bqp = p1[b] * aw, bpq = p2[b] * aw, bpp = p3[b] * aw;
                    tq[b] += bqq + bqp;
                    tp[b] += bpq + bpp;
                    sq[a] += bqq + bpq;
                    sp[a] += bqp + bpp;
                }
                for (Py_ssize_t r = 0; r < k; r++) {
                    Py_ssize_t i = rows[r];
                    rq[i] = rq[i] + (tq[i] + sq[i]);
                    rp[i] = rp[i] + (tp[i] + sp[i]);
                    tq[i] = sq[i] = tp[i] = sp[i] = 0.0;
                }
            }
            unsigned long long bad = 0;
            for (Py_ssize_t r = 0; r < k; r++) {
                Py_ssize_t i = rows[r];
                bad |= nonfinite(rq[i]) | nonfinite(rp[i]);
                R = rq[i] > R ? rq[i] : R;
                R = rp[i] > R ? rp[i] : R;
            }
            ok = ok && !bad;
            at += m0 + m1;
        }
        if (ok) {
            memcpy(bufs[0].view.buf, rq, sizeof(double) * (size_t)n);
            memcpy(bufs[1].view.buf, rp, sizeof(double) * (size_t)n);
        }
    }
    PyMem_Free(mem);
    PyMem_Free(imem);
    release(bufs, 7);
    if (!ok) {
        Py_RETURN_NONE;
    }
    return PyFloat_FromDouble(R);
}

/* One value of a buffer that holds n values or one (numpy's broadcast of a one-value array). */
static inline double one_or_each(const double *a, Py_ssize_t len, Py_ssize_t i) { return len == 1 ? a[0] : a[i]; }

PyDoc_STRVAR(frame_errors_doc,
"frame_errors(levels, y, vx, vy, leader_y, v0, gap, x, left_x, x_f, g_x) -> (gap_err, lat_err, speed_err, spread)\n"
"--\n\n"
"The errors of sandbox.model.metrics.theory_errors past its level gap, bit for bit its numpy code: per level\n"
"(1..max) the mean y from np.bincount's sums in car order, the largest |(ahead - mean) - gap| over the levels\n"
"with a car (ahead: leader_y, then the level before, empty or not), the largest |(x - left_x) - g_x x_f| and\n"
"max(|vy - v0|, |vx|) over the cars, and the largest y spread of one level (0 when no level holds two cars).\n"
"levels: integers; the others float64, n values (left_x, x_f, g_x: n or one). x, left_x, x_f and g_x None:\n"
"the spacing and speed errors only (spacing_speed_errors), lat_err and spread 0. None, with nothing written,\n"
"where numpy's result could differ or numpy raises: an input of another kind or length, no car, a negative\n"
"level, no car above level 0, a value read or made that is not finite, a y of 0 where a spread is taken.");

static PyObject *frame_errors(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (!arity(nargs, 11, "frame_errors")) {
        return NULL;
    }
    double leader_y = PyFloat_AsDouble(args[4]), v0 = PyFloat_AsDouble(args[5]), gap = PyFloat_AsDouble(args[6]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    int full = args[7] != Py_None;
    Buf bufs[8];
    memset(bufs, 0, sizeof bufs);
    enum { LV, Y, VX, VY, X, LEFT, XF, GX };
    static const int pos[8] = {0, 1, 2, 3, 7, 8, 9, 10};
    long long *count = NULL;
    double *sums = NULL;
    PyObject *result = NULL;
    int ok = take_many(args, pos, "iddd", "0000", 4, bufs);
    if (ok && full) {
        for (int i = 4; i < 8 && ok; i++) {
            ok = take(args[pos[i]], &bufs[i], 'd', 0);
        }
    }
    Py_ssize_t n = ok ? items(&bufs[LV]) : 0;
    ok = ok && n > 0 && items(&bufs[Y]) == n && items(&bufs[VX]) == n && items(&bufs[VY]) == n
         && isfinite(leader_y) && isfinite(v0) && isfinite(gap);
    Py_ssize_t nl = 0, nf = 0, ng = 0;
    if (ok && full) {
        nl = items(&bufs[LEFT]);
        nf = items(&bufs[XF]);
        ng = items(&bufs[GX]);
        ok = items(&bufs[X]) == n && (nl == n || nl == 1) && (nf == n || nf == 1) && (ng == n || ng == 1);
    }
    if (!ok) {
        goto done;
    }
    {
        const double *y = (const double *)bufs[Y].view.buf, *vx = (const double *)bufs[VX].view.buf;
        const double *vy = (const double *)bufs[VY].view.buf;
        Py_ssize_t top = -1;
        for (Py_ssize_t i = 0; i < n; i++) {
            Py_ssize_t l = index_of(&bufs[LV], i);
            if (l < 0) {
                goto done;  /* (np.bincount raises) */
            }
            top = l > top ? l : top;
        }
        if (top < 1) {
            goto done;  /* (no level above 0: count.max() of an empty array raises) */
        }
        /* per level 0..top: the count, the y sum (from +0.0 in car order), the y max and min */
        count = PyMem_Calloc((size_t)top + 1, sizeof(long long));
        sums = PyMem_Malloc(3 * ((size_t)top + 1) * sizeof(double));
        if (count == NULL || sums == NULL) {
            PyErr_NoMemory();
            goto done;
        }
        double *sy = sums, *hi = sums + top + 1, *lo = sums + 2 * (top + 1);
        for (Py_ssize_t l = 0; l <= top; l++) {
            sy[l] = 0.0;
        }
        double speed = 0.0, lat = 0.0;
        int zero = 0;
        unsigned long long bad = 0;
        for (Py_ssize_t i = 0; i < n; i++) {
            Py_ssize_t l = index_of(&bufs[LV], i);
            double yi = y[i];
            bad |= nonfinite(yi) | nonfinite(vx[i]) | nonfinite(vy[i]);
            zero |= yi == 0.0;
            sy[l] += yi;
            if (count[l]++ == 0) {
                hi[l] = lo[l] = yi;
            } else {
                hi[l] = yi > hi[l] ? yi : hi[l];
                lo[l] = yi < lo[l] ? yi : lo[l];
            }
            double a = fabs(vy[i] - v0), b = fabs(vx[i]);
            double e = a > b ? a : b;  /* (np.maximum of two values, checked finite below) */
            bad |= nonfinite(e);
            speed = e > speed ? e : speed;  /* (every e >= +0.0: the running maximum from +0.0 is np.max's) */
        }
        if (full) {
            const double *x = (const double *)bufs[X].view.buf, *left = (const double *)bufs[LEFT].view.buf;
            const double *xf = (const double *)bufs[XF].view.buf, *gx = (const double *)bufs[GX].view.buf;
            for (Py_ssize_t i = 0; i < n; i++) {
                double e = fabs((x[i] - one_or_each(left, nl, i)) - one_or_each(gx, ng, i) * one_or_each(xf, nf, i));
                bad |= nonfinite(e);
                lat = e > lat ? e : lat;
            }
        }
        if (bad) {
            goto done;
        }
        /* the levels 1..top: mean y = sum / max(count, 1); the gap error of each level with a car */
        double ahead = leader_y, gap_err = 0.0, spread = 0.0;  /* (maxima of values >= +0.0, from +0.0) */
        long long most = 0;
        for (Py_ssize_t l = 1; l <= top; l++) {
            long long c = count[l];
            double mean = sy[l] / (double)(c > 1 ? c : 1);
            if (c > 0) {
                double e = fabs((ahead - mean) - gap);
                if (!isfinite(e)) {
                    goto done;
                }
                gap_err = e > gap_err ? e : gap_err;
                double d = hi[l] - lo[l];  /* (>= +0.0: hi >= lo, both finite) */
                spread = d > spread ? d : spread;
                most = c > most ? c : most;
            }
            ahead = mean;
        }
        if (full && most > 1 && zero) {
            goto done;  /* (which zero a max or a min of 0.0 and -0.0 is depends on the order numpy takes) */
        }
        if (!full || most <= 1) {
            spread = 0.0;  /* (at most one car a level: y - y, +0.0 for every finite y) */
        }
        result = Py_BuildValue("(dddd)", gap_err, full ? lat : 0.0, speed, spread);
    }
done:
    PyMem_Free(count);
    PyMem_Free(sums);
    release(bufs, 8);
    if (result == NULL && !PyErr_Occurred()) {
        Py_RETURN_NONE;
    }
    return result;
}

static PyMethodDef methods[] = {
    {"held_pair", (PyCFunction)(void (*)(void))held_pair, METH_FASTCALL, held_pair_doc},
    {"consensus_law", (PyCFunction)(void (*)(void))consensus_law, METH_FASTCALL, consensus_law_doc},
    {"idm_law", (PyCFunction)(void (*)(void))idm_law, METH_FASTCALL, idm_law_doc},
    {"union_add", (PyCFunction)(void (*)(void))union_add, METH_FASTCALL, union_add_doc},
    {"edges_into", (PyCFunction)(void (*)(void))edges_into, METH_FASTCALL, edges_into_doc},
    {"rank_repair", (PyCFunction)(void (*)(void))rank_repair, METH_FASTCALL, rank_repair_doc},
    {"string_levels", (PyCFunction)(void (*)(void))string_levels, METH_FASTCALL, string_levels_doc},
    {"axis_update", (PyCFunction)(void (*)(void))axis_update, METH_FASTCALL, axis_update_doc},
    {"longest_levels", (PyCFunction)(void (*)(void))longest_levels, METH_FASTCALL, longest_levels_doc},
    {"x_residual_sums", (PyCFunction)(void (*)(void))x_residual_sums, METH_FASTCALL, x_residual_sums_doc},
    {"coupling_flush", (PyCFunction)(void (*)(void))coupling_flush, METH_FASTCALL, coupling_flush_doc},
    {"cert_switch", (PyCFunction)(void (*)(void))cert_switch, METH_FASTCALL, cert_switch_doc},
    {"frame_errors", (PyCFunction)(void (*)(void))frame_errors, METH_FASTCALL, frame_errors_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "sandbox.model._kernels",
    "Compiled loops of the theory's per-tick work, bit for bit the numpy code's (see sandbox/model/kernels.py).",
    -1, methods,
};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
