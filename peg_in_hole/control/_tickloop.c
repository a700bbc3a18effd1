/* The control layer's tick loop in C: the same arithmetic as ComplianceController's Python loop.
 *
 * One call runs the ticks of one policy step: PI force law (force.py), joint targets from the
 * resolved-rate IK map, the physics (MuJoCo's mj_step, called through the pointer the caller
 * passes), the F/T reading at its latch point (sensing.py), the tick logs, the safety check and,
 * where the step has one, the watch that halts its motion (safety.py's SafetyMonitor.watch).
 * Every floating-point operation is the one the Python loop does, in the same order (the build
 * turns off contraction into fused multiply-adds), so both loops give bit-identical results;
 * tests/test_tickloop.py holds them equal.
 *
 * The module needs no MuJoCo headers: the caller passes the addresses of mj_step, of the model
 * and data, of the arrays inside mjData the loop reads and writes, and of MuJoCo's legacy error
 * hook. A MuJoCo error inside mj_step returns here through longjmp and raises RuntimeError
 * instead of ending the process.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

typedef void (*step_fn)(const void *model, void *data);
typedef void (*error_hook)(const char *msg);

/* Layout of the parameter array (doubles), filled by tickloop.py by name (PARAM_LAYOUT). */
enum {
  P_DESIRED = 0,   /* desired wrench (6) */
  P_KP = 6,        /* K_p (6) */
  P_KI = 12,       /* K_i (6) */
  P_OFFSET = 18,   /* largest displacement (6) */
  P_STEP = 24,     /* largest change per tick (6) */
  P_DT = 30,       /* tick, s */
  P_WEIGHT = 31,   /* peg weight, world (3) */
  P_COM = 34,      /* peg centre of mass from the sensor site, site frame (3) */
  P_BIAS = 37,     /* sensor bias (6) */
  P_F2 = 43,       /* |F|^2 limit */
  P_M2 = 44,       /* |M|^2 limit */
  P_COUNT = 45
};

/* Layout of the state array (doubles), copied in and out by the caller (STATE_LAYOUT). */
enum {
  S_INTEGRAL = 0,  /* integral of the force error (6) */
  S_OUTPUT = 6,    /* compliant displacement P_s (6) */
  S_CHANGE = 12,   /* last change of P_s (6) */
  S_VALUES = 18,   /* held F/T reading (6) */
  S_Q = 24,        /* commanded joints (6) */
  S_FORCE_SQ = 30, /* |F|^2 of the held reading */
  S_TORQUE_SQ = 31,
  S_COUNT = 32
};

/* Layout of the address array (uint64; ADDRESS_LAYOUT). */
enum {
  A_STEP = 0,      /* mj_step */
  A_MODEL,         /* const mjModel* */
  A_DATA,          /* mjData* */
  A_CTRL,          /* &d->ctrl[first arm actuator] (6 contiguous) */
  A_QPOS,          /* &d->qpos[first arm joint] (6 contiguous) */
  A_SENSOR,        /* &d->sensordata[force sensor] (force 3, torque 3) */
  A_XMAT,          /* &d->site_xmat[9 * sensor site] */
  A_ERROR_HOOK,    /* &mju_user_error */
  A_COUNT
};

/* The layouts as the module reports them: name, offset, length; in offset order, tiling the
 * array (checked when the module loads). */
typedef struct {
  const char *name;
  int offset;
  int length;
} slot;

static const slot param_layout[] = {
    {"desired", P_DESIRED, 6}, {"kp", P_KP, 6},          {"ki", P_KI, 6},
    {"max_offset", P_OFFSET, 6}, {"max_step", P_STEP, 6}, {"dt", P_DT, 1},
    {"weight", P_WEIGHT, 3},   {"com", P_COM, 3},        {"bias", P_BIAS, 6},
    {"max_force_sq", P_F2, 1}, {"max_torque_sq", P_M2, 1},
};

static const slot state_layout[] = {
    {"integral", S_INTEGRAL, 6}, {"output", S_OUTPUT, 6}, {"change", S_CHANGE, 6},
    {"values", S_VALUES, 6},     {"q", S_Q, 6},           {"force_sq", S_FORCE_SQ, 1},
    {"torque_sq", S_TORQUE_SQ, 1},
};

/* Layout of the watch array (doubles; WATCH_LAYOUT): SafetyMonitor's settings, filled by
 * safety.py. The watch's state (its last readings, its counts) lives one step, in the call. */
enum {
  W_AXIS = 0,      /* the tool axis, world (3) */
  W_BIAS = 3,      /* subtracted from the force before it is projected on the axis (3) */
  W_BELOW = 6,     /* the drop halt: the force along the axis below this ... */
  W_NEED = 7,      /* ... for this many readings running */
  W_FLOOR = 8,     /* or below this once */
  W_ABOVE = 9,     /* the touch halt: the force along the axis above this once */
  W_GUARD2 = 10,   /* the guarded move: |F|^2 less the axial part's square above this */
  W_WINDOW = 11,   /* readings averaged (0: no averaged monitor; at most MAX_WINDOW) */
  W_AVG_F2 = 12,   /* |F|^2 limit of the average */
  W_AVG_M2 = 13,   /* |M|^2 limit of the average */
  W_COUNT = 14
};

#define MAX_WINDOW 64

static const slot watch_layout[] = {
    {"axis", W_AXIS, 3},          {"bias", W_BIAS, 3},       {"below", W_BELOW, 1},
    {"need", W_NEED, 1},          {"floor", W_FLOOR, 1},     {"above", W_ABOVE, 1},
    {"guard_sq", W_GUARD2, 1},    {"window", W_WINDOW, 1},   {"average_force_sq", W_AVG_F2, 1},
    {"average_torque_sq", W_AVG_M2, 1},
};

static const slot address_layout[] = {
    {"step", A_STEP, 1},   {"model", A_MODEL, 1},   {"data", A_DATA, 1},
    {"ctrl", A_CTRL, 1},   {"qpos", A_QPOS, 1},     {"sensor", A_SENSOR, 1},
    {"xmat", A_XMAT, 1},   {"error_hook", A_ERROR_HOOK, 1},
};

static jmp_buf error_jump;
static char error_message[1024];

static void on_mujoco_error(const char *msg) {
  snprintf(error_message, sizeof(error_message), "%s", msg);
  longjmp(error_jump, 1);
}

static void *address(unsigned long long value) { return (void *)(uintptr_t)value; }

/* The PI law of force.py's update_floats, one tick. */
static void force_update(const double *p, double *s) {
  const double dt = p[P_DT];
  for (int k = 0; k < 6; ++k) {
    const double desired = p[P_DESIRED + k], kp = p[P_KP + k], ki = p[P_KI + k];
    const double off = p[P_OFFSET + k], lim = p[P_STEP + k];
    const double e = s[S_VALUES + k] - desired;
    const double i = s[S_INTEGRAL + k] + e * dt;
    const double law = kp * e + ki * i;
    const double target = law > off ? off : law < -off ? -off : law;
    const double before = s[S_OUTPUT + k];
    double step = target - before;
    step = step > lim ? lim : step < -lim ? -lim : step;
    const double out = before + step;
    s[S_OUTPUT + k] = out;
    s[S_CHANGE + k] = step;
    s[S_INTEGRAL + k] = (out == law || ki == 0.0) ? i : (out - kp * e) / ki;
  }
}

/* The F/T reading of sensing.py's read_floats; noise (6) or NULL. */
static void sensor_read(const double *p, const double *sensor, const double *xmat,
                        const double *noise, double *s) {
  const double r0 = xmat[0], r1 = xmat[1], r2 = xmat[2], r3 = xmat[3], r4 = xmat[4];
  const double r5 = xmat[5], r6 = xmat[6], r7 = xmat[7], r8 = xmat[8];
  const double fx = sensor[0], fy = sensor[1], fz = sensor[2];
  const double mx = sensor[3], my = sensor[4], mz = sensor[5];
  const double wx = p[P_WEIGHT], wy = p[P_WEIGHT + 1], wz = p[P_WEIGHT + 2];
  const double cx = p[P_COM], cy = p[P_COM + 1], cz = p[P_COM + 2];
  const double rx = r0 * cx + r1 * cy + r2 * cz;
  const double ry = r3 * cx + r4 * cy + r5 * cz;
  const double rz = r6 * cx + r7 * cy + r8 * cz;
  const double *b = p + P_BIAS;
  double f0 = wx - (r0 * fx + r1 * fy + r2 * fz) + b[0];
  double f1 = wy - (r3 * fx + r4 * fy + r5 * fz) + b[1];
  double f2 = wz - (r6 * fx + r7 * fy + r8 * fz) + b[2];
  double m0 = -(r0 * mx + r1 * my + r2 * mz) + (ry * wz - rz * wy) + b[3];
  double m1 = -(r3 * mx + r4 * my + r5 * mz) + (rz * wx - rx * wz) + b[4];
  double m2 = -(r6 * mx + r7 * my + r8 * mz) + (rx * wy - ry * wx) + b[5];
  if (noise != NULL) {
    f0 += noise[0], f1 += noise[1], f2 += noise[2];
    m0 += noise[3], m1 += noise[4], m2 += noise[5];
  }
  double *v = s + S_VALUES;
  v[0] = f0, v[1] = f1, v[2] = f2, v[3] = m0, v[4] = m1, v[5] = m2;
  s[S_FORCE_SQ] = f0 * f0 + f1 * f1 + f2 * f2;
  s[S_TORQUE_SQ] = m0 * m0 + m1 * m1 + m2 * m2;
}

/* One policy step's watch (SafetyMonitor.watch, the same operations in the same order). */
typedef struct {
  double recent[MAX_WINDOW][6]; /* the last readings, a ring: the oldest at `next` once full */
  int count, next, low, window, need;
  int tripped; /* the average passed its limits */
} watch_state;

/* Take one reading; nonzero: stop the step's motion. */
static int watch(const double *w, const double *v, watch_state *st) {
  if (st->window) {
    memcpy(st->recent[st->next], v, 6 * sizeof(double));
    st->next = (st->next + 1) % st->window;
    if (st->count < st->window) ++st->count;
  }
  const double *a = w + W_AXIS, *b = w + W_BIAS;
  const double normal = (v[0] - b[0]) * a[0] + (v[1] - b[1]) * a[1] + (v[2] - b[2]) * a[2];
  st->low = normal < w[W_BELOW] ? st->low + 1 : 0;
  if (normal < w[W_FLOOR]) st->low = st->need;
  const int pushed = normal > w[W_ABOVE];
  const int guarded = v[0] * v[0] + v[1] * v[1] + v[2] * v[2] - normal * normal > w[W_GUARD2];
  if (st->window && st->count == st->window) {
    double mean[6];
    for (int i = 0; i < 6; ++i) {
      double sum = 0.0;
      for (int r = 0; r < st->window; ++r) sum += st->recent[(st->next + r) % st->window][i];
      mean[i] = sum / st->window;
    }
    if (mean[0] * mean[0] + mean[1] * mean[1] + mean[2] * mean[2] > w[W_AVG_F2] ||
        mean[3] * mean[3] + mean[4] * mean[4] + mean[5] * mean[5] > w[W_AVG_M2]) {
      st->tripped = 1;
    }
  }
  return st->tripped || pushed || guarded || st->low >= st->need;
}

/* run(addresses, params, state, noise, shares, per_tick, ik_map, firsts, ticks,
 *     steps_per_tick, qlog, wrench_log, compliance_log, start, watch)
 *     -> (ticks run, tripped, halted, average tripped)
 *
 * Runs ticks start .. ticks-1. Every argument but the integers is the address of a
 * C-contiguous float64 (int64 for firsts, uint64 for addresses) array the caller owns: noise
 * (ticks, 6) added to the readings, or 0 for none; shares (ticks or 1, 6) joint increments of
 * the policy's shares; ik_map (6, 6); firsts (ticks) physics steps before each tick's latch;
 * the logs (ticks, 6); watch (W_COUNT), or 0 for none. The call returns after the tick whose
 * reading the watch halts on (halted true): the caller applies the halt to the motion and runs
 * the rest of the step with another call.
 */
static PyObject *run(PyObject *self, PyObject *args) {
  (void)self;
  unsigned long long a_adr, a_params, a_state, a_noise, a_shares, a_map, a_firsts;
  unsigned long long a_qlog, a_wlog, a_clog, a_watch;
  int per_tick, ticks, spt, start;
  if (!PyArg_ParseTuple(args, "KKKKKpKKiiKKKiK", &a_adr, &a_params, &a_state, &a_noise,
                        &a_shares, &per_tick, &a_map, &a_firsts, &ticks, &spt, &a_qlog, &a_wlog,
                        &a_clog, &start, &a_watch)) {
    return NULL;
  }
  const double *w = address(a_watch);
  watch_state st;
  st.count = st.next = st.low = st.tripped = 0;
  st.window = w == NULL ? 0 : (int)w[W_WINDOW];
  st.need = w == NULL ? 1 : (int)w[W_NEED];
  if (st.window < 0 || st.window > MAX_WINDOW || st.need < 1) {
    PyErr_Format(PyExc_ValueError, "watch: window %d (at most %d), need %d (at least 1)",
                 st.window, MAX_WINDOW, st.need);
    return NULL;
  }
  const unsigned long long *adr = address(a_adr);
  const double *p = address(a_params);
  double *s = address(a_state);
  const double *noise = address(a_noise);
  const double *shares = address(a_shares);
  const double *map = address(a_map);
  const long long *firsts = address(a_firsts);
  double *qlog = address(a_qlog), *wlog = address(a_wlog), *clog = address(a_clog);
  const step_fn physics = (step_fn)address(adr[A_STEP]);
  const void *m = address(adr[A_MODEL]);
  void *d = address(adr[A_DATA]);
  double *ctrl = address(adr[A_CTRL]);
  const double *qpos = address(adr[A_QPOS]);
  const double *sensor = address(adr[A_SENSOR]);
  const double *xmat = address(adr[A_XMAT]);
  error_hook *hook = address(adr[A_ERROR_HOOK]);

  /* volatile: read after a longjmp back into this frame */
  volatile int ran = ticks, tripped = 0, halted = 0;
  volatile error_hook previous = *hook;
  *hook = on_mujoco_error;
  if (setjmp(error_jump) != 0) {
    *hook = previous;
    PyErr_Format(PyExc_RuntimeError, "MuJoCo error inside mj_step: %s", error_message);
    return NULL;
  }
  double *q = s + S_Q;
  const double *c = s + S_CHANGE;
  for (int j = start; j < ticks; ++j) {
    force_update(p, s);
    const double *share = shares + (per_tick ? 6 * j : 0);
    for (int k = 0; k < 6; ++k) {
      const double *r = map + 6 * k;
      q[k] = q[k] + share[k] + r[0] * c[0] + r[1] * c[1] + r[2] * c[2] + r[3] * c[3] +
             r[4] * c[4] + r[5] * c[5];
      ctrl[k] = q[k];
    }
    const long long first = firsts[j];
    for (long long i = 0; i < first; ++i) physics(m, d);
    sensor_read(p, sensor, xmat, noise == NULL ? NULL : noise + 6 * j, s);
    for (long long i = first; i < spt; ++i) physics(m, d);
    memcpy(qlog + 6 * j, qpos, 6 * sizeof(double));
    memcpy(wlog + 6 * j, s + S_VALUES, 6 * sizeof(double));
    memcpy(clog + 6 * j, s + S_OUTPUT, 6 * sizeof(double));
    if (s[S_FORCE_SQ] > p[P_F2] || s[S_TORQUE_SQ] > p[P_M2]) {
      ran = j + 1;
      tripped = 1;
      break;
    }
    if (w != NULL && watch(w, s + S_VALUES, &st)) {
      ran = j + 1;
      halted = 1;
      break;
    }
  }
  *hook = previous;
  return Py_BuildValue("(iOOO)", (int)ran, tripped ? Py_True : Py_False,
                       halted ? Py_True : Py_False, st.tripped ? Py_True : Py_False);
}

static PyMethodDef methods[] = {
    {"run", run, METH_VARARGS, "Run the ticks of one policy step (see tickloop.py)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    .m_base = PyModuleDef_HEAD_INIT,
    .m_name = "_tickloop",
    .m_doc = "The control layer's tick loop in C.",
    .m_size = -1,
    .m_methods = methods,
};

/* Add the layout as a dict name -> (offset, length), after checking that it tiles the array. */
static int add_layout(PyObject *mod, const char *attr, const slot *slots, size_t n, int count) {
  PyObject *dict = PyDict_New();
  if (dict == NULL) return -1;
  int end = 0;
  for (size_t i = 0; i < n; ++i) {
    if (slots[i].offset != end) {
      PyErr_Format(PyExc_SystemError, "%s: %s starts at %d, expected %d", attr, slots[i].name,
                   slots[i].offset, end);
      Py_DECREF(dict);
      return -1;
    }
    end = slots[i].offset + slots[i].length;
    PyObject *place = Py_BuildValue("(ii)", slots[i].offset, slots[i].length);
    if (place == NULL || PyDict_SetItemString(dict, slots[i].name, place) < 0) {
      Py_XDECREF(place);
      Py_DECREF(dict);
      return -1;
    }
    Py_DECREF(place);
  }
  if (end != count) {
    PyErr_Format(PyExc_SystemError, "%s ends at %d, the array holds %d", attr, end, count);
    Py_DECREF(dict);
    return -1;
  }
  if (PyModule_AddObject(mod, attr, dict) < 0) {
    Py_DECREF(dict);
    return -1;
  }
  return 0;
}

#define LENGTH(array) (sizeof(array) / sizeof((array)[0]))

PyMODINIT_FUNC PyInit__tickloop(void) {
  PyObject *mod = PyModule_Create(&module);
  if (mod == NULL) return NULL;
  if (PyModule_AddIntConstant(mod, "PARAMS", P_COUNT) < 0 ||
      PyModule_AddIntConstant(mod, "STATE", S_COUNT) < 0 ||
      PyModule_AddIntConstant(mod, "ADDRESSES", A_COUNT) < 0 ||
      PyModule_AddIntConstant(mod, "WATCH", W_COUNT) < 0 ||
      PyModule_AddIntConstant(mod, "MAX_WINDOW", MAX_WINDOW) < 0 ||
      add_layout(mod, "PARAM_LAYOUT", param_layout, LENGTH(param_layout), P_COUNT) < 0 ||
      add_layout(mod, "STATE_LAYOUT", state_layout, LENGTH(state_layout), S_COUNT) < 0 ||
      add_layout(mod, "ADDRESS_LAYOUT", address_layout, LENGTH(address_layout), A_COUNT) < 0 ||
      add_layout(mod, "WATCH_LAYOUT", watch_layout, LENGTH(watch_layout), W_COUNT) < 0) {
    Py_DECREF(mod);
    return NULL;
  }
  return mod;
}
