// Compiled hot path of ppm_pin.models.closed_chain.ClosedChainModel on Pinocchio's C++ API.
//
// The same mathematics as ppm_pin/models/closures.py (closure residual phi, Jacobian K, drift
// k = Kdot v; same row order and weighting) and ppm_pin/models/closed_chain.py (warm-started
// Newton with the same predictor, backtracking and tolerances; the weighted least-squares
// dependent solve with the exact smallest singular value; the velocity map S, the drift s, the
// reduced M_u = S^T M S, C_u = S^T (M s + h - tau_p); forward dynamics by constraintDynamics or
// the reduced Cholesky solve; inverse dynamics by rnea; the derivatives of both in the
// independent coordinates, as ClosedChainModel.*_dynamics_derivatives), so that results agree
// with the Python path to rounding. Everything the kernel does not do (damped Newton after a
// failed Newton, singular states, bad quaternions, a non-positive-definite reduced mass matrix)
// returns a status code and the Python path re-runs that one state, raising its typed errors.
//
// C ABI only (loaded with ctypes); every function catches all C++ exceptions.
// Units: SI ([m], [rad], [kg], [N], [N m], [s]).

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/spatial.hpp>

#include <Eigen/Cholesky>
#include <Eigen/SVD>

#include <cmath>
#include <limits>
#include <vector>

namespace pin = pinocchio;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;
typedef Eigen::Matrix<double, 6, Eigen::Dynamic> Matrix6x;
typedef Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> RowMatrix;

enum Status {
  OK = 0,
  NEWTON_FAILED = 1,   // Newton did not close the loops: the Python path tries damped Newton
  SINGULAR = 2,        // rank lost or sigma < SINGULARITY_TOLERANCE
  BAD_INPUT = 3,       // e.g. a root quaternion that is not unit: the Python path raises
  NOT_PD = 4,          // reduced mass matrix not positive definite
  EXCEPTION = 5,       // a C++ exception (message lost): the Python path re-runs the state
  NOT_FINITE = 6,      // the outputs of this state are written but not finite (Python raises)
  OUT_OF_BOX = 7,      // x (or an rk4_held stage) outside the model's input box (Python raises its error)
  UNSUPPORTED = 8,     // a computation this kernel does not do for this model (Python path)
};

static bool finite(const double* a, long n) {
  for (long i = 0; i < n; ++i)
    if (!std::isfinite(a[i])) return false;
  return true;
}

enum ClosureType { POINT = 0, WELD = 1, AXIS = 2 };
enum IndKind { FREE = 0, SCALAR = 1, UNBOUNDED = 2 };

struct Closure {
  int type;
  int start;        // first row
  int joint1, joint2;
  pin::SE3 M1, M2;  // frame placements in their parent joints
  Vector3d axis;    // hinge axis (parent placement frame), axis closures
  Eigen::Matrix<double, 3, 2> U;  // perpendicular basis (parent placement frame)
};

struct Coupling {
  int row, iv, iq, cont, iv_ref, iq_ref, cont_ref;
  double ratio, offset;
};

struct Spring {
  int iv, iq, cont;
  double k, d, ref;
};

struct Reader {
  const int* i;
  const double* d;
  int gi() { return *i++; }
  double gd() { return *d++; }
  pin::SE3 se3() {
    Eigen::Matrix3d R;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R(r, c) = gd();
    Vector3d p;
    for (int r = 0; r < 3; ++r) p[r] = gd();
    return pin::SE3(R, p);
  }
  Vector3d vec3() {
    Vector3d v;
    for (int r = 0; r < 3; ++r) v[r] = gd();
    return v;
  }
};

struct Kernel {
  pin::Model model;
  pin::Data* data = nullptr;
  int nq = 0, nv = 0, m = 0, nu = 0, nx = 0, nd = 0;
  std::vector<Closure> closures;
  std::vector<Coupling> couplings;
  std::vector<Spring> springs;
  std::vector<int> ind_v, dep_v, ind_kind, ind_q, x_scalar, v_scalar;
  VectorXd row_w, col_w, x_scale, v_scale, q_reference;
  bool vector_space = true, warm_start = true, expressible = false;
  double assembly_tol = 1e-13, warm_radius = 0.2, singular_tol = 1e-3, quat_atol = 1e-6;
  int max_newton = 30;
  std::vector<pin::RigidConstraintModel, Eigen::aligned_allocator<pin::RigidConstraintModel>> cms;
  std::vector<pin::RigidConstraintData, Eigen::aligned_allocator<pin::RigidConstraintData>> cds;
  pin::ProximalSettings prox;

  // work
  MatrixXd K, Ss, P, Wa, A, T, MC, Q, R, Rinv;
  VectorXd rj;
  Matrix6x J1, J2;
  VectorXd phi, kd, dv, du, v, tau, wr, qw, tpw, Cuw;
  MatrixXd Mrw;
  struct Bound {
    const double *a = nullptr, *b = nullptr, *c = nullptr, *g = nullptr;
    double *o1 = nullptr, *o2 = nullptr, *o3 = nullptr;
  } bound[7];  // one-state buffers per op (ppk_bind / ppk_bind3 / ppk_one)
  VectorXd box_lo, box_hi;  // the model's input box on x (empty: none): rk4_held, the CPython entry
  VectorXd guess_list;      // the CPython entry's seed when given as a list
  VectorXd batch_q, batch_a, batch_tau, batch_tp, batch_u;  // the batched ppk_<op>s' work (sized in the guard)
  bool force_warm = false;  // warm-start inside rk4_held even when the model does not
  Matrix6x Jj;
  double sigma = 0.0;
  bool P_ok = false, P_fresh = false, predicted = false;
  // warm start
  bool has_warm = false, warm_P_ok = false;
  VectorXd warm_x, warm_q;
  MatrixXd warm_P, warm_K;

  ~Kernel() { delete data; }

  // ------------------------------------------------------------ closure rows
  // World (LOCAL_WORLD_ALIGNED) placement, 6-row Jacobian (linear rows first) of a frame
  // (joint, placement), from data after computeJointJacobians / computeAllTerms.
  void frame_jacobian(int joint, const pin::SE3& M, const pin::SE3& oMf, Matrix6x& J) {
    Jj.setZero();
    pin::getJointJacobian(model, *data, (pin::JointIndex)joint, pin::WORLD, Jj);
    const Vector3d& p = oMf.translation();
    J = Jj;
    for (Index c = 0; c < nv; ++c) {
      Vector3d w = Jj.col(c).tail<3>();
      J.col(c).head<3>() += w.cross(p);  // v_p = v_O + omega x p
    }
    (void)M;
  }

  // Fill K (and phi when with_phi) at data's configuration (q given for couplings).
  void closure_rows(const VectorXd& q, bool with_phi) {
    for (const Closure& c : closures) {
      pin::SE3 o1 = data->oMi[c.joint1] * c.M1, o2 = data->oMi[c.joint2] * c.M2;
      frame_jacobian(c.joint1, c.M1, o1, J1);
      frame_jacobian(c.joint2, c.M2, o2, J2);
      const int r = c.start;
      K.middleRows(r, 3) = J1.topRows<3>() - J2.topRows<3>();
      if (with_phi) phi.segment<3>(r) = o1.translation() - o2.translation();
      if (c.type == WELD) {
        K.middleRows(r + 3, 3) = J1.bottomRows<3>() - J2.bottomRows<3>();
        if (with_phi) {
          Eigen::Matrix3d Rr = o1.rotation() * o2.rotation().transpose();
          phi.segment<3>(r + 3) = pin::log3(Rr);
        }
      } else if (c.type == AXIS) {
        Eigen::Matrix<double, 3, 2> C = o1.rotation() * c.U;
        K.middleRows(r + 3, 2) = C.transpose() * (J1.bottomRows<3>() - J2.bottomRows<3>());
        if (with_phi) {
          Vector3d e1 = o1.rotation() * c.axis, e2 = o2.rotation() * c.axis;
          phi.segment<2>(r + 3) = C.transpose() * e2.cross(e1);
        }
      }
    }
    for (const Coupling& cp : couplings) {
      K.row(cp.row).setZero();
      K(cp.row, cp.iv) += 1.0;
      K(cp.row, cp.iv_ref) -= cp.ratio;
      if (with_phi)
        phi[cp.row] = joint_scalar(q, cp.iq, cp.cont) - cp.ratio * joint_scalar(q, cp.iq_ref, cp.cont_ref) -
                      cp.offset;
    }
  }

  static double joint_scalar(const VectorXd& q, int iq, int cont) {
    return cont ? std::atan2(q[iq + 1], q[iq]) : q[iq];
  }

  // k = Kdot v from data after forwardKinematics(q, v, 0) or computeAllTerms(q, v).
  void drift() {
    for (const Closure& c : closures) {
      Eigen::Matrix<double, 6, 1> a1, a2;
      Vector3d w1, w2;
      frame_classical(c.joint1, c.M1, a1, w1);
      frame_classical(c.joint2, c.M2, a2, w2);
      const int r = c.start;
      kd.segment<3>(r) = a1.head<3>() - a2.head<3>();
      if (c.type == WELD) {
        kd.segment<3>(r + 3) = a1.tail<3>() - a2.tail<3>();
      } else if (c.type == AXIS) {
        pin::SE3 o1 = data->oMi[c.joint1] * c.M1;
        Eigen::Matrix<double, 3, 2> C = o1.rotation() * c.U;
        Vector3d alpha = a1.tail<3>() - a2.tail<3>();
        kd.segment<2>(r + 3) = C.transpose() * (alpha + (w1 - w2).cross(w1));
      }
    }
    for (const Coupling& cp : couplings) kd[cp.row] = 0.0;
  }

  // The spatial acceleration of a joint at zero joint acceleration and without gravity (data->a
  // after forwardKinematics(q, v, 0) or computeAllTerms). After nonLinearEffects (acc_gf) it is
  // data->a_gf with gravity taken out: a_gf[0] = -g propagates as a_gf[i] = a[i] - oMi^-1 g, and
  // a motion without angular part transforms by the rotation alone, so a[i] = a_gf[i] + R_i^T g.
  bool acc_gf = false;
  pin::Motion joint_acceleration(int joint) const {
    if (!acc_gf) return data->a[joint];
    pin::Motion a = data->a_gf[joint];
    a.linear() += data->oMi[joint].rotation().transpose() * model.gravity.linear();
    return a;
  }

  // Classical acceleration (linear) and angular acceleration of a frame, world-aligned, and its
  // angular velocity (as pin.getFrameClassicalAcceleration / getFrameVelocity, LOCAL_WORLD_ALIGNED).
  void frame_classical(int joint, const pin::SE3& M, Eigen::Matrix<double, 6, 1>& acc, Vector3d& w) {
    pin::SE3 oMf = data->oMi[joint] * M;
    pin::Motion vf = M.actInv(data->v[joint]);
    pin::Motion af = M.actInv(joint_acceleration(joint));
    const Eigen::Matrix3d& R = oMf.rotation();
    Vector3d vl = R * vf.linear();
    w = R * vf.angular();
    acc.head<3>() = R * af.linear() + w.cross(vl);
    acc.tail<3>() = R * af.angular();
  }

  // ---------------------------------------------------------------- assembly
  double closure(const VectorXd& q) {
    if (!closures.empty()) pin::computeJointJacobians(model, *data, q);  // couplings need only q
    closure_rows(q, true);
    P_fresh = false;
    return phi.cwiseProduct(row_w).norm();
  }

  // P = -K_D^+ (weighted least squares: K_D^+ = W_c A^+ W_r, A = W_r K_D W_c) and a certified
  // sigma, P_ok false when A lost rank (LAPACK dgelsd's rank rule with rcond = eps: singular
  // values <= eps * s_max are zero).
  //
  // Fast route: A = Q R by classical Gram-Schmidt with reorthogonalisation (CGS2, "twice is
  // enough": Q orthonormal to rounding for cond(A) << 1/eps), A^+ = R^-1 Q^T, and the bound
  // sigma_min(A) = sigma_min(R) >= 1 / ||R^-1||_F. When that bound is >= singular_tol the state is
  // certified non-singular (full rank, and sigma >= singular_tol, the only use of sigma here), and
  // A^+ is the same least-squares operator dgelsd gives, to rounding (~eps cond(A)). Otherwise the
  // exact route: one Eigen JacobiSVD, the exact smallest singular value, as the Python path.
  void dependent_solve() {
    P_fresh = true;
    if (!nd) {
      P_ok = true;
      sigma = std::numeric_limits<double>::infinity();
      return;
    }
    for (int j = 0; j < nd; ++j) A.col(j) = K.col(dep_v[j]);
    A.array() *= Wa.array();
    if (qr_solve()) return;
    Eigen::JacobiSVD<MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const VectorXd& sv = svd.singularValues();
    sigma = sv.size() >= nd ? sv[nd - 1] : 0.0;
    const double eps = std::numeric_limits<double>::epsilon();
    if (!std::isfinite(sigma)) sigma = 0.0;
    if (sv.size() < nd || !(sigma > eps * sv[0]) || !(sigma > 0.0)) {
      P_ok = false;
      return;
    }
    // A^+ = V diag(1/sv) U^T; P = -(W_c,D)(A^+)(W_r)
    P.noalias() = svd.matrixV() * sv.cwiseInverse().asDiagonal() * svd.matrixU().transpose();
    scale_P();
  }

  void scale_P() {
    for (int j = 0; j < nd; ++j) P.row(j) *= -col_w[dep_v[j]];
    P.array().rowwise() *= row_w.transpose().array();
    P_ok = true;
  }

  // The fast route of dependent_solve; false (nothing decided) when the bound does not certify.
  // Plain loops over the column-major arrays: the blocks here are a few rows by a few columns,
  // where Eigen's general (dynamic-size) products and triangular solve cost more in set-up than
  // in arithmetic.
  bool qr_solve() {
    const int mr = static_cast<int>(A.rows());
    Q = A;
    R.setZero();
    double* Qd = Q.data();
    double* rv = rj.data();
    for (int j = 0; j < nd; ++j) {
      double* qj = Qd + static_cast<Index>(j) * mr;
      double norm0 = 0.0;
      for (int r = 0; r < mr; ++r) norm0 += qj[r] * qj[r];
      norm0 = std::sqrt(norm0);
      for (int pass = 0; pass < 2 && j; ++pass) {  // classical Gram-Schmidt, twice
        for (int k = 0; k < j; ++k) {
          const double* qk = Qd + static_cast<Index>(k) * mr;
          double dot = 0.0;
          for (int r = 0; r < mr; ++r) dot += qk[r] * qj[r];
          rv[k] = dot;
        }
        for (int k = 0; k < j; ++k) {
          const double* qk = Qd + static_cast<Index>(k) * mr;
          const double c = rv[k];
          for (int r = 0; r < mr; ++r) qj[r] -= c * qk[r];
          R(k, j) += c;
        }
      }
      double rjj = 0.0;
      for (int r = 0; r < mr; ++r) rjj += qj[r] * qj[r];
      rjj = std::sqrt(rjj);
      if (!(rjj > 1e-8 * norm0) || !(rjj > 0.0)) return false;  // (near) dependent column
      R(j, j) = rjj;
      const double inv = 1.0 / rjj;
      for (int r = 0; r < mr; ++r) qj[r] *= inv;
    }
    // R^-1 by back substitution, column by column (upper triangular), and its Frobenius norm
    Rinv.setZero();
    double fro = 0.0;
    for (int j = 0; j < nd; ++j) {
      Rinv(j, j) = 1.0 / R(j, j);
      fro += Rinv(j, j) * Rinv(j, j);
      for (int i = j - 1; i >= 0; --i) {
        double acc = 0.0;
        for (int k = i + 1; k <= j; ++k) acc += R(i, k) * Rinv(k, j);
        Rinv(i, j) = -acc / R(i, i);
        fro += Rinv(i, j) * Rinv(i, j);
      }
    }
    const double bound = 1.0 / std::sqrt(fro);  // <= sigma_min(R) = sigma_min(A)
    if (!(bound >= singular_tol) || !std::isfinite(bound)) return false;
    sigma = bound;
    // P = R^-1 Q^T (then the weights)
    for (int i = 0; i < nd; ++i)
      for (int r = 0; r < mr; ++r) {
        double acc = 0.0;
        for (int k = i; k < nd; ++k) acc += Rinv(i, k) * Qd[static_cast<Index>(k) * mr + r];
        P(i, r) = acc;
      }
    scale_P();
    return true;
  }

  void integrate(const VectorXd& q, const VectorXd& d, VectorXd& out) {
    if (vector_space)
      out = q + d;
    else
      out = pin::integrate(model, q, d);
  }

  bool newton(VectorXd& q) {
    double r = closure(q);
    VectorXd trial(nq);
    for (int it = 0; it < max_newton; ++it) {
      dependent_solve();
      if (r < assembly_tol) return true;
      if (!P_ok) return false;
      for (int j = 0; j < nd; ++j) {
        double acc = 0.0;
        for (int r = 0; r < m; ++r) acc += P(j, r) * phi[r];
        dv[dep_v[j]] = acc;
      }
      double step = 1.0, r_trial = 0.0;
      bool accepted = false;
      for (int b = 0; b < 8; ++b) {
        integrate(q, step == 1.0 ? dv : VectorXd(step * dv), trial);
        r_trial = closure(trial);
        if (r_trial < r || r_trial < assembly_tol) {
          accepted = true;
          break;
        }
        step *= 0.5;
      }
      if (!accepted) {
        closure(q);
        return false;
      }
      q = trial;
      r = r_trial;
    }
    return r < 10 * assembly_tol;
  }

  int set_x(VectorXd& q, const double* x) {
    int k = 0;
    for (size_t i = 0; i < ind_kind.size(); ++i) {
      const int iq = ind_q[i];
      if (ind_kind[i] == FREE) {
        Eigen::Map<const Eigen::Vector4d> quat(x + k + 3);
        double norm = quat.norm();
        if (!(std::abs(norm - 1.0) <= quat_atol)) return BAD_INPUT;
        for (int r = 0; r < 3; ++r) q[iq + r] = x[k + r];
        q.segment<4>(iq + 3) = quat / norm;
        k += 7;
      } else if (ind_kind[i] == SCALAR) {
        q[iq] = x[k++];
      } else {
        q[iq] = std::cos(x[k]);
        q[iq + 1] = std::sin(x[k]);
        ++k;
      }
    }
    return OK;
  }

  // Newton start (see ClosedChainModel._start); guess: the cold start (nq) or null for
  // q_reference with x set.
  int start(const double* x, const double* guess, bool predict, VectorXd& q) {
    predicted = false;
    if ((warm_start || force_warm) && has_warm) {
      Eigen::Map<const VectorXd> xv(x, nx);
      VectorXd dx = xv - warm_x;
      if ((dx.cwiseProduct(x_scale)).cwiseAbs().maxCoeff() <= warm_radius) {
        q = warm_q;
        int st = set_x(q, x);
        if (st) return st;
        if (predict && warm_P_ok && !x_scalar.empty()) {
          du.setZero();
          for (size_t i = 0; i < x_scalar.size(); ++i) du[v_scalar[i]] = dx[x_scalar[i]];
          VectorXd pd = warm_P * (warm_K * du);
          VectorXd d = VectorXd::Zero(nv);
          for (int j = 0; j < nd; ++j) d[dep_v[j]] = pd[j];
          if ((d.cwiseProduct(v_scale)).cwiseAbs().maxCoeff() <= warm_radius) {
            VectorXd q2(nq);
            integrate(q, d, q2);
            q = q2;
            predicted = true;
          }
        }
        return OK;
      }
    }
    if (guess) {  // the model's own initial_guess(x), evaluated in Python (it sets x itself)
      q = Eigen::Map<const VectorXd>(guess, nq);
      return OK;
    }
    q = q_reference;
    return set_x(q, x);
  }

  int assemble(const double* x, const double* guess, VectorXd& q) {
    int st = start(x, guess, true, q);
    if (st) return st;
    if (!m) {
      closure(q);
      return OK;
    }
    bool ok = newton(q);
    if (!ok && predicted) {
      st = start(x, guess, false, q);
      if (st) return st;
      ok = newton(q);
    }
    if (!ok) return NEWTON_FAILED;
    if (warm_start || force_warm) {
      warm_x = Eigen::Map<const VectorXd>(x, nx);
      warm_q = q;
      warm_P_ok = P_fresh && P_ok;
      if (warm_P_ok) warm_P = P;
      warm_K = K;
      has_warm = true;
    }
    return OK;
  }

  // ------------------------------------------------------------ velocity terms
  int dependent_map() {
    if (!P_fresh) dependent_solve();
    if (!P_ok || sigma < singular_tol) return SINGULAR;
    return OK;
  }

  void fill_S() {
    for (int j = 0; j < nd; ++j)
      for (int i = 0; i < nu; ++i) {
        double s = 0.0;
        for (int r = 0; r < m; ++r) s += P(j, r) * K(r, ind_v[i]);
        Ss(dep_v[j], i) = s;
      }
  }

  void fill_s() {
    for (int j = 0; j < nd; ++j) {
      double acc = 0.0;
      for (int r = 0; r < m; ++r) acc += P(j, r) * kd[r];
      Ss(dep_v[j], nu) = acc;
    }
  }

  // mode 0: v only; 1: forwardKinematics(q, v, 0) + drift; 2: crba + nonLinearEffects + drift
  int state(const double* x, const double* u, const double* guess, int mode, VectorXd& q) {
    int st = assemble(x, guess, q);
    if (st) return st;
    if (m) {
      st = dependent_map();
      if (st) return st;
      fill_S();
    }
    if (!u) return OK;
    v = Ss.leftCols(nu) * Eigen::Map<const VectorXd>(u, nu);
    if (mode == 0) return OK;
    // mode 2: M (crba, whose world convention also gives oMi) and nle (whose pass gives v and the
    // joint accelerations with gravity, a_gf): what the reduced terms and the drift read, ~30 %
    // cheaper than computeAllTerms (which adds the centre of mass, its Jacobian and the energies)
    acc_gf = mode == 2;
    if (mode == 2) {
      pin::crba(model, *data, q, pin::Convention::WORLD);
      pin::nonLinearEffects(model, *data, q, v);
    } else {
      pin::forwardKinematics(model, *data, q, v, VectorXd::Zero(nv));
    }
    if (m) {
      drift();
      fill_s();
    } else {
      Ss.col(nu).setZero();
    }
    return OK;
  }

  void passive(const VectorXd& q, const VectorXd& vel, VectorXd& out) {
    out.setZero();
    for (const Spring& s : springs)
      out[s.iv] = -s.k * (joint_scalar(q, s.iq, s.cont) - s.ref) - s.d * vel[s.iv];
  }

  // (M_u, C_u) with data after crba + nonLinearEffects (or computeAllTerms) at (q, vel) and Ss = [S | s].
  void reduced(const VectorXd& q, const VectorXd& vel, double* Mu, double* Cu) {
    MatrixXd& Mt = data->M;
    Mt.triangularView<Eigen::StrictlyLower>() = Mt.transpose().triangularView<Eigen::StrictlyLower>();
    T.noalias() = Mt * Ss;
    T.col(nu) += data->nle;
    if (!springs.empty()) {
      VectorXd tp(nv);
      passive(q, vel, tp);
      T.col(nu) -= tp;
    }
    MC.noalias() = Ss.transpose() * T;
    Eigen::Map<RowMatrix>(Mu, nu, nu) = MC.topLeftCorner(nu, nu);
    Eigen::Map<VectorXd>(Cu, nu) = MC.col(nu).head(nu);
  }

  // Forward dynamics of one state: u' (nu) under F (nu) at (x, u); a status code (module header).
  int forward_one(const double* xi, const double* ui, const double* Fi_, const double* gi, double* out) {
    if (!finite(xi, nx) || !finite(ui, nu) || !finite(Fi_, nu)) return BAD_INPUT;
    Eigen::Map<const VectorXd> Fi(Fi_, nu);
    // With closures: the reduced system M_u u' = F - C_u (Cholesky of the nu x nu M_u). The
    // assembly has factorised the closure block already (P), so this takes one crba, one
    // nonLinearEffects and small products, where constraintDynamics would redo the kinematics,
    // the constraint Jacobians and a KKT factorisation: the same accelerations to rounding.
    if (m) {
      int st = state(xi, ui, gi, 2, qw);
      if (st) return st;
      kernel_reduced(qw, v, Mrw.data(), Cuw.data());
      Eigen::LLT<MatrixXd> llt(Mrw);
      if (llt.info() != Eigen::Success) return NOT_PD;
      Eigen::Map<VectorXd>(out, nu) = llt.solve(Fi - Cuw);
      return finite(out, nu) ? OK : NOT_FINITE;
    }
    int st = state(xi, ui, gi, 0, qw);
    if (st) return st;
    tau.setZero();
    for (int j = 0; j < nu; ++j) tau[ind_v[j]] = Fi[j];
    if (!springs.empty()) {
      passive(qw, v, tpw);
      tau += tpw;
    }
    pin::aba(model, *data, qw, v, tau);  // an open tree
    for (int j = 0; j < nu; ++j) out[j] = data->ddq[ind_v[j]];
    return finite(out, nu) ? OK : NOT_FINITE;
  }

  bool box_failed = false;
  bool in_box(const VectorXd& xv) {
    if (!box_lo.size()) return true;
    for (int i = 0; i < nx; ++i)
      if (!(xv[i] >= box_lo[i] && xv[i] <= box_hi[i])) {
        box_failed = true;
        return false;
      }
    return true;
  }

  void kernel_reduced(const VectorXd& q, const VectorXd& vel, double* Mu, double* Cu) {
    RowMatrix Mr(nu, nu);
    reduced(q, vel, Mr.data(), Cu);
    Eigen::Map<MatrixXd>(Mu, nu, nu) = Mr;  // symmetric: the layout does not matter
  }

  // RK4 of x' = u, u' = forward(x, u, F) with F held over n steps of h, from (x0, u0); the state
  // after every step into xs (n, nx), us (n, nu). The same arithmetic as ppm_pin.models.integration
  // .rk4_step. Independent coordinates must be a vector space (nx == nu). Assembly warm-starts
  // from the previous stage (the first stage from guess, when given, or the model's start).
  int rk4_held(const double* x0, const double* u0, const double* F, const double* guess, double hstep, long n,
               double* xs, double* us) {
    if (nx != nu) return BAD_INPUT;
    const bool saved = force_warm;
    force_warm = true;
    box_failed = false;
    int st = OK;
    VectorXd x = Eigen::Map<const VectorXd>(x0, nx), uu = Eigen::Map<const VectorXd>(u0, nu);
    VectorXd k1(nu), k2(nu), k3(nu), k4(nu), a1(nu), a2(nu), a3(nu), a4(nu), xt(nx), ut(nu);
    const double* g = guess;
    for (long i = 0; i < n && !st; ++i) {
      if (!in_box(x) || (st = forward_one(x.data(), uu.data(), F, g, a1.data()))) break;
      g = nullptr;
      k1 = uu;
      xt = x + 0.5 * hstep * k1;
      ut = uu + 0.5 * hstep * a1;
      k2 = ut;
      if (!in_box(xt) || (st = forward_one(xt.data(), ut.data(), F, nullptr, a2.data()))) break;
      xt = x + 0.5 * hstep * k2;
      ut = uu + 0.5 * hstep * a2;
      k3 = ut;
      if (!in_box(xt) || (st = forward_one(xt.data(), ut.data(), F, nullptr, a3.data()))) break;
      xt = x + hstep * k3;
      ut = uu + hstep * a3;
      k4 = ut;
      if (!in_box(xt) || (st = forward_one(xt.data(), ut.data(), F, nullptr, a4.data()))) break;
      x = x + (hstep / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      uu = uu + (hstep / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
      Eigen::Map<VectorXd>(xs + i * nx, nx) = x;
      Eigen::Map<VectorXd>(us + i * nu, nu) = uu;
      if (!finite(x.data(), nx) || !finite(uu.data(), nu)) st = NOT_FINITE;
    }
    force_warm = saved;
    if (!warm_start) has_warm = false;
    return st ? st : (box_failed ? OUT_OF_BOX : OK);
  }

  // ------------------------------------------------------------- derivatives
  // Derivatives of the reduced inverse and forward dynamics in the independent coordinates: the
  // same mathematics and conventions as ClosedChainModel._inverse_derivatives_one,
  // ClosureSet.acceleration_derivatives and ClosureSet.force_derivative (closed_chain.py module
  // docstring, *Derivatives*). Configuration derivatives are along the tangent of x (a
  // free-flyer root's 6 in its LOCAL frame, as Pinocchio's q-derivatives).
  std::vector<Matrix6x> dVq, dAq, dAv, dJ;  // per closure frame (2 per closure, parent side first)
  std::vector<Vector3d> fW, fAL;            // frame angular velocity and acceleration (axis rows)
  MatrixXd dVqc, dCqc, dCvc;                // closure velocity/acceleration derivatives (m, nv)
  RowMatrix dtq, dtv;  // Pinocchio's dtau_dq, dtau_dv (row-major) with the springs and dampers
  MatrixXd dMf, dW, dSS, dVd, dAd, dAud;
  RowMatrix dX, dDh;
  VectorXd d_a, d_tau, d_lam, d_tp;
  // forward_derivatives' work
  VectorXd fq, fqdd, fCu;
  RowMatrix fGx, fGu, fMr;
  Eigen::LLT<MatrixXd> fllt;
  bool deriv_sized = false;

  static Eigen::Matrix3d skew(const Vector3d& a) {
    Eigen::Matrix3d S;
    S << 0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0;
    return S;
  }

  void derivative_work() {
    if (deriv_sized) return;
    const size_t nf = 2 * closures.size();
    // zero outside each frame's support columns, which acceleration_derivatives never writes
    dVq.assign(nf, Matrix6x::Zero(6, nv));
    dAq.assign(nf, Matrix6x::Zero(6, nv));
    dAv.assign(nf, Matrix6x::Zero(6, nv));
    dJ.assign(nf, Matrix6x::Zero(6, nv));
    fW.assign(nf, Vector3d::Zero());
    fAL.assign(nf, Vector3d::Zero());
    dVqc = MatrixXd::Zero(m, nv);
    dCqc = MatrixXd::Zero(m, nv);
    dCvc = MatrixXd::Zero(m, nv);
    dMf = MatrixXd::Zero(nv, nv);
    dW = MatrixXd::Zero(nv, 3 * nu);
    dDh = RowMatrix::Zero(nv, nu);
    dSS = MatrixXd::Zero(m, nu);
    dX = RowMatrix::Zero(nu, 3 * nu);
    d_a = VectorXd::Zero(nv);
    d_tau = VectorXd::Zero(nv);
    d_lam = VectorXd::Zero(m);
    d_tp = VectorXd::Zero(nv);
    fq = VectorXd::Zero(nq);
    fqdd = VectorXd::Zero(nu);
    fCu = VectorXd::Zero(nu);
    fGx = fGu = fMr = RowMatrix::Zero(nu, nu);
    force_work();
    deriv_sized = true;
  }

  int frame_joint(size_t f) const { return f % 2 ? closures[f / 2].joint2 : closures[f / 2].joint1; }
  const pin::SE3& frame_placement(size_t f) const { return f % 2 ? closures[f / 2].M2 : closures[f / 2].M1; }

  // (Vq, Cq, Cv) = d(K v)/dq, d(K a + k)/dq, d(K a + k)/dv, each (m, nv), from the world-frame
  // kinematics computeRNEADerivatives(q, v, a) leaves in data (oMi, ov, oa without gravity, J),
  // column by column over each closure frame's support. Column k (world motion X = J_k) of joint
  // i with parent p, in the body b of the frame's joint (world spatial velocity V and
  // acceleration A at the origin, V_0 = A_0 = 0; x the motion cross product):
  //   dV_b/dq_k = X x (V_b - V_p),   dA_b/dv_k = V_i x X + dV_b/dq_k,
  //   dA_b/dq_k = X x (A_b - A_p) - (X x V_p) x (V_b - V_p)
  // (the Jacobi identity on dJ_j/dq_k = X x J_j for every column j of joint i and of its
  // descendants, joint i's own columns included: true when the joint's tangent acts on the right,
  // M(q + dq) = M(q) exp(S dq), as on every joint with a constant motion subspace; Pinocchio's
  // WORLD form, which uses V_i for V_p in the last term, agrees with this on one-DoF joints and
  // on a root, not on a spherical joint below another body). At the frame point p (world
  // position; point velocity v_p = v_b + w x p, classical acceleration a_p = a_b + alpha x p +
  // w x v_p, J_p = X_lin + X_ang x p = dp/dq_k), with (v, w), (a, alpha) the parts of V, A:
  //   dv_p/dq_k = dv_b/dq_k + dw/dq_k x p + w x J_p,
  //   da_p/dq_k = da_b/dq_k + dalpha/dq_k x p + alpha x J_p + dw/dq_k x v_p + w x dv_p/dq_k,
  //   da_p/dv_k = da_b/dv_k + dalpha/dv_k x p + X_ang x v_p + w x J_p.
  // The Python path (ClosureSet.acceleration_derivatives) takes Pinocchio's LOCAL frame
  // derivatives and rotates them: the same to rounding (tests/test_kernel_derivatives.py), here
  // without the per-column frame changes.
  void acceleration_derivatives() {
    for (size_t f = 0; f < dJ.size(); ++f) {
      const int b = frame_joint(f);
      const pin::Motion& Vb = data->ov[b];
      const pin::Motion& Ab = data->oa[b];
      const Vector3d p = data->oMi[b].act(frame_placement(f).translation());
      const Vector3d w = Vb.angular(), al = Ab.angular();
      const Vector3d vp = Vb.linear() + w.cross(p);
      fW[f] = w;
      fAL[f] = al;
      Matrix6x &Jf = dJ[f], &Vq = dVq[f], &Aq = dAq[f], &Av = dAv[f];
      const Vector3d vb = Vb.linear(), ab = Ab.linear();
      for (int k : frame_cols[f]) {
        const int i = col_body[k], par = model.parents[i];
        const Vector3d Xl = data->J.col(k).head<3>(), Xa = data->J.col(k).tail<3>();
        // motion cross products written out: (x_l, x_a) x (y_l, y_a) = (x_a x y_l + x_l x y_a, x_a x y_a)
        Vector3d dVl = vb, dVa = w, dAl = ab, dAa = al;  // V_b - V_p, A_b - A_p
        if (par > 0) {
          dVl -= data->ov[par].linear();
          dVa -= data->ov[par].angular();
          dAl -= data->oa[par].linear();
          dAa -= data->oa[par].angular();
        }
        const Vector3d vql = Xa.cross(dVl) + Xl.cross(dVa), vqa = Xa.cross(dVa);
        Vector3d aql = Xa.cross(dAl) + Xl.cross(dAa), aqa = Xa.cross(dAa);
        if (par > 0) {  // - (X x V_p) x (V_b - V_p)
          const Vector3d &Vpl = data->ov[par].linear(), &Vpa = data->ov[par].angular();
          const Vector3d Yl = Xa.cross(Vpl) + Xl.cross(Vpa), Ya = Xa.cross(Vpa);
          aql -= Ya.cross(dVl) + Yl.cross(dVa);
          aqa -= Ya.cross(dVa);
        }
        const Vector3d &Vil = data->ov[i].linear(), &Via = data->ov[i].angular();
        const Vector3d avl = Via.cross(Xl) + Vil.cross(Xa) + vql, ava = Via.cross(Xa) + vqa;  // V_i x X + vq
        const Vector3d Jp = Xl + Xa.cross(p);
        const Vector3d wJp = w.cross(Jp);
        const Vector3d dvp = vql + vqa.cross(p) + wJp;
        Jf.col(k).head<3>() = Jp;
        Jf.col(k).tail<3>() = Xa;
        Vq.col(k).head<3>() = dvp;
        Vq.col(k).tail<3>() = vqa;
        Aq.col(k).head<3>() = aql + aqa.cross(p) + al.cross(Jp) + vqa.cross(vp) + w.cross(dvp);
        Aq.col(k).tail<3>() = aqa;
        Av.col(k).head<3>() = avl + ava.cross(p) + Xa.cross(vp) + wJp;
        Av.col(k).tail<3>() = ava;
      }
    }
    for (size_t i = 0; i < closures.size(); ++i) {
      const Closure& c = closures[i];
      const size_t f1 = 2 * i, f2 = 2 * i + 1;
      const int r = c.start, width = c.type == WELD ? 6 : 3;
      dVqc.middleRows(r, width) = dVq[f1].topRows(width) - dVq[f2].topRows(width);
      dCqc.middleRows(r, width) = dAq[f1].topRows(width) - dAq[f2].topRows(width);
      dCvc.middleRows(r, width) = dAv[f1].topRows(width) - dAv[f2].topRows(width);
      if (c.type != AXIS) continue;
      const Vector3d &w1 = fW[f1], &w2 = fW[f2];
      const auto J1 = dJ[f1].bottomRows<3>();
      const auto J2 = dJ[f2].bottomRows<3>();
      const Eigen::Matrix<double, 3, 2> C = (data->oMi[c.joint1] * c.M1).rotation() * c.U;
      const Vector3d wr = w1 - w2;
      const Vector3d ya = fAL[f1] - fAL[f2] + wr.cross(w1);
      const Eigen::Matrix3d Swr = skew(wr), Sw1 = skew(w1);
      Eigen::Matrix<double, 3, Eigen::Dynamic> wr_q = dVq[f1].bottomRows<3>() - dVq[f2].bottomRows<3>();
      Eigen::Matrix<double, 3, Eigen::Dynamic> ya_q =
          dAq[f1].bottomRows<3>() - dAq[f2].bottomRows<3>() + Swr * dVq[f1].bottomRows<3>() - Sw1 * wr_q;
      Eigen::Matrix<double, 3, Eigen::Dynamic> ya_v =
          dAv[f1].bottomRows<3>() - dAv[f2].bottomRows<3>() + Swr * J1 - Sw1 * (J1 - J2);
      dVqc.middleRows(r + 3, 2) = C.transpose() * (wr_q + Swr * J1);
      dCqc.middleRows(r + 3, 2) = C.transpose() * (ya_q + skew(ya) * J1);
      dCvc.middleRows(r + 3, 2) = C.transpose() * ya_v;
    }
    // coupling rows are linear in q and v: zero
  }

  // H (nu, nu), H_jl = lam^T d(K S_j)/dq S_l (ClosureSet.force_derivative), as Dh (nv, nu) with
  // H = S^T Dh (inverse_derivatives applies the S^T with the other terms), from the joint
  // Jacobian columns J_c (world frame, data->J at q) without another kinematics pass: K's
  // directional derivative along S_l is its time variation at v = S_l. Every joint here has a
  // motion subspace constant in its own frame (SphericalZYX excepted: the caller sends such a
  // model to the Python path), so dJ_c = V_b(c) x J_c with V_b the world spatial velocity of the
  // body of column c at v = S_l. A frame point p (LOCAL_WORLD_ALIGNED Jacobian columns
  // (J_lin + J_ang x p, J_ang)) moving at pdot: d(J_p,lin) = dJ_lin + dJ_ang x p + J_ang x pdot,
  // d(J_p,ang) = dJ_ang; axis rows C^T (J_1w - J_2w) add -C^T (omega_1 x (J_1w - J_2w)) (dC = [omega_1]_x C).
  std::vector<int> col_body;                  // body (joint index) of each velocity column
  std::vector<std::vector<int>> frame_cols;   // support columns of each closure frame's body
  // (linear, angular) world spatial velocity of each body at v = S_l, column l < nu
  std::vector<Eigen::Matrix<double, 6, Eigen::Dynamic>> body_S;
  bool constant_subspaces = true;

  void force_work() {
    col_body.assign(nv, 0);
    body_S.assign(model.njoints, Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, nu));
    for (int i = 1; i < model.njoints; ++i) {
      const int iv = model.joints[i].idx_v(), n = model.joints[i].nv();
      for (int k = 0; k < n; ++k) col_body[iv + k] = i;
      if (model.joints[i].shortname() == "JointModelSphericalZYX") constant_subspaces = false;
    }
    frame_cols.assign(dJ.size(), std::vector<int>());
    for (size_t f = 0; f < dJ.size(); ++f) {
      for (pin::JointIndex j : model.supports[frame_joint(f)]) {
        if (j == 0) continue;
        const int iv = model.joints[j].idx_v(), n = model.joints[j].nv();
        for (int k = 0; k < n; ++k) frame_cols[f].push_back(iv + k);
      }
    }
  }

  // Each (frame, column) term by scalar triple products (a . (b x c) = b . (c x a)): with lp, lw
  // the closure's point and angular multipliers, p the frame point, J_l, J_a the column's linear
  // and angular parts, (v_c, w_c) the velocity of its body and (v_b, w_b) that of the frame's body
  // at v = S_l (pdot = v_b + w_b x p),
  //   lp . dJl = w_c . (J_l x lp + J_a x (p x lp)) + (v_c - pdot) . (J_a x lp),
  //   lw . dJa = w_c . (J_a x lw)  (weld),  lw . (dJa - w1 x J_a) = (w_c - w1) . (J_a x lw)  (axis);
  // with G = J_l x lp + J_a x (p x lp) (+ J_a x lw for a weld), B = J_a x lp, D = J_a x lw (axis):
  //   Dh(col, l) += +-( (B, G + D) . V_c(l) - (B, p x B) . V_b(l) - D . w_1(l) ),
  // each a 6-vector dotted with the body velocities of all l at once (body_S).
  void force_derivative(const VectorXd& lam) {
    dDh.setZero();
    if (closures.empty()) return;
    const Matrix6x& J = data->J;  // (linear, angular) rows, world frame
    for (int i = 1; i < model.njoints; ++i) {
      Eigen::Matrix<double, 6, Eigen::Dynamic>& Bi = body_S[i];
      Bi = body_S[model.parents[i]];
      const int iv = model.joints[i].idx_v(), n = model.joints[i].nv();
      for (int k = 0; k < n; ++k) {
        const Eigen::Matrix<double, 6, 1> Jk = J.col(iv + k);
        for (int l = 0; l < nu; ++l) {
          const double s = Ss(iv + k, l);
          if (s != 0.0) Bi.col(l) += s * Jk;
        }
      }
    }
    const int n_u = nu;
    for (size_t i = 0; i < closures.size(); ++i) {
      const Closure& c = closures[i];
      const Vector3d lp = lam.segment<3>(c.start);
      Vector3d lw = Vector3d::Zero();
      if (c.type == WELD) lw = lam.segment<3>(c.start + 3);
      if (c.type == AXIS) lw = (data->oMi[c.joint1] * c.M1).rotation() * c.U * lam.segment<2>(c.start + 3);
      const Eigen::Matrix<double, 6, Eigen::Dynamic>& B1 = body_S[c.joint1];
      for (int end = 0; end < 2; ++end) {
        const size_t f = 2 * i + end;
        const double sign = end ? -1.0 : 1.0;
        const int b = frame_joint(f);
        const Eigen::Matrix<double, 6, Eigen::Dynamic>& Bb = body_S[b];
        const Vector3d p = data->oMi[b].act(frame_placement(f).translation());
        const Vector3d pxl = p.cross(lp);
        for (int col : frame_cols[f]) {
          const Vector3d Jl = J.col(col).head<3>(), Ja = J.col(col).tail<3>();
          const Vector3d B = Ja.cross(lp);
          Eigen::Matrix<double, 6, 1> cc, cb;
          cc.head<3>() = sign * B;
          cc.tail<3>() = sign * (Jl.cross(lp) + Ja.cross(pxl));
          cb.head<3>() = -sign * B;
          cb.tail<3>() = -sign * p.cross(B);
          Vector3d D = Vector3d::Zero();
          if (c.type == WELD) cc.tail<3>() += sign * Ja.cross(lw);
          if (c.type == AXIS) {
            D = sign * Ja.cross(lw);
            cc.tail<3>() += D;
          }
          const Eigen::Matrix<double, 6, Eigen::Dynamic>& Bc = body_S[col_body[col]];
          double* __restrict row = dDh.data() + col * n_u;  // row-major
          for (int l = 0; l < n_u; ++l) {
            double h = cc.dot(Bc.col(l)) + cb.dot(Bb.col(l));
            if (c.type == AXIS) h -= D.dot(B1.col(l).tail<3>());
            row[l] += h;
          }
        }
      }
    }
  }

  // The dependent rows of S, Ss(dep_v, 0:nu), packed (nd x nu, column-major) for the loops below,
  // which read through local restrict pointers (so that no store can alias what they read).
  std::vector<double> s_dep;
  void pack_S() {
    s_dep.resize(static_cast<size_t>(nd) * nu);
    for (int i = 0; i < nu; ++i)
      for (int j = 0; j < nd; ++j) s_dep[j + i * nd] = Ss(dep_v[j], i);
  }
  // out (rows x nu, column-major) = A S for A (rows x nv) with A(r, c) at a[r * rs + c * cs]
  void times_S(const double* __restrict a, Index rows, Index rs, Index cs, double* __restrict out) const {
    const int *ind = ind_v.data(), *dep = dep_v.data();
    const double* __restrict sd = s_dep.data();
    const int n_u = nu, n_d = nd;
    for (int i = 0; i < n_u; ++i) {
      double* __restrict o = out + i * rows;
      const double* ai = a + ind[i] * cs;
      const double* si = sd + i * n_d;
      for (Index r = 0; r < rows; ++r) {
        double acc = ai[r * rs];
        for (int j = 0; j < n_d; ++j) acc += si[j] * a[dep[j] * cs + r * rs];
        o[r] = acc;
      }
    }
  }
  void times_S(const MatrixXd& A, double* out) const { times_S(A.data(), A.rows(), 1, A.rows(), out); }
  void times_S(const RowMatrix& A, double* out) const { times_S(A.data(), A.rows(), A.cols(), 1, out); }
  // out (nu x cols, row-major) = S^T W.middleCols(c0, cols)
  void S_transpose_times(Index c0, Index cols, double* __restrict out) const {
    const int *ind = ind_v.data(), *dep = dep_v.data();
    const double* __restrict sd = s_dep.data();
    const int n_u = nu, n_d = nd, n_v = nv;
    for (Index c = 0; c < cols; ++c) {
      const double* __restrict w = dW.data() + (c0 + c) * n_v;
      for (int i = 0; i < n_u; ++i) {
        double acc = w[ind[i]];
        for (int j = 0; j < n_d; ++j) acc += sd[j + i * n_d] * w[dep[j]];
        out[i * cols + c] = acc;
      }
    }
  }

  int inverse_derivatives(const VectorXd& q, const VectorXd& ud, double* Fx, double* Fu, double* Mu) {
    derivative_work();
    if (m && !constant_subspaces) return UNSUPPORTED;
    d_a.noalias() = Ss.leftCols(nu) * ud;
    d_a += Ss.col(nu);
    pin::computeRNEADerivatives(model, *data, q, v, d_a);
    d_tau = data->tau;  // ID = rnea(q, v, a)
    dMf = data->M;      // upper triangle only
    dMf.triangularView<Eigen::StrictlyLower>() = dMf.transpose().triangularView<Eigen::StrictlyLower>();
    if (!springs.empty()) {
      dtq = data->dtau_dq;
      dtv = data->dtau_dv;
      passive(q, v, d_tp);
      d_tau -= d_tp;
      for (const Spring& s : springs) {
        dtq(s.iv, s.iv) += s.k;
        dtv(s.iv, s.iv) += s.d;
      }
    }
    const RowMatrix& Tq = springs.empty() ? data->dtau_dq : dtq;  // dID/dq, dID/dv
    const RowMatrix& Tv = springs.empty() ? data->dtau_dv : dtv;
    pack_S();
    times_S(Tq, dW.data());
    times_S(Tv, dW.data() + nv * nu);
    times_S(dMf, dW.data() + 2 * nv * nu);
    if (m) {
      // computeRNEADerivatives(q, v, d_a) has filled the world-frame kinematics at (q, v, a)
      // that the closure rows' derivatives read (oMi, ov, oa, J)
      acceleration_derivatives();
      times_S(dVqc, dSS.data());  // (m, nu)
      dVd.noalias() = P.lazyProduct(dSS);  // dv_D/dx (nd, nu)
      times_S(dCqc, dSS.data());
      for (int j = 0; j < nd; ++j)
        for (int l = 0; l < nu; ++l) dSS.col(l) += dVd(j, l) * dCvc.col(dep_v[j]);
      dAd.noalias() = P.lazyProduct(dSS);  // da_D/dx
      times_S(dCvc, dSS.data());
      dAud.noalias() = P.lazyProduct(dSS);  // da_D/du
      // closure forces of ID = T F + K^T lam: lam = (K_D^+)^T ID_D = -P^T ID_D
      d_lam.setZero();
      for (int j = 0; j < nd; ++j) d_lam.noalias() -= d_tau[dep_v[j]] * P.row(j).transpose();
      force_derivative(d_lam);
      dW.leftCols(nu) -= dDh;
      const int n_v = nv;
      for (int j = 0; j < nd; ++j) {
        const int c = dep_v[j];
        const double* __restrict tv = Tv.data() + c;  // column c of the row-major dID/dv: stride nv
        const double* __restrict mc = dMf.data() + c * n_v;
        for (int l = 0; l < nu; ++l) {
          const double vx = dVd(j, l), ax = dAd(j, l), au = dAud(j, l);
          double* __restrict wx = dW.data() + l * n_v;
          double* __restrict wu = dW.data() + (nu + l) * n_v;
          for (int r = 0; r < n_v; ++r) {
            wx[r] += tv[r * n_v] * vx + mc[r] * ax;
            wu[r] += mc[r] * au;
          }
        }
      }
    }
    S_transpose_times(0, nu, Fx);
    S_transpose_times(nu, nu, Fu);
    S_transpose_times(2 * nu, nu, Mu);
    return OK;
  }

  // Forward derivatives: u' from the forward dynamics of this state (with closures the reduced
  // Cholesky solve M_u u' = F - C_u, as forward_one: the same accelerations as the Python path's
  // constraintDynamics to rounding; an open tree by aba), then dqdd/dx = -M_u^{-1} dF/dx,
  // dqdd/du = -M_u^{-1} dF/du, dqdd/dF = M_u^{-1} with the same Cholesky factor. Status as the
  // other ops.
  // B (nu x cols, row-major) <- (L L^T)^-1 B with L the factor in fllt: the two triangular
  // solves in plain loops, four columns at a time in registers (independent sums: Eigen's blocked
  // solver costs more in set-up at these sizes, and one column at a time waits on each product)
  VectorXd l_inv;
  void llt_solve(double* __restrict B, Index cols) {
    const MatrixXd& L = fllt.matrixLLT();  // lower triangle
    const double* __restrict l = L.data();
    const int n = nu;
    l_inv.resize(n);
    for (int i = 0; i < n; ++i) l_inv[i] = 1.0 / l[i + i * n];
    // row i of X from rows k of X, k in [k0, k1), through L(i, k) (forward) or L(k, i) (back)
    auto row = [&](int i, int k0, int k1, bool forward) {
      double* bi = B + i * cols;
      const double d = l_inv[i];
      Index c = 0;
      for (; c + 4 <= cols; c += 4) {
        double s0 = bi[c], s1 = bi[c + 1], s2 = bi[c + 2], s3 = bi[c + 3];
        for (int k = k0; k < k1; ++k) {
          const double lk = forward ? l[i + k * n] : l[k + i * n];
          const double* bk = B + k * cols + c;
          s0 -= lk * bk[0];
          s1 -= lk * bk[1];
          s2 -= lk * bk[2];
          s3 -= lk * bk[3];
        }
        bi[c] = s0 * d;
        bi[c + 1] = s1 * d;
        bi[c + 2] = s2 * d;
        bi[c + 3] = s3 * d;
      }
      for (; c < cols; ++c) {
        double s = bi[c];
        for (int k = k0; k < k1; ++k) s -= (forward ? l[i + k * n] : l[k + i * n]) * B[k * cols + c];
        bi[c] = s * d;
      }
    };
    for (int i = 0; i < n; ++i) row(i, 0, i, true);           // L Y = B
    for (int i = n - 1; i >= 0; --i) row(i, i + 1, n, false);  // L^T X = Y
  }

  int forward_derivatives(const double* x, const double* u, const double* F, const double* guess,
                          double* Qx, double* Qu, double* QF) {
    derivative_work();
    Eigen::Map<const VectorXd> Fi(F, nu);
    VectorXd &q = fq, &qdd = fqdd;
    if (m) {
      int st = state(x, u, guess, 2, q);  // crba + nle, S and s (kept for the derivatives)
      if (st) return st;
      reduced(q, v, fMr.data(), fCu.data());
      fllt.compute(fMr);
      if (fllt.info() != Eigen::Success) return NOT_PD;
      qdd = Fi - fCu;
      llt_solve(qdd.data(), 1);
    } else {
      int st = state(x, u, guess, 1, q);
      if (st) return st;
      d_tau.setZero();
      for (int j = 0; j < nu; ++j) d_tau[ind_v[j]] = Fi[j];
      if (!springs.empty()) {
        passive(q, v, d_tp);
        d_tau += d_tp;
      }
      const VectorXd& ddq = pin::aba(model, *data, q, v, d_tau);
      for (int j = 0; j < nu; ++j) qdd[j] = ddq[ind_v[j]];
    }
    if (!qdd.allFinite()) {  // written as NaN: the caller raises with the state's context
      const double nan = std::numeric_limits<double>::quiet_NaN();
      for (double* out : {Qx, Qu, QF}) Eigen::Map<RowMatrix>(out, nu, nu).setConstant(nan);
      return NOT_FINITE;
    }
    int st = inverse_derivatives(q, qdd, fGx.data(), fGu.data(), fMr.data());
    if (st) return st;
    if (!m) {
      fllt.compute(fMr);
      if (fllt.info() != Eigen::Success) return NOT_PD;
    }
    dX.leftCols(nu) = fGx;
    dX.middleCols(nu, nu) = fGu;
    dX.rightCols(nu).setIdentity();
    llt_solve(dX.data(), 3 * nu);  // dX row-major
    Eigen::Map<RowMatrix>(Qx, nu, nu) = -dX.leftCols(nu);
    Eigen::Map<RowMatrix>(Qu, nu, nu) = -dX.middleCols(nu, nu);
    Eigen::Map<RowMatrix>(QF, nu, nu) = dX.rightCols(nu);
    return OK;
  }
};

static void read_spec(Kernel& kn, const int* ints, const double* reals) {
  Reader rd{ints, reals};
  pin::Model& model = kn.model;
  Vector3d g = rd.vec3();
  model.gravity = pin::Motion(g, Vector3d::Zero());
  const int njoints = rd.gi();  // excluding the universe
  for (int j = 0; j < njoints; ++j) {
    const int type = rd.gi();
    const int parent = rd.gi();
    pin::SE3 placement = rd.se3();
    Vector3d axis = rd.vec3();
    double mass = rd.gd();
    Vector3d lever = rd.vec3();
    Eigen::Matrix3d I;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) I(r, c) = rd.gd();
    pin::JointIndex id = 0;
    const std::string name = "j" + std::to_string(j + 1);
    switch (type) {
      case 0: id = model.addJoint(parent, pin::JointModelRX(), placement, name); break;
      case 1: id = model.addJoint(parent, pin::JointModelRY(), placement, name); break;
      case 2: id = model.addJoint(parent, pin::JointModelRZ(), placement, name); break;
      case 3: id = model.addJoint(parent, pin::JointModelRUBX(), placement, name); break;
      case 4: id = model.addJoint(parent, pin::JointModelRUBY(), placement, name); break;
      case 5: id = model.addJoint(parent, pin::JointModelRUBZ(), placement, name); break;
      case 6: id = model.addJoint(parent, pin::JointModelPX(), placement, name); break;
      case 7: id = model.addJoint(parent, pin::JointModelPY(), placement, name); break;
      case 8: id = model.addJoint(parent, pin::JointModelPZ(), placement, name); break;
      case 9: id = model.addJoint(parent, pin::JointModelRevoluteUnaligned(axis), placement, name); break;
      case 10:
        id = model.addJoint(parent, pin::JointModelRevoluteUnboundedUnaligned(axis), placement, name);
        break;
      case 11: id = model.addJoint(parent, pin::JointModelPrismaticUnaligned(axis), placement, name); break;
      case 12: id = model.addJoint(parent, pin::JointModelFreeFlyer(), placement, name); break;
      case 13: id = model.addJoint(parent, pin::JointModelSpherical(), placement, name); break;
      case 14: id = model.addJoint(parent, pin::JointModelSphericalZYX(), placement, name); break;
      case 15: id = model.addJoint(parent, pin::JointModelPlanar(), placement, name); break;
      case 16: id = model.addJoint(parent, pin::JointModelTranslation(), placement, name); break;
      default: throw std::runtime_error("unsupported joint type");
    }
    model.appendBodyToJoint(id, pin::Inertia(mass, lever, pin::Symmetric3(I)), pin::SE3::Identity());
  }
  kn.nq = model.nq;
  kn.nv = model.nv;
  for (int i = 0; i < model.nv; ++i) model.armature[i] = rd.gd();
  kn.data = new pin::Data(model);
  const int nv = kn.nv;
  // closures
  kn.m = rd.gi();
  const int nc = rd.gi();
  for (int i = 0; i < nc; ++i) {
    Closure c;
    c.type = rd.gi();
    c.start = rd.gi();
    c.joint1 = rd.gi();
    c.M1 = rd.se3();
    c.joint2 = rd.gi();
    c.M2 = rd.se3();
    c.axis = rd.vec3();
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 2; ++k) c.U(r, k) = rd.gd();
    kn.closures.push_back(c);
  }
  const int ncp = rd.gi();
  for (int i = 0; i < ncp; ++i) {
    Coupling cp;
    cp.row = rd.gi();
    cp.iv = rd.gi();
    cp.iq = rd.gi();
    cp.cont = rd.gi();
    cp.iv_ref = rd.gi();
    cp.iq_ref = rd.gi();
    cp.cont_ref = rd.gi();
    cp.ratio = rd.gd();
    cp.offset = rd.gd();
    kn.couplings.push_back(cp);
  }
  const int nsp = rd.gi();
  for (int i = 0; i < nsp; ++i) {
    Spring s;
    s.iv = rd.gi();
    s.iq = rd.gi();
    s.cont = rd.gi();
    s.k = rd.gd();
    s.d = rd.gd();
    s.ref = rd.gd();
    kn.springs.push_back(s);
  }
  // independent / dependent coordinates
  kn.nu = rd.gi();
  for (int i = 0; i < kn.nu; ++i) kn.ind_v.push_back(rd.gi());
  kn.nd = rd.gi();
  for (int i = 0; i < kn.nd; ++i) kn.dep_v.push_back(rd.gi());
  const int nind = rd.gi();
  for (int i = 0; i < nind; ++i) {
    kn.ind_kind.push_back(rd.gi());
    kn.ind_q.push_back(rd.gi());
  }
  kn.nx = rd.gi();
  const int nxs = rd.gi();
  for (int i = 0; i < nxs; ++i) {
    kn.x_scalar.push_back(rd.gi());
    kn.v_scalar.push_back(rd.gi());
  }
  kn.vector_space = rd.gi() != 0;
  kn.warm_start = rd.gi() != 0;
  kn.expressible = rd.gi() != 0;
  kn.max_newton = rd.gi();
  const int prox_iter = rd.gi();
  kn.row_w.resize(kn.m);
  for (int i = 0; i < kn.m; ++i) kn.row_w[i] = rd.gd();
  kn.col_w.resize(nv);
  for (int i = 0; i < nv; ++i) kn.col_w[i] = rd.gd();
  kn.x_scale.resize(kn.nx);
  for (int i = 0; i < kn.nx; ++i) kn.x_scale[i] = rd.gd();
  kn.v_scale.resize(nv);
  for (int i = 0; i < nv; ++i) kn.v_scale[i] = rd.gd();
  kn.q_reference.resize(kn.nq);
  for (int i = 0; i < kn.nq; ++i) kn.q_reference[i] = rd.gd();
  kn.assembly_tol = rd.gd();
  kn.warm_radius = rd.gd();
  kn.singular_tol = rd.gd();
  kn.quat_atol = rd.gd();
  const double prox_abs = rd.gd(), prox_rel = rd.gd(), prox_mu = rd.gd();
  kn.prox = pin::ProximalSettings(prox_abs, prox_rel, prox_mu, prox_iter);
  if (kn.expressible) {
    for (const Closure& c : kn.closures) {
      kn.cms.push_back(pin::RigidConstraintModel(c.type == POINT ? pin::CONTACT_3D : pin::CONTACT_6D, kn.model,
                                                 (pin::JointIndex)c.joint1, c.M1, (pin::JointIndex)c.joint2,
                                                 c.M2, pin::LOCAL));
      kn.cds.push_back(pin::RigidConstraintData(kn.cms.back()));
    }
    if (!kn.cms.empty()) pin::initConstraintDynamics(kn.model, *kn.data, kn.cms, kn.cds);
  }
  // work arrays
  const int m = kn.m, nd = kn.nd, nu = kn.nu;
  kn.K = MatrixXd::Zero(m, nv);
  kn.phi = VectorXd::Zero(m);
  kn.kd = VectorXd::Zero(m);
  kn.A = MatrixXd::Zero(m, nd);
  kn.Wa = MatrixXd(m, nd);
  for (int r = 0; r < m; ++r)
    for (int j = 0; j < nd; ++j) kn.Wa(r, j) = kn.row_w[r] * kn.col_w[kn.dep_v[j]];
  kn.P = MatrixXd::Zero(nd, m);
  kn.Q = MatrixXd::Zero(m, nd);
  kn.R = MatrixXd::Zero(nd, nd);
  kn.Rinv = MatrixXd::Zero(nd, nd);
  kn.rj = VectorXd::Zero(nd);
  kn.Ss = MatrixXd::Zero(nv, nu + 1);
  for (int i = 0; i < nu; ++i) kn.Ss(kn.ind_v[i], i) = 1.0;
  kn.dv = VectorXd::Zero(nv);
  kn.du = VectorXd::Zero(nv);
  kn.v = VectorXd::Zero(nv);
  kn.tau = VectorXd::Zero(nv);
  kn.qw = VectorXd::Zero(kn.nq);
  kn.tpw = VectorXd::Zero(nv);
  kn.Cuw = VectorXd::Zero(nu);
  kn.Mrw = MatrixXd::Zero(nu, nu);
  kn.Jj = Matrix6x::Zero(6, nv);
  kn.J1 = Matrix6x::Zero(6, nv);
  kn.J2 = Matrix6x::Zero(6, nv);
}

#define GUARD_BEGIN try {
#define GUARD_END \
  }               \
  catch (...) { return EXCEPTION; }

// The batch protocol of every batched ppk_<op>: state i by one(i), which returns a status; the
// loop stops at the first state that is not OK (its code in *status) or at a C++ exception
// (EXCEPTION). Returns the number of states done; the caller re-runs the next one on its Python
// path, which raises the typed error or finishes it.
template <typename One>
static long run_batch(long n, int* status, One&& one) {
  *status = OK;
  long i = 0;
  try {
    for (; i < n; ++i) {
      const int st = one(i);
      if (st) {
        *status = st;
        return i;
      }
    }
  } catch (...) {
    *status = EXCEPTION;
  }
  return i;
}

extern "C" {

int ppk_abi_version() { return 5; }

void* ppk_create(const int* ints, const double* reals) {
  Kernel* kn = new Kernel();
  try {
    read_spec(*kn, ints, reals);
  } catch (...) {
    delete kn;
    return nullptr;
  }
  return kn;
}

void ppk_destroy(void* h) { delete static_cast<Kernel*>(h); }

// Self-check: M (full), nle, K, phi at (q, v).
int ppk_check(void* h, const double* q, const double* v, double* M, double* nle, double* K, double* phi) {
  GUARD_BEGIN
  Kernel& kn = *static_cast<Kernel*>(h);
  VectorXd qv = Eigen::Map<const VectorXd>(q, kn.nq), vv = Eigen::Map<const VectorXd>(v, kn.nv);
  pin::computeAllTerms(kn.model, *kn.data, qv, vv);
  MatrixXd& Mt = kn.data->M;
  Mt.triangularView<Eigen::StrictlyLower>() = Mt.transpose().triangularView<Eigen::StrictlyLower>();
  Eigen::Map<RowMatrix>(M, kn.nv, kn.nv) = Mt;
  Eigen::Map<VectorXd>(nle, kn.nv) = kn.data->nle;
  pin::computeJointJacobians(kn.model, *kn.data, qv);
  kn.closure_rows(qv, true);
  kn.P_fresh = false;
  Eigen::Map<RowMatrix>(K, kn.m, kn.nv) = kn.K;
  Eigen::Map<VectorXd>(phi, kn.m) = kn.phi;
  return OK;
  GUARD_END
}

void ppk_reset_warm(void* h) { static_cast<Kernel*>(h)->has_warm = false; }

// Warm state out: returns 0 when there is none, else 1 (P valid) or 2 (P not valid).
int ppk_get_warm(void* h, double* x, double* q, double* P, double* K) {
  Kernel& kn = *static_cast<Kernel*>(h);
  if (!kn.has_warm) return 0;
  Eigen::Map<VectorXd>(x, kn.nx) = kn.warm_x;
  Eigen::Map<VectorXd>(q, kn.nq) = kn.warm_q;
  if (kn.warm_P_ok) Eigen::Map<RowMatrix>(P, kn.nd, kn.m) = kn.warm_P;
  Eigen::Map<RowMatrix>(K, kn.m, kn.nv) = kn.warm_K;
  return kn.warm_P_ok ? 1 : 2;
}

void ppk_set_warm(void* h, const double* x, const double* q, const double* P, const double* K) {
  Kernel& kn = *static_cast<Kernel*>(h);
  kn.warm_x = Eigen::Map<const VectorXd>(x, kn.nx);
  kn.warm_q = Eigen::Map<const VectorXd>(q, kn.nq);
  kn.warm_P_ok = P != nullptr;
  if (P) kn.warm_P = Eigen::Map<const RowMatrix>(P, kn.nd, kn.m);
  kn.warm_K = Eigen::Map<const RowMatrix>(K, kn.m, kn.nv);
  kn.has_warm = true;
}

// Batches: n states, row-major inputs; guesses (n, nq) or null. Returns the number of states done;
// on a state that needs the Python path, *status holds its code and the loop stops there.
long ppk_assemble(void* h, long n, const double* x, const double* guess, double* q_out, int* status) {
  Kernel& kn = *static_cast<Kernel*>(h);
  return run_batch(n, status, [&](long i) -> int {
    VectorXd& q = kn.batch_q;
    q.resize(kn.nq);
    if (!finite(x + i * kn.nx, kn.nx)) return BAD_INPUT;
    int st = kn.assemble(x + i * kn.nx, guess ? guess + i * kn.nq : nullptr, q);
    if (st) return st;
    Eigen::Map<VectorXd>(q_out + i * kn.nq, kn.nq) = q;
    return finite(q_out + i * kn.nq, kn.nq) ? OK : NOT_FINITE;
  });
}

long ppk_dynamics(void* h, long n, const double* x, const double* u, const double* guess, double* M, double* C,
                  int* status) {
  Kernel& kn = *static_cast<Kernel*>(h);
  const int nu = kn.nu, nn = kn.nu * kn.nu;
  return run_batch(n, status, [&](long i) -> int {
    VectorXd& q = kn.batch_q;
    q.resize(kn.nq);
    if (!finite(x + i * kn.nx, kn.nx) || !finite(u + i * nu, nu)) return BAD_INPUT;
    int st = kn.state(x + i * kn.nx, u + i * nu, guess ? guess + i * kn.nq : nullptr, 2, q);
    if (st) return st;
    kn.reduced(q, kn.v, M + i * nn, C + i * nu);
    return finite(M + i * nn, nn) && finite(C + i * nu, nu) ? OK : NOT_FINITE;
  });
}

int ppk_dynamics_full(void* h, const double* q, const double* v, double* M, double* C) {
  GUARD_BEGIN
  Kernel& kn = *static_cast<Kernel*>(h);
  VectorXd qv = Eigen::Map<const VectorXd>(q, kn.nq);
  kn.v = Eigen::Map<const VectorXd>(v, kn.nv);
  pin::computeAllTerms(kn.model, *kn.data, qv, kn.v);
  kn.acc_gf = false;
  if (kn.m) {
    kn.closure_rows(qv, false);
    kn.P_fresh = false;
    int st = kn.dependent_map();
    if (st) return st;
    kn.fill_S();
    kn.drift();
    kn.fill_s();
  }
  kn.reduced(qv, kn.v, M, C);
  if (!finite(M, kn.nu * kn.nu) || !finite(C, kn.nu)) return NOT_FINITE;
  return OK;
  GUARD_END
}

long ppk_forward(void* h, long n, const double* x, const double* u, const double* F, const double* guess,
                 double* qdd, int* status) {
  Kernel& kn = *static_cast<Kernel*>(h);
  const int nu = kn.nu;
  return run_batch(n, status, [&](long i) -> int {
    return kn.forward_one(x + i * kn.nx, u + i * nu, F + i * nu, guess ? guess + i * kn.nq : nullptr, qdd + i * nu);
  });
}

long ppk_inverse(void* h, long n, const double* x, const double* u, const double* ud, const double* guess,
                 double* F, int* status) {
  Kernel& kn = *static_cast<Kernel*>(h);
  const int nu = kn.nu, nv = kn.nv;
  return run_batch(n, status, [&](long i) -> int {
    VectorXd &q = kn.batch_q, &tp = kn.batch_tp, &a = kn.batch_a, &tau = kn.batch_tau;
    q.resize(kn.nq);
    tp.resize(nv);
    a.resize(nv);
    if (!finite(x + i * kn.nx, kn.nx) || !finite(u + i * nu, nu) || !finite(ud + i * nu, nu)) return BAD_INPUT;
    int st = kn.state(x + i * kn.nx, u + i * nu, guess ? guess + i * kn.nq : nullptr, 1, q);
    if (st) return st;
    a.noalias() = kn.Ss.leftCols(nu) * Eigen::Map<const VectorXd>(ud + i * nu, nu);
    a += kn.Ss.col(nu);
    tau = pin::rnea(kn.model, *kn.data, q, kn.v, a);
    if (!kn.springs.empty()) {
      kn.passive(q, kn.v, tp);
      tau -= tp;
    }
    Eigen::Map<VectorXd>(F + i * nu, nu) = kn.Ss.leftCols(nu).transpose() * tau;
    return finite(F + i * nu, nu) ? OK : NOT_FINITE;
  });
}

// Derivatives (closed_chain.py, *Derivatives*): n states, row-major; outputs (n, nu, nu) each.
// Inverse: (dF/dx, dF/du, dF/du' = M_u) at (x, u, u'); forward: (du'/dx, du'/du, du'/dF = M_u^-1)
// at (x, u, F). Same status protocol as ppk_forward / ppk_inverse.
long ppk_inverse_derivatives(void* h, long n, const double* x, const double* u, const double* ud,
                             const double* guess, double* Fx, double* Fu, double* Fud, int* status) {
  Kernel& kn = *static_cast<Kernel*>(h);
  const int nu = kn.nu, nn = kn.nu * kn.nu;
  return run_batch(n, status, [&](long i) -> int {
    VectorXd &q = kn.batch_q, &udi = kn.batch_u;
    q.resize(kn.nq);
    if (!finite(x + i * kn.nx, kn.nx) || !finite(u + i * nu, nu) || !finite(ud + i * nu, nu)) return BAD_INPUT;
    int st = kn.state(x + i * kn.nx, u + i * nu, guess ? guess + i * kn.nq : nullptr, 1, q);
    if (st) return st;
    udi = Eigen::Map<const VectorXd>(ud + i * nu, nu);
    st = kn.inverse_derivatives(q, udi, Fx + i * nn, Fu + i * nn, Fud + i * nn);
    if (st) return st;
    return finite(Fx + i * nn, nn) && finite(Fu + i * nn, nn) && finite(Fud + i * nn, nn) ? OK : NOT_FINITE;
  });
}

long ppk_forward_derivatives(void* h, long n, const double* x, const double* u, const double* F,
                             const double* guess, double* Qx, double* Qu, double* QF, int* status) {
  Kernel& kn = *static_cast<Kernel*>(h);
  const int nu = kn.nu, nn = kn.nu * kn.nu;
  return run_batch(n, status, [&](long i) -> int {
    if (!finite(x + i * kn.nx, kn.nx) || !finite(u + i * nu, nu) || !finite(F + i * nu, nu)) return BAD_INPUT;
    int st = kn.forward_derivatives(x + i * kn.nx, u + i * nu, F + i * nu, guess ? guess + i * kn.nq : nullptr,
                                    Qx + i * nn, Qu + i * nn, QF + i * nn);
    if (st) return st;
    return finite(Qx + i * nn, nn) && finite(Qu + i * nn, nn) && finite(QF + i * nn, nn) ? OK : NOT_FINITE;
  });
}

// One state of op (0 assemble, 1 dynamics, 2 forward, 3 inverse, 4 full-state dynamics, 5 forward
// and 6 inverse derivatives) on the buffers bound by ppk_bind (and ppk_bind3: the derivatives'
// third output); flags bit 3: use the bound guess. Returns the state's status.
void ppk_bind(void* h, int op, const double* a, const double* b, const double* c, const double* g, double* o1,
              double* o2) {
  Kernel& kn = *static_cast<Kernel*>(h);
  kn.bound[op] = Kernel::Bound{a, b, c, g, o1, o2, nullptr};
}

void ppk_bind3(void* h, int op, double* o3) { static_cast<Kernel*>(h)->bound[op].o3 = o3; }

int ppk_one(void* h, int flags) {
  Kernel& kn = *static_cast<Kernel*>(h);
  const int op = flags & 7;
  const Kernel::Bound& bd = kn.bound[op];
  const double* g = (flags & 8) ? bd.g : nullptr;
  int status = OK;
  long done = 0;
  switch (op) {
    case 0: done = ppk_assemble(h, 1, bd.a, g, bd.o1, &status); break;
    case 1: done = ppk_dynamics(h, 1, bd.a, bd.b, g, bd.o1, bd.o2, &status); break;
    case 2: done = ppk_forward(h, 1, bd.a, bd.b, bd.c, g, bd.o1, &status); break;
    case 3: done = ppk_inverse(h, 1, bd.a, bd.b, bd.c, g, bd.o1, &status); break;
    case 4: return ppk_dynamics_full(h, bd.a, bd.b, bd.o1, bd.o2);
    case 5: done = ppk_forward_derivatives(h, 1, bd.a, bd.b, bd.c, g, bd.o1, bd.o2, bd.o3, &status); break;
    case 6: done = ppk_inverse_derivatives(h, 1, bd.a, bd.b, bd.c, g, bd.o1, bd.o2, bd.o3, &status); break;
    default: return EXCEPTION;
  }
  return done == 1 ? OK : (status ? status : EXCEPTION);
}

// The model's input box on x (lower, upper: nx each), or none (null): rk4_held stops a run whose
// stage leaves it; the CPython entry refuses a state outside it (OUT_OF_BOX).
void ppk_set_box(void* h, const double* lo, const double* hi) {
  Kernel& kn = *static_cast<Kernel*>(h);
  if (!lo) {
    kn.box_lo.resize(0);
    kn.box_hi.resize(0);
    return;
  }
  kn.box_lo = Eigen::Map<const VectorXd>(lo, kn.nx);
  kn.box_hi = Eigen::Map<const VectorXd>(hi, kn.nx);
}

// RK4 with the force held (Kernel::rk4_held) for n_runs runs of n steps each: x0 (n_runs, nx),
// u0, F (n_runs, nu), guess (n_runs, nq) or null; xs (n_runs, n, nx), us (n_runs, n, nu).
// Returns the number of runs done; *status holds the code of the run that stopped.
long ppk_rk4_held(void* h, long n_runs, const double* x0, const double* u0, const double* F, const double* guess,
                  double hstep, long n, double* xs, double* us, int* status) {
  Kernel& kn = *static_cast<Kernel*>(h);
  return run_batch(n_runs, status, [&](long r) -> int {
    return kn.rk4_held(x0 + r * kn.nx, u0 + r * kn.nu, F + r * kn.nu, guess ? guess + r * kn.nq : nullptr, hstep, n,
                       xs + r * n * kn.nx, us + r * n * kn.nu);
  });
}

}  // extern "C"

#ifdef PPK_PYTHON_EXTENSION
// ------------------------------------------------------------------------------------------
// The same library is also a CPython extension module (built when Python's and numpy's headers
// are found): one-state calls that take the numpy arrays themselves, so a call from Python costs
// no ctypes conversions and no buffer copies. one(handle, op, a, b, c, guess) with op 0-6 as
// ppk_one (4: a = q (nq,), b = v (nv,), c and guess None); a, b, c float64 C-contiguous arrays of shapes (k,) each, or (1, k) each (unused ones
// None), guess None, (nq,) or a list of nq floats. Returns None when the arrays are not exactly
// that (the caller takes its general route), (OUT_OF_BOX,) when a box is set (ppk_set_box) and x is
// outside it, else (status, out1[, out2]) with new arrays shaped like the inputs' batch.
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

static const double* ext_vec(PyObject* o, npy_intp k, int nd) {
  if (!PyArray_CheckExact(o)) return nullptr;
  PyArrayObject* a = reinterpret_cast<PyArrayObject*>(o);
  if (PyArray_TYPE(a) != NPY_DOUBLE || PyArray_NDIM(a) != nd || !PyArray_IS_C_CONTIGUOUS(a)) return nullptr;
  const npy_intp* d = PyArray_DIMS(a);
  if (nd == 1 ? d[0] != k : (d[0] != 1 || d[1] != k)) return nullptr;
  return static_cast<const double*>(PyArray_DATA(a));
}

// A seed given as None, an (nq,) array or a list of nq floats (as one()); false: not one of those.
static bool ext_seed(PyObject* o, Kernel& kn, const double*& guess) {
  guess = nullptr;
  if (o == Py_None) return true;
  if ((guess = ext_vec(o, kn.nq, 1))) return true;
  if (!PyList_CheckExact(o) || PyList_GET_SIZE(o) != kn.nq) return false;
  kn.guess_list.resize(kn.nq);
  for (Py_ssize_t i = 0; i < kn.nq; ++i) {
    PyObject* item = PyList_GET_ITEM(o, i);
    if (!PyFloat_CheckExact(item)) return false;
    kn.guess_list[i] = PyFloat_AS_DOUBLE(item);
  }
  guess = kn.guess_list.data();
  return true;
}

static PyObject* ext_one(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 6) {
    PyErr_SetString(PyExc_TypeError, "one(handle, op, a, b, c, guess)");
    return nullptr;
  }
  void* h = PyLong_AsVoidPtr(args[0]);
  const long op = PyLong_AsLong(args[1]);
  if (PyErr_Occurred()) return nullptr;
  if (!h || op < 0 || op > 6) Py_RETURN_NONE;
  Kernel& kn = *static_cast<Kernel*>(h);
  if (op == 4) {  // full-state dynamics: q (nq,), v (nv,) -> M (nu, nu), C (nu,)
    const double* q = ext_vec(args[2], kn.nq, 1);
    const double* vv = ext_vec(args[3], kn.nv, 1);
    if (!q || !vv || args[4] != Py_None || args[5] != Py_None) Py_RETURN_NONE;
    npy_intp dm[2] = {kn.nu, kn.nu};
    PyObject* oM = PyArray_SimpleNew(2, dm, NPY_DOUBLE);
    PyObject* oC = oM ? PyArray_SimpleNew(1, dm, NPY_DOUBLE) : nullptr;
    if (!oC) {
      Py_XDECREF(oM);
      return nullptr;
    }
    const int status = ppk_dynamics_full(h, q, vv, static_cast<double*>(PyArray_DATA((PyArrayObject*)oM)),
                                         static_cast<double*>(PyArray_DATA((PyArrayObject*)oC)));
    PyObject* st = PyLong_FromLong(status);
    PyObject* out = PyTuple_Pack(3, st, oM, oC);
    Py_DECREF(st);
    Py_DECREF(oM);
    Py_DECREF(oC);
    return out;
  }
  if (!PyArray_CheckExact(args[2])) Py_RETURN_NONE;
  const int nd = PyArray_NDIM(reinterpret_cast<PyArrayObject*>(args[2]));
  if (nd != 1 && nd != 2) Py_RETURN_NONE;
  const npy_intp sizes[3] = {kn.nx, op == 0 ? 0 : kn.nu, op >= 2 ? kn.nu : 0};
  const int n_in = op == 0 ? 1 : (op == 1 ? 2 : 3);
  const double* in[3] = {nullptr, nullptr, nullptr};
  for (int i = 0; i < n_in; ++i)
    if (!(in[i] = ext_vec(args[2 + i], sizes[i], nd))) Py_RETURN_NONE;
  for (int i = n_in; i < 3; ++i)
    if (args[2 + i] != Py_None) Py_RETURN_NONE;
  const double* guess = nullptr;  // None, (nq,), or a list of nq floats (a closed-form seed)
  if (!ext_seed(args[5], kn, guess)) Py_RETURN_NONE;
  // the model's input box on x (ppk_set_box), when set: a state outside is not evaluated
  // (status OUT_OF_BOX; the caller's Python path raises the model's own error)
  if (kn.box_lo.size()) {
    for (int i = 0; i < kn.nx; ++i)
      if (!(in[0][i] >= kn.box_lo[i] && in[0][i] <= kn.box_hi[i])) {
        PyObject* st = PyLong_FromLong(OUT_OF_BOX);
        PyObject* out = st ? PyTuple_Pack(1, st) : nullptr;
        Py_XDECREF(st);
        return out;
      }
  }
  // outputs: assemble q (nq); dynamics M (nu, nu), C (nu); forward / inverse (nu); derivatives
  // three (nu, nu)
  npy_intp d1[3], d2[3];
  int r1 = 0, r2 = 0;
  if (nd == 2) d1[r1++] = d2[r2++] = 1;
  if (op >= 5) {
    d1[r1++] = kn.nu;
    d1[r1++] = kn.nu;
    PyObject* o[3] = {nullptr, nullptr, nullptr};
    for (int k = 0; k < 3; ++k)
      if (!(o[k] = PyArray_SimpleNew(r1, d1, NPY_DOUBLE))) {
        for (int j = 0; j < k; ++j) Py_DECREF(o[j]);
        return nullptr;
      }
    double* p[3];
    for (int k = 0; k < 3; ++k) p[k] = static_cast<double*>(PyArray_DATA(reinterpret_cast<PyArrayObject*>(o[k])));
    int status = OK;
    const long done = op == 5 ? ppk_forward_derivatives(h, 1, in[0], in[1], in[2], guess, p[0], p[1], p[2], &status)
                              : ppk_inverse_derivatives(h, 1, in[0], in[1], in[2], guess, p[0], p[1], p[2], &status);
    if (done == 1) status = OK;
    else if (!status) status = EXCEPTION;
    PyObject* st = PyLong_FromLong(status);
    PyObject* out = PyTuple_Pack(4, st, o[0], o[1], o[2]);
    Py_DECREF(st);
    for (int k = 0; k < 3; ++k) Py_DECREF(o[k]);
    return out;
  }
  if (op == 0) {
    d1[r1++] = kn.nq;
  } else if (op == 1) {
    d1[r1++] = kn.nu;
    d1[r1++] = kn.nu;
    d2[r2++] = kn.nu;
  } else {
    d1[r1++] = kn.nu;
  }
  PyObject* o1 = PyArray_SimpleNew(r1, d1, NPY_DOUBLE);
  if (!o1) return nullptr;
  PyObject* o2 = nullptr;
  if (op == 1 && !(o2 = PyArray_SimpleNew(r2, d2, NPY_DOUBLE))) {
    Py_DECREF(o1);
    return nullptr;
  }
  double* p1 = static_cast<double*>(PyArray_DATA(reinterpret_cast<PyArrayObject*>(o1)));
  double* p2 = o2 ? static_cast<double*>(PyArray_DATA(reinterpret_cast<PyArrayObject*>(o2))) : nullptr;
  int status = OK;
  long done = 0;
  switch (op) {
    case 0: done = ppk_assemble(h, 1, in[0], guess, p1, &status); break;
    case 1: done = ppk_dynamics(h, 1, in[0], in[1], guess, p1, p2, &status); break;
    case 2: done = ppk_forward(h, 1, in[0], in[1], in[2], guess, p1, &status); break;
    default: done = ppk_inverse(h, 1, in[0], in[1], in[2], guess, p1, &status); break;
  }
  if (done == 1) status = OK;
  else if (!status) status = EXCEPTION;
  PyObject* st = PyLong_FromLong(status);
  PyObject* out = o2 ? PyTuple_Pack(3, st, o1, o2) : PyTuple_Pack(2, st, o1);
  Py_DECREF(st);
  Py_DECREF(o1);
  Py_XDECREF(o2);
  return out;
}

// rk4(handle, x0, u0, F, guess, h, n): Kernel::rk4_held for exactly one run, x0, u0, F float64
// C-contiguous (k,) or (1, k) arrays (all the same rank), guess as one()'s. None when the inputs
// are not exactly that; else (status, xs (n, nx), us (n, nu)) (status not 0: the run stopped, the
// caller re-runs it on its general route).
static PyObject* ext_rk4(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 7) {
    PyErr_SetString(PyExc_TypeError, "rk4(handle, x0, u0, F, guess, h, n)");
    return nullptr;
  }
  void* h = PyLong_AsVoidPtr(args[0]);
  const double hstep = PyFloat_AsDouble(args[5]);
  const long n = PyLong_AsLong(args[6]);
  if (PyErr_Occurred()) return nullptr;
  if (!h || n < 1 || !PyArray_CheckExact(args[1])) Py_RETURN_NONE;
  Kernel& kn = *static_cast<Kernel*>(h);
  const int nd = PyArray_NDIM(reinterpret_cast<PyArrayObject*>(args[1]));
  if (nd != 1 && nd != 2) Py_RETURN_NONE;
  const double* x0 = ext_vec(args[1], kn.nx, nd);
  const double* u0 = ext_vec(args[2], kn.nu, nd);
  const double* F = ext_vec(args[3], kn.nu, nd);
  const double* guess = nullptr;
  if (!x0 || !u0 || !F || !ext_seed(args[4], kn, guess)) Py_RETURN_NONE;
  npy_intp dx[2] = {n, kn.nx}, du[2] = {n, kn.nu};
  PyObject* oX = PyArray_SimpleNew(2, dx, NPY_DOUBLE);
  PyObject* oU = oX ? PyArray_SimpleNew(2, du, NPY_DOUBLE) : nullptr;
  if (!oU) {
    Py_XDECREF(oX);
    return nullptr;
  }
  int status = OK;
  ppk_rk4_held(h, 1, x0, u0, F, guess, hstep, n, static_cast<double*>(PyArray_DATA((PyArrayObject*)oX)),
               static_cast<double*>(PyArray_DATA((PyArrayObject*)oU)), &status);
  PyObject* st = PyLong_FromLong(status);
  PyObject* out = st ? PyTuple_Pack(3, st, oX, oU) : nullptr;
  Py_XDECREF(st);
  Py_DECREF(oX);
  Py_DECREF(oU);
  return out;
}

// gaps(handle, q): the norm of each closure's point gap [m] (ClosureSet.per_closure_gap) at one
// full configuration q, a float64 C-contiguous (nq,) or (1, nq) array; None when it is not exactly
// that (or not finite), else a new array (n_closures,) or (1, n_closures).
static PyObject* ext_gaps(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 2) {
    PyErr_SetString(PyExc_TypeError, "gaps(handle, q)");
    return nullptr;
  }
  void* h = PyLong_AsVoidPtr(args[0]);
  if (PyErr_Occurred()) return nullptr;
  if (!h || !PyArray_CheckExact(args[1])) Py_RETURN_NONE;
  Kernel& kn = *static_cast<Kernel*>(h);
  const int nd = PyArray_NDIM(reinterpret_cast<PyArrayObject*>(args[1]));
  if (nd != 1 && nd != 2) Py_RETURN_NONE;
  const double* q = ext_vec(args[1], kn.nq, nd);
  if (!q || !finite(q, kn.nq)) Py_RETURN_NONE;
  const npy_intp nc = static_cast<npy_intp>(kn.closures.size());
  npy_intp dims[2] = {1, nc};
  PyObject* out = PyArray_SimpleNew(nd, nd == 1 ? dims + 1 : dims, NPY_DOUBLE);
  if (!out) return nullptr;
  double* g = static_cast<double*>(PyArray_DATA(reinterpret_cast<PyArrayObject*>(out)));
  try {
    VectorXd qv = Eigen::Map<const VectorXd>(q, kn.nq);
    pin::forwardKinematics(kn.model, *kn.data, qv);
    for (npy_intp i = 0; i < nc; ++i) {
      const Closure& c = kn.closures[i];
      const Vector3d p1 = kn.data->oMi[c.joint1].act(c.M1.translation());
      const Vector3d p2 = kn.data->oMi[c.joint2].act(c.M2.translation());
      g[i] = (p1 - p2).norm();
    }
  } catch (...) {
    Py_DECREF(out);
    Py_RETURN_NONE;
  }
  return out;
}

static PyMethodDef ext_methods[] = {
    {"one", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(ext_one)), METH_FASTCALL,
     "one(handle, op, a, b, c, guess) -> None or (status, outputs...)"},
    {"rk4", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(ext_rk4)), METH_FASTCALL,
     "rk4(handle, x0, u0, F, guess, h, n) -> None or (status, xs, us)"},
    {"gaps", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(ext_gaps)), METH_FASTCALL,
     "gaps(handle, q) -> None or the closures' point gaps [m]"},
    {nullptr, nullptr, 0, nullptr}};

static struct PyModuleDef ext_module = {PyModuleDef_HEAD_INIT, "closed_chain_kernel",
                                        "ppm_pin's compiled closed-chain kernel (one-state calls)", -1,
                                        ext_methods};

PyMODINIT_FUNC PyInit_closed_chain_kernel(void) {
  import_array();
  return PyModule_Create(&ext_module);
}
#endif  // PPK_PYTHON_EXTENSION
