// Construction of a ChainModel (the closure rows, the independent/dependent split, the scales of
// the numerical method, the tables of the derivatives) and of a ChainData's workspace.
#include "chain.hpp"

#include <pinocchio/multibody/joint/joint-generic.hpp>

#include <algorithm>
#include <set>
#include <stdexcept>

namespace ppm {

const char* status_name(int status) {
  switch (status) {
    case OK: return "ok";
    case NOT_CLOSED: return "not closed";
    case SINGULAR: return "singular";
    case BAD_QUATERNION: return "bad quaternion";
    case NOT_PD: return "mass matrix not positive definite";
    case ERROR: return "error";
    case NOT_FINITE: return "not finite";
    case OUT_OF_BOX: return "outside the input box";
    case NOT_SUPPORTED: return "not supported";
    case BAD_INPUT: return "bad input";
    default: return "unknown status";
  }
}

bool all_finite(const double* a, long n) {
  for (long i = 0; i < n; ++i)
    if (!std::isfinite(a[i])) return false;
  return true;
}

namespace {

// Which velocity coordinates of a joint are length rates [m/s] (else angle rates [rad/s]).
std::vector<char> linear_velocities(const pin::Model::JointModel& joint) {
  const std::string name = joint.shortname();
  const int n = joint.nv();
  if (name.find("FreeFlyer") != std::string::npos) return {1, 1, 1, 0, 0, 0};
  if (name.find("Planar") != std::string::npos) return {1, 1, 0};
  if (name.find("Prismatic") != std::string::npos || name.find("Translation") != std::string::npos ||
      name == "JointModelPX" || name == "JointModelPY" || name == "JointModelPZ")
    return std::vector<char>(n, 1);
  return std::vector<char>(n, 0);
}

// Joints whose motion subspace is constant in their own frame and whose tangent acts on the right
// (M(q + dq) = M(q) exp(S dq)): what the closure-row derivatives of derivatives.cpp assume.
bool constant_subspace(const std::string& name) {
  static const std::set<std::string> ok = {
      "JointModelRX",        "JointModelRY",       "JointModelRZ",
      "JointModelRUBX",      "JointModelRUBY",     "JointModelRUBZ",
      "JointModelPX",        "JointModelPY",       "JointModelPZ",
      "JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned", "JointModelPrismaticUnaligned",
      "JointModelFreeFlyer", "JointModelSpherical", "JointModelPlanar",
      "JointModelTranslation"};
  return ok.count(name) > 0;
}

struct OneDof {
  int iv, iq, cont;
};

OneDof one_dof(const pin::Model& model, std::size_t joint, const char* what) {
  if (joint == 0 || joint >= model.joints.size())
    throw std::invalid_argument(std::string(what) + ": joint index " + std::to_string(joint) +
                                " is not a joint of the model");
  const auto& j = model.joints[joint];
  if (j.nv() != 1 || (j.nq() != 1 && j.nq() != 2))
    throw std::invalid_argument(std::string(what) + ": joint '" + model.names[joint] + "' (" + j.shortname() +
                                ") must have one degree of freedom");
  return {j.idx_v(), j.idx_q(), j.nq() == 2};
}

Eigen::Matrix<double, 3, 2> perpendicular_basis(const Vector3d& axis) {
  // (u1, u2, axis) right-handed and orthonormal (as ppm_pin.models.closures did)
  const Vector3d helper = std::abs(axis[0]) < 0.9 ? Vector3d::UnitX() : Vector3d::UnitY();
  Vector3d u1 = axis.cross(helper);
  u1.normalize();
  const Vector3d u2 = axis.cross(u1);
  Eigen::Matrix<double, 3, 2> U;
  U.col(0) = u1;
  U.col(1) = u2;
  return U;
}

}  // namespace

ChainModel::ChainModel(const pin::Model& model_in, const std::vector<ClosureSpec>& closure_specs,
                       const std::vector<CouplingSpec>& coupling_specs, const std::vector<SpringSpec>& spring_specs,
                       const std::vector<std::size_t>& independent, const VectorXd& q_ref, bool warm)
    : model(model_in), warm_start(warm) {
  nq = model.nq;
  nv = model.nv;
  floating = model.njoints > 1 && model.joints[1].shortname() == "JointModelFreeFlyer";
  for (int j = 1 + (floating ? 1 : 0); j < model.njoints; ++j) {
    const std::string name = model.joints[j].shortname();
    if (name == "JointModelFreeFlyer")
      throw std::invalid_argument("joint '" + model.names[j] + "' is a free-flyer below the root");
    if (name.find("Mimic") != std::string::npos)
      throw std::invalid_argument("joint '" + model.names[j] +
                                  "' is a mimic joint: give the coupling as a closure-chain coupling instead");
  }
  for (int j = 1; j < model.njoints; ++j) {
    if (model.joints[j].nq() != model.joints[j].nv()) vector_space = false;
    if (!constant_subspace(model.joints[j].shortname()) && unsupported_joint.empty())
      unsupported_joint = "'" + model.names[j] + "' (" + model.joints[j].shortname() + ")";
  }
  constant_subspaces = unsupported_joint.empty();
  if (q_ref.size() != nq || !q_ref.allFinite())
    throw std::invalid_argument("q_reference must hold " + std::to_string(nq) + " finite values");
  q_reference = q_ref;

  // closures: rows in order, point rows first in each
  int row = 0;
  for (const ClosureSpec& c : closure_specs) {
    if (c.type != POINT && c.type != WELD && c.type != AXIS)
      throw std::invalid_argument("closure type " + std::to_string(c.type) + " is not point (0), weld (1) or axis (2)");
    if (c.frame1 >= model.frames.size() || c.frame2 >= model.frames.size())
      throw std::invalid_argument("a closure frame index is not a frame of the model");
    Closure k;
    k.type = c.type;
    k.start = row;
    k.joint1 = static_cast<int>(model.frames[c.frame1].parentJoint);
    k.joint2 = static_cast<int>(model.frames[c.frame2].parentJoint);
    k.M1 = model.frames[c.frame1].placement;
    k.M2 = model.frames[c.frame2].placement;
    k.axis.setZero();
    k.U.setZero();
    if (c.type == AXIS) {
      const double n = c.axis.norm();
      if (!(n > 1e-12) || !c.axis.allFinite())
        throw std::invalid_argument("an axis closure needs a finite, nonzero axis");
      k.axis = c.axis / n;
      k.U = perpendicular_basis(k.axis);
    }
    const int n_rows = c.type == POINT ? 3 : (c.type == WELD ? 6 : 5);
    for (int r = 0; r < n_rows; ++r) row_kind.push_back(r < 3 ? LINEAR : ANGULAR);
    row += n_rows;
    closures.push_back(k);
  }
  for (const CouplingSpec& c : coupling_specs) {
    const OneDof a = one_dof(model, c.joint, "coupling"), b = one_dof(model, c.reference, "coupling");
    if (!std::isfinite(c.ratio) || !std::isfinite(c.offset))
      throw std::invalid_argument("a coupling's ratio and offset must be finite");
    couplings.push_back({row, a.iv, a.iq, a.cont, b.iv, b.iq, b.cont, c.ratio, c.offset});
    row_kind.push_back(ANGULAR);
    ++row;
  }
  m = row;
  for (const SpringSpec& s : spring_specs) {
    const OneDof a = one_dof(model, s.joint, "joint spring");
    if (!std::isfinite(s.stiffness) || !std::isfinite(s.damping) || !std::isfinite(s.reference))
      throw std::invalid_argument("a joint spring's stiffness, damping and reference must be finite");
    springs.push_back({a.iv, a.iq, a.cont, s.stiffness, s.damping, s.reference});
  }

  // scales: lengths against the largest joint or closure-frame offset from its parent joint [m]
  double scale = 0.0;
  for (int j = 1; j < model.njoints; ++j) scale = std::max(scale, model.jointPlacements[j].translation().norm());
  for (const Closure& c : closures) scale = std::max({scale, c.M1.translation().norm(), c.M2.translation().norm()});
  length_scale = scale > 1e-9 ? scale : 1.0;
  linear_v.assign(nv, 0);
  for (int j = 1; j < model.njoints; ++j) {
    const std::vector<char> lin = linear_velocities(model.joints[j]);
    for (std::size_t k = 0; k < lin.size(); ++k) linear_v[model.joints[j].idx_v() + k] = lin[k];
  }
  row_w.resize(m);
  for (int r = 0; r < m; ++r) row_w[r] = row_kind[r] == LINEAR ? 1.0 : length_scale;
  col_w.resize(nv);
  v_scale.resize(nv);
  for (int i = 0; i < nv; ++i) {
    col_w[i] = linear_v[i] ? 1.0 : 1.0 / length_scale;
    v_scale[i] = linear_v[i] ? 1.0 / length_scale : 1.0;
  }

  // independent coordinates
  std::vector<double> xs;
  std::set<int> taken;
  int k = 0;
  for (std::size_t i = 0; i < independent.size(); ++i) {
    const std::size_t jid = independent[i];
    if (jid == 0 || jid >= model.joints.size())
      throw std::invalid_argument("independent joint index " + std::to_string(jid) + " is not a joint of the model");
    const auto& joint = model.joints[jid];
    if (floating && jid == 1) {
      if (i != 0) throw std::invalid_argument("the free-flyer root must be the first independent joint");
      ind_kind.push_back(FREE);
      ind_q.push_back(joint.idx_q());
      for (int r = 0; r < 6; ++r) ind_v.push_back(joint.idx_v() + r);
      for (int r = 0; r < 7; ++r) xs.push_back(1.0);
      k += 7;
    } else {
      const OneDof d = one_dof(model, jid, "independent coordinate");
      ind_kind.push_back(d.cont ? UNBOUNDED : SCALAR);
      ind_q.push_back(d.iq);
      ind_v.push_back(d.iv);
      xs.push_back(linear_v[d.iv] ? 1.0 / length_scale : 1.0);
      x_scalar.push_back(k);
      v_scalar.push_back(d.iv);
      ++k;
    }
  }
  for (int i : ind_v)
    if (!taken.insert(i).second) throw std::invalid_argument("an independent joint is named twice");
  nu = static_cast<int>(ind_v.size());
  nx = k;
  x_scale = Eigen::Map<VectorXd>(xs.data(), static_cast<Index>(xs.size()));
  for (int i = 0; i < nv; ++i)
    if (!taken.count(i)) dep_v.push_back(i);
  nd = m ? static_cast<int>(dep_v.size()) : 0;
  if (!m && !dep_v.empty())
    throw std::invalid_argument("without closures or couplings every velocity coordinate must be independent");
  Wa.resize(m, nd);
  for (int r = 0; r < m; ++r)
    for (int j = 0; j < nd; ++j) Wa(r, j) = row_w[r] * col_w[dep_v[j]];

  // tables of the derivatives
  col_body.assign(nv, 0);
  for (int i = 1; i < model.njoints; ++i)
    for (int c = 0; c < model.joints[i].nv(); ++c) col_body[model.joints[i].idx_v() + c] = i;
  frame_cols.assign(2 * closures.size(), std::vector<int>());
  for (std::size_t f = 0; f < frame_cols.size(); ++f)
    for (pin::JointIndex j : model.supports[frame_joint(f)]) {
      if (j == 0) continue;
      for (int c = 0; c < model.joints[j].nv(); ++c) frame_cols[f].push_back(model.joints[j].idx_v() + c);
    }
}

ChainData::ChainData(const ChainModel& c)
    : cm(c),
      model(c.model),
      closures(c.closures),
      couplings(c.couplings),
      springs(c.springs),
      ind_v(c.ind_v),
      dep_v(c.dep_v),
      ind_kind(c.ind_kind),
      ind_q(c.ind_q),
      x_scalar(c.x_scalar),
      v_scalar(c.v_scalar),
      row_w(c.row_w),
      col_w(c.col_w),
      x_scale(c.x_scale),
      v_scale(c.v_scale),
      q_reference(c.q_reference),
      nq(c.nq),
      nv(c.nv),
      m(c.m),
      nu(c.nu),
      nx(c.nx),
      nd(c.nd),
      data(c.model) {
  K = MatrixXd::Zero(m, nv);
  phi = VectorXd::Zero(m);
  kd = VectorXd::Zero(m);
  A = MatrixXd::Zero(m, nd);
  P = MatrixXd::Zero(nd, m);
  Q = MatrixXd::Zero(m, nd);
  R = MatrixXd::Zero(nd, nd);
  Rinv = MatrixXd::Zero(nd, nd);
  rj = VectorXd::Zero(nd);
  Ss = MatrixXd::Zero(nv, nu + 1);
  for (int i = 0; i < nu; ++i) Ss(ind_v[i], i) = 1.0;
  dv = VectorXd::Zero(nv);
  du = VectorXd::Zero(nv);
  v = VectorXd::Zero(nv);
  tau = VectorXd::Zero(nv);
  qw = VectorXd::Zero(nq);
  trial = VectorXd::Zero(nq);
  predicted_dq = VectorXd::Zero(nv);
  zero_v = VectorXd::Zero(nv);
  tpw = VectorXd::Zero(nv);
  Cuw = VectorXd::Zero(nu);
  Mrw = MatrixXd::Zero(nu, nu);
  llt = Eigen::LLT<MatrixXd>(nu);
  Jj = Matrix6x::Zero(6, nv);
  J1 = Matrix6x::Zero(6, nv);
  J2 = Matrix6x::Zero(6, nv);
}

}  // namespace ppm
