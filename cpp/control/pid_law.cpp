// The sampled PID computed-torque law of eq. (18): see pid_law.hpp.
#include "pid_law.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

namespace ppm {

namespace {

int sign(double x) { return (x > 0.0) - (x < 0.0); }  // numpy.sign on numbers

}  // namespace

PidLaw::PidLaw(int n_, double period, std::vector<double> kp, std::vector<double> ki, std::vector<double> kd,
               int gain_rows_, std::vector<double> alpha, bool alpha_per_run_, std::vector<double> limit,
               bool anti_windup_, std::vector<char> from_error, std::vector<char> estimate)
    : n(n_),
      T(period),
      gain_rows(gain_rows_),
      alpha_per_run(alpha_per_run_),
      anti_windup(anti_windup_),
      kp_(std::move(kp)),
      ki_(std::move(ki)),
      kd_(std::move(kd)),
      alpha_(std::move(alpha)),
      limit_(std::move(limit)),
      from_error_(std::move(from_error)),
      estimate_(std::move(estimate)) {
  const std::size_t g = static_cast<std::size_t>(gain_rows) * n;
  if (n < 1 || gain_rows < 1 || kp_.size() != g || ki_.size() != g || kd_.size() != g)
    throw std::invalid_argument("PidLaw: kp, ki and kd must hold gain_rows x n values");
  if (alpha_.empty() || limit_.size() != static_cast<std::size_t>(n) || from_error_.empty() || estimate_.empty())
    throw std::invalid_argument("PidLaw: alpha, from_error and estimate need 1 or n_runs values, limit n");
  if (!(T > 0.0)) throw std::invalid_argument("PidLaw: the period must be > 0 s");
}

std::string PidLaw::check_runs(long runs) const {
  const auto fits = [runs](std::size_t size) { return size == 1 || static_cast<long>(size) == runs; };
  if (gain_rows != 1 && gain_rows != runs)
    return "the controller has per-run gains for " + std::to_string(gain_rows) + " runs, the readings have " +
           std::to_string(runs);
  if (!fits(alpha_.size()))
    return "the controller has per-run derivative cutoffs for " + std::to_string(alpha_.size()) +
           " runs, the readings have " + std::to_string(runs);
  if (!fits(from_error_.size()))
    return "the controller has a per-run derivative_source for " + std::to_string(from_error_.size()) +
           " runs, the readings have " + std::to_string(runs);
  if (!fits(estimate_.size()))
    return "the controller has a per-run velocity_source for " + std::to_string(estimate_.size()) +
           " runs, the readings have " + std::to_string(runs);
  return "";
}

double PidLaw::u_of(long r, int j, double a, double e, double z, double edot) const {
  // numpy's a_d + kp * e + ki * z + kd * edot, left to right
  return ((a + gain(kp_, r, j) * e) + gain(ki_, r, j) * z) + gain(kd_, r, j) * edot;
}

void PidLaw::pre(long runs, const double* q_meas, const double* q_d, long q_d_rows, const double* qd_d,
                 long qd_d_rows, const double* a_d, long a_d_rows, double* e, double* edot, double* v_model) {
  const std::size_t size = static_cast<std::size_t>(runs) * n;
  const bool fresh = !started || runs_ != runs;  // the first sample, or another batch size: afresh
  p_e_.resize(size);
  p_s_.resize(size);
  p_w_.resize(size);
  p_u_.resize(size);
  p_z_.resize(size);
  for (long r = 0; r < runs; ++r) {
    const double* qdr = q_d + (q_d_rows == 1 ? 0 : r) * n;
    const double* vdr = qd_d + (qd_d_rows == 1 ? 0 : r) * n;
    const double* adr = a_d + (a_d_rows == 1 ? 0 : r) * n;
    const bool from_err = switch_of(from_error_, r), est = switch_of(estimate_, r);
    const double al = alpha(r);
    for (int j = 0; j < n; ++j) {
      const long i = r * n + j;
      const double ei = qdr[j] - q_meas[i];
      const double s = from_err ? ei : q_meas[i];
      // a position derivative starts at the profile's velocity (at rest: 0), an error's at 0
      const double s_prev = fresh ? s : s_prev_[i];
      const double w_prev = fresh ? (from_err ? 0.0 : vdr[j]) : w_[i];
      const double z = fresh ? 0.0 : z_[i];
      const double raw = (s - s_prev) / T;
      const double w = (alpha_per_run && al == 1.0) ? raw : w_prev + al * (raw - w_prev);
      const double rest = vdr[j] - w;
      const double ed = from_err ? w : rest;
      const double v_hat = from_err ? rest : w;
      e[i] = ei;
      edot[i] = ed;
      v_model[i] = est ? v_hat : vdr[j];
      p_e_[i] = ei;
      p_s_[i] = s;
      p_w_[i] = w;
      p_z_[i] = z;
      p_u_[i] = u_of(r, j, adr[j], ei, z, ed);
    }
  }
  p_runs_ = runs;
  p_fresh_ = fresh;
}

void PidLaw::post(const double* M, const double* C, double* force, double* demand, double* z_used) {
  if (p_runs_ < 0) throw std::logic_error("PidLaw.post without a pending sample (call pre first)");
  const long runs = p_runs_;
  for (long r = 0; r < runs; ++r)
    for (int i = 0; i < n; ++i) {
      double acc = 0.0;  // M u summed from j = 0 up, then + C
      const double* Mi = M + (r * n + i) * n;
      for (int j = 0; j < n; ++j) acc += Mi[j] * p_u_[r * n + j];
      demand[r * n + i] = acc + C[r * n + i];
    }
  const long size = runs * n;
  saturate(runs, demand, force);
  std::copy(p_z_.begin(), p_z_.begin() + size, z_used);
  // z + T e where the axis integrates, z + (T e) * 0 where the anti-windup holds it
  std::vector<double> mask(size);
  integrate_mask(runs, demand, p_e_.data(), mask.data());
  for (long i = 0; i < size; ++i) p_z_[i] = p_z_[i] + (T * p_e_[i]) * mask[i];
}

void PidLaw::commit() {
  if (p_runs_ < 0) return;
  const std::size_t size = static_cast<std::size_t>(p_runs_) * n;
  z_.assign(p_z_.begin(), p_z_.begin() + size);
  s_prev_.assign(p_s_.begin(), p_s_.begin() + size);
  w_.assign(p_w_.begin(), p_w_.begin() + size);
  runs_ = p_runs_;
  started = true;
  p_runs_ = -1;
}

void PidLaw::demand(long runs, const double* M, const double* C, const double* a_d, long a_d_rows, const double* e,
                    const double* z, const double* edot, double* out) const {
  std::vector<double> u(n);
  for (long r = 0; r < runs; ++r) {
    const double* adr = a_d + (a_d_rows == 1 ? 0 : r) * n;
    for (int j = 0; j < n; ++j) u[j] = u_of(r, j, adr[j], e[r * n + j], z[r * n + j], edot[r * n + j]);
    for (int i = 0; i < n; ++i) {
      double acc = 0.0;
      const double* Mi = M + (r * n + i) * n;
      for (int j = 0; j < n; ++j) acc += Mi[j] * u[j];
      out[r * n + i] = acc + C[r * n + i];
    }
  }
}

void PidLaw::saturate(long count, const double* demand, double* out) const {
  for (long r = 0; r < count; ++r)
    for (int j = 0; j < n; ++j) {
      const double lim = limit_[j], d = demand[r * n + j];
      // numpy.minimum(numpy.maximum(d, -lim), lim)
      const double lo = d < -lim ? -lim : d;
      out[r * n + j] = lo > lim ? lim : lo;
    }
}

void PidLaw::integrate_mask(long runs, const double* demand, const double* e, double* out) const {
  for (long r = 0; r < runs; ++r)
    for (int j = 0; j < n; ++j) {
      const long i = r * n + j;
      const bool saturated = anti_windup && std::abs(demand[i]) > limit_[j];
      out[i] = saturated && sign(e[i]) == sign(demand[i]) ? 0.0 : 1.0;
    }
}

}  // namespace ppm
