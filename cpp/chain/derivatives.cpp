// Derivatives of the reduced inverse and forward dynamics in the independent coordinates
// (docs/derivatives.md and the module docstring of ppm_pin.models.closed_chain, *Derivatives*).
// With E the (nv, m) matrix holding P = -K_D^+ on the dependent rows, the closure velocity K v and
// acceleration c = K a + k differentiated (V_q = d(Kv)/dq, C_q = dc/dq, C_v = dc/dv), the
// implicit-function theorem on phi(q) = 0, K v = 0, c = 0 gives
//   dq/dx = S, dv/dx = E V_q S, dv/du = S, da/dx = E (C_q S + C_v dv/dx), da/du = E C_v S, da/du' = S,
// and with ID = T F + K^T lambda (S^T K^T = 0)
//   dF/dx = S^T (dID/dq S + dID/dv dv/dx + M da/dx) - H, H_jl = lambda^T d(K S_j)/dq S_l,
//   dF/du = S^T (dID/dv S + M da/du), dF/du' = M_u;
// the forward derivatives follow at u' = forward(x, u, F): du'/dx = -M_u^-1 dF/dx,
// du'/du = -M_u^-1 dF/du, du'/dF = M_u^-1. Configuration derivatives are along the tangent of x (a
// free-flyer root's 6 in its LOCAL frame, as Pinocchio's q-derivatives).
#include "chain.hpp"

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>

#include <limits>

namespace ppm {

namespace {
Eigen::Matrix3d skew(const Vector3d& a) {
  Eigen::Matrix3d S;
  S << 0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0;
  return S;
}
}  // namespace

void ChainData::derivative_work() {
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
  body_S.assign(model.njoints, Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, nu));
  deriv_sized = true;
}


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
// The test oracle (tests/oracle/closed_chain.py) takes Pinocchio's LOCAL frame derivatives and
// rotates them: the same to rounding, here without the per-column frame changes.
void ChainData::acceleration_derivatives() {
  for (size_t f = 0; f < dJ.size(); ++f) {
    const int b = cm.frame_joint(f);
    const pin::Motion& Vb = data.ov[b];
    const pin::Motion& Ab = data.oa[b];
    const Vector3d p = data.oMi[b].act(cm.frame_placement(f).translation());
    const Vector3d w = Vb.angular(), al = Ab.angular();
    const Vector3d vp = Vb.linear() + w.cross(p);
    fW[f] = w;
    fAL[f] = al;
    Matrix6x &Jf = dJ[f], &Vq = dVq[f], &Aq = dAq[f], &Av = dAv[f];
    const Vector3d vb = Vb.linear(), ab = Ab.linear();
    for (int k : cm.frame_cols[f]) {
      const int i = cm.col_body[k], par = model.parents[i];
      const Vector3d Xl = data.J.col(k).head<3>(), Xa = data.J.col(k).tail<3>();
      // motion cross products written out: (x_l, x_a) x (y_l, y_a) = (x_a x y_l + x_l x y_a, x_a x y_a)
      Vector3d dVl = vb, dVa = w, dAl = ab, dAa = al;  // V_b - V_p, A_b - A_p
      if (par > 0) {
        dVl -= data.ov[par].linear();
        dVa -= data.ov[par].angular();
        dAl -= data.oa[par].linear();
        dAa -= data.oa[par].angular();
      }
      const Vector3d vql = Xa.cross(dVl) + Xl.cross(dVa), vqa = Xa.cross(dVa);
      Vector3d aql = Xa.cross(dAl) + Xl.cross(dAa), aqa = Xa.cross(dAa);
      if (par > 0) {  // - (X x V_p) x (V_b - V_p)
        const Vector3d &Vpl = data.ov[par].linear(), &Vpa = data.ov[par].angular();
        const Vector3d Yl = Xa.cross(Vpl) + Xl.cross(Vpa), Ya = Xa.cross(Vpa);
        aql -= Ya.cross(dVl) + Yl.cross(dVa);
        aqa -= Ya.cross(dVa);
      }
      const Vector3d &Vil = data.ov[i].linear(), &Via = data.ov[i].angular();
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
    const Eigen::Matrix<double, 3, 2> C = (data.oMi[c.joint1] * c.M1).rotation() * c.U;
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
// Jacobian columns J_c (world frame, data.J at q) without another kinematics pass: K's
// directional derivative along S_l is its time variation at v = S_l. Every joint here has a
// motion subspace constant in its own frame (ChainModel::constant_subspaces; other joints are
// refused with NOT_SUPPORTED), so dJ_c = V_b(c) x J_c with V_b the world spatial velocity of the
// body of column c at v = S_l. A frame point p (LOCAL_WORLD_ALIGNED Jacobian columns
// (J_lin + J_ang x p, J_ang)) moving at pdot: d(J_p,lin) = dJ_lin + dJ_ang x p + J_ang x pdot,
// d(J_p,ang) = dJ_ang; axis rows C^T (J_1w - J_2w) add -C^T (omega_1 x (J_1w - J_2w)) (dC = [omega_1]_x C).



// Each (frame, column) term by scalar triple products (a . (b x c) = b . (c x a)): with lp, lw
// the closure's point and angular multipliers, p the frame point, J_l, J_a the column's linear
// and angular parts, (v_c, w_c) the velocity of its body and (v_b, w_b) that of the frame's body
// at v = S_l (pdot = v_b + w_b x p),
//   lp . dJl = w_c . (J_l x lp + J_a x (p x lp)) + (v_c - pdot) . (J_a x lp),
//   lw . dJa = w_c . (J_a x lw)  (weld),  lw . (dJa - w1 x J_a) = (w_c - w1) . (J_a x lw)  (axis);
// with G = J_l x lp + J_a x (p x lp) (+ J_a x lw for a weld), B = J_a x lp, D = J_a x lw (axis):
//   Dh(col, l) += +-( (B, G + D) . V_c(l) - (B, p x B) . V_b(l) - D . w_1(l) ),
// each a 6-vector dotted with the body velocities of all l at once (body_S).
void ChainData::force_derivative(const VectorXd& lam) {
  dDh.setZero();
  if (closures.empty()) return;
  const Matrix6x& J = data.J;  // (linear, angular) rows, world frame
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
    if (c.type == AXIS) lw = (data.oMi[c.joint1] * c.M1).rotation() * c.U * lam.segment<2>(c.start + 3);
    const Eigen::Matrix<double, 6, Eigen::Dynamic>& B1 = body_S[c.joint1];
    for (int end = 0; end < 2; ++end) {
      const size_t f = 2 * i + end;
      const double sign = end ? -1.0 : 1.0;
      const int b = cm.frame_joint(f);
      const Eigen::Matrix<double, 6, Eigen::Dynamic>& Bb = body_S[b];
      const Vector3d p = data.oMi[b].act(cm.frame_placement(f).translation());
      const Vector3d pxl = p.cross(lp);
      for (int col : cm.frame_cols[f]) {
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
        const Eigen::Matrix<double, 6, Eigen::Dynamic>& Bc = body_S[cm.col_body[col]];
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
void ChainData::pack_S() {
  s_dep.resize(static_cast<size_t>(nd) * nu);
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nd; ++j) s_dep[j + i * nd] = Ss(dep_v[j], i);
}
// out (rows x nu, column-major) = A S for A (rows x nv) with A(r, c) at a[r * rs + c * cs]
void ChainData::times_S(const double* __restrict a, Index rows, Index rs, Index cs, double* __restrict out) const {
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
// out (nu x cols, row-major) = S^T W.middleCols(c0, cols)
void ChainData::S_transpose_times(Index c0, Index cols, double* __restrict out) const {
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

int ChainData::inverse_derivatives_q(const VectorXd& q, const VectorXd& ud, double* Fx, double* Fu, double* Mu) {
  derivative_work();
  if (m && !cm.constant_subspaces) {
    failure.message = "the derivatives of a closed chain need joints whose motion subspace is constant in their "
                      "own frame; joint " + cm.unsupported_joint + " is not";
    return fail(NOT_SUPPORTED);
  }
  d_a.noalias() = Ss.leftCols(nu) * ud;
  d_a += Ss.col(nu);
  pin::computeRNEADerivatives(model, data, q, v, d_a);
  d_tau = data.tau;  // ID = rnea(q, v, a)
  dMf = data.M;      // upper triangle only
  dMf.triangularView<Eigen::StrictlyLower>() = dMf.transpose().triangularView<Eigen::StrictlyLower>();
  if (!springs.empty()) {
    dtq = data.dtau_dq;
    dtv = data.dtau_dv;
    passive(q, v, d_tp);
    d_tau -= d_tp;
    for (const Spring& s : springs) {
      dtq(s.iv, s.iv) += s.k;
      dtv(s.iv, s.iv) += s.d;
    }
  }
  const RowMatrix& Tq = springs.empty() ? data.dtau_dq : dtq;  // dID/dq, dID/dv
  const RowMatrix& Tv = springs.empty() ? data.dtau_dv : dtv;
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
void ChainData::llt_solve(double* __restrict B, Index cols) {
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

int ChainData::forward_derivatives(const double* x, const double* u, const double* F, const double* guess,
                                   double* Qx, double* Qu, double* QF) {
  if (!all_finite(x, nx) || !all_finite(u, nu) || !all_finite(F, nu)) {
    failure.message = "a non-finite x, u or F";
    return fail(BAD_INPUT);
  }
  derivative_work();
  Eigen::Map<const VectorXd> Fi(F, nu);
  VectorXd &q = fq, &qdd = fqdd;
  if (m) {
    int st = state(x, u, guess, 2, q);  // crba + nle, S and s (kept for the derivatives)
    if (st) return st;
    reduced(q, v, fMr.data(), fCu.data());
    fllt.compute(fMr);
    if (fllt.info() != Eigen::Success) return fail(NOT_PD);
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
    const VectorXd& ddq = pin::aba(model, data, CRef(q), CRef(v), CRef(d_tau), pin::Convention::LOCAL);
    for (int j = 0; j < nu; ++j) qdd[j] = ddq[ind_v[j]];
  }
  if (!qdd.allFinite()) {  // written as NaN: the caller raises with the state's context
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (double* out : {Qx, Qu, QF}) Eigen::Map<RowMatrix>(out, nu, nu).setConstant(nan);
    return fail(NOT_FINITE);
  }
  int st = inverse_derivatives_q(q, qdd, fGx.data(), fGu.data(), fMr.data());
  if (st) return st;
  if (!m) {
    fllt.compute(fMr);
    if (fllt.info() != Eigen::Success) return fail(NOT_PD);
  }
  dX.leftCols(nu) = fGx;
  dX.middleCols(nu, nu) = fGu;
  dX.rightCols(nu).setIdentity();
  llt_solve(dX.data(), 3 * nu);  // dX row-major
  Eigen::Map<RowMatrix>(Qx, nu, nu) = -dX.leftCols(nu);
  Eigen::Map<RowMatrix>(Qu, nu, nu) = -dX.middleCols(nu, nu);
  Eigen::Map<RowMatrix>(QF, nu, nu) = dX.rightCols(nu);
  const long nn = static_cast<long>(nu) * nu;
  return all_finite(Qx, nn) && all_finite(Qu, nn) && all_finite(QF, nn) ? OK : fail(NOT_FINITE);
}

int ChainData::inverse_derivatives(const double* x, const double* u, const double* ud, const double* guess,
                                   double* Fx, double* Fu, double* Fud) {
  if (!all_finite(x, nx) || !all_finite(u, nu) || !all_finite(ud, nu)) {
    failure.message = "a non-finite x, u or u'";
    return fail(BAD_INPUT);
  }
  VectorXd& q = qw;
  int st = state(x, u, guess, 1, q);
  if (st) return st;
  const VectorXd udi = Eigen::Map<const VectorXd>(ud, nu);
  st = inverse_derivatives_q(q, udi, Fx, Fu, Fud);
  if (st) return st;
  const long nn = static_cast<long>(nu) * nu;
  return all_finite(Fx, nn) && all_finite(Fu, nn) && all_finite(Fud, nn) ? OK : fail(NOT_FINITE);
}

}  // namespace ppm
