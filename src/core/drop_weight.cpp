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

#include "core/error.hpp"

namespace boram {
namespace {

// The piecewise model of drop_weight.hpp, for doubles and Ceres jets.
template <typename T>
T piecewise_angle(double t, const T* p) {
  const T& c = p[0];
  const T& t0 = p[1];
  const T& td = p[2];
  const T& a1 = p[3];
  const T& a2 = p[4];
  if (t < t0) return c;  // rest
  if (t < td) {          // accelerating: theta = c + a1 (t - t0)^2 / 2
    const T u = t - t0;
    return c + 0.5 * a1 * u * u;
  }
  const T d = td - t0;  // coasting from the detach angle and rate
  const T wd = a1 * d;
  T u = t - td;
  if (a2 < 0.0) {
    const T us = -wd / a2;  // stopped: the rate reached zero at ts = td + us
    if (u > us) u = us;
  }
  return c + 0.5 * a1 * d * d + wd * u + 0.5 * a2 * u * u;
}

// One encoder sample: r = w (theta(t; p) - theta_measured) / sigma_q.
struct AngleResidual {
  template <typename T>
  bool operator()(const T* const p, T* residual) const {
    residual[0] = scale * (piecewise_angle(t_s, p) - theta_rad);
    return true;
  }
  static ceres::CostFunction* Create(double t_s, double theta_rad, double scale) {
    return new ceres::AutoDiffCostFunction<AngleResidual, 1, 5>(
        new AngleResidual{t_s, theta_rad, scale});
  }
  const double t_s, theta_rad, scale;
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
  const double inv_sqrt2 = 1 / std::sqrt(2.0), inv_sqrt2pi = 1 / std::sqrt(2 * M_PI);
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
    f = 0.5 * x1 * x1 + std::log(x1 * std::sqrt(2 * M_PI)) - std::log(series);
    df = x1 / (s * series);  // the Mills ratio phi(x) / Phi(-x)
  }
  if (!(f > 1e-300)) return {0.0, 0.0};
  const double r = std::sqrt(2 * f);
  return {r, sign * df / r};
}

namespace {

// One encoder sample under the quantiser's likelihood (analytic derivatives,
// from drop_weight_angle's gradient).
class CellResidual : public ceres::SizedCostFunction<1, 5> {
 public:
  CellResidual(double t_s, double theta_rad, double q, double s)
      : t_s_(t_s), theta_rad_(theta_rad), q_(q), s_(s) {}
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const DropWeightParams p = Eigen::Map<const DropWeightParams>(parameters[0]);
    DropWeightParams g;
    const double e = drop_weight_angle(t_s_, p, &g) - theta_rad_;
    auto [r, dr] = drop_weight_cell_residual(e, q_, s_);
    residuals[0] = r;
    if (jacobians != nullptr && jacobians[0] != nullptr) {
      for (int k = 0; k < 5; ++k) jacobians[0][k] = dr * g(k);
    }
    return std::isfinite(r);
  }

 private:
  double t_s_, theta_rad_, q_, s_;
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

constexpr std::int64_t kMinMotionCounts = 8;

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
  const double theta = piecewise_angle(t, p.data());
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
  if (std::llabs(travel) < kMinMotionCounts) {
    throw Error(
        fmt::format("the wheel never moved: its count changed by at most {} (need at "
                    "least {} counts)",
                    std::llabs(travel), kMinMotionCounts));
  }
  DropWeightPhases ph;
  ph.direction = travel > 0 ? 1 : -1;
  ph.quantum_rad = 2 * M_PI / trace.counts_per_rev;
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

DropWeightFit fit_drop_weight(const EncoderTrace& trace, const DropWeightSetup& setup,
                              const DropWeightOptions& options) {
  check_setup(setup);
  const DropWeightPhases ph = detect_drop_weight_phases(trace, options.min_phase_samples);
  const std::size_t n = trace.t_s.size();
  const double q = ph.quantum_rad;
  const double sigma_q = q / std::sqrt(12.0);

  // Weights: 1/sqrt(k) for each sample of a run of k equal counts.
  std::vector<double> weight(n, 1.0);
  if (options.collapse_repeated_counts) {
    std::size_t start = 0;
    for (std::size_t i = 1; i <= n; ++i) {
      if (i == n || trace.counts[i] != trace.counts[start]) {
        const double w = 1 / std::sqrt(static_cast<double>(i - start));
        for (std::size_t j = start; j < i; ++j) weight[j] = w;
        start = i;
      }
    }
  }
  std::vector<double> theta(n);
  const std::int64_t c0 = trace.counts.front();
  for (std::size_t i = 0; i < n; ++i) {
    theta[i] = static_cast<double>(ph.direction * (trace.counts[i] - c0)) * q;
  }

  DropWeightParams p;
  p << ph.initial_angle_rad, ph.release_time_s, ph.detach_time_s, ph.accel_rad_s2, ph.decel_rad_s2;
  ceres::Problem problem;
  for (std::size_t i = 0; i < n; ++i) {
    problem.AddResidualBlock(AngleResidual::Create(trace.t_s[i], theta[i], weight[i] / sigma_q),
                             nullptr, p.data());
  }
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = options.max_iterations;
  solver.function_tolerance = 1e-12;
  solver.gradient_tolerance = 1e-14;
  solver.parameter_tolerance = 1e-12;
  solver.logging_type = ceres::SILENT;
  solver.minimizer_progress_to_stdout = false;
  solver.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);

  DropWeightFit fit;
  fit.direction = ph.direction;
  fit.quantum_rad = q;
  fit.params = p;
  fit.iterations = static_cast<int>(summary.iterations.size());
  fit.converged =
      summary.IsSolutionUsable() && summary.termination_type == ceres::CONVERGENCE && p.allFinite();
  if (!fit.converged) {
    throw Error(fmt::format("the fit did not converge ({} after {} iterations): {}",
                            ceres::TerminationTypeToString(summary.termination_type),
                            fit.iterations, summary.message));
  }
  // The uncertainty: the least-squares covariance at its own solution, in
  // units of sigma_q^2, scaled up by the chi-square per degree of freedom when
  // the residuals exceed quantisation.
  double weight_sq = 0;
  for (double w : weight) weight_sq += w * w;
  fit.chi2_per_dof = 2 * summary.final_cost / std::max(weight_sq - 5, 1.0);
  {
    ceres::Covariance::Options cov_options;
    cov_options.algorithm_type = ceres::DENSE_SVD;
    cov_options.num_threads = 1;
    ceres::Covariance covariance(cov_options);
    std::vector<std::pair<const double*, const double*>> blocks = {{p.data(), p.data()}};
    Eigen::Matrix<double, 5, 5, Eigen::RowMajor> cov;
    if (!covariance.Compute(blocks, &problem) ||
        !covariance.GetCovarianceBlock(p.data(), p.data(), cov.data()) || !cov.allFinite()) {
      throw Error("the fit is degenerate: its covariance cannot be computed");
    }
    fit.covariance = cov * std::max(1.0, fit.chi2_per_dof);
  }

  // Stage 2: the quantiser's own likelihood, started from the least-squares
  // solution. Its estimate is kept when it converges; its curvature is not
  // used as the uncertainty (it is overconfident as soon as the encoder's
  // edges are not evenly spaced, docs/drop-weight.md), so the least-squares
  // covariance above stays the reported one: conservative for this estimate.
  if (options.cell_likelihood) {
    const DropWeightParams least_squares = p;
    const double s = options.edge_jitter_counts * q;
    ceres::Problem cells;
    for (std::size_t i = 0; i < n; ++i) {
      // A Cauchy loss beyond 3 edge-jitter deviations outside the cell: a
      // glitched count must not pull the fit.
      cells.AddResidualBlock(new CellResidual(trace.t_s[i], theta[i], q, s),
                             new ceres::CauchyLoss(3.0), p.data());
    }
    ceres::Solver::Summary cell_summary;
    ceres::Solve(solver, &cells, &cell_summary);
    if (cell_summary.IsSolutionUsable() && cell_summary.termination_type == ceres::CONVERGENCE &&
        p.allFinite() && p(2) > p(1) && p(3) > 0) {
      fit.cell_likelihood = true;
      fit.iterations += static_cast<int>(cell_summary.iterations.size());
    } else {
      p = least_squares;
      fit.warnings.push_back(
          fmt::format("the quantiser-likelihood refinement did not converge ({}); reporting the "
                      "least-squares fit",
                      ceres::TerminationTypeToString(cell_summary.termination_type)));
    }
  }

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
  const double detach_rate = fit.accel_rad_s2 * (fit.detach_time_s - fit.release_time_s);
  fit.stop_time_s =
      fit.decel_rad_s2 < 0 ? fit.detach_time_s - detach_rate / fit.decel_rad_s2 : HUGE_VAL;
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

  // Residual RMS (unweighted, rad) of the reported solution.
  double sum_sq = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = drop_weight_angle(trace.t_s[i], p) - theta[i];
    sum_sq += r * r;
  }
  fit.rmse_rad = std::sqrt(sum_sq / static_cast<double>(n));
  auto sd = [&](int i) { return std::sqrt(std::max(0.0, fit.covariance(i, i))); };
  fit.release_time_s_stddev = sd(1);
  fit.detach_time_s_stddev = sd(2);
  fit.accel_rad_s2_stddev = sd(3);
  fit.decel_rad_s2_stddev = sd(4);

  const DropWeightTorques torques = drop_weight_torques(fit.accel_rad_s2, fit.decel_rad_s2, setup);
  fit.tau_g_Nm = torques.tau_g_Nm;
  fit.inertia_kgm2 = torques.inertia_kgm2;
  fit.friction_torque_Nm = torques.friction_torque_Nm;
  const Eigen::Matrix<double, 3, 2> G =
      drop_weight_torques_jacobian(fit.accel_rad_s2, fit.decel_rad_s2, setup);
  const Eigen::Matrix3d torque_cov = G * fit.covariance.block<2, 2>(3, 3) * G.transpose();
  fit.tau_g_Nm_stddev = std::sqrt(std::max(0.0, torque_cov(0, 0)));
  fit.inertia_kgm2_stddev = std::sqrt(std::max(0.0, torque_cov(1, 1)));
  fit.friction_torque_Nm_stddev = std::sqrt(std::max(0.0, torque_cov(2, 2)));
  check_drop_weight_physical(fit);
  if (fit.rmse_rad > 2 * q) {
    fit.warnings.push_back(fmt::format(
        "the residual RMS is {:.2f} counts (quantisation alone gives 0.29): constant "
        "accelerations fit this run poorly (viscous friction, backlash, a slipping string?)",
        fit.rmse_rad / q));
  }
  return fit;
}

}  // namespace boram
