/* The contact-state test of dexdlo_suite.geometry (`contact_states`),
   compiled: the one test the task runs every control step that NumPy's
   per-call overhead makes slow.

   contact_states(rows, height, points) -> (controlled, disabled)

   points: (R, 3) float64, C-contiguous (the task's gathered sites);
   rows: int64 (intp), n >= 2 keypoint rows P_0 .. P_{n-1}, then the 10
     surface points' rows (thumb chain t0..t3, index chain f0..f3, wrist W,
     base B: geometry's `surface_points` order);
   height: the disabled surface's curtain height, m.

   The triangles are geometry's `_SURFACE_TRIANGLES` (the 6 controlled ones,
   then the 3 disabled ones), and each (segment, triangle) pair is tested by
   `geometry._segments_cross`' formulas: Moller-Trumbore with the scalar
   triple products rewritten so that they are dot products of the segment's
   (D, O x D, O, 1) with per-triangle coefficients,
     det   = -D . n
     u det = (O x D) . e2 - D . (e2 x v0)
     v det = -(O x D) . e1 - D . (v0 x e1)
     t det = O . n - v0 . n,
   a pair with |det| < EPSILON is parallel and does not cross, else it
   crosses when u, v, t >= 0, u + v <= 1 and t <= 1. The sums run in the
   rows' order, with no fused multiply-adds (setup.py: -ffp-contract=off);
   NumPy's matrix product may sum in another order, so the two agree except
   where a keypoint lies on a triangle's edge or plane to within rounding
   (tests/test_contact_states.py). */

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#define EPSILON 1e-12
#define NUM_SURFACE 10
#define NUM_CORNERS 12
#define NUM_TRIANGLES 9
#define NUM_CONTROLLED 6
#define MAX_KEYPOINTS 4096

/* Corners: the 10 surface points, then B + up (10) and W + up (11). */
enum { T0, T1, T2, T3, F0, F1, F2, F3, W, B, B_UP, W_UP };

static const int kTriangles[NUM_TRIANGLES][3] = {
    {T0, F0, T1}, {T1, F0, F1}, {T1, F1, T2}, {T2, F1, F2},
    {T2, F2, T3}, {T3, F2, F3}, {T3, W, B},   {W, B, B_UP},
    {W, B_UP, W_UP}};

typedef struct {
  double minus_n[3];   /* -(e1 x e2) */
  double minus_a[3];   /* -(e2 x v0) */
  double minus_b[3];   /* -(v0 x e1) */
  double e2[3];
  double minus_e1[3];
  double n[3];
  double minus_v0n;    /* -(v0 . n) */
} Triangle;

static void cross(const double a[3], const double b[3], double out[3]) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

static double dot(const double a[3], const double b[3]) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void make_triangle(const double *v0, const double *v1,
                          const double *v2, Triangle *t) {
  double e1[3], e2[3], c[3];
  for (int k = 0; k < 3; ++k) {
    e1[k] = v1[k] - v0[k];
    e2[k] = v2[k] - v0[k];
    t->e2[k] = e2[k];
    t->minus_e1[k] = -e1[k];
  }
  cross(e1, e2, t->n);
  cross(e2, v0, c);
  for (int k = 0; k < 3; ++k) t->minus_a[k] = -c[k];
  cross(v0, e1, c);
  for (int k = 0; k < 3; ++k) {
    t->minus_b[k] = -c[k];
    t->minus_n[k] = -t->n[k];
  }
  t->minus_v0n = -dot(v0, t->n);
}

/* Whether the segment O + s D, s in [0, 1], crosses the triangle. */
static int segment_crosses(const double d[3], const double od[3],
                           const double o[3], const Triangle *t) {
  const double det = dot(d, t->minus_n);
  if (fabs(det) < EPSILON) return 0;
  const double u = (dot(d, t->minus_a) + dot(od, t->e2)) / det;
  const double v = (dot(d, t->minus_b) + dot(od, t->minus_e1)) / det;
  const double s = (dot(o, t->n) + t->minus_v0n) / det;
  return u >= 0 && v >= 0 && s >= 0 && u + v <= 1 && s <= 1;
}

/* 0 when every index is in [0, limit), else -1 with an IndexError naming
   `what` and the `limit` `of`. */
static int check_indices(const int64_t *indices, Py_ssize_t count,
                         Py_ssize_t limit, const char *what, const char *of) {
  for (Py_ssize_t i = 0; i < count; ++i) {
    if (indices[i] < 0 || indices[i] >= limit) {
      PyErr_Format(PyExc_IndexError, "%s %lld outside the %zd %s", what,
                   (long long)indices[i], limit, of);
      return -1;
    }
  }
  return 0;
}

/* A C-contiguous ndim-D buffer of 8-byte items of one of `formats`. */
static int get_buffer(PyObject *object, Py_buffer *view, const char *name,
                      const char *formats, int ndim) {
  if (PyObject_GetBuffer(object, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT)) {
    PyErr_Format(PyExc_TypeError,
                 "%s must be a C-contiguous array (a NumPy array)", name);
    return -1;
  }
  const char *format = view->format ? view->format : "B";
  if (view->ndim != ndim || view->itemsize != 8 || strlen(format) != 1 ||
      strchr(formats, format[0]) == NULL) {
    PyErr_Format(PyExc_ValueError,
                 "%s must be a %d-D array of 8-byte '%s' items, got %d-D '%s'",
                 name, ndim, formats, view->ndim, format);
    PyBuffer_Release(view);
    return -1;
  }
  return 0;
}

static PyObject *contact_states(PyObject *self, PyObject *const *args,
                                Py_ssize_t nargs) {
  (void)self;
  if (nargs != 3) {
    PyErr_SetString(PyExc_TypeError,
                    "contact_states(rows, height, points) takes 3 arguments");
    return NULL;
  }
  const double height = PyFloat_AsDouble(args[1]);
  if (height == -1.0 && PyErr_Occurred()) return NULL;
  Py_buffer rows_view, points_view;
  if (get_buffer(args[0], &rows_view, "rows", "lq", 1)) return NULL;
  if (get_buffer(args[2], &points_view, "points", "d", 2)) {
    PyBuffer_Release(&rows_view);
    return NULL;
  }
  PyObject *result = NULL;
  const int64_t *rows = (const int64_t *)rows_view.buf;
  const Py_ssize_t num_rows = rows_view.shape[0];
  const Py_ssize_t n = num_rows - NUM_SURFACE;
  const double *points = (const double *)points_view.buf;
  const Py_ssize_t num_points = points_view.shape[0];
  if (points_view.shape[1] != 3 || n < 2 || n > MAX_KEYPOINTS) {
    PyErr_Format(PyExc_ValueError,
                 "need points of shape (R, 3) and 12..%d rows (keypoints, "
                 "then 10 surface points); got points (%zd, %zd), %zd rows",
                 MAX_KEYPOINTS + NUM_SURFACE, num_points,
                 points_view.shape[1], num_rows);
    goto done;
  }
  if (check_indices(rows, num_rows, num_points, "row", "points")) goto done;
  double corners[NUM_CORNERS][3];
  for (int c = 0; c < NUM_SURFACE; ++c) {
    const double *p = points + 3 * rows[n + c];
    corners[c][0] = p[0];
    corners[c][1] = p[1];
    corners[c][2] = p[2];
  }
  for (int k = 0; k < 3; ++k) {
    corners[B_UP][k] = corners[B][k];
    corners[W_UP][k] = corners[W][k];
  }
  corners[B_UP][2] += height;
  corners[W_UP][2] += height;
  Triangle triangles[NUM_TRIANGLES];
  for (int j = 0; j < NUM_TRIANGLES; ++j) {
    make_triangle(corners[kTriangles[j][0]], corners[kTriangles[j][1]],
                  corners[kTriangles[j][2]], &triangles[j]);
  }
  int controlled = 0, disabled = 0;
  for (Py_ssize_t i = 0; i + 1 < n && !(controlled && disabled); ++i) {
    const double *o = points + 3 * rows[i];
    const double *next = points + 3 * rows[i + 1];
    double d[3], od[3];
    for (int k = 0; k < 3; ++k) d[k] = next[k] - o[k];
    cross(o, d, od);
    for (int j = controlled ? NUM_CONTROLLED : 0; j < NUM_TRIANGLES; ++j) {
      if (disabled && j >= NUM_CONTROLLED) break;
      if (segment_crosses(d, od, o, &triangles[j])) {
        if (j < NUM_CONTROLLED) {
          controlled = 1;
          j = NUM_CONTROLLED - 1;  /* on to the disabled triangles */
        } else {
          disabled = 1;
          break;
        }
      }
    }
  }
  result = PyTuple_Pack(2, controlled ? Py_True : Py_False,
                        disabled ? Py_True : Py_False);
done:
  PyBuffer_Release(&points_view);
  PyBuffer_Release(&rows_view);
  return result;
}

static PyMethodDef kMethods[] = {
    {"contact_states", (PyCFunction)(void (*)(void))contact_states,
     METH_FASTCALL,
     "contact_states(rows, height, points) -> (controlled, disabled)"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef kModule = {
    PyModuleDef_HEAD_INIT, "_contact",
    "The contact-state test of dexdlo_suite.geometry, compiled.", -1,
    kMethods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__contact(void) { return PyModule_Create(&kModule); }
