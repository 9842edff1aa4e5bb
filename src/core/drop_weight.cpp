// Drop-weight identification: phase detection, one Ceres problem over the
// whole run, eqs. 23-25 with propagated uncertainty.
//
// The loss. An encoder count is the angle rounded down to a multiple of
// q = 2 pi / cpr at edges fixed on the wheel, so the reading error of a moving
// wheel is uniform over one count: mean q/2 (absorbed by the offset c) and
// variance q^2 / 12, bounded, with no outliers. For zero-mean, bounded,
// finite-variance errors least squares is the right estimator (the
// Gauss-Markov argument; a robust loss would only throw away information,
// since no residual is ever far out), so each residual is plain least squares
// scaled by sigma_q = q / sqrt(12). Two refinements make it honest:
// - Samples in a run of equal counts (the wheel at rest, or slower than one
//   count per sample) do not carry independent errors: a wheel standing still
//   gives one reading however often it is sampled. Each sample of a run of k
//   equal counts gets weight 1/sqrt(k), so a run weighs as one reading and
//   the long rest and stopped phases do not pin the offset c.
// - The covariance is (J^T J)^-1 in units of sigma_q^2, multiplied by the
//   weighted residuals' chi-square per degree of freedom when that exceeds one
//   (model error, backlash, noise beyond quantisation), never shrunk below it.
#include "core/drop_weight.hpp"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <optional>

#include "core/constants.hpp"
#include "core/error.hpp"
#include "core/least_squares.hpp"

namespace boram {
namespace {

double scalar_of(double v) { return v; }
template <typename T, int N>
double scalar_of(const ceres::Jet<T, N>& v) {
  return v.a;
}

// The exponential approach of w_dot = a - k w from w(0) = w0 (k >= 0):
//   w(u) = w0 e^{-k u} + a u f1(k u),  theta(u) = theta0 + w0 u f1(k u) + a u^2 f2(k u)
// with f1(x) = (1 - e^{-x}) / x and f2(x) = (x - 1 + e^{-x}) / x^2, both 1 and
// 1/2 at x = 0 (the constant-acceleration parabola). Near 0 they are taken
// from their series, where the closed forms cancel.
template <typename T>
T decay_f1(const T& x) {
  using std::expm1;
  if (std::abs(scalar_of(x)) < 1e-2) {
    return 1.0 - x * (1.0 / 2 - x * (1.0 / 6 - x * (1.0 / 24 - x / 120.0)));
  }
  return -expm1(-x) / x;
}
template <typename T>
T decay_f2(const T& x) {
  using std::expm1;
  if (std::abs(scalar_of(x)) < 1e-2) {
    return 0.5 - x * (1.0 / 6 - x * (1.0 / 24 - x * (1.0 / 120 - x / 720.0)));
  }
  return (x + expm1(-x)) / (x * x);
}
// log(1 + x) / x, 1 at x = 0.
template <typename T>
T log1p_ratio(const T& x) {
  using std::log1p;
  if (std::abs(scalar_of(x)) < 1e-2) {
    return 1.0 - x * (0.5 - x * (1.0 / 3 - x * (0.25 - x / 5.0)));
  }
  return log1p(x) / x;
}

// The model of drop_weight.hpp, for doubles and Ceres jets; p = [c, t0, td,
// a1, a2], k = b / J.
//   accelerating (eqs. 23-24 with b w): (J + m r^2) w_dot = m g r - tau_f - b w,
//     so w_dot = a1 - k1 w with a1 = (m g r - tau_f) / (J + m r^2) and
//     k1 = b / (J + m r^2) = k (g - r a1) / (g - r a2) (from J = m r (g - r a1)
//     / (a1 - a2), eqs. 23-25);
//   coasting (eq. 25 with b w): J w_dot = -tau_f - b w, so w_dot = a2 - k w
//     with a2 = -tau_f / J;
//   stopped when w reaches 0: u_s = log(1 + k w_d / |a2|) / k after the detach.
// k = 0 is the piecewise parabola. `rate` (optional) receives d theta / dt.
template <typename T>
T model_angle(double t, const T* p, const T& k, double rp, double g, T* rate = nullptr) {
  const T& c = p[0];
  const T& t0 = p[1];
  const T& td = p[2];
  const T& a1 = p[3];
  const T& a2 = p[4];
  if (t < t0) {  // rest
    if (rate) *rate = T(0.0);
    return c;
  }
  const T k1 = k * (g - rp * a1) / (g - rp * a2);
  if (t < td) {  // accelerating from rest
    const T u = t - t0;
    const T x = k1 * u;
    if (rate) *rate = a1 * u * decay_f1(x);
    return c + a1 * u * u * decay_f2(x);
  }
  const T d = td - t0;  // coasting from the detach angle and rate
  const T xd = k1 * d;
  const T wd = a1 * d * decay_f1(xd);
  const T theta_d = c + a1 * d * d * decay_f2(xd);
  T u = t - td;
  bool stopped = false;
  if (a2 < 0.0) {
    const T us = wd / -a2 * log1p_ratio(k * wd / -a2);  // the rate reaches zero
    if (u > us) {
      u = us;
      stopped = true;
    }
  }
  const T x = k * u;
  if (rate) {
    using std::exp;
    *rate = stopped ? T(0.0) : wd * exp(-x) + a2 * u * decay_f1(x);
  }
  return theta_d + wd * u * decay_f1(x) + a2 * u * u * decay_f2(x);
}

// One encoder sample: r = w (theta(t; p, k) - theta_measured) / sigma_q.
struct AngleResidual {
  template <typename T>
  bool operator()(const T* const p, const T* const k, T* residual) const {
    residual[0] = scale * (model_angle(t_s, p, k[0], rp, g) - theta_rad);
    return true;
  }
  static ceres::CostFunction* Create(double t_s, double theta_rad, double scale, double rp,
                                     double g) {
    return new ceres::AutoDiffCostFunction<AngleResidual, 1, 5, 1>(
        new AngleResidual{t_s, theta_rad, scale, rp, g});
  }
  const double t_s, theta_rad, scale, rp, g;
};

// The quantiser's own likelihood. A count n says the angle lies in one cell,
// e = theta(t) - n q in [-q/2, q/2) once the offset c is fitted; with edges
// jittered by N(0, s^2) (edge placement, timing), the probability of the
// reading is L(e) = Phi((q/2 - e) / s) - Phi((-q/2 - e) / s). The cost
// f = -log L is flat inside the cell and grows as ((|e| - q/2) / s)^2 / 2
// outside; residual r = sqrt(2 f), so that the sum of squares is -2 log of
// the likelihood. Returns r and dr/de.
}  // namespace

std::pair<double, double> drop_weight_cell_residual(double e, double q, double s) {
  const double sign = e < 0 ? -1 : 1;
  e = std::fabs(e);
  const double x1 = (e - 0.5 * q) / s;  // > 0: outside the cell
  const double x2 = (e + 0.5 * q) / s;
  const double inv_sqrt2 = 1 / std::sqrt(2.0), inv_sqrt2pi = 1 / std::sqrt(2 * kPi);
  auto pdf = [&](double x) { return inv_sqrt2pi * std::exp(-0.5 * x * x); };
  double f = 0, df = 0;  // f = -log L, df = d f / d e
  if (x1 < 0) {
    // Inside: 1 - L = Phi(x1) + Phi(-x2), both small tails.
    const double tail = 0.5 * std::erfc(-x1 * inv_sqrt2) + 0.5 * std::erfc(x2 * inv_sqrt2);
    f = -std::log1p(-tail);
    df = (pdf(x1) - pdf(x2)) / (s * (1 - tail));
  } else if (x1 < 8) {
    const double L = 0.5 * (std::erfc(x1 * inv_sqrt2) - std::erfc(x2 * inv_sqrt2));
    f = -std::log(L);
    df = (pdf(x1) - pdf(x2)) / (s * L);
  } else {
    // Far outside: log Phi(-x) = -x^2/2 - log(x sqrt(2 pi)) + log(1 - 1/x^2 + 3/x^4).
    const double x2inv = 1 / (x1 * x1);
    const double series = 1 - x2inv + 3 * x2inv * x2inv;
    f = 0.5 * x1 * x1 + std::log(x1 * std::sqrt(2 * kPi)) - std::log(series);
    df = x1 / (s * series);  // the Mills ratio phi(x) / Phi(-x)
  }
  if (!(f > 1e-300)) return {0.0, 0.0};
  const double r = std::sqrt(2 * f);
  return {r, sign * df / r};
}

namespace {

// One encoder sample under the quantiser's likelihood (derivatives of the
// model by forward-mode jets, then the chain rule through dr/de).
class CellResidual : public ceres::SizedCostFunction<1, 5, 1> {
 public:
  CellResidual(double t_s, double theta_rad, double q, double s, double rp, double g)
      : t_s_(t_s), theta_rad_(theta_rad), q_(q), s_(s), rp_(rp), g_(g) {}
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    using Jet = ceres::Jet<double, 6>;
    Jet p[5];
    for (int i = 0; i < 5; ++i) p[i] = Jet(parameters[0][i], i);
    const Jet k(parameters[1][0], 5);
    const Jet theta = model_angle(t_s_, p, k, rp_, g_);
    const double e = theta.a - theta_rad_;
    auto [r, dr] = drop_weight_cell_residual(e, q_, s_);
    residuals[0] = r;
    if (jacobians != nullptr) {
      if (jacobians[0] != nullptr) {
        for (int i = 0; i < 5; ++i) jacobians[0][i] = dr * theta.v[i];
      }
      if (jacobians[1] != nullptr) jacobians[1][0] = dr * theta.v[5];
    }
    return std::isfinite(r);
  }

 private:
  double t_s_, theta_rad_, q_, s_, rp_, g_;
};

void check_setup(const DropWeightSetup& s) {
  auto positive = [](double v, const char* name) {
    if (!(std::isfinite(v) && v > 0)) {
      throw Error(fmt::format("{} = {} must be positive and finite", name, v));
    }
  };
  positive(s.load_mass_kg, "load_mass_kg");
  positive(s.pulley_radius_m, "pulley_radius_m");
  positive(s.gravity_m_s2, "gravity_m_s2");
}

// theta at time t by linear interpolation between samples (clamped).
double interpolate(const std::vector<double>& t, const std::vector<double>& y, double at) {
  if (at <= t.front()) return y.front();
  if (at >= t.back()) return y.back();
  auto hi = static_cast<std::size_t>(std::upper_bound(t.begin(), t.end(), at) - t.begin());
  const std::size_t lo = hi - 1;
  const double f = (at - t[lo]) / (t[hi] - t[lo]);
  return y[lo] + f * (y[hi] - y[lo]);
}

// Least-squares parabola y = alpha + beta u + gamma u^2 (u = t - centre)
// over samples [from, to); false when fewer than 3 samples or singular.
struct Parabola {
  double centre = 0, alpha = 0, beta = 0, gamma = 0;
};
bool fit_parabola(const std::vector<double>& t, const std::vector<double>& y, std::size_t from,
                  std::size_t to, Parabola& out) {
  if (to <= from + 3) return false;
  out.centre = 0.5 * (t[from] + t[to - 1]);
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (std::size_t i = from; i < to; ++i) {
    const double u = t[i] - out.centre;
    const Eigen::Vector3d row(1, u, u * u);
    A += row * row.transpose();
    b += row * y[i];
  }
  Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
  if (ldlt.info() != Eigen::Success) return false;
  Eigen::Vector3d x = ldlt.solve(b);
  if (!x.allFinite()) return false;
  out.alpha = x(0);
  out.beta = x(1);
  out.gamma = x(2);
  return true;
}

std::size_t first_at_or_after(const std::vector<double>& t, double at) {
  return static_cast<std::size_t>(std::lower_bound(t.begin(), t.end(), at) - t.begin());
}

void check_trace(const EncoderTrace& trace) {
  if (trace.counts_per_rev <= 0) {
    throw Error(fmt::format("encoder_cpr = {} must be positive", trace.counts_per_rev));
  }
  if (trace.t_s.size() != trace.counts.size()) {
    throw Error(
        fmt::format("{} times for {} encoder counts", trace.t_s.size(), trace.counts.size()));
  }
  if (trace.t_s.size() < 2) {
    throw Error(fmt::format("only {} samples: the wheel never moved", trace.t_s.size()));
  }
}

void check_phase_samples(std::size_t accelerating, std::size_t coasting, std::size_t min) {
  if (accelerating < min) {
    throw Error(
        fmt::format("the accelerating phase has {} samples (need at least {}): log at a "
                    "higher rate or drop the weight further",
                    accelerating, min));
  }
  if (coasting < min) {
    throw Error(
        fmt::format("the coasting phase has {} samples (need at least {}): the wheel "
                    "stopped right after the detach",
                    coasting, min));
  }
}

}  // namespace

void check_drop_weight_physical(const DropWeightFit& fit) {
  if (!(fit.inertia_kgm2 > 0)) {
    throw Error(
        fmt::format("J = {:.4g} kg m^2 is not positive (not physical): tau_g = {:.4g} N m "
                    "(an acceleration of {:.4g} rad/s^2 at or above g / r_p: wrong mass "
                    "or pulley radius?)",
                    fit.inertia_kgm2, fit.tau_g_Nm, fit.accel_rad_s2));
  }
  if (!(fit.friction_torque_Nm > 0)) {
    throw Error(
        fmt::format("tau_f = {:.4g} N m is not positive (not physical): the wheel did not "
                    "slow down after the detach (a2 = {:.4g} rad/s^2)",
                    fit.friction_torque_Nm, fit.decel_rad_s2));
  }
}

DropWeightTorques drop_weight_torques(double a1, double a2, const DropWeightSetup& s) {
  check_setup(s);
  DropWeightTorques out;
  out.tau_g_Nm = s.load_mass_kg * s.pulley_radius_m * (s.gravity_m_s2 - s.pulley_radius_m * a1);
  out.inertia_kgm2 = out.tau_g_Nm / (a1 - a2);      // from eqs. 23 and 25
  out.friction_torque_Nm = -out.inertia_kgm2 * a2;  // eq. 25
  return out;
}

Eigen::Matrix<double, 3, 2> drop_weight_torques_jacobian(double a1, double a2,
                                                         const DropWeightSetup& s) {
  check_setup(s);
  const double m = s.load_mass_kg, r = s.pulley_radius_m;
  const double tau_g = m * r * (s.gravity_m_s2 - r * a1);
  const double span = a1 - a2;
  const double J = tau_g / span;
  Eigen::Matrix<double, 3, 2> G;
  G(0, 0) = -m * r * r;  // d tau_g / d a1
  G(0, 1) = 0;
  G(1, 0) = (G(0, 0) * span - tau_g) / (span * span);  // d J / d a1
  G(1, 1) = tau_g / (span * span);                     // d J / d a2
  G(2, 0) = -a2 * G(1, 0);                             // d tau_f / d a1, tau_f = -J a2
  G(2, 1) = -J - a2 * G(1, 1);
  return G;
}

double drop_weight_angle(double t, const DropWeightParams& p, DropWeightParams* gradient) {
  const double theta = model_angle(t, p.data(), 0.0, 0.0, 1.0);  // k = 0
  if (gradient == nullptr) return theta;
  const double t0 = p(1), td = p(2), a1 = p(3), a2 = p(4);
  DropWeightParams& g = *gradient;
  g.setZero();
  g(0) = 1;
  if (t < t0) return theta;
  if (t < td) {
    const double u = t - t0;
    g(1) = -a1 * u;
    g(3) = 0.5 * u * u;
    return theta;
  }
  const double d = td - t0;
  const double u = t - td;
  if (a2 < 0 && u > -a1 * d / a2) {  // stopped: theta_s = c + a1 d^2 / 2 - (a1 d)^2 / (2 a2)
    g(1) = -a1 * d * (1 - a1 / a2);
    g(2) = a1 * d * (1 - a1 / a2);
    g(3) = 0.5 * d * d - a1 * d * d / a2;
    g(4) = 0.5 * a1 * a1 * d * d / (a2 * a2);
    return theta;
  }
  g(1) = -a1 * d - a1 * u;  // coasting
  g(2) = (a1 - a2) * u;
  g(3) = 0.5 * d * d + d * u;
  g(4) = 0.5 * u * u;
  return theta;
}

DropWeightPhases detect_drop_weight_phases(const EncoderTrace& trace,
                                           std::size_t min_phase_samples) {
  check_trace(trace);
  const std::vector<double>& t = trace.t_s;
  const std::vector<std::int64_t>& counts = trace.counts;
  const std::size_t n = t.size();
  const std::int64_t c0 = counts.front();
  std::size_t extreme = 0;
  for (std::size_t i = 1; i < n; ++i) {
    if (std::llabs(counts[i] - c0) > std::llabs(counts[extreme] - c0)) extreme = i;
  }
  const std::int64_t travel = counts[extreme] - c0;
  if (std::llabs(travel) < kDropWeightMinMotionCounts) {
    throw Error(fmt::format(
        "the wheel never moved: its count changed by at most {} (need at "
        "least {} counts); was the weight already down? (wind the string back onto the rim)",
        std::llabs(travel), kDropWeightMinMotionCounts));
  }
  DropWeightPhases ph;
  ph.direction = travel > 0 ? 1 : -1;
  ph.quantum_rad = 2 * kPi / trace.counts_per_rev;
  std::vector<double> theta(n);
  for (std::size_t i = 0; i < n; ++i) {
    theta[i] = static_cast<double>(ph.direction * (counts[i] - c0)) * ph.quantum_rad;
  }
  ph.first_move = 0;
  while (counts[ph.first_move] == c0) ++ph.first_move;
  ph.last_move = n - 1;
  while (counts[ph.last_move] == counts[ph.last_move - 1]) --ph.last_move;

  // The rate, smoothed over +-h, on a grid over the motion: its peak is the
  // detach (the rate rises under the weight, falls under friction alone).
  const double t_begin = t[ph.first_move > 0 ? ph.first_move - 1 : 0];
  const double t_end = t[ph.last_move];
  const double motion_s = t_end - t_begin;
  const double dt = (t.back() - t.front()) / static_cast<double>(n - 1);
  const double h = std::max(motion_s / 100, 2.5 * dt);
  // The grid stays h inside the motion, so that the end of a log cut short
  // does not look like a slowing wheel.
  constexpr int kGrid = 400;
  std::vector<double> rate(kGrid + 1);
  int peak = 0;
  const double grid_begin = t_begin + h, grid_s = std::max(motion_s - 2 * h, 0.0);
  for (int k = 0; k <= kGrid; ++k) {
    const double at = grid_begin + grid_s * k / kGrid;
    rate[k] = (interpolate(t, theta, at + h) - interpolate(t, theta, at - h)) / (2 * h);
    if (rate[k] > rate[peak]) peak = k;
  }
  ph.peak_rate_rad_s = rate[peak];
  ph.detach_time_s = grid_begin + grid_s * peak / kGrid;
  bool slowed = false;
  for (int k = peak + 1; k <= kGrid; ++k) slowed = slowed || rate[k] < 0.7 * rate[peak];
  if (!slowed) {
    throw Error(
        fmt::format("no detach found: the wheel was still speeding up at the end of its "
                    "motion (t = {:.4g} s); let the string leave the rim and the wheel "
                    "coast to a stop",
                    t_end));
  }
  ph.stop_time_s = t_end;

  const std::size_t detach = first_at_or_after(t, ph.detach_time_s);
  const std::size_t accel_samples = detach - std::min(detach, ph.first_move);
  const std::size_t coast_samples = ph.last_move + 1 - std::min(ph.last_move + 1, detach);
  check_phase_samples(accel_samples, coast_samples, min_phase_samples);

  // Starting values: a parabola through each phase, away from the detach.
  Parabola up, down;
  const std::size_t up_end = first_at_or_after(t, ph.detach_time_s - 1.5 * h);
  const std::size_t down_begin = first_at_or_after(t, ph.detach_time_s + 1.5 * h);
  const std::size_t up_begin = ph.first_move > 0 ? ph.first_move - 1 : 0;
  ph.release_time_s = t_begin;
  ph.accel_rad_s2 = ph.peak_rate_rad_s / std::max(ph.detach_time_s - t_begin, dt);
  if (fit_parabola(t, theta, up_begin, std::max(up_end, up_begin), up) && up.gamma > 0) {
    ph.accel_rad_s2 = 2 * up.gamma;
    const double vertex = up.centre - up.beta / (2 * up.gamma);
    ph.release_time_s = std::clamp(vertex, t.front() - motion_s, t[ph.first_move]);
  }
  ph.decel_rad_s2 = -ph.peak_rate_rad_s / std::max(t_end - ph.detach_time_s, dt);
  if (fit_parabola(t, theta, down_begin, ph.last_move + 1, down) && down.gamma < 0) {
    ph.decel_rad_s2 = 2 * down.gamma;
  }
  ph.initial_angle_rad = 0;
  return ph;
}

const char* drop_weight_friction_name(DropWeightFriction f) {
  return f == DropWeightFriction::kCoulomb ? "coulomb" : "coulomb+viscous";
}

double drop_weight_viscous_angle(double t, const DropWeightParams& p, double k, double rp,
                                 double g) {
  return model_angle(t, p.data(), k, rp, g);
}

double drop_weight_viscous_rate(double t, const DropWeightParams& p, double k, double rp,
                                double g) {
  double rate = 0;
  model_angle(t, p.data(), k, rp, g, &rate);
  return rate;
}

Eigen::Matrix<double, 4, 3> drop_weight_viscous_jacobian(double a1, double a2, double k,
                                                         const DropWeightSetup& s) {
  const Eigen::Matrix<double, 3, 2> G = drop_weight_torques_jacobian(a1, a2, s);
  const double J = drop_weight_torques(a1, a2, s).inertia_kgm2;
  Eigen::Matrix<double, 4, 3> out = Eigen::Matrix<double, 4, 3>::Zero();
  out.block<3, 2>(0, 0) = G;
  out(3, 0) = k * G(1, 0);  // b = k J
  out(3, 1) = k * G(1, 1);
  out(3, 2) = J;
  return out;
}

namespace {

// What every structure's fit shares: the samples as angles in the direction
// of motion, and their weights.
struct FitData {
  const std::vector<double>& t;
  std::vector<double> theta, weight;
  double q = 0, sigma_q = 0, weight_sq = 0, rp = 0, g = 0;
};

struct StructureResult {
  DropWeightParams p = DropWeightParams::Zero();
  double k = 0;
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  double chi2 = 0, chi2_per_dof = 0;
  bool cell_likelihood = false;
  bool at_bound = false;  // viscous, stopped at k = 0 without converging: Coulomb again
  int iterations = 0;
  std::vector<std::string> warnings;
};

SolverSettings solver_settings(const DropWeightOptions& options) {
  SolverSettings solver;
  solver.max_iterations = options.max_iterations;
  return solver;
}

// k's constraint: held at 0 (Coulomb) or bounded below by 0 (viscous).
void constrain_decay(ceres::Problem& problem, double* k, bool viscous) {
  if (viscous) {
    problem.SetParameterLowerBound(k, 0, 0.0);
  } else {
    problem.SetParameterBlockConstant(k);
  }
}

// The least-squares covariance of [p, k] at its own solution, in units of
// sigma_q^2, scaled up by the chi-square per degree of freedom when the
// residuals exceed quantisation (for Coulomb the k row and column are zero).
Eigen::Matrix<double, 6, 6> least_squares_covariance(ceres::Problem& problem, DropWeightParams& p,
                                                     double& k, bool viscous, double chi2_per_dof) {
  const std::vector<double*> blocks =
      viscous ? std::vector<double*>{p.data(), &k} : std::vector<double*>{p.data()};
  const std::vector<int> sizes = viscous ? std::vector<int>{5, 1} : std::vector<int>{5};
  const std::optional<Eigen::MatrixXd> cov =
      parameter_covariance(problem, blocks, sizes, std::max(1.0, chi2_per_dof));
  if (!cov || !cov->allFinite()) {
    throw Error("the fit is degenerate: its covariance cannot be computed", ErrorKind::kFitFailed);
  }
  Eigen::Matrix<double, 6, 6> out = Eigen::Matrix<double, 6, 6>::Zero();
  out.topLeftCorner(cov->rows(), cov->cols()) = *cov;
  return out;
}

// Stage 2: the quantiser's own likelihood, started from the least-squares
// solution (p, k). Its estimate is kept when it converges; its curvature is
// not used as the uncertainty (it is overconfident as soon as the encoder's
// edges are not evenly spaced, docs/drop-weight.md), so the least-squares
// covariance stays the reported one: conservative for this estimate. When it
// does not converge, p and k are left at the least-squares solution and
// `out` gets a warning.
void refine_by_cell_likelihood(const FitData& d, DropWeightParams& p, double& k, bool viscous,
                               const DropWeightOptions& options, StructureResult& out) {
  const DropWeightParams least_squares = p;
  const double least_squares_k = k;
  const double s = options.edge_jitter_counts * d.q;
  ceres::Problem cells;
  for (std::size_t i = 0; i < d.t.size(); ++i) {
    // A Cauchy loss beyond 3 edge-jitter deviations outside the cell: a
    // glitched count must not pull the fit.
    cells.AddResidualBlock(new CellResidual(d.t[i], d.theta[i], d.q, s, d.rp, d.g),
                           new ceres::CauchyLoss(3.0), p.data(), &k);
  }
  constrain_decay(cells, &k, viscous);
  const SolveSummary summary = solve_least_squares(cells, solver_settings(options));
  if (summary.usable && summary.converged && p.allFinite() && std::isfinite(k) && p(2) > p(1) &&
      p(3) > 0) {
    out.cell_likelihood = true;
    out.iterations += summary.iterations;
  } else {
    p = least_squares;
    k = least_squares_k;
    out.warnings.push_back(
        fmt::format("the quantiser-likelihood refinement did not converge ({}); reporting the "
                    "least-squares fit",
                    summary.termination));
  }
}

// One structure: stage 1 (least squares, covariance), then stage 2 (the
// quantiser's likelihood). Coulomb holds k at 0; viscous bounds it below by
// 0. Throws boram::Error when stage 1 does not converge or its covariance
// cannot be computed.
StructureResult fit_structure(const FitData& d, DropWeightParams p, double k, bool viscous,
                              const DropWeightOptions& options) {
  const std::size_t n = d.t.size();
  const int parameters = viscous ? 6 : 5;
  if (!viscous) k = 0;
  ceres::Problem problem;
  for (std::size_t i = 0; i < n; ++i) {
    problem.AddResidualBlock(
        AngleResidual::Create(d.t[i], d.theta[i], d.weight[i] / d.sigma_q, d.rp, d.g), nullptr,
        p.data(), &k);
  }
  constrain_decay(problem, &k, viscous);
  const SolveSummary summary = solve_least_squares(problem, solver_settings(options));
  StructureResult out;
  out.iterations = summary.iterations;
  // The viscous structure creeping along its bound k = 0 may run out of
  // iterations there: that is the Coulomb solution again, not a failure.
  const bool at_bound = viscous && summary.usable && summary.out_of_iterations && p.allFinite() &&
                        std::isfinite(k) && k * (p(2) - p(1)) < 1e-6;
  out.at_bound = at_bound;
  if (at_bound) {
    out.p = p;
    out.k = k;
    out.chi2 = summary.chi2();
    return out;
  }
  if (!(summary.usable && summary.converged && p.allFinite() && std::isfinite(k))) {
    throw Error(not_converged_message(summary, "the fit"), ErrorKind::kFitFailed);
  }
  out.chi2 = summary.chi2();
  out.chi2_per_dof = residual_variance(summary.final_cost, d.weight_sq, parameters);
  out.covariance = least_squares_covariance(problem, p, k, viscous, out.chi2_per_dof);
  if (options.cell_likelihood) refine_by_cell_likelihood(d, p, k, viscous, options, out);
  out.p = p;
  out.k = k;
  return out;
}

// Least-squares straight line, or line with a hinge, through (w_i, y_i) with
// standard deviations s_i: y = alpha + beta w [+ h max(0, w - w_c)].
// Returns the chi-square; `coef` receives (alpha, beta, h).
double weighted_fit(const std::vector<double>& w, const std::vector<double>& y,
                    const std::vector<double>& sd, double hinge, bool with_hinge,
                    Eigen::Vector3d& coef) {
  const int m = with_hinge ? 3 : 2;
  Eigen::MatrixXd A(static_cast<Eigen::Index>(w.size()), m);
  Eigen::VectorXd b(static_cast<Eigen::Index>(w.size()));
  for (std::size_t i = 0; i < w.size(); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    A(r, 0) = 1 / sd[i];
    A(r, 1) = w[i] / sd[i];
    if (with_hinge) A(r, 2) = std::max(0.0, w[i] - hinge) / sd[i];
    b(r) = y[i] / sd[i];
  }
  Eigen::VectorXd x = A.colPivHouseholderQr().solve(b);
  coef.setZero();
  for (int i = 0; i < m; ++i) coef(i) = x(i);
  return (A * x - b).squaredNorm();
}

}  // namespace

namespace {

// The hinge test on one phase, [t_from, t_to]: the coast (the wheel slows,
// y = its deceleration) or the pull (the wheel speeds up, y = its
// acceleration). Either way a brake above w_c lowers y there.
DropWeightBraking hinge_test(const std::vector<double>& t, const std::vector<double>& theta,
                             double q, double td, double ts, bool coasting) {
  DropWeightBraking out;
  out.in_pull = !coasting;
  // The coasting samples, a little away from the detach and the stop.
  const std::size_t begin = first_at_or_after(t, td);
  const std::size_t end = first_at_or_after(t, ts);
  if (end <= begin + 40) return out;
  const double dt = (t[end - 1] - t[begin]) / static_cast<double>(end - 1 - begin);
  const std::size_t from = first_at_or_after(t, td + 2 * dt);
  const std::size_t to = first_at_or_after(t, ts - 2 * dt);
  if (to <= from + 40) return out;
  // Windows of equal travel: the angle left to the stop goes as the square of
  // the rate, so the windows crowd where the wheel is fast.
  constexpr std::size_t kMinSamples = 8;
  const double start_angle = theta[from], travel = theta[to - 1] - theta[from];
  if (!(travel > 40 * q)) return out;
  // 40 windows on the coast; on the pull, which is shorter, windows of at
  // least 8 counts each (10 to 40 of them).
  const int kWindows = coasting ? 40 : std::clamp(static_cast<int>(travel / (8 * q)), 10, 40);
  const double sigma_q = q / std::sqrt(12.0);
  // Each window's rate at its centre (a local parabola) and its variance
  // under independent errors of sigma_q; the deceleration at a window is the
  // central difference of its neighbours' rates (the rates are far better
  // determined than one window's own curvature).
  std::vector<double> centre, beta, var_beta;
  std::size_t lo = from;
  for (int k = 1; k <= kWindows; ++k) {
    const double bound = start_angle + travel * k / kWindows;
    std::size_t hi = lo;
    while (hi < to && (theta[hi] < bound || k == kWindows)) ++hi;
    if (hi >= lo + kMinSamples && theta[hi - 1] - theta[lo] >= 6 * q) {
      Parabola pb;
      if (fit_parabola(t, theta, lo, hi, pb)) {
        Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
        for (std::size_t i = lo; i < hi; ++i) {
          const double u = t[i] - pb.centre;
          const Eigen::Vector3d row(1, u, u * u);
          A += row * row.transpose();
        }
        centre.push_back(pb.centre);
        beta.push_back(pb.beta);
        var_beta.push_back(std::max(A.inverse()(1, 1), 0.0) * sigma_q * sigma_q);
      }
    }
    lo = hi;
  }
  std::vector<double> rate, decel, sd;
  for (std::size_t i = 1; i + 1 < beta.size(); ++i) {
    const double span = centre[i + 1] - centre[i - 1];
    if (!(span > 0)) continue;
    rate.push_back(beta[i]);
    decel.push_back((beta[i + 1] - beta[i - 1]) / span);
    sd.push_back(std::sqrt(var_beta[i + 1] + var_beta[i - 1]) / span);
  }
  if (rate.empty()) return out;
  if (coasting) {
    // Start after the fastest window: a braked run's fitted detach can sit
    // early, and a difference across the peak rate is not coasting.
    const auto fastest =
        static_cast<std::size_t>(std::max_element(rate.begin(), rate.end()) - rate.begin()) + 1;
    rate.erase(rate.begin(), rate.begin() + static_cast<std::ptrdiff_t>(fastest));
    decel.erase(decel.begin(), decel.begin() + static_cast<std::ptrdiff_t>(fastest));
    sd.erase(sd.begin(), sd.begin() + static_cast<std::ptrdiff_t>(fastest));
  } else if (rate.size() > 2) {
    // End two windows before the detach: a difference across the detach is
    // not the pull.
    rate.resize(rate.size() - 2);
    decel.resize(decel.size() - 2);
    sd.resize(sd.size() - 2);
  }
  out.windows = rate.size();
  if (out.windows < 8) return out;
  Eigen::Vector3d line;
  out.chi2_line = weighted_fit(rate, decel, sd, 0, false, line);
  // The hinge at each window's rate, keeping at least 2 windows above it and
  // 4 below.
  std::vector<double> sorted = rate;
  std::sort(sorted.begin(), sorted.end());
  double best = HUGE_VAL;
  Eigen::Vector3d best_coef = Eigen::Vector3d::Zero();
  for (std::size_t i = 3; i + 2 < sorted.size(); ++i) {
    Eigen::Vector3d coef;
    const double chi2 = weighted_fit(rate, decel, sd, sorted[i], true, coef);
    if (chi2 < best) {
      best = chi2;
      best_coef = coef;
      out.hinge_rate_rad_s = sorted[i];
    }
  }
  if (!std::isfinite(best)) return out;
  // Scale both by the hinge model's own scatter when it exceeds the
  // quantisation (window errors beyond sigma_q).
  const double dof = static_cast<double>(out.windows) - 4;
  const double scale = std::max(1.0, best / dof);
  out.chi2_line /= scale;
  out.chi2_hinge = best / scale;
  out.top_rate_rad_s = sorted.back();
  std::size_t top = 0;
  for (std::size_t i = 0; i < rate.size(); ++i) {
    if (rate[i] > rate[top]) top = i;
  }
  out.top_decel_rad_s2 = decel[top];
  const double below = best_coef(0) + best_coef(1) * out.top_rate_rad_s;  // friction alone
  const double with_hinge = below + best_coef(2) * (out.top_rate_rad_s - out.hinge_rate_rad_s);
  out.line_decel_rad_s2 = below;
  // Braked: the hinge explains the windows far better than any line (a
  // chi-square drop of 25 for two extra parameters, the hinge's slope and
  // place), and it adds deceleration at speed: at the top rate at least a
  // quarter more than friction below the hinge gives.
  const double extra = below - with_hinge;  // > 0: more deceleration
  // On the pull, with fewer windows, a drop of 10 (p = 0.007 for two
  // parameters) with the same size of effect.
  const double min_drop = coasting ? 25 : 10;
  out.detected = out.chi2_line - out.chi2_hinge > min_drop && best_coef(2) < 0 &&
                 extra > 0.25 * std::abs(below) && std::abs(below) > 0;
  return out;
}

}  // namespace

DropWeightBraking detect_drop_weight_braking(const std::vector<double>& t,
                                             const std::vector<double>& theta, double q, double td,
                                             double ts) {
  return hinge_test(t, theta, q, td, ts, true);
}

DropWeightBraking detect_drop_weight_braking_in_pull(const std::vector<double>& t,
                                                     const std::vector<double>& theta, double q,
                                                     double release_s, double td) {
  return hinge_test(t, theta, q, release_s, td, false);
}

namespace {

// The samples as angles in the direction of motion from the first count,
// and their weights: 1/sqrt(k) for each sample of a run of k equal counts
// (when options.collapse_repeated_counts).
FitData fit_data(const EncoderTrace& trace, const DropWeightPhases& ph,
                 const DropWeightSetup& setup, const DropWeightOptions& options) {
  const std::size_t n = trace.t_s.size();
  FitData data{trace.t_s,
               {},
               {},
               ph.quantum_rad,
               ph.quantum_rad / std::sqrt(12.0),
               0,
               setup.pulley_radius_m,
               setup.gravity_m_s2};
  data.weight.assign(n, 1.0);
  if (options.collapse_repeated_counts) {
    std::size_t start = 0;
    for (std::size_t i = 1; i <= n; ++i) {
      if (i == n || trace.counts[i] != trace.counts[start]) {
        const double w = 1 / std::sqrt(static_cast<double>(i - start));
        for (std::size_t j = start; j < i; ++j) data.weight[j] = w;
        start = i;
      }
    }
  }
  for (double w : data.weight) data.weight_sq += w * w;
  data.theta.resize(n);
  const std::int64_t c0 = trace.counts.front();
  for (std::size_t i = 0; i < n; ++i) {
    data.theta[i] = static_cast<double>(ph.direction * (trace.counts[i] - c0)) * data.q;
  }
  return data;
}

// Both structures' fits: Coulomb from the detected phases, and (when asked)
// Coulomb + viscous from the Coulomb solution; a viscous fit that fails or
// is not physical is dropped with a note saying why.
struct StructureFits {
  StructureResult coulomb;
  std::optional<StructureResult> viscous;
  std::vector<std::string> viscous_notes;
};

StructureFits fit_structures(const FitData& data, const DropWeightPhases& ph,
                             const DropWeightSetup& setup, const DropWeightOptions& options) {
  DropWeightParams start;
  start << ph.initial_angle_rad, ph.release_time_s, ph.detach_time_s, ph.accel_rad_s2,
      ph.decel_rad_s2;
  StructureFits out;
  out.coulomb = fit_structure(data, start, 0, false, options);
  if (!options.consider_viscous) return out;
  // Coulomb + viscous, started from the Coulomb solution with a tenth of the
  // deceleration at the detach rate given to b.
  const StructureResult& coulomb = out.coulomb;
  std::optional<StructureResult>& viscous = out.viscous;
  const double wd = coulomb.p(3) * (coulomb.p(2) - coulomb.p(1));
  const double k0 = wd > 0 ? 0.1 * std::abs(coulomb.p(4)) / wd : 0.0;
  try {
    viscous = fit_structure(data, coulomb.p, k0, true, options);
    if (viscous->at_bound) {
      // b = 0 is the best viscous fit: the Coulomb fit is it, with one
      // parameter more.
      StructureResult same = coulomb;
      same.chi2_per_dof = coulomb.chi2 / std::max(data.weight_sq - 6, 1.0);
      viscous = same;
    }
    const DropWeightTorques tv = drop_weight_torques(viscous->p(3), viscous->p(4), setup);
    if (!(tv.inertia_kgm2 > 0 && tv.friction_torque_Nm > 0 && viscous->p(2) > viscous->p(1))) {
      out.viscous_notes.push_back(fmt::format(
          "the Coulomb + viscous fit is not physical (J {:.4g} kg m^2, tau_f {:.4g} N m); "
          "reporting Coulomb friction",
          tv.inertia_kgm2, tv.friction_torque_Nm));
      viscous.reset();
    }
  } catch (const Error& e) {
    out.viscous_notes.push_back(
        fmt::format("the Coulomb + viscous fit failed ({}); reporting Coulomb friction", e.what()));
    viscous.reset();
  }
  return out;
}

// The evidence for each structure (fit.structures, noise_scale,
// likelihood_ratio, viscous_p_value); returns whether the viscous one is
// chosen. Both structures' stage-1 chi-squares are in units of sigma_q^2; s,
// the larger model's chi-square per degree of freedom when above one, puts
// them in units of the noise actually seen (the same factor the covariance
// takes).
bool weigh_evidence(const StructureFits& fits, const FitData& data, const DropWeightSetup& setup,
                    const DropWeightOptions& options, DropWeightFit& fit) {
  const StructureResult& coulomb = fits.coulomb;
  const std::optional<StructureResult>& viscous = fits.viscous;
  const StructureResult& larger = viscous ? *viscous : coulomb;
  fit.noise_scale = std::max(1.0, larger.chi2_per_dof);
  const double log_n = std::log(std::max(data.weight_sq, 2.0));
  auto entry = [&](const StructureResult& r, DropWeightFriction f) {
    DropWeightStructureFit e;
    e.friction = f;
    e.parameters = f == DropWeightFriction::kCoulomb ? 5 : 6;
    e.chi2 = r.chi2;
    e.bic = r.chi2 / fit.noise_scale + e.parameters * log_n;
    e.aic = r.chi2 / fit.noise_scale + 2 * e.parameters;
    const DropWeightTorques tq = drop_weight_torques(r.p(3), r.p(4), setup);
    e.inertia_kgm2 = tq.inertia_kgm2;
    e.friction_torque_Nm = tq.friction_torque_Nm;
    e.viscous_friction_Nm_s_per_rad = r.k * tq.inertia_kgm2;
    return e;
  };
  fit.structures.push_back(entry(coulomb, DropWeightFriction::kCoulomb));
  if (!viscous) return false;
  fit.structures.push_back(entry(*viscous, DropWeightFriction::kCoulombViscous));
  fit.likelihood_ratio = std::max(0.0, (coulomb.chi2 - viscous->chi2) / fit.noise_scale);
  // Chi-square with one degree of freedom: P(X > L) = erfc(sqrt(L / 2)).
  fit.viscous_p_value = std::erfc(std::sqrt(fit.likelihood_ratio / 2));
  return fit.structures[1].bic < fit.structures[0].bic &&
         fit.viscous_p_value < options.viscous_significance && viscous->k > 0;
}

// The chosen structure's model: its parameters, phase times and each
// phase's samples. Throws when it has no accelerating phase, or a phase has
// too few samples.
void fill_phases(const StructureResult& chosen, bool viscous, const EncoderTrace& trace,
                 const DropWeightSetup& setup, const DropWeightOptions& options,
                 DropWeightFit& fit) {
  fit.decay_per_s = viscous ? chosen.k : 0;
  const DropWeightParams& p = chosen.p;
  fit.params = p;
  fit.initial_angle_rad = p(0);
  fit.release_time_s = p(1);
  fit.detach_time_s = p(2);
  fit.accel_rad_s2 = p(3);
  fit.decel_rad_s2 = p(4);
  if (!(fit.detach_time_s > fit.release_time_s) || !(fit.accel_rad_s2 > 0)) {
    throw Error(
        fmt::format("the fit found no accelerating phase (release {:.4g} s, detach "
                    "{:.4g} s, acceleration {:.4g} rad/s^2)",
                    fit.release_time_s, fit.detach_time_s, fit.accel_rad_s2));
  }
  {
    // The stop: where the model's rate reaches zero (drop_weight_angle's
    // clamp), td + log(1 + k w_d / |a2|) / k.
    const double k = fit.decay_per_s;
    const double k1 = k * (setup.gravity_m_s2 - setup.pulley_radius_m * fit.accel_rad_s2) /
                      (setup.gravity_m_s2 - setup.pulley_radius_m * fit.decel_rad_s2);
    const double d = fit.detach_time_s - fit.release_time_s;
    const double wd = fit.accel_rad_s2 * d * decay_f1(k1 * d);
    fit.stop_time_s =
        fit.decel_rad_s2 < 0
            ? fit.detach_time_s + wd / -fit.decel_rad_s2 * log1p_ratio(k * wd / -fit.decel_rad_s2)
            : HUGE_VAL;
  }
  for (double ti : trace.t_s) {
    if (ti < fit.release_time_s) {
      ++fit.samples_rest;
    } else if (ti < fit.detach_time_s) {
      ++fit.samples_accelerating;
    } else if (ti < fit.stop_time_s) {
      ++fit.samples_coasting;
    } else {
      ++fit.samples_stopped;
    }
  }
  check_phase_samples(fit.samples_accelerating, fit.samples_coasting, options.min_phase_samples);
}

// The residual RMS (unweighted, rad) of the reported solution, the
// deviations of its times and accelerations, and J, tau_f, tau_g (and b)
// with theirs (eqs. 23-25). Throws when J or tau_f is not physical.
void fill_torques(const StructureResult& chosen, bool viscous, const FitData& data,
                  const DropWeightSetup& setup, DropWeightFit& fit) {
  double sum_sq = 0;
  for (std::size_t i = 0; i < data.t.size(); ++i) {
    const double r = drop_weight_fitted_angle(data.t[i], fit) - data.theta[i];
    sum_sq += r * r;
  }
  fit.rmse_rad = std::sqrt(sum_sq / static_cast<double>(data.t.size()));
  auto sd = [&](int i) { return std::sqrt(std::max(0.0, chosen.covariance(i, i))); };
  fit.release_time_s_stddev = sd(1);
  fit.detach_time_s_stddev = sd(2);
  fit.accel_rad_s2_stddev = sd(3);
  fit.decel_rad_s2_stddev = sd(4);

  const DropWeightTorques torques = drop_weight_torques(fit.accel_rad_s2, fit.decel_rad_s2, setup);
  fit.tau_g_Nm = torques.tau_g_Nm;
  fit.inertia_kgm2 = torques.inertia_kgm2;
  fit.friction_torque_Nm = torques.friction_torque_Nm;
  // (a1, a2, k) -> (tau_g, J, tau_f, b); for Coulomb the k row and column
  // are zero.
  const Eigen::Matrix<double, 4, 3> G =
      drop_weight_viscous_jacobian(fit.accel_rad_s2, fit.decel_rad_s2, fit.decay_per_s, setup);
  Eigen::Matrix3d acc_cov = chosen.covariance.block<3, 3>(3, 3);
  if (!viscous) acc_cov.row(2).setZero(), acc_cov.col(2).setZero();
  const Eigen::Matrix4d torque_cov = G * acc_cov * G.transpose();
  fit.tau_g_Nm_stddev = std::sqrt(std::max(0.0, torque_cov(0, 0)));
  fit.inertia_kgm2_stddev = std::sqrt(std::max(0.0, torque_cov(1, 1)));
  fit.friction_torque_Nm_stddev = std::sqrt(std::max(0.0, torque_cov(2, 2)));
  if (viscous) {
    fit.viscous_friction_Nm_s_per_rad = fit.decay_per_s * fit.inertia_kgm2;
    fit.viscous_friction_Nm_s_per_rad_stddev = std::sqrt(std::max(0.0, torque_cov(3, 3)));
  }
  check_drop_weight_physical(fit);
}

// Speed-dependent braking (the driver's clamp diodes), looked for in the
// coast and then in the pull; a warning when found.
void look_for_braking(const EncoderTrace& trace, const DropWeightPhases& ph, const FitData& data,
                      DropWeightFit& fit) {
  const double q = data.q;
  fit.braking =
      detect_drop_weight_braking(trace.t_s, data.theta, q, fit.detach_time_s, fit.stop_time_s);
  if (!fit.braking.detected) {
    // The clamp can act in the pull, when the weight drives the wheel past
    // the clamp speed and the coast that follows is short.
    // From the first count that moved: a braked pull, fitted with a
    // constant torque, can put the fitted release well before it.
    const double pull_from = std::max(fit.release_time_s, trace.t_s[ph.first_move]);
    const DropWeightBraking pull =
        detect_drop_weight_braking_in_pull(trace.t_s, data.theta, q, pull_from, fit.detach_time_s);
    if (pull.detected) fit.braking = pull;
  }
  if (fit.braking.detected && fit.braking.in_pull) {
    const DropWeightBraking& b = fit.braking;
    fit.warnings.push_back(fmt::format(
        "the wheel is braked above {:.3g} rad/s: pulled by the weight at {:.3g} rad/s it "
        "accelerates at {:.3g} rad/s^2 where the pull seen below {:.3g} rad/s predicts {:.3g} "
        "rad/s^2 (over {} windows of the pull, a hinge at {:.3g} rad/s lowers the chi-square "
        "from {:.1f} to {:.1f}), which neither Coulomb nor viscous friction explains: the "
        "motor leads are probably still connected to the driver, whose clamp diodes conduct "
        "once the back-emf K w exceeds supply + 2 diode drops; unplug the motor leads for a "
        "drop-weight run (J and tau_f above are biased; `boram plan-drop` gives the drops "
        "that stay below the clamp voltage)",
        b.hinge_rate_rad_s, b.top_rate_rad_s, b.top_decel_rad_s2, b.hinge_rate_rad_s,
        b.line_decel_rad_s2, b.windows, b.hinge_rate_rad_s, b.chi2_line, b.chi2_hinge));
  } else if (fit.braking.detected) {
    const DropWeightBraking& b = fit.braking;
    fit.warnings.push_back(fmt::format(
        "the wheel is braked above {:.3g} rad/s: coasting at {:.3g} rad/s it decelerates at "
        "{:.3g} rad/s^2 where the friction seen below {:.3g} rad/s predicts {:.3g} rad/s^2 "
        "(over {} windows of the coast, a hinge at {:.3g} rad/s lowers the chi-square from "
        "{:.1f} to {:.1f}), which neither Coulomb nor viscous friction explains: the motor "
        "leads are probably still connected to the driver, whose clamp diodes conduct once "
        "the back-emf K w exceeds supply + 2 diode drops; unplug the motor leads for a "
        "drop-weight run (J and tau_f above are biased; `boram plan-drop` gives the drops "
        "that stay below the clamp voltage)",
        b.hinge_rate_rad_s, b.top_rate_rad_s, -b.top_decel_rad_s2, b.hinge_rate_rad_s,
        -b.line_decel_rad_s2, b.windows, b.hinge_rate_rad_s, b.chi2_line, b.chi2_hinge));
  }
}

}  // namespace

DropWeightFit fit_drop_weight(const EncoderTrace& trace, const DropWeightSetup& setup,
                              const DropWeightOptions& options) {
  check_setup(setup);
  const DropWeightPhases ph = detect_drop_weight_phases(trace, options.min_phase_samples);
  const FitData data = fit_data(trace, ph, setup, options);
  const StructureFits fits = fit_structures(data, ph, setup, options);

  DropWeightFit fit;
  fit.direction = ph.direction;
  fit.quantum_rad = data.q;
  fit.pulley_radius_m = setup.pulley_radius_m;
  fit.gravity_m_s2 = setup.gravity_m_s2;
  fit.n_effective = data.weight_sq;
  const bool viscous = weigh_evidence(fits, data, setup, options, fit);
  const StructureResult& chosen = viscous ? *fits.viscous : fits.coulomb;
  fit.friction = viscous ? DropWeightFriction::kCoulombViscous : DropWeightFriction::kCoulomb;
  fit.warnings = chosen.warnings;
  for (const std::string& w : fits.viscous_notes) fit.warnings.push_back(w);
  fit.converged = true;
  fit.cell_likelihood = chosen.cell_likelihood;
  fit.iterations = fits.coulomb.iterations + (fits.viscous ? fits.viscous->iterations : 0);
  fit.chi2_per_dof = chosen.chi2_per_dof;
  fit.covariance = chosen.covariance.block<5, 5>(0, 0);

  fill_phases(chosen, viscous, trace, setup, options, fit);
  fill_torques(chosen, viscous, data, setup, fit);
  if (options.detect_braking) look_for_braking(trace, ph, data, fit);
  if (fit.rmse_rad > 2 * data.q) {
    fit.warnings.push_back(fmt::format(
        "the residual RMS is {:.2f} counts (quantisation alone gives 0.29): the {} friction "
        "model fits this run poorly (backlash, a slipping string, braking?)",
        fit.rmse_rad / data.q, viscous ? "Coulomb + viscous" : "Coulomb"));
  }
  return fit;
}

double drop_weight_fitted_angle(double t, const DropWeightFit& fit) {
  return model_angle(t, fit.params.data(), fit.decay_per_s, fit.pulley_radius_m,
                     fit.gravity_m_s2 > 0 ? fit.gravity_m_s2 : 1.0);
}

double drop_weight_fitted_rate(double t, const DropWeightFit& fit) {
  double rate = 0;
  model_angle(t, fit.params.data(), fit.decay_per_s, fit.pulley_radius_m,
              fit.gravity_m_s2 > 0 ? fit.gravity_m_s2 : 1.0, &rate);
  return rate;
}

DropWeightPlan plan_drop_weight(const DropWeightPlanInput& in) {
  auto positive = [](double v, const char* name) {
    if (!(std::isfinite(v) && v > 0)) {
      throw Error(fmt::format("{} = {} must be positive and finite", name, v));
    }
  };
  auto non_negative = [](double v, const char* name) {
    if (!(std::isfinite(v) && v >= 0)) {
      throw Error(fmt::format("{} = {} must not be negative", name, v));
    }
  };
  positive(in.inertia_kgm2, "inertia_kgm2");
  non_negative(in.friction_torque_Nm, "friction_torque_Nm");
  positive(in.torque_constant_Nm_per_A, "torque_constant_Nm_per_A");
  positive(in.supply_V, "supply_V");
  non_negative(in.diode_drop_V, "diode_drop_V");
  positive(in.drop_m, "drop_m");
  check_setup(in.setup);
  const double m = in.setup.load_mass_kg, r = in.setup.pulley_radius_m, g = in.setup.gravity_m_s2;
  const double J = in.inertia_kgm2, tf = in.friction_torque_Nm, K = in.torque_constant_Nm_per_A;
  DropWeightPlan out;
  // Eqs. 23-24: (J + m r^2) a1 = m g r - tau_f.
  out.accel_rad_s2 = (m * g * r - tf) / (J + m * r * r);
  if (!(out.accel_rad_s2 > 0)) {
    throw Error(fmt::format(
        "the weight's torque m g r_p = {:.4g} N m does not overcome the friction tau_f = {:.4g} "
        "N m: the wheel would not turn",
        m * g * r, tf));
  }
  // The string leaves the rim after D / r_p radians: w^2 = 2 a1 D / r_p.
  out.detach_rate_rad_s = std::sqrt(2 * out.accel_rad_s2 * in.drop_m / r);
  out.back_emf_V = K * out.detach_rate_rad_s;
  out.clamp_V = in.supply_V + 2 * in.diode_drop_V;
  out.clamp_rate_rad_s = out.clamp_V / K;
  out.leads_must_be_unplugged = out.back_emf_V > out.clamp_V;
  const double wc = out.clamp_rate_rad_s;
  out.max_drop_m = r * wc * wc / (2 * out.accel_rad_s2);
  // The largest mass for this drop: a1(m) <= A = r_p w_c^2 / (2 D), and a1
  // rises with m towards g / r_p, so m g r - tau_f = A (J + m r^2) gives it.
  const double A = r * wc * wc / (2 * in.drop_m);
  if (A >= g / r) {
    out.max_mass_unbounded = true;
    out.max_mass_kg = HUGE_VAL;
  } else {
    out.max_mass_kg = (tf + A * J) / (g * r - A * r * r);
  }
  return out;
}

}  // namespace boram
