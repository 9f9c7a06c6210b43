// Reduced dynamics M_u, C_u; forward dynamics u' = M_u^-1 (F - C_u) (the reduced Cholesky solve;
// aba on an open tree); inverse dynamics F = S^T (rnea(q, v, S u' + s) - tau_p); the full
// accelerations and closure forces; RK4 with the force held.
#include "chain.hpp"

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <exception>

namespace ppm {

void ChainData::passive(const VectorXd& q, const VectorXd& vel, VectorXd& out) const {
  out.setZero();
  for (const Spring& s : springs)
    out[s.iv] = -s.k * (joint_scalar(q, s.iq, s.cont) - s.ref) - s.d * vel[s.iv];
}

// (M_u, C_u) (row-major M_u) with data after crba + nonLinearEffects (or computeAllTerms) at
// (q, vel) and Ss = [S | s]: one product T = M [S | s], h - tau_p added to its last column, one
// product [S | s]^T T whose leading block is M_u and last column C_u. Leaves data.M symmetric.
void ChainData::reduced(const VectorXd& q, const VectorXd& vel, double* Mu, double* Cu) {
  MatrixXd& Mt = data.M;
  Mt.triangularView<Eigen::StrictlyLower>() = Mt.transpose().triangularView<Eigen::StrictlyLower>();
  T.noalias() = Mt * Ss;
  T.col(nu) += data.nle;
  if (!springs.empty()) {
    passive(q, vel, tpw);
    T.col(nu) -= tpw;
  }
  MC.noalias() = Ss.transpose() * T;
  Eigen::Map<RowMatrix>(Mu, nu, nu) = MC.topLeftCorner(nu, nu);
  Eigen::Map<VectorXd>(Cu, nu) = MC.col(nu).head(nu);
}

namespace {
bool check(ChainData& d, const double* a, long n, const char* name) {
  if (all_finite(a, n)) return true;
  d.failure.message = std::string(name) + " is not finite";
  d.fail(BAD_INPUT);
  return false;
}
}  // namespace

int ChainData::dynamics(const double* x, const double* u, const double* guess, double* M, double* C) {
  if (!check(*this, x, nx, "x") || !check(*this, u, nu, "u")) return BAD_INPUT;
  VectorXd& q = qw;
  const int st = state(x, u, guess, 2, q);
  if (st) return st;
  reduced(q, v, M, C);
  return all_finite(M, static_cast<long>(nu) * nu) && all_finite(C, nu) ? OK : fail(NOT_FINITE);
}

// u' of one state; the assembled q in qw.
int ChainData::forward_q(const double* x, const double* u, const double* F_, const double* guess, double* out) {
  if (!check(*this, x, nx, "x") || !check(*this, u, nu, "u") || !check(*this, F_, nu, "F")) return BAD_INPUT;
  Eigen::Map<const VectorXd> Fi(F_, nu);
  VectorXd& q = qw;
  if (m) {
    // The assembly has factorised the closure block already (P): one crba, one nonLinearEffects
    // and small products, where constraintDynamics would redo the kinematics, the constraint
    // Jacobians and a KKT factorisation (the same accelerations to rounding).
    const int st = state(x, u, guess, 2, q);
    if (st) return st;
    reduced(q, v, Mrw.data(), Cuw.data());  // M_u is symmetric: its row-major layout is its column-major one
    llt.compute(Mrw);
    if (llt.info() != Eigen::Success) return fail(NOT_PD);
    Eigen::Map<VectorXd> a(out, nu);
    a = Fi - Cuw;
    llt.solveInPlace(a);
    return all_finite(out, nu) ? OK : fail(NOT_FINITE);
  }
  const int st = state(x, u, guess, 0, q);
  if (st) return st;
  tau.setZero();
  for (int j = 0; j < nu; ++j) tau[ind_v[j]] = Fi[j];
  if (!springs.empty()) {
    passive(q, v, tpw);
    tau += tpw;
  }
  pin::aba(model, data, CRef(q), CRef(v), CRef(tau), pin::Convention::LOCAL);  // an open tree
  for (int j = 0; j < nu; ++j) out[j] = data.ddq[ind_v[j]];
  return all_finite(out, nu) ? OK : fail(NOT_FINITE);
}

int ChainData::forward(const double* x, const double* u, const double* F, const double* guess, double* out) {
  return forward_q(x, u, F, guess, out);
}

int ChainData::inverse(const double* x, const double* u, const double* ud, const double* guess, double* out) {
  if (!check(*this, x, nx, "x") || !check(*this, u, nu, "u") || !check(*this, ud, nu, "u'")) return BAD_INPUT;
  VectorXd& q = qw;
  const int st = state(x, u, guess, 1, q);
  if (st) return st;
  d_a.resize(nv);
  d_a.noalias() = Ss.leftCols(nu) * Eigen::Map<const VectorXd>(ud, nu);
  d_a += Ss.col(nu);
  tau = pin::rnea(model, data, q, v, d_a);
  if (!springs.empty()) {
    passive(q, v, tpw);
    tau -= tpw;
  }
  Eigen::Map<VectorXd>(out, nu).noalias() = Ss.leftCols(nu).transpose() * tau;
  return all_finite(out, nu) ? OK : fail(NOT_FINITE);
}

int ChainData::dynamics_from_full_state(const double* q_, const double* v_, double* M, double* C) {
  if (!check(*this, q_, nq, "q") || !check(*this, v_, nv, "v")) return BAD_INPUT;
  const VectorXd q = Eigen::Map<const VectorXd>(q_, nq);
  v = Eigen::Map<const VectorXd>(v_, nv);
  pin::computeAllTerms(model, data, q, v);
  acc_gf = false;
  if (m) {
    closure_rows(q, false);
    P_fresh = false;
    const int st = dependent_map();
    if (st) return st;
    fill_S();
    drift();
    fill_s();
  }
  reduced(q, v, M, C);
  return all_finite(M, static_cast<long>(nu) * nu) && all_finite(C, nu) ? OK : fail(NOT_FINITE);
}

// ddq = S u' + s; the closure forces lambda of M ddq + h - tau_p - tau = K^T lambda: on the
// dependent columns K_D^T lambda = r_D, so lambda = (K_D^+)^T r_D = -P^T r_D (the independent
// columns then hold because S^T r = 0); the acceleration residual |K ddq + k|.
int ChainData::solve_constrained(const double* x, const double* u, const double* F, const double* guess,
                                 double* ddq, double* lambda, double* residual) {
  VectorXd qdd(nu);
  const int st = forward_q(x, u, F, guess, qdd.data());
  if (st) return st;
  Eigen::Map<VectorXd> a(ddq, nv);
  if (!m) {
    a = data.ddq;
    *residual = 0.0;
    return all_finite(ddq, nv) ? OK : fail(NOT_FINITE);
  }
  a.noalias() = Ss.leftCols(nu) * qdd;
  a += Ss.col(nu);
  VectorXd r = data.M * a + data.nle;  // data.M symmetric (reduced)
  for (int j = 0; j < nu; ++j) r[ind_v[j]] -= F[j];
  if (!springs.empty()) r -= tpw;  // tpw: passive(q, v) of this state (reduced)
  Eigen::Map<VectorXd> lam(lambda, m);
  lam.setZero();
  for (int j = 0; j < nd; ++j) lam.noalias() -= r[dep_v[j]] * P.row(j).transpose();
  *residual = (K * a + kd).norm();
  return all_finite(ddq, nv) && all_finite(lambda, m) ? OK : fail(NOT_FINITE);
}

bool ChainData::in_box(const VectorXd& xv) {
  if (!box_lo.size()) return true;
  for (int i = 0; i < nx; ++i)
    if (!(xv[i] >= box_lo[i] && xv[i] <= box_hi[i])) {
      box_failed = true;
      failure.index = i;
      failure.value = xv[i];
      failure.x.assign(xv.data(), xv.data() + nx);
      return false;
    }
  return true;
}

int ChainData::in_box_status(const double* x) {
  if (!box_lo.size()) return OK;
  for (int i = 0; i < nx; ++i)
    if (!(x[i] >= box_lo[i] && x[i] <= box_hi[i])) {
      failure.index = i;
      failure.value = x[i];
      failure.x.assign(x, x + nx);
      return fail(OUT_OF_BOX);
    }
  return OK;
}

// RK4 of x' = u, u' = forward(x, u, F) with F held over n steps of h from (x0, u0); the state
// after every step into xs (n, nx), us (n, nu). The independent coordinates must be a vector space
// (nx == nu). Assembly warm-starts from stage to stage (the first stage from guess, when given, or
// the model's start). A stage outside the input box stops the run (OUT_OF_BOX).
int ChainData::rk4_held(const double* x0, const double* u0, const double* F, const double* guess, double hstep,
                        long n, double* xs, double* us) {
  if (nx != nu) {
    failure.message = "rk4_held integrates x' = u in a vector space (no free-flyer root)";
    return fail(NOT_SUPPORTED);
  }
  const bool saved = force_warm;
  force_warm = true;
  box_failed = false;
  int st = OK;
  VectorXd x = Eigen::Map<const VectorXd>(x0, nx), uu = Eigen::Map<const VectorXd>(u0, nu);
  VectorXd k1(nu), k2(nu), k3(nu), k4(nu), a1(nu), a2(nu), a3(nu), a4(nu), xt(nx), ut(nu);
  const double* g = guess;
  for (long i = 0; i < n && !st; ++i) {
    if (!in_box(x) || (st = forward_q(x.data(), uu.data(), F, g, a1.data()))) break;
    g = nullptr;
    k1 = uu;
    xt = x + 0.5 * hstep * k1;
    ut = uu + 0.5 * hstep * a1;
    k2 = ut;
    if (!in_box(xt) || (st = forward_q(xt.data(), ut.data(), F, nullptr, a2.data()))) break;
    xt = x + 0.5 * hstep * k2;
    ut = uu + 0.5 * hstep * a2;
    k3 = ut;
    if (!in_box(xt) || (st = forward_q(xt.data(), ut.data(), F, nullptr, a3.data()))) break;
    xt = x + hstep * k3;
    ut = uu + hstep * a3;
    k4 = ut;
    if (!in_box(xt) || (st = forward_q(xt.data(), ut.data(), F, nullptr, a4.data()))) break;
    x = x + (hstep / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    uu = uu + (hstep / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
    Eigen::Map<VectorXd>(xs + i * nx, nx) = x;
    Eigen::Map<VectorXd>(us + i * nu, nu) = uu;
    if (!all_finite(x.data(), nx) || !all_finite(uu.data(), nu)) st = fail(NOT_FINITE);
  }
  force_warm = saved;
  if (!cm.warm_start) has_warm = false;
  if (st) return st;
  return box_failed ? fail(OUT_OF_BOX) : OK;
}

}  // namespace ppm
