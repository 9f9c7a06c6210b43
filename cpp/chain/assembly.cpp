// Assembly (the dependent coordinates that close the loops at given independent ones), the
// dependent solve and the velocity map.
//
// Newton on the dependent coordinates with backtracking, started from the previous solution when
// the call is close to it (warm start, moved to first order along the closed set:
// dq_D = S_D dx), else from the given guess or q_reference with x set; a failed Newton is retried
// from the unpredicted start, then damped Newton (Levenberg-Marquardt, minimum-norm steps through
// the SVD, backtracking on the damping) from the same start. Only when that fails too is the state
// NOT_CLOSED (failure.residual: the residual reached).
#include "chain.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <Eigen/SVD>

#include <limits>

namespace ppm {

// P = -K_D^+ (weighted least squares: K_D^+ = W_c A^+ W_r, A = W_r K_D W_c) and a certified
// sigma; P_ok false when A lost rank (the rank rule of LAPACK's dgelsd with rcond = eps: singular
// values <= eps * s_max are zero).
//
// Fast route: A = Q R by classical Gram-Schmidt with reorthogonalisation (CGS2, "twice is
// enough": Q orthonormal to rounding for cond(A) << 1/eps), A^+ = R^-1 Q^T, and the bound
// sigma_min(A) = sigma_min(R) >= 1 / ||R^-1||_F. When that bound is >= singular_tol the state is
// certified non-singular (full rank, and sigma >= singular_tol, the only use of sigma here), and
// A^+ is the least-squares operator dgelsd gives, to rounding (~eps cond(A)). Otherwise the exact
// route: one Eigen JacobiSVD and the exact smallest singular value.
void ChainData::dependent_solve() {
  P_fresh = true;
  if (!nd) {
    P_ok = true;
    sigma = std::numeric_limits<double>::infinity();
    return;
  }
  for (int j = 0; j < nd; ++j) A.col(j) = K.col(dep_v[j]);
  A.array() *= cm.Wa.array();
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

void ChainData::scale_P() {
  for (int j = 0; j < nd; ++j) P.row(j) *= -col_w[dep_v[j]];
  P.array().rowwise() *= row_w.transpose().array();
  P_ok = true;
}

// The fast route of dependent_solve; false (nothing decided) when the bound does not certify.
// Plain loops over the column-major arrays: the blocks are a few rows by a few columns, where
// Eigen's general (dynamic-size) products and triangular solve cost more in set-up than in
// arithmetic.
bool ChainData::qr_solve() {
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
  if (!(bound >= cm.singular_tol) || !std::isfinite(bound)) return false;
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

void ChainData::integrate(const VectorXd& q, const VectorXd& d, VectorXd& out) {
  if (cm.vector_space)
    out = q + d;
  else
    out = pin::integrate(model, q, d);
}

// Newton on the dependent coordinates with backtracking. Leaves K at the returned q and, on
// success, P and sigma of that K (the last iterate's factorisation serves the velocity map too).
bool ChainData::newton(VectorXd& q) {
  double r = closure(q);
  for (int it = 0; it < cm.max_newton; ++it) {
    dependent_solve();
    if (r < cm.assembly_tol) return true;
    if (!P_ok) return false;
    for (int j = 0; j < nd; ++j) {
      double acc = 0.0;
      for (int row = 0; row < m; ++row) acc += P(j, row) * phi[row];
      dv[dep_v[j]] = acc;
    }
    double step = 1.0, r_trial = 0.0;
    bool accepted = false;
    for (int b = 0; b < 8; ++b) {
      integrate(q, step == 1.0 ? dv : VectorXd(step * dv), trial);
      r_trial = closure(trial);
      if (r_trial < r || r_trial < cm.assembly_tol) {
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
  return r < 10 * cm.assembly_tol;
}

// Damped Newton (Levenberg-Marquardt) on the velocity columns cols: steps
// -V diag(s / (s^2 + lambda s_max^2)) U^T (W_r phi) of the SVD of the weighted block
// W_r K_cols W_c, scaled back by W_c (minimum-norm steps for underdetermined or redundant rows);
// lambda grows tenfold until a step lowers the residual (at most 12 times), then shrinks tenfold.
// Returns the weighted residual reached; K and phi at the returned q.
double ChainData::damped_newton(VectorXd& q, const std::vector<int>& cols) {
  const int nc = static_cast<int>(cols.size());
  VectorXd dq = VectorXd::Zero(nv), qt(nq), b, step;
  MatrixXd Ac(m, nc);
  double r = closure(q);
  double lam = 1e-3;
  for (int it = 0; it < cm.max_damped; ++it) {
    if (r < cm.assembly_tol) break;
    for (int j = 0; j < nc; ++j) Ac.col(j) = K.col(cols[j]).cwiseProduct(row_w) * col_w[cols[j]];
    Eigen::JacobiSVD<MatrixXd> svd(Ac, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const VectorXd& sv = svd.singularValues();
    b.noalias() = svd.matrixU().transpose() * phi.cwiseProduct(row_w);
    bool accepted = false;
    double r_trial = 0.0;
    for (int k = 0; k < 12; ++k) {
      const double damp = lam * (sv.size() ? sv[0] * sv[0] : 1.0);
      VectorXd g = (sv.array() / (sv.array().square() + damp)).matrix().cwiseProduct(b);
      step.noalias() = -(svd.matrixV() * g);
      for (int j = 0; j < nc; ++j) dq[cols[j]] = step[j] * col_w[cols[j]];
      qt = pin::integrate(model, q, dq);
      r_trial = closure(qt);
      if (r_trial < r) {
        accepted = true;
        break;
      }
      lam *= 10.0;
    }
    if (!accepted) {
      closure(q);
      break;
    }
    q = qt;
    r = r_trial;
    lam = std::max(lam / 10.0, 1e-15);
  }
  return r;
}

int ChainData::close(double* q, const std::vector<int>& cols, double* residual) {
  if (!all_finite(q, nq)) {
    failure.message = "a non-finite configuration";
    return fail(BAD_INPUT);
  }
  for (int c : cols)
    if (c < 0 || c >= nv) {
      failure.message = "a velocity column outside 0.." + std::to_string(nv - 1);
      return fail(BAD_INPUT);
    }
  VectorXd qv = Eigen::Map<const VectorXd>(q, nq);
  *residual = m ? damped_newton(qv, cols) : 0.0;
  Eigen::Map<VectorXd>(q, nq) = qv;
  return OK;
}

// Write the independent configuration x into the tree configuration q.
int ChainData::set_x(VectorXd& q, const double* x) {
  int k = 0;
  for (std::size_t i = 0; i < ind_kind.size(); ++i) {
    const int iq = ind_q[i];
    if (ind_kind[i] == FREE) {
      Eigen::Map<const Eigen::Vector4d> quat(x + k + 3);
      const double norm = quat.norm();
      if (!(std::abs(norm - 1.0) <= cm.quat_atol)) {
        failure.value = norm;
        return fail(BAD_QUATERNION);
      }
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

// Newton's start: the warm start (with the first-order predictor when predict and the predicted
// step stays within the warm-start radius), else guess (x set into it), else q_reference with x set.
// With guess_first a guess comes before the warm start (a caller's configuration to continue from).
int ChainData::start(const double* x, const double* guess, bool predict, VectorXd& q) {
  predicted = false;
  if ((cm.warm_start || force_warm) && has_warm && !(guess && guess_first)) {
    Eigen::Map<const VectorXd> xv(x, nx);
    const VectorXd dx = xv - warm_x;
    if ((dx.cwiseProduct(x_scale)).cwiseAbs().maxCoeff() <= cm.warm_radius) {
      q = warm_q;
      const int st = set_x(q, x);
      if (st) return st;
      if (predict && warm_P_ok && !x_scalar.empty()) {
        du.setZero();
        for (std::size_t i = 0; i < x_scalar.size(); ++i) du[v_scalar[i]] = dx[x_scalar[i]];
        const VectorXd pd = warm_P * (warm_K * du);
        predicted_dq.setZero();
        for (int j = 0; j < nd; ++j) predicted_dq[dep_v[j]] = pd[j];
        if ((predicted_dq.cwiseProduct(v_scale)).cwiseAbs().maxCoeff() <= cm.warm_radius) {
          integrate(q, predicted_dq, trial);
          q = trial;
          predicted = true;
        }
      }
      return OK;
    }
  }
  q = guess ? Eigen::Map<const VectorXd>(guess, nq) : q_reference;
  return set_x(q, x);
}

int ChainData::assemble_q(const double* x, const double* guess, VectorXd& q) {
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
  if (!ok) {
    st = start(x, guess, false, q);
    if (st) return st;
    const double r = damped_newton(q, dep_v);
    if (!(r < 10 * cm.assembly_tol)) {
      failure.residual = r;
      return fail(NOT_CLOSED);
    }
  }
  if (cm.warm_start || force_warm) {
    warm_x = Eigen::Map<const VectorXd>(x, nx);
    warm_q = q;
    warm_P_ok = P_fresh && P_ok;
    if (warm_P_ok) warm_P = P;
    warm_K = K;
    has_warm = true;
  }
  return OK;
}

int ChainData::dependent_map() {
  if (!P_fresh) dependent_solve();
  if (!P_ok || sigma < cm.singular_tol) {
    failure.sigma = sigma;
    return fail(SINGULAR);
  }
  return OK;
}

void ChainData::fill_S() {
  for (int j = 0; j < nd; ++j)
    for (int i = 0; i < nu; ++i) {
      double s = 0.0;
      for (int r = 0; r < m; ++r) s += P(j, r) * K(r, ind_v[i]);
      Ss(dep_v[j], i) = s;
    }
}

void ChainData::fill_s() {
  for (int j = 0; j < nd; ++j) {
    double acc = 0.0;
    for (int r = 0; r < m; ++r) acc += P(j, r) * kd[r];
    Ss(dep_v[j], nu) = acc;
  }
}

// Assembled q, S and, with u, v = S u. mode 0: v only; 1: forwardKinematics(q, v, 0) and the drift
// s; 2: crba (world convention: it also gives oMi and the joint Jacobians) and nonLinearEffects
// (whose pass gives v and the joint accelerations with gravity) and s: what the reduced terms read,
// ~30 % cheaper than computeAllTerms (which adds the centre of mass and the energies).
int ChainData::state(const double* x, const double* u, const double* guess, int mode, VectorXd& q) {
  int st = assemble_q(x, guess, q);
  if (st) return st;
  if (m) {
    st = dependent_map();
    if (st) return st;
    fill_S();
  }
  if (!u) return OK;
  v.noalias() = Ss.leftCols(nu) * Eigen::Map<const VectorXd>(u, nu);
  if (mode == 0) return OK;
  acc_gf = mode == 2;
  if (mode == 2) {
    pin::crba(model, data, CRef(q), pin::Convention::WORLD);
    pin::nonLinearEffects(model, data, q, v);
  } else {
    pin::forwardKinematics(model, data, q, v, zero_v);
  }
  if (m) {
    drift();
    fill_s();
  } else {
    Ss.col(nu).setZero();
  }
  return OK;
}

int ChainData::assemble(const double* x, const double* guess, double* q_out, bool from_guess) {
  VectorXd& q = qw;
  guess_first = from_guess;
  const int st = assemble_q(x, guess, q);
  guess_first = false;
  if (st) return st;
  Eigen::Map<VectorXd>(q_out, nq) = q;
  return OK;
}

int ChainData::velocity_map(const double* x, const double* guess, double* S_out) {
  VectorXd& q = qw;
  const int st = state(x, nullptr, guess, 0, q);
  if (st) return st;
  Eigen::Map<RowMatrix>(S_out, nv, nu) = Ss.leftCols(nu);
  return OK;
}

int ChainData::full_state(const double* x, const double* u, const double* guess, double* q_out, double* v_out) {
  VectorXd& q = qw;
  const int st = state(x, u, guess, 0, q);
  if (st) return st;
  Eigen::Map<VectorXd>(q_out, nq) = q;
  Eigen::Map<VectorXd>(v_out, nv) = v;
  return OK;
}

}  // namespace ppm
