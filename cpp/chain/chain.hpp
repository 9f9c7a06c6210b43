// The closed-chain dynamics of ppm_pin: an open Pinocchio tree plus loop closures and joint
// couplings, reduced to independent coordinates. The one implementation of closures, assembly,
// the reduced dynamics, forward and inverse dynamics and their derivatives; ppm_pin.models.
// closed_chain is its Python front (input checks, the mobility analysis, typed errors).
//
// Mathematics (the docstrings of ppm_pin/models/closed_chain.py give them in full):
//   closure rows  phi(q) = 0, K(q) v = 0, K vdot + k(q, v) = 0 (point, weld, axis, coupling);
//   velocity map  v = S u, vdot = S u' + s, S = P [I; -K_D^+ K_I], s = P [0; -K_D^+ k];
//   reduced       M_u u' + C_u = F, M_u = S^T M S, C_u = S^T (M s + h - tau_p).
// Units: SI ([m], [rad], [kg], [N], [N m], [s]). Layout: every matrix handed in or out is
// row-major (numpy's C order); state vectors are plain arrays of doubles.
//
// Model and data are separate, as in Pinocchio: a ChainModel is immutable once built and can be
// shared; a ChainData holds one evaluator's workspace (Pinocchio's Data, the work arrays, the warm
// start of the assembly and the details of the last failure). One ChainData per thread.
//
// The translation units split the work by job (model.cpp: construction; closures.cpp: the closure
// rows; assembly.cpp: Newton, damped Newton, the dependent solve and the velocity map;
// dynamics.cpp: reduced, forward and inverse dynamics and RK4; derivatives.cpp: their derivatives),
// so that they compile in parallel and each stays small.
#pragma once

#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

#include <Eigen/Cholesky>

#include <cmath>
#include <string>
#include <vector>

namespace ppm {

namespace pin = pinocchio;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;
typedef Eigen::Matrix<double, 6, Eigen::Dynamic> Matrix6x;
typedef Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> RowMatrix;
// Pinocchio's algorithms are explicitly instantiated in libpinocchio_default for arguments of this
// type (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION): a call with exactly these arguments compiles to a
// call into the library, any other argument type instantiates the whole algorithm again in the
// translation unit (crba: 40 s and 1.9 GB of compiler memory instead of 6 s and 0.6 GB).
typedef Eigen::Ref<const VectorXd> CRef;

// Per-state outcome of every evaluation. Anything but OK comes with the numbers its typed Python
// error needs in ChainData::failure.
enum Status {
  OK = 0,
  NOT_CLOSED = 1,    // Newton and damped Newton did not close the loops (failure.residual)
  SINGULAR = 2,      // K_D lost rank or sigma < singular_tol (failure.sigma)
  BAD_QUATERNION = 3,  // a free-flyer root's x[3:7] is not a unit quaternion (failure.value: its norm)
  NOT_PD = 4,        // the reduced mass matrix is not positive definite
  ERROR = 5,         // a C++ exception (failure.message)
  NOT_FINITE = 6,    // the outputs of this state are written but not finite
  OUT_OF_BOX = 7,    // x outside the data's input box (failure.index: the first coordinate outside)
  NOT_SUPPORTED = 8,  // a computation this model cannot do (failure.message says which and why)
  BAD_INPUT = 9,     // a non-finite input, or a wrong size (failure.message)
};

const char* status_name(int status);

// Defaults of the numerical method; ppm_pin.models.closed_chain documents each.
constexpr double ASSEMBLY_TOLERANCE = 1e-13;  // closure residual [m] at which assembly stops
constexpr double SINGULARITY_TOLERANCE = 1e-3;  // smallest allowed sigma of W_r K_D W_c
constexpr double WARM_START_RADIUS = 0.2;       // largest x change for a warm start (scaled)
constexpr double QUATERNION_TOLERANCE = 1e-6;   // | |quaternion| - 1 | allowed in x
constexpr int MAX_NEWTON_STEPS = 30;
constexpr int MAX_DAMPED_STEPS = 200;

enum ClosureType { POINT = 0, WELD = 1, AXIS = 2 };
enum IndKind { FREE = 0, SCALAR = 1, UNBOUNDED = 2 };
enum RowKind { LINEAR = 0, ANGULAR = 1 };

// A closure between two frames of the model (frame 1 on the parent side).
struct ClosureSpec {
  int type;            // POINT, WELD or AXIS
  std::size_t frame1;  // frame ids in the model
  std::size_t frame2;
  Vector3d axis;       // hinge axis in frame 1 (AXIS only; unit)
};

// v_joint = ratio v_reference (and q_joint = ratio q_reference + offset), 1-DoF joints.
struct CouplingSpec {
  std::size_t joint;
  std::size_t reference;
  double ratio, offset;
};

// A joint spring and damper on a 1-DoF joint: tau = -k (q - ref) - d v.
struct SpringSpec {
  std::size_t joint;
  double stiffness, damping, reference;
};

struct Closure {
  int type;
  int start;                       // first row
  int joint1, joint2;              // parent joints of the two frames
  pin::SE3 M1, M2;                 // frame placements in their parent joints
  Vector3d axis;                   // hinge axis (frame 1), AXIS
  Eigen::Matrix<double, 3, 2> U;   // basis perpendicular to axis (frame 1), AXIS
};

struct Coupling {
  int row, iv, iq, cont, iv_ref, iq_ref, cont_ref;
  double ratio, offset;
};

struct Spring {
  int iv, iq, cont;
  double k, d, ref;
};

class ChainModel {
 public:
  // model: the tree with the closure frames; independent: the joints of the independent
  // coordinates in order (a free-flyer root first); q_reference: the cold Newton start.
  // Throws std::invalid_argument naming what is wrong.
  ChainModel(const pin::Model& model, const std::vector<ClosureSpec>& closures,
             const std::vector<CouplingSpec>& couplings, const std::vector<SpringSpec>& springs,
             const std::vector<std::size_t>& independent, const VectorXd& q_reference, bool warm_start);

  pin::Model model;
  int nq = 0, nv = 0, m = 0, nu = 0, nx = 0, nd = 0;
  std::vector<Closure> closures;
  std::vector<Coupling> couplings;
  std::vector<Spring> springs;
  std::vector<int> ind_v, dep_v, ind_kind, ind_q, x_scalar, v_scalar;
  std::vector<int> row_kind;        // LINEAR or ANGULAR, per row
  std::vector<char> linear_v;       // velocity coordinate is a length rate (else an angle rate)
  VectorXd row_w, col_w, x_scale, v_scale, q_reference;
  double length_scale = 1.0;
  bool vector_space = true, warm_start = true, floating = false;
  double assembly_tol = ASSEMBLY_TOLERANCE, warm_radius = WARM_START_RADIUS,
         singular_tol = SINGULARITY_TOLERANCE, quat_atol = QUATERNION_TOLERANCE;
  int max_newton = MAX_NEWTON_STEPS, max_damped = MAX_DAMPED_STEPS;
  // derived tables of the derivatives (derivatives.cpp)
  std::vector<int> col_body;                 // body (joint index) of each velocity column
  std::vector<std::vector<int>> frame_cols;  // support columns of each closure frame's body
  bool constant_subspaces = true;            // every joint's motion subspace constant in its frame
  std::string unsupported_joint;             // the first joint that is not (derivatives refuse it)
  MatrixXd Wa;                               // row_w x col_w on the dependent columns (m, nd)

  int frame_joint(std::size_t f) const { return f % 2 ? closures[f / 2].joint2 : closures[f / 2].joint1; }
  const pin::SE3& frame_placement(std::size_t f) const {
    return f % 2 ? closures[f / 2].M2 : closures[f / 2].M1;
  }
};

// Details of the last state that did not end OK.
struct Failure {
  int status = OK;
  double sigma = 0.0;     // SINGULAR: the smallest singular value found
  double residual = 0.0;  // NOT_CLOSED: the closure residual reached [m]
  double value = 0.0;     // BAD_QUATERNION: the norm; OUT_OF_BOX: the value outside
  long index = -1;        // OUT_OF_BOX: the coordinate outside
  std::string message;    // ERROR, NOT_SUPPORTED, BAD_INPUT
  std::vector<double> x;  // OUT_OF_BOX: the independent coordinates outside the box (an RK4 stage's)
};

class ChainData {
 public:
  explicit ChainData(const ChainModel& model);
  ChainData(const ChainData&) = delete;
  ChainData& operator=(const ChainData&) = delete;

  const ChainModel& cm;
  // the model's fields under the names the algorithms use
  const pin::Model& model;
  const std::vector<Closure>& closures;
  const std::vector<Coupling>& couplings;
  const std::vector<Spring>& springs;
  const std::vector<int>&ind_v, &dep_v, &ind_kind, &ind_q, &x_scalar, &v_scalar;
  const VectorXd &row_w, &col_w, &x_scale, &v_scale, &q_reference;
  const int nq, nv, m, nu, nx, nd;

  pin::Data data;
  Failure failure;
  VectorXd box_lo, box_hi;  // the input box on x (empty: none)
  bool force_warm = false;  // warm-start inside rk4_held even when the model does not
  bool guess_first = false;  // a guess comes before the warm start (assemble from_guess)

  // ---- one-state operations: a Status, outputs row-major; guess: a full configuration (nq) to
  // start Newton from instead of the warm start or q_reference (x is set into it), or null
  // from_guess: the guess comes before the warm start (continue from that configuration's branch)
  int assemble(const double* x, const double* guess, double* q_out, bool from_guess = false);
  int dynamics(const double* x, const double* u, const double* guess, double* M, double* C);
  int forward(const double* x, const double* u, const double* F, const double* guess, double* out);
  int inverse(const double* x, const double* u, const double* ud, const double* guess, double* out);
  int full_state(const double* x, const double* u, const double* guess, double* q_out, double* v_out);
  int velocity_map(const double* x, const double* guess, double* S_out);
  int dynamics_from_full_state(const double* q, const double* v, double* M, double* C);
  // full accelerations (nv), closure forces (m, world rows: ID - tau = K^T lambda) and the norm of
  // the closure acceleration K a + k
  int solve_constrained(const double* x, const double* u, const double* F, const double* guess, double* ddq,
                        double* lambda, double* residual);
  int inverse_derivatives(const double* x, const double* u, const double* ud, const double* guess, double* Fx,
                          double* Fu, double* Fud);
  int forward_derivatives(const double* x, const double* u, const double* F, const double* guess, double* Qx,
                          double* Qu, double* QF);
  // n RK4 steps of h with F held from (x0, u0): the state after each step in xs (n, nx), us (n, nu)
  int rk4_held(const double* x0, const double* u0, const double* F, const double* guess, double h, long n,
               double* xs, double* us);
  // at a full configuration q: every row of phi (m), K (m, nv) unweighted, and with v the drift k
  int closure_terms(const double* q, const double* v, double* phi, double* K, double* k);
  // the position gap [m] of each closure at q
  int closure_gaps(const double* q, double* out);
  // damped Newton from q (in place) on the velocity columns cols (minimum-norm steps); the
  // weighted residual reached [m] in *residual
  int close(double* q, const std::vector<int>& cols, double* residual);
  int in_box_status(const double* x);

  void reset_warm() { has_warm = false; }

  // ---- internals (public: the translation units share them)
  MatrixXd K, Ss, P, A, T, MC, Q, R, Rinv;
  VectorXd rj, phi, kd, dv, du, v, tau, qw, tpw, Cuw, trial, predicted_dq, zero_v;
  Matrix6x J1, J2, Jj;
  MatrixXd Mrw;
  Eigen::LLT<MatrixXd> llt;  // of M_u, forward dynamics
  double sigma = 0.0;
  bool P_ok = false, P_fresh = false, predicted = false, acc_gf = false;
  bool has_warm = false, warm_P_ok = false;
  VectorXd warm_x, warm_q;
  MatrixXd warm_P, warm_K;

  // closures.cpp
  void frame_jacobian(int joint, const pin::SE3& oMf, Matrix6x& J);
  void closure_rows(const VectorXd& q, bool with_phi);
  void drift();
  pin::Motion joint_acceleration(int joint) const;
  void frame_classical(int joint, const pin::SE3& M, Eigen::Matrix<double, 6, 1>& acc, Vector3d& w);
  double closure(const VectorXd& q);  // phi, K at q; the weighted residual norm
  static double joint_scalar(const VectorXd& q, int iq, int cont) {
    return cont ? std::atan2(q[iq + 1], q[iq]) : q[iq];
  }
  // assembly.cpp
  void dependent_solve();
  void scale_P();
  bool qr_solve();
  void integrate(const VectorXd& q, const VectorXd& d, VectorXd& out);
  bool newton(VectorXd& q);
  double damped_newton(VectorXd& q, const std::vector<int>& cols);
  int set_x(VectorXd& q, const double* x);
  int start(const double* x, const double* guess, bool predict, VectorXd& q);
  int assemble_q(const double* x, const double* guess, VectorXd& q);
  int dependent_map();
  void fill_S();
  void fill_s();
  int state(const double* x, const double* u, const double* guess, int mode, VectorXd& q);
  // dynamics.cpp
  void passive(const VectorXd& q, const VectorXd& vel, VectorXd& out) const;
  void reduced(const VectorXd& q, const VectorXd& vel, double* Mu, double* Cu);
  int forward_q(const double* x, const double* u, const double* F, const double* guess, double* out);
  bool box_failed = false;
  bool in_box(const VectorXd& xv);
  // derivatives.cpp
  std::vector<Matrix6x> dVq, dAq, dAv, dJ;
  std::vector<Vector3d> fW, fAL;
  MatrixXd dVqc, dCqc, dCvc;
  RowMatrix dtq, dtv;
  MatrixXd dMf, dW, dSS, dVd, dAd, dAud;
  RowMatrix dX, dDh;
  VectorXd d_a, d_tau, d_lam, d_tp;
  VectorXd fq, fqdd, fCu, l_inv;
  RowMatrix fGx, fGu, fMr;
  Eigen::LLT<MatrixXd> fllt;
  std::vector<Eigen::Matrix<double, 6, Eigen::Dynamic>> body_S;
  std::vector<double> s_dep;
  bool deriv_sized = false;
  void derivative_work();
  void acceleration_derivatives();
  void force_derivative(const VectorXd& lam);
  void pack_S();
  void times_S(const double* a, Index rows, Index rs, Index cs, double* out) const;
  void times_S(const MatrixXd& A, double* out) const { times_S(A.data(), A.rows(), 1, A.rows(), out); }
  void times_S(const RowMatrix& A, double* out) const { times_S(A.data(), A.rows(), A.cols(), 1, out); }
  void S_transpose_times(Index c0, Index cols, double* out) const;
  int inverse_derivatives_q(const VectorXd& q, const VectorXd& ud, double* Fx, double* Fu, double* Mu);
  void llt_solve(double* B, Index cols);

  int fail(int status) {
    failure.status = status;
    return status;
  }
};

bool all_finite(const double* a, long n);

}  // namespace ppm
