// The closure rows: residual phi, Jacobian K and drift k = Kdot v of every closure and coupling.
//
// With frame 1 on the parent side and frame 2 on the child side (R_i world rotations, p_i world
// origins, J_i world-aligned 6-row Jacobians with linear rows first, omega_i angular velocities,
// alpha_i / a_i classical accelerations at zero joint acceleration, all in the world frame):
//   point  (3 rows [m])   phi = p1 - p2, K = J1_lin - J2_lin, k = a1 - a2;
//   weld   (6 rows)       the point rows, then phi = log3(R1 R2^T), K = J1_ang - J2_ang,
//                         k = alpha1 - alpha2;
//   axis   (5 rows)       the point rows, then with the hinge axis e and U = [u1 u2] completing it
//                         (frame 1), C = R1 U, e_i = R_i e, omega_r = omega1 - omega2:
//                         phi = C^T (e2 x e1), K = C^T (J1_ang - J2_ang),
//                         k = C^T (alpha1 - alpha2) + C^T (omega_r x omega1) (the exact Kdot v);
//   coupling (1 row)      phi = q_j - r q_ref - o, K = e_j - r e_ref, k = 0 (a continuous joint's q
//                         is its angle atan2(sin, cos)).
#include "chain.hpp"

#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/spatial/explog.hpp>

namespace ppm {

// World (LOCAL_WORLD_ALIGNED) 6-row Jacobian, linear rows first, of the point oMf of a joint's
// body, from data after computeJointJacobians (or crba in the world convention).
void ChainData::frame_jacobian(int joint, const pin::SE3& oMf, Matrix6x& J) {
  Jj.setZero();
  pin::getJointJacobian(model, data, (pin::JointIndex)joint, pin::WORLD, Jj);
  const Vector3d& p = oMf.translation();
  J = Jj;
  for (Index c = 0; c < nv; ++c) {
    const Vector3d w = Jj.col(c).tail<3>();
    J.col(c).head<3>() += w.cross(p);  // v_p = v_O + omega x p
  }
}

// K (and phi when with_phi) at data's configuration (q for the couplings).
void ChainData::closure_rows(const VectorXd& q, bool with_phi) {
  for (const Closure& c : closures) {
    const pin::SE3 o1 = data.oMi[c.joint1] * c.M1, o2 = data.oMi[c.joint2] * c.M2;
    frame_jacobian(c.joint1, o1, J1);
    frame_jacobian(c.joint2, o2, J2);
    const int r = c.start;
    K.middleRows(r, 3) = J1.topRows<3>() - J2.topRows<3>();
    if (with_phi) phi.segment<3>(r) = o1.translation() - o2.translation();
    if (c.type == WELD) {
      K.middleRows(r + 3, 3) = J1.bottomRows<3>() - J2.bottomRows<3>();
      if (with_phi) {
        const Eigen::Matrix3d Rr = o1.rotation() * o2.rotation().transpose();
        phi.segment<3>(r + 3) = pin::log3(Rr);
      }
    } else if (c.type == AXIS) {
      const Eigen::Matrix<double, 3, 2> C = o1.rotation() * c.U;
      K.middleRows(r + 3, 2) = C.transpose() * (J1.bottomRows<3>() - J2.bottomRows<3>());
      if (with_phi) {
        const Vector3d e1 = o1.rotation() * c.axis, e2 = o2.rotation() * c.axis;
        phi.segment<2>(r + 3) = C.transpose() * e2.cross(e1);
      }
    }
  }
  for (const Coupling& cp : couplings) {
    K.row(cp.row).setZero();
    K(cp.row, cp.iv) += 1.0;
    K(cp.row, cp.iv_ref) -= cp.ratio;
    if (with_phi)
      phi[cp.row] =
          joint_scalar(q, cp.iq, cp.cont) - cp.ratio * joint_scalar(q, cp.iq_ref, cp.cont_ref) - cp.offset;
  }
}

// The spatial acceleration of a joint at zero joint acceleration and without gravity (data.a after
// forwardKinematics(q, v, 0)). After nonLinearEffects (acc_gf) it is data.a_gf with gravity taken
// out: a_gf[0] = -g propagates as a_gf[i] = a[i] - oMi^-1 g, and a motion without angular part
// transforms by the rotation alone, so a[i] = a_gf[i] + R_i^T g.
pin::Motion ChainData::joint_acceleration(int joint) const {
  if (!acc_gf) return data.a[joint];
  pin::Motion a = data.a_gf[joint];
  a.linear() += data.oMi[joint].rotation().transpose() * model.gravity.linear();
  return a;
}

// Classical acceleration (linear) and angular acceleration of a frame, world-aligned, and its
// angular velocity (as pin.getFrameClassicalAcceleration / getFrameVelocity, LOCAL_WORLD_ALIGNED).
void ChainData::frame_classical(int joint, const pin::SE3& M, Eigen::Matrix<double, 6, 1>& acc, Vector3d& w) {
  const pin::SE3 oMf = data.oMi[joint] * M;
  const pin::Motion vf = M.actInv(data.v[joint]);
  const pin::Motion af = M.actInv(joint_acceleration(joint));
  const Eigen::Matrix3d& Rf = oMf.rotation();
  const Vector3d vl = Rf * vf.linear();
  w = Rf * vf.angular();
  acc.head<3>() = Rf * af.linear() + w.cross(vl);
  acc.tail<3>() = Rf * af.angular();
}

// k = Kdot v, from data after forwardKinematics(q, v, 0) or nonLinearEffects (acc_gf).
void ChainData::drift() {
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
      const pin::SE3 o1 = data.oMi[c.joint1] * c.M1;
      const Eigen::Matrix<double, 3, 2> C = o1.rotation() * c.U;
      const Vector3d alpha = a1.tail<3>() - a2.tail<3>();
      kd.segment<2>(r + 3) = C.transpose() * (alpha + (w1 - w2).cross(w1));
    }
  }
  for (const Coupling& cp : couplings) kd[cp.row] = 0.0;
}

double ChainData::closure(const VectorXd& q) {
  if (!closures.empty()) pin::computeJointJacobians(model, data, q);  // couplings need only q
  closure_rows(q, true);
  P_fresh = false;
  return phi.cwiseProduct(row_w).norm();
}

int ChainData::closure_terms(const double* q, const double* vel, double* phi_out, double* K_out, double* k_out) {
  if (!all_finite(q, nq) || (vel && !all_finite(vel, nv))) {
    failure.message = "a non-finite configuration or velocity";
    return fail(BAD_INPUT);
  }
  const VectorXd qv = Eigen::Map<const VectorXd>(q, nq);
  closure(qv);
  Eigen::Map<VectorXd>(phi_out, m) = phi;
  if (K_out) Eigen::Map<RowMatrix>(K_out, m, nv) = K;
  if (vel && k_out) {
    v = Eigen::Map<const VectorXd>(vel, nv);
    acc_gf = false;
    pin::forwardKinematics(model, data, qv, v, zero_v);
    drift();
    Eigen::Map<VectorXd>(k_out, m) = kd;
  }
  return OK;
}

int ChainData::closure_gaps(const double* q, double* out) {
  if (!all_finite(q, nq)) {
    failure.message = "a non-finite configuration";
    return fail(BAD_INPUT);
  }
  const VectorXd qv = Eigen::Map<const VectorXd>(q, nq);
  pin::forwardKinematics(model, data, qv);
  for (std::size_t i = 0; i < closures.size(); ++i) {
    const Closure& c = closures[i];
    out[i] = ((data.oMi[c.joint1] * c.M1).translation() - (data.oMi[c.joint2] * c.M2).translation()).norm();
  }
  return OK;
}

}  // namespace ppm
