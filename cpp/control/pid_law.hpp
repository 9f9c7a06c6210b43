// The sampled PID computed-torque law of eq. (18) (Cheung & Hung 2005), for n independent
// coordinates and a batch of runs: the one implementation of the law. The Python controller
// (ppm_pin.control.controller.ComputedTorqueController) holds one PidLaw and calls it around its
// model's M, C; the compiled closed loop (closed_loop in the bindings) calls the same functions
// beside the plant's RK4 steps.
//
//   e = q^d - q_meas                                   position error [m or rad]
//   s = e (derivative_source "error") or q_meas ("measurement")
//   w <- w + alpha ((s - s_prev) / T - w)              filtered backward difference, alpha = 1 - exp(-wc T)
//   edot = w, v_hat = qd^d - w   ("error")   or   v_hat = w, edot = qd^d - w   ("measurement")
//   u = a^d + Kp e + Ki z + Kd edot                    commanded acceleration (eq. (18)'s bracket)
//   tau_demand = M(q_meas, v_model) u + C(q_meas, v_model),  v_model = v_hat or qd^d ("profile")
//   tau = clip(tau_demand, -limit, limit)              saturation, per coordinate
//   z <- z + T e, except where saturated and sign(e) = sign(tau_demand) (conditional integration)
//
// Units are each coordinate's (m and N for a slider, rad and N m for a revolute joint); T [s].
// The arithmetic is numpy's elementwise arithmetic in the same order (the Python controller's
// results before this law moved here are reproduced to the bit for n <= 2: M u is summed from
// j = 0 up, where numpy's einsum pairs terms from n = 3 on). No fused multiply-adds
// (-ffp-contract=off): the same rounding on every machine.
#pragma once

#include <string>
#include <vector>

namespace ppm {

class PidLaw {
 public:
  // kp, ki, kd: gain_rows x n (row-major; gain_rows 1 = one set for every run); alpha: one value, or
  // one per run (alpha_per_run: a run with alpha == 1 takes the raw difference); limit: n values
  // (+inf: none); from_error, estimate: one value or one per run.
  PidLaw(int n, double period, std::vector<double> kp, std::vector<double> ki, std::vector<double> kd,
         int gain_rows, std::vector<double> alpha, bool alpha_per_run, std::vector<double> limit,
         bool anti_windup, std::vector<char> from_error, std::vector<char> estimate);

  const int n;
  const double T;
  const int gain_rows;
  const bool alpha_per_run, anti_windup;

  // "" when a batch of `runs` runs fits the per-run options, else what does not
  std::string check_runs(long runs) const;
  // Forget the integral and the filter (the next sample starts afresh).
  void reset() { started = false; }

  // The sample's first half, for `runs` runs: readings q_meas (runs, n); the profile q_d, qd_d
  // (rows 1 or runs, n) and the feedforward acceleration a_d (rows 1 or runs, n). Writes the
  // error e, its rate edot and the velocity for the model v_model (runs, n); keeps the sample
  // pending for post().
  void pre(long runs, const double* q_meas, const double* q_d, long q_d_rows, const double* qd_d, long qd_d_rows,
           const double* a_d, long a_d_rows, double* e, double* edot, double* v_model);
  // The second half: the model's M (runs, n, n) and C (runs, n) at (q_meas, v_model) give the
  // saturated force, the demand and the integral this sample used (runs, n). The sample stays
  // pending until commit() (a caller whose plant fails can drop it: the state is the last commit's).
  void post(const double* M, const double* C, double* force, double* demand, double* z_used);
  // Make the pending sample the law's state (integral, filter, previous signal).
  void commit();

  // The law's pieces on any batch (the continuous-time loop and tests use them): eq. (18) before
  // saturation, rows of a_d 1 or runs; the saturation; the conditional-integration mask (1.0
  // integrate, 0.0 hold).
  void demand(long runs, const double* M, const double* C, const double* a_d, long a_d_rows, const double* e,
              const double* z, const double* edot, double* out) const;
  void saturate(long count, const double* demand, double* out) const;
  void integrate_mask(long runs, const double* demand, const double* e, double* out) const;

  // the committed state (runs_ x n), for inspection
  long state_runs() const { return started ? runs_ : 0; }
  const std::vector<double>& integral() const { return z_; }

 private:
  std::vector<double> kp_, ki_, kd_, alpha_, limit_;
  std::vector<char> from_error_, estimate_;
  bool started = false;
  long runs_ = 0;
  std::vector<double> z_, s_prev_, w_;  // committed state
  // the pending sample
  long p_runs_ = -1;
  std::vector<double> p_e_, p_s_, p_w_, p_u_, p_z_;
  bool p_fresh_ = false;

  double gain(const std::vector<double>& g, long r, int j) const { return g[(gain_rows == 1 ? 0 : r) * n + j]; }
  bool switch_of(const std::vector<char>& s, long r) const { return s.size() == 1 ? s[0] : s[r]; }
  double alpha(long r) const { return alpha_.size() == 1 ? alpha_[0] : alpha_[r]; }
  double u_of(long r, int j, double a, double e, double z, double edot) const;
};

}  // namespace ppm
