// ppm_pin._chain: the Python bindings of the closed-chain dynamics (cpp/chain).
//
// boost.python against the registry of the pin wheel, as Pinocchio's own extension libraries (and
// crocoddyl) are: a ChainModel takes the pinocchio.Model object itself. State arguments are read
// with the numpy C API and must be exactly what ppm_pin.models.closed_chain's normaliser makes of
// a user's input: numpy.ndarray (not a subclass), float64 in native byte order, C-contiguous and
// aligned, shape (k,) for one state or (n, k) for n states; anything else is a TypeError (never a
// silent conversion). Outputs are new numpy arrays shaped alike.
//
// A state that does not end OK raises ppm_pin._chain.Failure with args = (status, state index,
// coordinate index, sigma, residual, value, message, x): what the Python front needs for its typed
// error (ppm_pin.models.closed_chain; ppm::Failure says which field each status fills).
//
// Threads. A ChainModel is immutable and shared; a ChainData is one thread's workspace (the Python
// front keeps one per thread). A call with at least GIL_RELEASE_WORK state evaluations (RK4: runs x
// steps x 4 stages) releases the GIL while it computes, so threads evaluating big batches run in
// parallel; a smaller call keeps it: when another thread runs Python code, a thread that released
// the GIL waits up to the switch interval (5 ms) to take it back (measured: a batch of 2 states
// went from 231 000 calls/s to 248 beside a pure-Python thread, where a one-state call, keeping the
// GIL, went from 316 000 to 146 000). A ChainData entered by a second thread while a first is
// inside (possible only during a call that released the GIL) refuses it with Failure (ERROR,
// "in use by another thread") instead of computing on a workspace being written.
#include "../chain/chain.hpp"
#include "../control/pid_law.hpp"

#include <boost/python.hpp>

#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#define PY_ARRAY_UNIQUE_SYMBOL ppm_chain_ARRAY_API
#include <numpy/arrayobject.h>

#if defined(__SSE2__)
#include <xmmintrin.h>
#endif

#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace bp = boost::python;
using ppm::ChainData;
using ppm::ChainModel;

namespace {

PyObject* failure_type = nullptr;

// State evaluations from which a call releases the GIL (see Threads above): about the switch
// interval's worth of work (1024 states of 3-7 us), so a thread beside Python code loses at most
// about half its speed by releasing, as it does by keeping the GIL.
constexpr long GIL_RELEASE_WORK = 1024;

// A ChainData together with the model it reads (kept alive with it).
struct Data {
  explicit Data(std::shared_ptr<ChainModel> m) : model(std::move(m)), d(*model), guess_list(model->nq) {}
  std::shared_ptr<ChainModel> model;
  ChainData d;
  std::vector<double> guess_list;  // a one-state guess given as a list of floats
  std::atomic<bool> busy{false};   // a thread is inside (see Claim)
};

[[noreturn]] void type_error(const std::string& what) {
  PyErr_SetString(PyExc_TypeError, what.c_str());
  bp::throw_error_already_set();
  throw std::logic_error("unreachable");
}

[[noreturn]] void value_error(const std::string& what) {
  PyErr_SetString(PyExc_ValueError, what.c_str());
  bp::throw_error_already_set();
  throw std::logic_error("unreachable");
}

// A state argument: its data and its number of states (one: a (k,) array).
struct Arg {
  const double* p = nullptr;
  long n = 1;
  bool one = true;
};

Arg arg(const bp::object& o, long k, const char* name) {
  PyObject* obj = o.ptr();
  if (!PyArray_CheckExact(obj))
    type_error(std::string(name) + " must be a numpy.ndarray (the front normalises inputs)");
  PyArrayObject* a = reinterpret_cast<PyArrayObject*>(obj);
  if (PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(a) || !PyArray_IS_C_CONTIGUOUS(a) ||
      !PyArray_ISALIGNED(a))
    type_error(std::string(name) + " must be a C-contiguous, aligned float64 array in native byte order");
  const int nd = PyArray_NDIM(a);
  const npy_intp* dims = PyArray_DIMS(a);
  Arg r;
  r.p = static_cast<const double*>(PyArray_DATA(a));
  if (nd == 1 && dims[0] == k) return r;
  if (nd == 2 && dims[1] == k) {
    r.n = static_cast<long>(dims[0]);
    r.one = false;
    return r;
  }
  value_error(std::string(name) + " must have shape (" + std::to_string(k) + ",) or (n, " + std::to_string(k) +
              ")");
}

// The states of several arguments, all one state or all batches of one length.
Arg batch(std::initializer_list<Arg> args) {
  const Arg& first = *args.begin();
  for (const Arg& a : args)
    if (a.one != first.one || a.n != first.n)
      value_error("the state arguments must all be one state or all batches of one length");
  return first;
}

// None, (nq,) / (n, nq) arrays alike the states, or for one state (or a batch of one) a list of nq
// floats (a seed computed in Python from closed-form geometry: no array to build per call).
const double* guess_arg(Data& s, const bp::object& g, const Arg& b) {
  if (g.is_none()) return nullptr;
  const ChainModel& m = *s.model;
  PyObject* o = g.ptr();
  if (PyList_CheckExact(o) && b.n == 1) {
    if (PyList_GET_SIZE(o) != m.nq) value_error("guess must hold nq = " + std::to_string(m.nq) + " values");
    for (int i = 0; i < m.nq; ++i) {
      const double v = PyFloat_AsDouble(PyList_GET_ITEM(o, i));
      if (v == -1.0 && PyErr_Occurred()) bp::throw_error_already_set();
      s.guess_list[i] = v;
    }
    return s.guess_list.data();
  }
  const Arg a = arg(g, m.nq, "guess");
  if (a.one != b.one || a.n != b.n) value_error("guess must hold one configuration (nq,) per state");
  return a.p;
}

// A new float64 array of shape (n,) + tail (one: tail only).
PyObject* new_array(const Arg& b, std::initializer_list<npy_intp> tail, double*& data) {
  npy_intp dims[4];
  int nd = 0;
  if (!b.one) dims[nd++] = b.n;
  for (npy_intp t : tail) dims[nd++] = t;
  PyObject* a = PyArray_SimpleNew(nd, dims, NPY_DOUBLE);
  if (!a) bp::throw_error_already_set();
  data = static_cast<double*>(PyArray_DATA(reinterpret_cast<PyArrayObject*>(a)));
  return a;
}

bp::object own(PyObject* a) { return bp::object(bp::handle<>(a)); }

// Subnormal floats flushed to zero (and read as zero) while the core runs, the thread's mode restored
// after. Coordinates that are zero in truth (a ball joint's angles in a planar chain) otherwise decay
// through warm-started assemblies into the subnormal range (seen: 1e-18, 1e-37, 1e-55, ... 1e-310),
// where every operation on them costs ~100x: the four-bar with an axis closure ran 30 % slower. No
// result above 2.2e-308 changes.
struct FlushSubnormals {
#if defined(__SSE2__)
  unsigned int saved = _mm_getcsr();
  FlushSubnormals() { _mm_setcsr(saved | 0x8040); }  // FTZ (bit 15) and DAZ (bit 6)
  ~FlushSubnormals() { _mm_setcsr(saved); }
#endif
};

// Run fn(i) over the states (the GIL released for work >= GIL_RELEASE_WORK state evaluations, by
// default one per state); a state that fails raises Failure.
template <typename Fn>
void run(ChainData& d, const Arg& b, Fn&& fn, long work = -1) {
  long failed = -1;
  int status = ppm::OK;
  PyThreadState* saved = (work < 0 ? b.n : work) >= GIL_RELEASE_WORK ? PyEval_SaveThread() : nullptr;
  const FlushSubnormals flush;
  try {
    for (long i = 0; i < b.n; ++i) {
      d.failure = ppm::Failure();
      status = fn(i);
      if (status) {
        failed = i;
        break;
      }
    }
  } catch (const std::exception& e) {
    d.failure.message = e.what();
    status = ppm::ERROR;
    failed = failed < 0 ? 0 : failed;
  }
  if (saved) PyEval_RestoreThread(saved);
  if (!status) return;
  const ppm::Failure& f = d.failure;
  PyObject* x = PyTuple_New(static_cast<Py_ssize_t>(f.x.size()));
  for (std::size_t i = 0; x && i < f.x.size(); ++i) PyTuple_SET_ITEM(x, i, PyFloat_FromDouble(f.x[i]));
  PyObject* args = x ? Py_BuildValue("(illdddsN)", status, failed, f.index, f.sigma, f.residual, f.value,
                                     f.message.empty() ? ppm::status_name(status) : f.message.c_str(), x)
                     : nullptr;
  PyErr_SetObject(failure_type, args);
  Py_XDECREF(args);
  bp::throw_error_already_set();
}

// The Data claimed by the calling thread for the scope (a second thread is refused with Failure:
// status ERROR, state index 0, the message naming the rule).
struct Claim {
  std::atomic<bool>& busy;
  explicit Claim(Data& s) : busy(s.busy) {
    if (busy.exchange(true, std::memory_order_acquire)) {
      PyObject* args = Py_BuildValue("(illdddsN)", static_cast<int>(ppm::ERROR), 0L, -1L, 0.0, 0.0, 0.0,
                                     "this ChainData is in use by another thread (one data per thread: "
                                     "ClosedChainModel.create_data())",
                                     PyTuple_New(0));
      PyErr_SetObject(failure_type, args);
      Py_XDECREF(args);
      bp::throw_error_already_set();
    }
  }
  ~Claim() { busy.store(false, std::memory_order_release); }
  Claim(const Claim&) = delete;
  Claim& operator=(const Claim&) = delete;
};

// run() on a Data claimed for the call.
template <typename Fn>
void run(Data& s, const Arg& b, Fn&& fn, long work = -1) {
  const Claim claim(s);
  run(s.d, b, fn, work);
}

const double* at(const double* p, long i, long k) { return p ? p + i * k : nullptr; }

std::shared_ptr<ChainModel> make_model(const pinocchio::Model& model, const bp::object& closures,
                                       const bp::object& couplings, const bp::object& springs,
                                       const bp::object& independent, const bp::object& q_reference,
                                       bool warm_start) {
  std::vector<ppm::ClosureSpec> cs;
  for (long i = 0; i < bp::len(closures); ++i) {
    const bp::object c = closures[i];
    const bp::object axis = c[3];
    cs.push_back({bp::extract<int>(c[0]), bp::extract<std::size_t>(c[1]), bp::extract<std::size_t>(c[2]),
                  ppm::Vector3d(bp::extract<double>(axis[0]), bp::extract<double>(axis[1]),
                                bp::extract<double>(axis[2]))});
  }
  std::vector<ppm::CouplingSpec> cp;
  for (long i = 0; i < bp::len(couplings); ++i) {
    const bp::object c = couplings[i];
    cp.push_back({bp::extract<std::size_t>(c[0]), bp::extract<std::size_t>(c[1]), bp::extract<double>(c[2]),
                  bp::extract<double>(c[3])});
  }
  std::vector<ppm::SpringSpec> sp;
  for (long i = 0; i < bp::len(springs); ++i) {
    const bp::object s = springs[i];
    sp.push_back({bp::extract<std::size_t>(s[0]), bp::extract<double>(s[1]), bp::extract<double>(s[2]),
                  bp::extract<double>(s[3])});
  }
  std::vector<std::size_t> ind;
  for (long i = 0; i < bp::len(independent); ++i) ind.push_back(bp::extract<std::size_t>(independent[i]));
  const Arg q = arg(q_reference, model.nq, "q_reference");
  if (!q.one) value_error("q_reference must be one configuration");
  const ppm::VectorXd qr = Eigen::Map<const ppm::VectorXd>(q.p, model.nq);
  return std::make_shared<ChainModel>(model, cs, cp, sp, ind, qr, warm_start);
}

template <typename T>
bp::list to_list(const std::vector<T>& v) {
  bp::list out;
  for (const T& x : v) out.append(x);
  return out;
}

bp::list vec_list(const ppm::VectorXd& v) {
  bp::list out;
  for (Eigen::Index i = 0; i < v.size(); ++i) out.append(v[i]);
  return out;
}

// ---- ChainData methods ----------------------------------------------------------------------
void set_box(Data& s, const bp::object& lo, const bp::object& hi) {
  const Claim claim(s);
  const Arg l = arg(lo, s.d.nx, "lower"), h = arg(hi, s.d.nx, "upper");
  if (!l.one || !h.one) value_error("the box bounds must have shape (nx,)");
  s.d.box_lo = Eigen::Map<const ppm::VectorXd>(l.p, s.d.nx);
  s.d.box_hi = Eigen::Map<const ppm::VectorXd>(h.p, s.d.nx);
}

void clear_box(Data& s) {
  const Claim claim(s);
  s.d.box_lo.resize(0);
  s.d.box_hi.resize(0);
}

void reset_warm(Data& s) {
  const Claim claim(s);
  s.d.reset_warm();
}

bp::object assemble(Data& s, const bp::object& x, const bp::object& guess, bool from_guess) {
  ChainData& d = s.d;
  const Arg b = arg(x, d.nx, "x");
  const double* g = guess_arg(s, guess, b);
  double* q;
  bp::object out = own(new_array(b, {d.nq}, q));
  run(s, b, [&](long i) {
    const int st = d.in_box_status(b.p + i * d.nx);
    return st ? st : d.assemble(b.p + i * d.nx, at(g, i, d.nq), q + i * d.nq, from_guess);
  });
  return out;
}

bp::object dynamics(Data& s, const bp::object& x, const bp::object& u, const bp::object& guess) {
  ChainData& d = s.d;
  const Arg ax = arg(x, d.nx, "x"), au = arg(u, d.nu, "u"), b = batch({ax, au});
  const double* g = guess_arg(s, guess, b);
  double *M, *C;
  bp::object oM = own(new_array(b, {d.nu, d.nu}, M)), oC = own(new_array(b, {d.nu}, C));
  const long nn = static_cast<long>(d.nu) * d.nu;
  run(s, b, [&](long i) {
    const int st = d.in_box_status(ax.p + i * d.nx);
    return st ? st : d.dynamics(ax.p + i * d.nx, au.p + i * d.nu, at(g, i, d.nq), M + i * nn, C + i * d.nu);
  });
  return bp::make_tuple(oM, oC);
}

bp::object forward(Data& s, const bp::object& x, const bp::object& u, const bp::object& F, const bp::object& guess) {
  ChainData& d = s.d;
  const Arg ax = arg(x, d.nx, "x"), au = arg(u, d.nu, "u"), aF = arg(F, d.nu, "F"), b = batch({ax, au, aF});
  const double* g = guess_arg(s, guess, b);
  double* a;
  bp::object out = own(new_array(b, {d.nu}, a));
  run(s, b, [&](long i) {
    const int st = d.in_box_status(ax.p + i * d.nx);
    return st ? st
              : d.forward(ax.p + i * d.nx, au.p + i * d.nu, aF.p + i * d.nu, at(g, i, d.nq), a + i * d.nu);
  });
  return out;
}

bp::object inverse(Data& s, const bp::object& x, const bp::object& u, const bp::object& ud, const bp::object& guess) {
  ChainData& d = s.d;
  const Arg ax = arg(x, d.nx, "x"), au = arg(u, d.nu, "u"), aa = arg(ud, d.nu, "ud"), b = batch({ax, au, aa});
  const double* g = guess_arg(s, guess, b);
  double* F;
  bp::object out = own(new_array(b, {d.nu}, F));
  run(s, b, [&](long i) {
    const int st = d.in_box_status(ax.p + i * d.nx);
    return st ? st
              : d.inverse(ax.p + i * d.nx, au.p + i * d.nu, aa.p + i * d.nu, at(g, i, d.nq), F + i * d.nu);
  });
  return out;
}

bp::object derivatives(Data& s, bool fwd, const bp::object& x, const bp::object& u, const bp::object& w,
                       const bp::object& guess) {
  ChainData& d = s.d;
  const Arg ax = arg(x, d.nx, "x"), au = arg(u, d.nu, "u"), aw = arg(w, d.nu, fwd ? "F" : "ud"),
            b = batch({ax, au, aw});
  const double* g = guess_arg(s, guess, b);
  double *A, *B, *C;
  bp::object oA = own(new_array(b, {d.nu, d.nu}, A)), oB = own(new_array(b, {d.nu, d.nu}, B)),
             oC = own(new_array(b, {d.nu, d.nu}, C));
  const long nn = static_cast<long>(d.nu) * d.nu;
  run(s, b, [&](long i) {
    const int st = d.in_box_status(ax.p + i * d.nx);
    if (st) return st;
    const double *xi = ax.p + i * d.nx, *ui = au.p + i * d.nu, *wi = aw.p + i * d.nu, *gi = at(g, i, d.nq);
    return fwd ? d.forward_derivatives(xi, ui, wi, gi, A + i * nn, B + i * nn, C + i * nn)
               : d.inverse_derivatives(xi, ui, wi, gi, A + i * nn, B + i * nn, C + i * nn);
  });
  return bp::make_tuple(oA, oB, oC);
}

bp::object velocity_map(Data& s, const bp::object& x, const bp::object& guess) {
  ChainData& d = s.d;
  const Arg b = arg(x, d.nx, "x");
  const double* g = guess_arg(s, guess, b);
  double* S;
  bp::object out = own(new_array(b, {d.nv, d.nu}, S));
  const long nn = static_cast<long>(d.nv) * d.nu;
  run(s, b, [&](long i) {
    const int st = d.in_box_status(b.p + i * d.nx);
    return st ? st : d.velocity_map(b.p + i * d.nx, at(g, i, d.nq), S + i * nn);
  });
  return out;
}

bp::object full_state(Data& s, const bp::object& x, const bp::object& u, const bp::object& guess) {
  ChainData& d = s.d;
  const Arg ax = arg(x, d.nx, "x"), au = arg(u, d.nu, "u"), b = batch({ax, au});
  const double* g = guess_arg(s, guess, b);
  double *q, *v;
  bp::object oq = own(new_array(b, {d.nq}, q)), ov = own(new_array(b, {d.nv}, v));
  run(s, b, [&](long i) {
    const int st = d.in_box_status(ax.p + i * d.nx);
    return st ? st : d.full_state(ax.p + i * d.nx, au.p + i * d.nu, at(g, i, d.nq), q + i * d.nq, v + i * d.nv);
  });
  return bp::make_tuple(oq, ov);
}

bp::object dynamics_from_full_state(Data& s, const bp::object& q, const bp::object& v) {
  ChainData& d = s.d;
  const Arg aq = arg(q, d.nq, "q"), av = arg(v, d.nv, "v"), b = batch({aq, av});
  double *M, *C;
  bp::object oM = own(new_array(b, {d.nu, d.nu}, M)), oC = own(new_array(b, {d.nu}, C));
  const long nn = static_cast<long>(d.nu) * d.nu;
  run(s, b, [&](long i) {
    return d.dynamics_from_full_state(aq.p + i * d.nq, av.p + i * d.nv, M + i * nn, C + i * d.nu);
  });
  return bp::make_tuple(oM, oC);
}

bp::object solve_constrained(Data& s, const bp::object& x, const bp::object& u, const bp::object& F,
                             const bp::object& guess) {
  ChainData& d = s.d;
  const Arg ax = arg(x, d.nx, "x"), au = arg(u, d.nu, "u"), aF = arg(F, d.nu, "F"), b = batch({ax, au, aF});
  const double* g = guess_arg(s, guess, b);
  double *a, *lam, *res;
  bp::object oa = own(new_array(b, {d.nv}, a)), ol = own(new_array(b, {d.m}, lam)), orr = own(new_array(b, {}, res));
  run(s, b, [&](long i) {
    const int st = d.in_box_status(ax.p + i * d.nx);
    return st ? st
              : d.solve_constrained(ax.p + i * d.nx, au.p + i * d.nu, aF.p + i * d.nu, at(g, i, d.nq),
                                    a + i * d.nv, lam + i * d.m, res + i);
  });
  return bp::make_tuple(oa, ol, orr);
}

bp::object rk4_held(Data& s, const bp::object& x0, const bp::object& u0, const bp::object& F, const bp::object& guess,
                    double h, long n) {
  ChainData& d = s.d;
  const Arg ax = arg(x0, d.nx, "x0"), au = arg(u0, d.nu, "u0"), aF = arg(F, d.nu, "F"), b = batch({ax, au, aF});
  if (n < 1) value_error("n_steps must be >= 1");
  const double* g = guess_arg(s, guess, b);
  double *xs, *us;
  bp::object ox = own(new_array(b, {n, d.nx}, xs)), ou = own(new_array(b, {n, d.nu}, us));
  run(s, b, [&](long r) {
    return d.rk4_held(ax.p + r * d.nx, au.p + r * d.nu, aF.p + r * d.nu, at(g, r, d.nq), h, n, xs + r * n * d.nx,
                      us + r * n * d.nu);
  }, b.n * n * 4);
  return bp::make_tuple(ox, ou);
}

bp::object closure_terms(Data& s, const bp::object& q, const bp::object& v) {
  ChainData& d = s.d;
  const Arg aq = arg(q, d.nq, "q");
  Arg av;
  av.p = nullptr;
  const bool with_v = !v.is_none();
  if (with_v) av = arg(v, d.nv, "v");
  const Arg b = with_v ? batch({aq, av}) : aq;
  double *phi, *K, *k;
  bp::object op = own(new_array(b, {d.m}, phi)), oK = own(new_array(b, {d.m, d.nv}, K)),
             ok = own(new_array(b, {d.m}, k));
  const long nn = static_cast<long>(d.m) * d.nv;
  run(s, b, [&](long i) {
    return d.closure_terms(aq.p + i * d.nq, with_v ? av.p + i * d.nv : nullptr, phi + i * d.m, K + i * nn,
                           k + i * d.m);
  });
  return with_v ? bp::make_tuple(op, oK, ok) : bp::make_tuple(op, oK);
}

bp::object closure_gaps(Data& s, const bp::object& q) {
  ChainData& d = s.d;
  const Arg b = arg(q, d.nq, "q");
  const long nc = static_cast<long>(d.closures.size());
  double* gaps;
  bp::object out = own(new_array(b, {nc}, gaps));
  run(s, b, [&](long i) { return d.closure_gaps(b.p + i * d.nq, gaps + i * nc); });
  return out;
}

bp::object close_loops(Data& s, const bp::object& q, const bp::object& columns) {
  ChainData& d = s.d;
  const Arg b = arg(q, d.nq, "q");
  if (!b.one) value_error("close takes one configuration (nq,)");
  std::vector<int> cols;
  for (long i = 0; i < bp::len(columns); ++i) cols.push_back(bp::extract<int>(columns[i]));
  double* out;
  bp::object oq = own(new_array(b, {d.nq}, out));
  std::copy(b.p, b.p + d.nq, out);
  double residual = 0.0;
  run(s, b, [&](long) { return d.close(out, cols, &residual); });
  return bp::make_tuple(oq, residual);
}

// ---- several data in one call (a Monte-Carlo chunk's plants, one model per run) ------------------
// What the next assembly of a ChainData starts from (ChainData::start), kept to give it back.
struct WarmStart {
  bool has = false, P_ok = false;
  ppm::VectorXd x, q;
  Eigen::MatrixXd P, K;
  void save(const ChainData& d) {
    has = d.has_warm;
    P_ok = d.warm_P_ok;
    if (has) {
      x = d.warm_x;
      q = d.warm_q;
      P = d.warm_P;
      K = d.warm_K;
    }
  }
  void restore(ChainData& d) const {
    d.has_warm = has;
    d.warm_P_ok = P_ok;
    if (has) {
      d.warm_x = x;
      d.warm_q = q;
      d.warm_P = P;
      d.warm_K = K;
    }
  }
};

// Run r on datas[r], for every run in one call: with gaps, first the largest closure gap of the
// assembled x0[r] (what assemble and closure_gaps give, in that order: gaps (runs,)), then
// rk4_held from (x0[r], u0[r]) under F[r] (xs (runs, n, nx), us (runs, n, nu)): the calls of one
// run after another through the front, in one. Returns (xs, us, gaps or None, failed): failed is
// the first run that did not end OK (-1: none), whose data gets back the warm start it had before
// the call; the runs after it are not evaluated, so the caller repeats that run through its
// model's front (the same computation: its typed error) and goes on from the next. Guesses are not
// taken (models without an initial_guess of their own).
bp::object held_runs(const bp::object& datas, const bp::object& x0, const bp::object& u0, const bp::object& F,
                     double h, long n, bool gaps) {
  const long runs = static_cast<long>(bp::len(datas));
  if (runs < 1) value_error("held_runs needs at least one ChainData");
  std::vector<Data*> ds;
  ds.reserve(runs);
  for (long r = 0; r < runs; ++r) {
    bp::extract<Data&> e(datas[r]);
    if (!e.check()) type_error("held_runs takes a sequence of ChainData (one per run)");
    ds.push_back(&e());
  }
  const ChainData& first = ds[0]->d;
  const long nx = first.nx, nu = first.nu, nq = first.nq;
  for (const Data* s : ds)
    if (s->d.nx != nx || s->d.nu != nu || s->d.nq != nq)
      value_error("the ChainData of held_runs must have one nq, nx and nu");
  const Arg ax = arg(x0, nx, "x0"), au = arg(u0, nu, "u0"), aF = arg(F, nu, "F"), b = batch({ax, au, aF});
  if (b.one || b.n != runs)
    value_error("x0, u0 and F must have one row per ChainData: shape (" + std::to_string(runs) + ", k)");
  if (n < 1) value_error("n_steps must be >= 1");
  std::vector<std::unique_ptr<Claim>> claims;  // each distinct data claimed once (runs may share one)
  for (long r = 0; r < runs; ++r)
    if (std::find(ds.begin(), ds.begin() + r, ds[r]) == ds.begin() + r) claims.emplace_back(new Claim(*ds[r]));
  double *xs, *us, *gp = nullptr;
  bp::object ox = own(new_array(b, {n, nx}, xs)), ou = own(new_array(b, {n, nu}, us));
  bp::object og;
  if (gaps) og = own(new_array(b, {}, gp));
  long failed = -1;
  PyThreadState* saved = runs * (n * 4 + (gaps ? 1 : 0)) >= GIL_RELEASE_WORK ? PyEval_SaveThread() : nullptr;
  {
    const FlushSubnormals flush;
    WarmStart warm;
    ppm::VectorXd q(nq), g;
    for (long r = 0; r < runs && failed < 0; ++r) {
      ChainData& d = ds[r]->d;
      const double *xr = ax.p + r * nx, *ur = au.p + r * nu, *Fr = aF.p + r * nu;
      warm.save(d);
      d.failure = ppm::Failure();
      int st = ppm::OK;
      try {
        if (gaps) {
          st = d.in_box_status(xr);
          if (!st) st = d.assemble(xr, nullptr, q.data(), false);
          if (!st) {
            g.resize(static_cast<Eigen::Index>(d.closures.size()));
            st = d.closure_gaps(q.data(), g.data());
            if (!st) gp[r] = g.size() ? g.maxCoeff() : 0.0;
          }
        }
        if (!st) st = d.rk4_held(xr, ur, Fr, nullptr, h, n, xs + r * n * nx, us + r * n * nu);
      } catch (const std::exception&) {
        st = ppm::ERROR;
      }
      if (st) {
        warm.restore(d);
        failed = r;
      }
    }
  }
  if (saved) PyEval_RestoreThread(saved);
  return bp::make_tuple(ox, ou, gaps ? og : bp::object(), failed);
}

// ---- the sampled PID computed-torque law (cpp/control/pid_law.hpp) and the compiled closed loop ----------
// A float64 array the call writes into: C-contiguous, aligned, native byte order, writeable, of
// exactly `dims`.
double* out_arg(const bp::object& o, std::initializer_list<npy_intp> dims, const char* name) {
  PyObject* obj = o.ptr();
  if (!PyArray_CheckExact(obj)) type_error(std::string(name) + " must be a numpy.ndarray");
  PyArrayObject* a = reinterpret_cast<PyArrayObject*>(obj);
  if (PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(a) || !PyArray_IS_C_CONTIGUOUS(a) ||
      !PyArray_ISALIGNED(a) || !PyArray_ISWRITEABLE(a))
    type_error(std::string(name) + " must be a writeable, C-contiguous, aligned float64 array in native byte order");
  if (PyArray_NDIM(a) != static_cast<int>(dims.size()) ||
      !std::equal(dims.begin(), dims.end(), PyArray_DIMS(a)))
    value_error(std::string(name) + " does not have the shape the call needs");
  return static_cast<double*>(PyArray_DATA(a));
}

// rows of a (k,) or (rows, k) argument that is one row or `runs` rows
long rows_of(const Arg& a, long runs, const char* name) {
  const long rows = a.one ? 1 : a.n;
  if (rows != 1 && rows != runs)
    value_error(std::string(name) + " must have 1 or " + std::to_string(runs) + " rows");
  return rows;
}

template <typename T>
std::vector<T> list_of(const bp::object& o) {
  std::vector<T> out;
  for (long i = 0; i < bp::len(o); ++i) out.push_back(static_cast<T>(bp::extract<double>(o[i])));
  return out;
}

std::shared_ptr<ppm::PidLaw> make_law(int n, double period, const bp::object& kp, const bp::object& ki,
                                      const bp::object& kd, int gain_rows, const bp::object& alpha,
                                      bool alpha_per_run, const bp::object& limit, bool anti_windup,
                                      const bp::object& from_error, const bp::object& estimate) {
  try {
    return std::make_shared<ppm::PidLaw>(n, period, list_of<double>(kp), list_of<double>(ki), list_of<double>(kd),
                                         gain_rows, list_of<double>(alpha), alpha_per_run, list_of<double>(limit),
                                         anti_windup, list_of<char>(from_error), list_of<char>(estimate));
  } catch (const std::invalid_argument& e) {
    value_error(e.what());
  }
}

long law_runs(const ppm::PidLaw& law, const Arg& a) {
  if (a.one) value_error("the readings must have shape (n_runs, n)");
  const std::string bad = law.check_runs(a.n);
  if (!bad.empty()) value_error(bad);
  return a.n;
}

bp::object law_pre(ppm::PidLaw& law, const bp::object& q_meas, const bp::object& q_d, const bp::object& qd_d,
                   const bp::object& a_d) {
  const long n = law.n;
  const Arg aq = arg(q_meas, n, "q_meas"), ad = arg(q_d, n, "q_d"), av = arg(qd_d, n, "qd_d"), aa = arg(a_d, n, "a_d");
  const long runs = law_runs(law, aq);
  const long rd = rows_of(ad, runs, "q_d"), rv = rows_of(av, runs, "qd_d"), ra = rows_of(aa, runs, "a_d");
  double *e, *edot, *vm;
  bp::object oe = own(new_array(aq, {n}, e)), oed = own(new_array(aq, {n}, edot)), ov = own(new_array(aq, {n}, vm));
  law.pre(runs, aq.p, ad.p, rd, av.p, rv, aa.p, ra, e, edot, vm);
  return bp::make_tuple(oe, oed, ov);
}

bp::object law_post(ppm::PidLaw& law, const bp::object& M, const bp::object& C) {
  const long n = law.n;
  const Arg aC = arg(C, n, "C");
  PyArrayObject* m = reinterpret_cast<PyArrayObject*>(M.ptr());
  if (!PyArray_CheckExact(M.ptr()) || PyArray_TYPE(m) != NPY_DOUBLE || !PyArray_IS_C_CONTIGUOUS(m) ||
      !PyArray_ISALIGNED(m) || !PyArray_ISNOTSWAPPED(m) || PyArray_NDIM(m) != 3 || PyArray_DIMS(m)[0] != aC.n ||
      PyArray_DIMS(m)[1] != n || PyArray_DIMS(m)[2] != n || aC.one)
    type_error("M must be a C-contiguous float64 array (n_runs, n, n) beside C (n_runs, n)");
  double *f, *d, *z;
  bp::object of = own(new_array(aC, {n}, f)), od = own(new_array(aC, {n}, d)), oz = own(new_array(aC, {n}, z));
  try {
    law.post(static_cast<const double*>(PyArray_DATA(m)), aC.p, f, d, z);
  } catch (const std::logic_error& e) {
    value_error(e.what());
  }
  return bp::make_tuple(of, od, oz);
}

bp::object law_demand(const ppm::PidLaw& law, const bp::object& M, const bp::object& C, const bp::object& a_d,
                      const bp::object& e, const bp::object& z, const bp::object& edot) {
  const long n = law.n;
  const Arg aC = arg(C, n, "C"), aa = arg(a_d, n, "a_d"), ae = arg(e, n, "e"), az = arg(z, n, "z"),
            aed = arg(edot, n, "edot"), b = batch({aC, ae, az, aed});
  const long runs = b.one ? 1 : b.n;
  const long ra = rows_of(aa, runs, "a_d");
  if (!b.one) law_runs(law, b);
  PyArrayObject* m = reinterpret_cast<PyArrayObject*>(M.ptr());
  if (!PyArray_CheckExact(M.ptr()) || PyArray_TYPE(m) != NPY_DOUBLE || !PyArray_IS_C_CONTIGUOUS(m) ||
      !PyArray_ISALIGNED(m) || !PyArray_ISNOTSWAPPED(m))
    type_error("M must be a C-contiguous, aligned float64 array in native byte order");
  if (PyArray_SIZE(m) != runs * n * n) value_error("M must hold one (n, n) matrix per state");
  double* out;
  bp::object o = own(new_array(b, {n}, out));
  law.demand(runs, static_cast<const double*>(PyArray_DATA(m)), aC.p, aa.p, ra, ae.p, az.p, aed.p, out);
  return o;
}

bp::object law_saturate(const ppm::PidLaw& law, const bp::object& demand) {
  const Arg a = arg(demand, law.n, "demand");
  double* out;
  bp::object o = own(new_array(a, {law.n}, out));
  law.saturate(a.n, a.p, out);
  return o;
}

bp::object law_mask(const ppm::PidLaw& law, const bp::object& demand, const bp::object& e) {
  const Arg ad = arg(demand, law.n, "demand"), ae = arg(e, law.n, "e"), b = batch({ad, ae});
  double* out;
  bp::object o = own(new_array(b, {law.n}, out));
  law.integrate_mask(b.n, ad.p, ae.p, out);
  return o;
}

bp::object law_integral(const ppm::PidLaw& law) {
  const long runs = law.state_runs();
  Arg b;
  b.one = false;
  b.n = runs;
  double* out;
  bp::object o = own(new_array(b, {law.n}, out));
  if (runs) std::copy(law.integral().begin(), law.integral().end(), out);
  return o;
}

// The sampled closed loop of eq. (18) over K control periods, in one call: per period k (global
// k0 + k) and run r, the encoder reading x[r] (+ noise[k, r]; rounded to the resolution's counts:
// numpy.rint(q / res) * res), the law's sample (pre) for every run, the controller model's M, C
// at (q_meas[r], v_model[r]) on ctl_data (the calls its front makes, run after run), the law's
// force (post), then each run's plant on plant_datas[r] as held_runs does it (with gaps, the
// closure gap of the assembled x[r], then rk4_held over `substeps` steps of h under the held
// force). The records (what simulate keeps: the state every `stride` steps from row rec0, the
// applied force, the control-rate arrays and gaps at column k0 + k) are written into the caller's
// arrays. A period in which any evaluation does not end OK is not taken: every data gets back
// the warm start it had at the period's start, the law drops the sample, and the call returns the
// number of periods completed (x, u then hold the state at that period's start), so the caller
// repeats that period through the Python fronts (the same computation: their typed errors).
long closed_loop_impl(ppm::PidLaw& law, const bp::object& ctl, const bp::object& plants, const bp::object& x,
                 const bp::object& u, const bp::object& q_d, const bp::object& qd_d, const bp::object& a_d,
                 long a_rows, const bp::object& noise, const bp::object& resolution, double h, long substeps,
                 long stride, bool gaps, const bp::object& q_rec, const bp::object& v_rec, const bp::object& f_rec,
                 long rec0, const bp::object& records, long k0, const bp::object& gap_rec) {
  bp::extract<Data&> ec(ctl);
  if (!ec.check()) type_error("closed_loop: ctl_data must be a ChainData");
  Data& cs = ec();
  const long runs = static_cast<long>(bp::len(plants));
  if (runs < 1) value_error("closed_loop needs at least one plant ChainData");
  std::vector<Data*> ds;
  for (long r = 0; r < runs; ++r) {
    bp::extract<Data&> e(plants[r]);
    if (!e.check()) type_error("closed_loop takes a sequence of plant ChainData (one per run)");
    ds.push_back(&e());
  }
  const long n = law.n;
  for (const Data* s : ds)
    if (s->d.nx != n || s->d.nu != n) value_error("the plants' ChainData must have nx = nu = the law's n");
  if (cs.d.nx != n || cs.d.nu != n) value_error("the controller's ChainData must have nx = nu = the law's n");
  const std::string bad = law.check_runs(runs);
  if (!bad.empty()) value_error(bad);
  if (substeps < 1 || stride < 1 || substeps % stride) value_error("stride must divide substeps >= 1");
  if (a_rows != 1 && a_rows != runs) value_error("a_rows must be 1 or n_runs");
  double* xp = out_arg(x, {runs, n}, "x");
  double* up = out_arg(u, {runs, n}, "u");
  const Arg aqd = arg(q_d, n, "q_d"), avd = arg(qd_d, n, "qd_d"), aad = arg(a_d, n, "a_d");
  const long K = aqd.one ? 1 : aqd.n;
  if ((avd.one ? 1 : avd.n) != K || (aad.one ? 1 : aad.n) != K * a_rows)
    value_error("q_d, qd_d must have K rows and a_d K * a_rows");
  const double* np_ = nullptr;
  if (!noise.is_none()) {
    const Arg an = arg(noise, n, "noise");
    if ((an.one ? 1 : an.n) != K * runs) value_error("noise must have K * n_runs rows");
    np_ = an.p;
  }
  const double* res = nullptr;
  if (!resolution.is_none()) {
    const Arg ar = arg(resolution, n, "resolution");
    if (!ar.one) value_error("resolution must have shape (n,)");
    res = ar.p;
  }
  PyArrayObject* qr = reinterpret_cast<PyArrayObject*>(q_rec.ptr());
  if (!PyArray_CheckExact(q_rec.ptr()) || PyArray_NDIM(qr) != 3) type_error("q_rec must be (n_runs, n_rec, n)");
  const long n_rec = PyArray_DIMS(qr)[1];
  const long per = substeps / stride;
  if (rec0 < 0 || rec0 + K * per >= n_rec) value_error("the state records are too short for K periods");
  double* qrp = out_arg(q_rec, {runs, n_rec, n}, "q_rec");
  double* vrp = out_arg(v_rec, {runs, n_rec, n}, "v_rec");
  double* frp = out_arg(f_rec, {runs, n_rec, n}, "f_rec");
  double* rec[6] = {nullptr, nullptr, nullptr, nullptr, nullptr, nullptr};
  long n_ctl = 0;
  if (!records.is_none()) {
    if (bp::len(records) != 6) value_error("records: (q_meas, force, demand, error, error_rate, integral)");
    PyArrayObject* r0 = reinterpret_cast<PyArrayObject*>(bp::object(records[0]).ptr());
    if (!PyArray_Check(reinterpret_cast<PyObject*>(r0)) || PyArray_NDIM(r0) != 3) type_error("records must be 3-D");
    n_ctl = PyArray_DIMS(r0)[1];
    for (int i = 0; i < 6; ++i) rec[i] = out_arg(records[i], {runs, n_ctl, n}, "records");
    if (k0 < 0 || k0 + K > n_ctl) value_error("the control records are too short for K periods");
  }
  double* gp = nullptr;
  if (!gap_rec.is_none()) {
    PyArrayObject* g0 = reinterpret_cast<PyArrayObject*>(gap_rec.ptr());
    if (!PyArray_Check(gap_rec.ptr()) || PyArray_NDIM(g0) != 2) type_error("gap_rec must be (n_runs, N)");
    const long ng = PyArray_DIMS(g0)[1];
    gp = out_arg(gap_rec, {runs, ng}, "gap_rec");
    if (k0 < 0 || k0 + K > ng) value_error("gap_rec is too short for K periods");
    if (!gaps) value_error("gap_rec needs gaps");
  }
  const long n_gap_cols = gp ? PyArray_DIMS(reinterpret_cast<PyArrayObject*>(gap_rec.ptr()))[1] : 0;

  // every distinct data once: claimed for the call, its warm start saved at each period's start
  std::vector<Data*> all{&cs};
  for (Data* s : ds)
    if (std::find(all.begin(), all.end(), s) == all.end()) all.push_back(s);
  std::vector<std::unique_ptr<Claim>> claims;
  for (Data* s : all) claims.emplace_back(new Claim(*s));
  std::vector<WarmStart> warm(all.size());

  const long rn = runs * n;
  std::vector<double> qm(rn), e(rn), edot(rn), vm(rn), M(rn * n), C(rn), force(rn), demand(rn), zu(rn),
      xs(runs * substeps * n), us(runs * substeps * n), gap(runs);
  ppm::VectorXd qfull(cs.d.nq), g;
  long done = 0;
  PyThreadState* saved = K * runs * (4 * substeps + 2) >= GIL_RELEASE_WORK ? PyEval_SaveThread() : nullptr;
  for (long k = 0; k < K; ++k) {
    for (std::size_t i = 0; i < all.size(); ++i) warm[i].save(all[i]->d);
    // the encoder
    for (long i = 0; i < rn; ++i) {
      double q = xp[i];
      if (np_) q = q + np_[k * rn + i];
      if (res) q = std::nearbyint(q / res[i % n]) * res[i % n];
      qm[i] = q;
    }
    law.pre(runs, qm.data(), aqd.p + k * n, 1, avd.p + k * n, 1, aad.p + k * a_rows * n, a_rows, e.data(),
            edot.data(), vm.data());
    int st = ppm::OK;
    {
      const FlushSubnormals flush;
      ChainData& d = cs.d;
      try {
        for (long r = 0; r < runs && !st; ++r) {
          d.failure = ppm::Failure();
          st = d.in_box_status(qm.data() + r * n);
          if (!st) st = d.dynamics(qm.data() + r * n, vm.data() + r * n, nullptr, M.data() + r * n * n, C.data() + r * n);
        }
      } catch (const std::exception&) {
        st = ppm::ERROR;
      }
    }
    if (!st) law.post(M.data(), C.data(), force.data(), demand.data(), zu.data());
    {
      const FlushSubnormals flush;
      try {
        for (long r = 0; r < runs && !st; ++r) {
          ChainData& d = ds[r]->d;
          const double* xr = xp + r * n;
          d.failure = ppm::Failure();
          if (gaps) {
            st = d.in_box_status(xr);
            if (!st) st = d.assemble(xr, nullptr, qfull.data(), false);
            if (!st) {
              g.resize(static_cast<Eigen::Index>(d.closures.size()));
              st = d.closure_gaps(qfull.data(), g.data());
              if (!st) gap[r] = g.size() ? g.maxCoeff() : 0.0;
            }
          }
          if (!st)
            st = d.rk4_held(xr, up + r * n, force.data() + r * n, nullptr, h, substeps, xs.data() + r * substeps * n,
                            us.data() + r * substeps * n);
        }
      } catch (const std::exception&) {
        st = ppm::ERROR;
      }
    }
    if (st) {
      for (std::size_t i = 0; i < all.size(); ++i) warm[i].restore(all[i]->d);
      break;  // the law's sample stays uncommitted
    }
    law.commit();
    const long kk = k0 + k;
    for (long r = 0; r < runs; ++r) {
      const long rr = r * n;
      if (rec[0]) {
        const long at = (r * n_ctl + kk) * n;
        std::copy(qm.begin() + rr, qm.begin() + rr + n, rec[0] + at);
        std::copy(force.begin() + rr, force.begin() + rr + n, rec[1] + at);
        std::copy(demand.begin() + rr, demand.begin() + rr + n, rec[2] + at);
        std::copy(e.begin() + rr, e.begin() + rr + n, rec[3] + at);
        std::copy(edot.begin() + rr, edot.begin() + rr + n, rec[4] + at);
        std::copy(zu.begin() + rr, zu.begin() + rr + n, rec[5] + at);
      }
      if (gp) gp[r * n_gap_cols + kk] = gap[r];
      for (long m = 0; m < per; ++m) {
        const long step = (m + 1) * stride - 1, row = rec0 + k * per + m + 1;
        const long at = (r * n_rec + row) * n;
        std::copy(xs.begin() + (r * substeps + step) * n, xs.begin() + (r * substeps + step + 1) * n, qrp + at);
        std::copy(us.begin() + (r * substeps + step) * n, us.begin() + (r * substeps + step + 1) * n, vrp + at);
        std::copy(force.begin() + rr, force.begin() + rr + n, frp + at);
      }
      if (kk == 0) std::copy(force.begin() + rr, force.begin() + rr + n, frp + r * n_rec * n);
      std::copy(xs.begin() + (r * substeps + substeps - 1) * n, xs.begin() + (r * substeps + substeps) * n, xp + rr);
      std::copy(us.begin() + (r * substeps + substeps - 1) * n, us.begin() + (r * substeps + substeps) * n, up + rr);
    }
    done = k + 1;
  }
  if (saved) PyEval_RestoreThread(saved);
  return done;
}

// closed_loop_impl with its arguments in groups (boost.python takes at most 15): profile (q_d,
// qd_d, a_d, a_rows), sensing (noise, resolution), steps (h, substeps, stride, gaps) and records
// (q_rec, v_rec, f_rec, rec0, control records, k0, gap_rec).
long closed_loop(ppm::PidLaw& law, const bp::object& ctl, const bp::object& plants, const bp::object& x,
                 const bp::object& u, const bp::tuple& profile, const bp::tuple& sensing, const bp::tuple& steps,
                 const bp::tuple& out) {
  if (bp::len(profile) != 4 || bp::len(sensing) != 2 || bp::len(steps) != 4 || bp::len(out) != 7)
    value_error("closed_loop: profile (4), sensing (2), steps (4) and records (7) tuples");
  return closed_loop_impl(law, ctl, plants, x, u, profile[0], profile[1], profile[2], bp::extract<long>(profile[3]),
                          sensing[0], sensing[1], bp::extract<double>(steps[0]), bp::extract<long>(steps[1]),
                          bp::extract<long>(steps[2]), bp::extract<bool>(steps[3]), out[0], out[1], out[2],
                          bp::extract<long>(out[3]), out[4], bp::extract<long>(out[5]), out[6]);
}

void* init_numpy() {
  import_array();
  return nullptr;
}

}  // namespace

BOOST_PYTHON_MODULE(_chain) {
  bp::import("pinocchio");  // registers the converters of pinocchio.Model
  if (init_numpy() == nullptr && PyErr_Occurred()) bp::throw_error_already_set();
  bp::scope().attr("__doc__") =
      "The closed-chain dynamics of ppm_pin (C++, on Pinocchio); its Python front is ppm_pin.models.closed_chain.";
  failure_type = PyErr_NewException("ppm_pin._chain.Failure", PyExc_RuntimeError, nullptr);
  bp::scope().attr("Failure") = bp::object(bp::handle<>(bp::borrowed(failure_type)));
  bp::scope().attr("ASSEMBLY_TOLERANCE") = ppm::ASSEMBLY_TOLERANCE;
  bp::scope().attr("SINGULARITY_TOLERANCE") = ppm::SINGULARITY_TOLERANCE;
  bp::scope().attr("WARM_START_RADIUS") = ppm::WARM_START_RADIUS;
  bp::scope().attr("QUATERNION_TOLERANCE") = ppm::QUATERNION_TOLERANCE;
  bp::scope().attr("MAX_NEWTON_STEPS") = ppm::MAX_NEWTON_STEPS;
  bp::scope().attr("MAX_DAMPED_STEPS") = ppm::MAX_DAMPED_STEPS;
  bp::scope().attr("GIL_RELEASE_WORK") = GIL_RELEASE_WORK;
  bp::dict status;
  for (int s = ppm::OK; s <= ppm::BAD_INPUT; ++s) status[ppm::status_name(s)] = s;
  bp::scope().attr("STATUS") = status;
  bp::scope().attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;

  bp::class_<ChainModel, std::shared_ptr<ChainModel>, boost::noncopyable>(
      "ChainModel", "An open tree plus closures, reduced to independent coordinates (immutable).", bp::no_init)
      .def("__init__", bp::make_constructor(&make_model, bp::default_call_policies(),
                                            (bp::arg("model"), bp::arg("closures"), bp::arg("couplings"),
                                             bp::arg("springs"), bp::arg("independent"), bp::arg("q_reference"),
                                             bp::arg("warm_start"))))
      .def_readonly("nq", &ChainModel::nq)
      .def_readonly("nv", &ChainModel::nv)
      .def_readonly("m", &ChainModel::m)
      .def_readonly("nu", &ChainModel::nu)
      .def_readonly("nx", &ChainModel::nx)
      .def_readonly("nd", &ChainModel::nd)
      .def_readonly("length_scale", &ChainModel::length_scale)
      .def_readonly("constant_subspaces", &ChainModel::constant_subspaces)
      .add_property("independent_v", +[](const ChainModel& c) { return to_list(c.ind_v); })
      .add_property("dependent_v", +[](const ChainModel& c) { return to_list(c.dep_v); })
      .add_property("row_kind", +[](const ChainModel& c) { return to_list(c.row_kind); })
      .add_property("linear_v", +[](const ChainModel& c) {
        bp::list out;
        for (char x : c.linear_v) out.append(bool(x));
        return out;
      })
      .add_property("row_weights", +[](const ChainModel& c) { return vec_list(c.row_w); })
      .add_property("column_weights", +[](const ChainModel& c) { return vec_list(c.col_w); })
      .add_property("x_scale", +[](const ChainModel& c) { return vec_list(c.x_scale); });

  bp::class_<Data, boost::noncopyable>("ChainData", "One evaluator's workspace of a ChainModel (one per thread).",
                                       bp::init<std::shared_ptr<ChainModel>>(bp::arg("model")))
      .def("reset_warm", &reset_warm)
      .def("set_box", &set_box, (bp::arg("lower"), bp::arg("upper")))
      .def("clear_box", &clear_box)
      .def("assemble", &assemble, (bp::arg("x"), bp::arg("guess") = bp::object(), bp::arg("from_guess") = false))
      .def("dynamics", &dynamics, (bp::arg("x"), bp::arg("u"), bp::arg("guess") = bp::object()))
      .def("forward", &forward, (bp::arg("x"), bp::arg("u"), bp::arg("F"), bp::arg("guess") = bp::object()))
      .def("inverse", &inverse, (bp::arg("x"), bp::arg("u"), bp::arg("ud"), bp::arg("guess") = bp::object()))
      .def("derivatives", &derivatives,
           (bp::arg("forward"), bp::arg("x"), bp::arg("u"), bp::arg("w"), bp::arg("guess") = bp::object()),
           "forward: (du'/dx, du'/du, du'/dF) at (x, u, F = w); else (dF/dx, dF/du, dF/du') at (x, u, u' = w).")
      .def("velocity_map", &velocity_map, (bp::arg("x"), bp::arg("guess") = bp::object()))
      .def("full_state", &full_state, (bp::arg("x"), bp::arg("u"), bp::arg("guess") = bp::object()))
      .def("dynamics_from_full_state", &dynamics_from_full_state, (bp::arg("q"), bp::arg("v")))
      .def("solve_constrained", &solve_constrained,
           (bp::arg("x"), bp::arg("u"), bp::arg("F"), bp::arg("guess") = bp::object()))
      .def("rk4_held", &rk4_held,
           (bp::arg("x0"), bp::arg("u0"), bp::arg("F"), bp::arg("guess"), bp::arg("h"), bp::arg("n_steps")))
      .def("closure_terms", &closure_terms, (bp::arg("q"), bp::arg("v") = bp::object()),
           "(phi, K) at full configuration(s) q, with v also the drift k = Kdot v (rows unweighted).")
      .def("closure_gaps", &closure_gaps, (bp::arg("q")))
      .def("close", &close_loops, (bp::arg("q"), bp::arg("columns")),
           "Damped Newton from q on the given velocity columns: (configuration reached, weighted residual [m]).");

  bp::def("held_runs", &held_runs,
          (bp::arg("datas"), bp::arg("x0"), bp::arg("u0"), bp::arg("F"), bp::arg("h"), bp::arg("n_steps"),
           bp::arg("gaps")),
          "Run r on datas[r]: with gaps the largest closure gap of the assembled x0[r], then rk4_held; "
          "(xs, us, gaps or None, first failed run or -1).");
  bp::class_<ppm::PidLaw, std::shared_ptr<ppm::PidLaw>, boost::noncopyable>(
      "PidLaw", "The sampled PID computed-torque law of eq. (18) for n coordinates and a batch of runs (its state: "
      "the integral, the derivative filter, the previous signal).", bp::no_init)
      .def("__init__", bp::make_constructor(&make_law, bp::default_call_policies(),
                                            (bp::arg("n"), bp::arg("period"), bp::arg("kp"), bp::arg("ki"),
                                             bp::arg("kd"), bp::arg("gain_rows"), bp::arg("alpha"),
                                             bp::arg("alpha_per_run"), bp::arg("limit"), bp::arg("anti_windup"),
                                             bp::arg("from_error"), bp::arg("estimate"))))
      .def_readonly("n", &ppm::PidLaw::n)
      .def_readonly("period", &ppm::PidLaw::T)
      .def("check_runs", &ppm::PidLaw::check_runs, (bp::arg("runs")))
      .def("reset", &ppm::PidLaw::reset)
      .def("pre", &law_pre, (bp::arg("q_meas"), bp::arg("q_d"), bp::arg("qd_d"), bp::arg("a_d")),
           "The sample's first half: (e, edot, v_model), each (n_runs, n); the sample is pending.")
      .def("post", &law_post, (bp::arg("M"), bp::arg("C")),
           "The second half: (force, demand, integral used), each (n_runs, n); commit() makes it the state.")
      .def("commit", &ppm::PidLaw::commit)
      .def("demand", &law_demand,
           (bp::arg("M"), bp::arg("C"), bp::arg("a_d"), bp::arg("e"), bp::arg("z"), bp::arg("edot")),
           "Eq. (18) before saturation: M (a_d + Kp e + Ki z + Kd edot) + C.")
      .def("saturate", &law_saturate, (bp::arg("demand")))
      .def("integrate_mask", &law_mask, (bp::arg("demand"), bp::arg("e")),
           "1.0 where the axis integrates, 0.0 where the anti-windup holds its integral.")
      .add_property("integral", &law_integral);

  bp::def("closed_loop", &closed_loop,
          (bp::arg("law"), bp::arg("ctl_data"), bp::arg("plant_datas"), bp::arg("x"), bp::arg("u"),
           bp::arg("profile"), bp::arg("sensing"), bp::arg("steps"), bp::arg("records")),
          "K periods of the sampled eq. (18) loop on the compiled plant(s), records written in place; returns "
          "the number of periods completed. profile (q_d, qd_d, a_d, a_rows), sensing (noise, resolution), "
          "steps (h, substeps, stride, gaps), records (q_rec, v_rec, f_rec, rec0, control records, k0, gap_rec).");
}
