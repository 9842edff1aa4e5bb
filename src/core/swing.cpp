#include "core/swing.hpp"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

#include "core/error.hpp"
#include "core/least_squares.hpp"
#include "core/plant.hpp"

namespace boram {
namespace {

// The encoder must leave its resting count by this much for the body to count
// as let go, and the swing ends where it stays within this of where it
// comes to rest: below it, a swing is a count or two of quantisation.
constexpr double kMoveCounts = 2;
constexpr double kEndCounts = 3;
constexpr int kMinZeroCrossings = 4;  // two full periods
// Residuals beyond these (in counts) are not a pendulum any more.
constexpr double kWheelDisagreementCounts = 2;
constexpr double kModelMismatchCounts = 1.5;

struct Window {
  std::size_t first = 0, last = 0;  // inclusive rows of the free swing
  std::vector<double> angle;        // the mean of the encoders (rad), whole run
  double centre_rad = 0;            // the angle (encoder units) the swing is about
  std::vector<double> crossing_s;   // the swing's zero crossings about the centre
  double period_s = 0;
  double amplitude_start_rad = 0, amplitude_end_rad = 0;
  std::size_t held_rows = 0;  // rows before the body moved
};

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  return v[mid];
}

Window find_window(const SwingRun& r) {
  const std::size_t n = r.t_s.size();
  const bool has_l = !r.enc_left_rad.empty(), has_r = !r.enc_right_rad.empty();
  if (!has_l && !has_r) throw Error(fmt::format("{}: no encoder column", r.name));
  if ((has_l && r.enc_left_rad.size() != n) || (has_r && r.enc_right_rad.size() != n) ||
      (!r.gyro_rad_s.empty() && r.gyro_rad_s.size() != n)) {
    throw Error(fmt::format("{}: the columns differ in length", r.name));
  }
  if (!(r.encoder_quantum_rad > 0)) {
    throw Error(fmt::format("{}: the encoder's count must be a positive angle", r.name));
  }
  Window w;
  w.angle.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    w.angle[i] = has_l && has_r ? 0.5 * (r.enc_left_rad[i] + r.enc_right_rad[i])
                                : (has_l ? r.enc_left_rad[i] : r.enc_right_rad[i]);
  }
  const double q = r.encoder_quantum_rad;
  std::size_t move = n;
  for (std::size_t i = 0; i < n; ++i) {
    if (std::abs(w.angle[i] - w.angle[0]) >= kMoveCounts * q) {
      move = i;
      break;
    }
  }
  if (move == n) {
    throw Error(fmt::format(
        "{}: the body never swung (the encoders stayed within {:g} counts): was it let go, "
        "and are the wheels clamped to the holder rather than the body?",
        r.name, kMoveCounts));
  }
  // Where it comes to rest: the median of the last tenth of the run.
  const std::size_t tail = std::max<std::size_t>(n / 10, 1);
  const double rest =
      median(std::vector<double>(w.angle.end() - static_cast<std::ptrdiff_t>(tail), w.angle.end()));
  std::size_t last = move;
  for (std::size_t i = n; i-- > move;) {
    if (std::abs(w.angle[i] - rest) >= kEndCounts * q) {
      last = i;
      break;
    }
  }
  // The row that moved is already free (the one before may be the release).
  w.first = move;
  w.last = last;
  w.held_rows = move;
  // The centre: midway between the turning points straddling it is the
  // pendulum's own (Coulomb friction moves each swing's end, not its centre);
  // the median of the window is close and needs no turning points.
  std::vector<double> span(w.angle.begin() + static_cast<std::ptrdiff_t>(w.first),
                           w.angle.begin() + static_cast<std::ptrdiff_t>(w.last) + 1);
  w.centre_rad = median(span);
  // Zero crossings with a hysteresis of one count: a crossing counts once the
  // swing has gone a count past the centre on the other side.
  int side = 0;
  for (std::size_t i = w.first; i <= w.last; ++i) {
    const double v = w.angle[i] - w.centre_rad;
    const int now = v > q ? 1 : (v < -q ? -1 : 0);
    if (now == 0) continue;
    if (side != 0 && now != side) {
      // The crossing: interpolate between the last rows on either side of
      // the centre before i.
      std::size_t k = i;
      while (k > w.first && (w.angle[k - 1] - w.centre_rad) * now > 0) --k;
      const std::size_t a = k > w.first ? k - 1 : k;
      const double va = w.angle[a] - w.centre_rad, vb = w.angle[k] - w.centre_rad;
      double t = r.t_s[k];
      if (vb != va) t = r.t_s[a] + (r.t_s[k] - r.t_s[a]) * (0 - va) / (vb - va);
      w.crossing_s.push_back(std::clamp(t, r.t_s[a], r.t_s[k]));
    }
    side = now;
  }
  if (static_cast<int>(w.crossing_s.size()) < kMinZeroCrossings) {
    throw Error(fmt::format(
        "{}: the free swing crosses its centre {} times between {:.3f} s and {:.3f} s; the fit "
        "needs at least {} (two periods): deflect the body further (0.5 to 1 rad), or check "
        "that the motor leads are open",
        r.name, w.crossing_s.size(), r.t_s[w.first], r.t_s[w.last], kMinZeroCrossings));
  }
  w.period_s = 2 * (w.crossing_s.back() - w.crossing_s.front()) /
               static_cast<double>(w.crossing_s.size() - 1);
  w.amplitude_start_rad = std::abs(w.angle[w.first] - w.centre_rad);
  // The last half swing's extreme.
  double end_amp = 0;
  for (std::size_t i = w.last; i-- > w.first;) {
    if (r.t_s[i] < w.crossing_s.back()) break;
    end_amp = std::max(end_amp, std::abs(w.angle[i] - w.centre_rad));
  }
  w.amplitude_end_rad = std::max(end_amp, kEndCounts * q);
  return w;
}

// The RMS of left minus right over the window, about its mean (0 with one
// encoder): a wheel that turns in its clamp.
double wheel_disagreement(const SwingRun& r, const Window& w) {
  if (r.enc_left_rad.empty() || r.enc_right_rad.empty()) return 0;
  const std::size_t n = w.last - w.first + 1;
  double mean = 0, var = 0;
  for (std::size_t i = w.first; i <= w.last; ++i) mean += r.enc_left_rad[i] - r.enc_right_rad[i];
  mean /= static_cast<double>(n);
  for (std::size_t i = w.first; i <= w.last; ++i) {
    var += std::pow(r.enc_left_rad[i] - r.enc_right_rad[i] - mean, 2);
  }
  return std::sqrt(var / static_cast<double>(n));
}

// One set-up: the added mass and its distance.
using Setup = std::pair<double, double>;

Setup setup_of(const SwingRun& r) { return {r.added_mass_kg, r.added_mass_distance_m}; }

// I_swing and M g l of the plain body from each run's small-angle rate
// omega^2 (rad^2/s^2): omega_k^2 (I_s + m_k d_k^2) = S + m_k g d_k, least
// squares over the runs, or I_s alone when S is known.
std::pair<double, double> solve_pendulum(const std::vector<SwingRun>& runs,
                                         const std::vector<double>& omega2, const SwingBody& body,
                                         std::optional<double> moment_Nm) {
  const double g = body.gravity_m_s2;
  if (moment_Nm) {
    double num = 0, den = 0;
    for (std::size_t k = 0; k < runs.size(); ++k) {
      const double m = runs[k].added_mass_kg, d = runs[k].added_mass_distance_m;
      // I_s = (S + m g d) / omega^2 - m d^2, averaged with weights omega^4.
      num += omega2[k] * (*moment_Nm + m * g * d - omega2[k] * m * d * d);
      den += omega2[k] * omega2[k];
    }
    return {num / den, *moment_Nm};
  }
  Eigen::MatrixXd A(runs.size(), 2);
  Eigen::VectorXd y(runs.size());
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const double m = runs[k].added_mass_kg, d = runs[k].added_mass_distance_m;
    const auto i = static_cast<Eigen::Index>(k);
    A(i, 0) = omega2[k];
    A(i, 1) = -1;
    y(i) = m * g * d - omega2[k] * m * d * d;
  }
  const Eigen::Vector2d x = A.colPivHouseholderQr().solve(y);
  return {x(0), x(1)};
}

std::size_t distinct_setups(const std::vector<SwingRun>& runs) {
  std::vector<Setup> seen;
  for (const SwingRun& r : runs) {
    const Setup s = setup_of(r);
    if (std::find(seen.begin(), seen.end(), s) == seen.end()) seen.push_back(s);
  }
  return seen.size();
}

// The data and weights of one run's window.
struct RunData {
  const SwingRun* run = nullptr;
  Window window;
  bool has_left = false, has_right = false, has_gyro = false;
  double enc_sigma = 0, gyro_sigma = 0;
  int residuals() const {
    const int per = (has_left ? 1 : 0) + (has_right ? 1 : 0) + (has_gyro ? 1 : 0);
    return per * static_cast<int>(window.last - window.first + 1);
  }
};

// The parameters, scaled to be near one: shared x = [I_s / I0, S / S0, c / c0,
// b / b0, gyro scale]; per run y = [theta_start, theta_dot_start, theta_0
// left, theta_0 right, gyro bias].
struct Scales {
  double inertia = 1, moment = 1, friction = 1, viscous = 1;
};

struct SwingResidual {
  const RunData* d;
  Scales s;
  double g, eps, max_h;

  template <typename T>
  bool operator()(const T* x, const T* y, T* res) const {
    const SwingRun& r = *d->run;
    const double m = r.added_mass_kg, dd = r.added_mass_distance_m;
    const T inertia = s.inertia * x[0] + T(m * dd * dd);
    const T moment = s.moment * x[1] + T(m * g * dd);
    const T c = s.friction * x[2], b = s.viscous * x[3], scale = x[4];
    T th = y[0], om = y[1];
    auto accel = [&](const T& a, const T& w) {
      return (moment * sin(a) - c * tanh(w / eps) - b * w) / inertia;
    };
    const double ie = 1 / d->enc_sigma, ig = d->has_gyro ? 1 / d->gyro_sigma : 0;
    int j = 0;
    for (std::size_t k = d->window.first; k <= d->window.last; ++k) {
      if (k > d->window.first) {
        const double dt = r.t_s[k] - r.t_s[k - 1];
        const int n = std::max(1, static_cast<int>(std::ceil(dt / max_h - 1e-9)));
        const double h = dt / n;
        for (int i = 0; i < n; ++i) {  // RK4
          const T k1a = om, k1w = accel(th, om);
          const T k2a = om + 0.5 * h * k1w, k2w = accel(th + 0.5 * h * k1a, k2a);
          const T k3a = om + 0.5 * h * k2w, k3w = accel(th + 0.5 * h * k2a, k3a);
          const T k4a = om + h * k3w, k4w = accel(th + h * k3a, k4a);
          th = th + h / 6 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a);
          om = om + h / 6 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w);
        }
      }
      if (d->has_left) res[j++] = (th - y[2] - r.enc_left_rad[k]) * ie;
      if (d->has_right) res[j++] = (th - y[3] - r.enc_right_rad[k]) * ie;
      if (d->has_gyro) {
        // A sample the gyro clipped (NaN) weighs nothing.
        const double g_k = r.gyro_rad_s[k];
        res[j++] = std::isfinite(g_k) ? (scale * om + y[4] - g_k) * ig : T(0);
      }
    }
    return true;
  }
};

struct Stage {
  std::array<double, 5> x{};
  std::vector<std::array<double, 5>> y;
  double chi2 = 0;
  int iterations = 0;
  double rho = 0;              // the residuals' lag-1 autocorrelation
  Eigen::MatrixXd covariance;  // shared block, scaled units (with the covariance flag)
};

// One least-squares solve from `start`. `viscous` frees b, `moment_free` S.
Stage solve_stage(std::vector<RunData>& data, const Stage& start, const Scales& sc,
                  const SwingBody& body, const SwingOptions& o, bool viscous, bool moment_free,
                  bool with_covariance) {
  Stage st = start;
  ceres::Problem problem;
  bool any_gyro = false;
  for (std::size_t k = 0; k < data.size(); ++k) {
    auto* f = new ceres::AutoDiffCostFunction<SwingResidual, ceres::DYNAMIC, 5, 5>(
        new SwingResidual{&data[k], sc, body.gravity_m_s2, o.friction_smoothing_rad_s,
                          o.max_substep_s},
        data[k].residuals());
    problem.AddResidualBlock(f, nullptr, st.x.data(), st.y[k].data());
    std::vector<int> fixed;
    if (!data[k].has_left) fixed.push_back(2);
    if (!data[k].has_right) fixed.push_back(3);
    if (!data[k].has_gyro) fixed.push_back(4);
    if (!fixed.empty()) problem.SetManifold(st.y[k].data(), new ceres::SubsetManifold(5, fixed));
    any_gyro = any_gyro || data[k].has_gyro;
  }
  std::vector<int> fixed;
  if (!moment_free) fixed.push_back(1);
  if (!viscous) {
    st.x[3] = 0;
    fixed.push_back(3);
  }
  if (!any_gyro) fixed.push_back(4);
  if (!fixed.empty()) problem.SetManifold(st.x.data(), new ceres::SubsetManifold(5, fixed));
  problem.SetParameterLowerBound(st.x.data(), 0, 1e-3);
  problem.SetParameterLowerBound(st.x.data(), 1, 1e-3);
  problem.SetParameterLowerBound(st.x.data(), 2, 0.0);
  // b is left unbounded: a fit that wants b < 0 has no viscous friction to
  // show, and a bound at 0 would make the solver creep along it.
  problem.SetParameterLowerBound(st.x.data(), 4, 0.5);
  problem.SetParameterUpperBound(st.x.data(), 4, 2.0);

  SolverSettings settings;
  settings.max_iterations = o.max_iterations;
  const SolveSummary summary = solve_least_squares(problem, settings);
  st.iterations = summary.iterations;
  bool finite = std::all_of(st.x.begin(), st.x.end(), [](double v) { return std::isfinite(v); });
  for (const auto& y : st.y) {
    finite = finite && std::all_of(y.begin(), y.end(), [](double v) { return std::isfinite(v); });
  }
  if (!(summary.usable && summary.converged && finite)) {
    throw Error(not_converged_message(summary, "the swing fit"), ErrorKind::kFitFailed);
  }
  st.chi2 = summary.chi2();
  if (with_covariance) {
    // Covariance from the Jacobian at the solution, (J^T J)^-1 over the free
    // parameters (a pseudo-inverse: directions the runs do not determine are
    // dropped), computed here rather than by ceres::Covariance, whose
    // ambient-space blocks under a SubsetManifold misbehave under
    // AddressSanitizer (core/motor_model_fit.cpp). Neighbouring residuals of
    // an output error are not independent (a quantised angle holds its count
    // for many samples near a turning point), so the covariance is inflated
    // by (1 + rho) / (1 - rho), rho the residuals' lag-1 autocorrelation (an
    // AR(1) residual: n samples carry the information of n (1 - rho) / (1 + rho)).
    std::vector<double*> blocks = {st.x.data()};
    for (auto& y : st.y) blocks.push_back(y.data());
    const Linearisation lin = linearise(problem, blocks);
    if (!lin.finite)
      throw Error("the swing fit is degenerate: its Jacobian is not finite", ErrorKind::kFitFailed);
    const std::vector<double>& res = lin.residuals;
    const auto m = lin.jtj.cols();
    const Eigen::MatrixXd full = pseudo_inverse(lin.jtj).value_or(Eigen::MatrixXd::Zero(m, m));
    // Each channel's lag-1 autocorrelation, pooled: the residuals of one run
    // are interleaved per sample (left, right, gyro).
    double num = 0, den = 0;
    std::size_t offset = 0;
    for (const RunData& d : data) {
      const int per = (d.has_left ? 1 : 0) + (d.has_right ? 1 : 0) + (d.has_gyro ? 1 : 0);
      const std::size_t n = static_cast<std::size_t>(d.residuals());
      for (int c = 0; c < per; ++c) {
        for (std::size_t i = offset + static_cast<std::size_t>(c); i < offset + n;
             i += static_cast<std::size_t>(per)) {
          den += res[i] * res[i];
          if (i + static_cast<std::size_t>(per) < offset + n) {
            num += res[i] * res[i + static_cast<std::size_t>(per)];
          }
        }
      }
      offset += n;
    }
    st.rho = den > 0 ? std::clamp(num / den, 0.0, 0.99) : 0;
    st.covariance = Eigen::MatrixXd::Zero(5, 5);
    Eigen::Index col = 0;
    std::array<Eigen::Index, 5> where{};
    for (int i = 0; i < 5; ++i) {
      where[static_cast<std::size_t>(i)] =
          std::find(fixed.begin(), fixed.end(), i) == fixed.end() ? col++ : -1;
    }
    for (std::size_t i = 0; i < 5; ++i) {
      for (std::size_t j = 0; j < 5; ++j) {
        if (where[i] >= 0 && where[j] >= 0) {
          st.covariance(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) =
              full(where[i], where[j]);
        }
      }
    }
    st.covariance *= (1 + st.rho) / (1 - st.rho);
  }
  return st;
}

// Per-run residual RMS of the encoders (rad) and the gyro (rad/s) at `st`,
// and the model's trace for figures.
void evaluate(const RunData& d, const std::array<double, 5>& x, const std::array<double, 5>& y,
              const Scales& sc, const SwingBody& body, const SwingOptions& o, SwingRunFit& out) {
  const SwingResidual f{&d, sc, body.gravity_m_s2, o.friction_smoothing_rad_s, o.max_substep_s};
  std::vector<double> res(static_cast<std::size_t>(d.residuals()));
  f(x.data(), y.data(), res.data());
  const SwingRun& r = *d.run;
  double se = 0, sg = 0;
  std::size_t ne = 0, ng = 0, j = 0;
  out.t_s.clear();
  out.theta_measured_rad.clear();
  out.theta_model_rad.clear();
  out.gyro_measured_rad_s.clear();
  out.gyro_model_rad_s.clear();
  for (std::size_t k = d.window.first; k <= d.window.last; ++k) {
    double model = 0, meas = 0;
    int encs = 0;
    if (d.has_left) {
      const double e = res[j++] * d.enc_sigma;
      se += e * e;
      ++ne;
      meas += r.enc_left_rad[k] + y[2];
      model += r.enc_left_rad[k] + y[2] + e;
      ++encs;
    }
    if (d.has_right) {
      const double e = res[j++] * d.enc_sigma;
      se += e * e;
      ++ne;
      meas += r.enc_right_rad[k] + y[3];
      model += r.enc_right_rad[k] + y[3] + e;
      ++encs;
    }
    out.t_s.push_back(r.t_s[k]);
    out.theta_measured_rad.push_back(meas / encs - kPi);
    out.theta_model_rad.push_back(model / encs - kPi);
    if (d.has_gyro) {
      const double e = res[j++] * d.gyro_sigma;
      if (std::isfinite(r.gyro_rad_s[k])) {
        sg += e * e;
        ++ng;
      }
      out.gyro_measured_rad_s.push_back((r.gyro_rad_s[k] - y[4]) / x[4]);
      out.gyro_model_rad_s.push_back((r.gyro_rad_s[k] + e - y[4]) / x[4]);
    }
  }
  out.enc_rms_rad = ne ? std::sqrt(se / static_cast<double>(ne)) : 0;
  out.gyro_rms_rad_s = ng ? std::sqrt(sg / static_cast<double>(ng)) : 0;
}

}  // namespace

SwingPeriodEstimate swing_period_estimate(const std::vector<SwingRun>& runs,
                                          const SwingBody& body) {
  if (runs.empty()) throw Error("the swing fit needs at least one log");
  SwingPeriodEstimate e;
  std::vector<double> omega2;
  for (const SwingRun& r : runs) {
    const Window w = find_window(r);
    e.period_s.push_back(w.period_s);
    omega2.push_back(std::pow(2 * kPi / w.period_s, 2));
  }
  std::optional<double> moment;
  if (distinct_setups(runs) < 2) {
    if (!body.cg_distance_m) {
      throw Error(
          "one set-up gives the pendulum's inertia only with body.cg_distance_m known: give "
          "it in a parameter file, or add a run with a known added mass");
    }
    moment = body.body_mass_kg * body.gravity_m_s2 * *body.cg_distance_m;
  }
  const auto [inertia, s] = solve_pendulum(runs, omega2, body, moment);
  e.swing_inertia_kgm2 = inertia;
  e.gravity_moment_Nm = s;
  e.cg_distance_m = s / (body.body_mass_kg * body.gravity_m_s2);
  e.inertia_kgm2 =
      inertia - body.drive_inertia_kgm2 - body.body_mass_kg * e.cg_distance_m * e.cg_distance_m;
  return e;
}

SwingFit fit_swing(const std::vector<SwingRun>& runs, const SwingBody& body,
                   const SwingOptions& o) {
  if (runs.empty()) throw Error("the swing fit needs at least one log");
  if (!(body.body_mass_kg > 0)) throw Error("the swing fit needs the body's mass M > 0");
  const bool cg_free = distinct_setups(runs) >= 2;
  if (!cg_free && !body.cg_distance_m) {
    throw Error(
        "one set-up gives the body's inertia only with body.cg_distance_m known: give it in a "
        "parameter file, or add a second run with a known mass added on the body's axis "
        "(added_mass_kg, added_mass_distance_m)");
  }
  std::vector<RunData> data(runs.size());
  std::vector<double> omega2;
  for (std::size_t k = 0; k < runs.size(); ++k) {
    RunData& d = data[k];
    d.run = &runs[k];
    d.window = find_window(runs[k]);
    d.has_left = !runs[k].enc_left_rad.empty();
    d.has_right = !runs[k].enc_right_rad.empty();
    d.has_gyro = !runs[k].gyro_rad_s.empty() && runs[k].gyro_quantum_rad_s > 0;
    d.enc_sigma = runs[k].encoder_quantum_rad / std::sqrt(12.0);
    d.gyro_sigma = runs[k].gyro_quantum_rad_s / std::sqrt(12.0);
    if (d.has_gyro && d.window.held_rows >= 20) {
      // The noise the gyro shows while the body is held still (hand tremor
      // included: a generous first weight).
      double mean = 0, var = 0;
      std::size_t n = 0;
      for (std::size_t i = 0; i < d.window.held_rows; ++i) {
        if (std::isfinite(runs[k].gyro_rad_s[i])) mean += runs[k].gyro_rad_s[i], ++n;
      }
      mean /= static_cast<double>(std::max<std::size_t>(n, 1));
      for (std::size_t i = 0; i < d.window.held_rows; ++i) {
        if (std::isfinite(runs[k].gyro_rad_s[i])) var += std::pow(runs[k].gyro_rad_s[i] - mean, 2);
      }
      if (n >= 20)
        d.gyro_sigma = std::max(d.gyro_sigma, std::sqrt(var / static_cast<double>(n - 1)));
    }
    // The small-angle rate of this swing, corrected for its mean amplitude
    // (T = T0 (1 + A^2 / 16)): the start only.
    const double a = 0.5 * (d.window.amplitude_start_rad + d.window.amplitude_end_rad);
    omega2.push_back(std::pow(2 * kPi / d.window.period_s * (1 + a * a / 16), 2));
    {
      const double rms = wheel_disagreement(runs[k], d.window);
      if (rms > kWheelDisagreementCounts * runs[k].encoder_quantum_rad) {
        throw Error(fmt::format(
            "{}: the two wheels' encoders disagree by {:.1f} counts RMS during the swing: a wheel "
            "turned in its clamp (both wheels must be held still, only the body swings)",
            runs[k].name, rms / runs[k].encoder_quantum_rad));
      }
    }
  }
  const double g = body.gravity_m_s2;
  std::optional<double> known_moment;
  if (!cg_free) known_moment = body.body_mass_kg * g * *body.cg_distance_m;
  auto [inertia0, moment0] = solve_pendulum(runs, omega2, body, known_moment);
  if (!(inertia0 > 0) || !(moment0 > 0)) {
    throw Error(fmt::format(
        "the swings' periods ({}) do not fit one pendulum with the added masses given: check "
        "added_mass_kg and added_mass_distance_m in each log",
        [&] {
          std::string s;
          for (const RunData& d : data)
            s += fmt::format("{}{:.4f} s", s.empty() ? "" : ", ", d.window.period_s);
          return s;
        }()));
  }
  Scales sc;
  sc.inertia = inertia0;
  sc.moment = moment0;
  sc.friction = 0.01 * moment0;
  sc.viscous = inertia0;  // b / I_s of 1/s
  Stage start;
  start.x = {1, 1, 0, 0, 1};
  // Coulomb friction from the decay: each half swing loses 2 c / S.
  double decay = 0;
  for (const RunData& d : data) {
    const double halves = static_cast<double>(d.window.crossing_s.size());
    decay += std::max(d.window.amplitude_start_rad - d.window.amplitude_end_rad, 0.0) / halves;
  }
  decay /= static_cast<double>(data.size());
  start.x[2] = std::max(decay * moment0 / 2 / sc.friction, 1e-3);
  for (const RunData& d : data) {
    const SwingRun& r = *d.run;
    const std::size_t i = d.window.first;
    std::array<double, 5> y{};
    y[0] = kPi + (d.window.angle[i] - d.window.centre_rad);
    const std::size_t j = std::min(i + 2, d.window.last);
    y[1] = j > i ? (d.window.angle[j] - d.window.angle[i]) / (r.t_s[j] - r.t_s[i]) : 0;
    y[2] = d.has_left ? y[0] - r.enc_left_rad[i] : 0;
    y[3] = d.has_right ? y[0] - r.enc_right_rad[i] : 0;
    if (d.has_gyro) {
      // The bias: the mean while held, else the swing's mean rate (about 0).
      const std::size_t a = d.window.held_rows >= 20 ? 0 : d.window.first;
      const std::size_t b = d.window.held_rows >= 20 ? d.window.held_rows : d.window.last + 1;
      double mean = 0;
      std::size_t n = 0;
      for (std::size_t k = a; k < b; ++k) {
        if (std::isfinite(r.gyro_rad_s[k])) mean += r.gyro_rad_s[k], ++n;
      }
      y[4] = n > 0 ? mean / static_cast<double>(n) : 0;
      if (std::isfinite(r.gyro_rad_s[i])) y[1] = r.gyro_rad_s[i] - y[4];
    }
    start.y.push_back(y);
  }

  // Stage 1 with the sensors' floors as weights; then each run's channels
  // reweighted by their own residual RMS (no better than the floor), and the
  // Coulomb model solved again; then with b free.
  Stage s1 = solve_stage(data, start, sc, body, o, false, cg_free, false);
  std::vector<SwingRunFit> fits(runs.size());
  for (std::size_t k = 0; k < data.size(); ++k) {
    evaluate(data[k], s1.x, s1.y[k], sc, body, o, fits[k]);
    data[k].enc_sigma =
        std::max(fits[k].enc_rms_rad, runs[k].encoder_quantum_rad / std::sqrt(12.0));
    if (data[k].has_gyro) {
      data[k].gyro_sigma =
          std::max(fits[k].gyro_rms_rad_s, runs[k].gyro_quantum_rad_s / std::sqrt(12.0));
    }
  }
  Stage coulomb = solve_stage(data, s1, sc, body, o, false, cg_free, true);
  Stage viscous_stage = coulomb;
  viscous_stage = solve_stage(data, viscous_stage, sc, body, o, true, cg_free, true);
  SwingFit fit;
  fit.viscous_chi2_drop = coulomb.chi2 - viscous_stage.chi2;
  fit.viscous = viscous_stage.x[3] > 0 && fit.viscous_chi2_drop > o.viscous_chi2_threshold;
  const Stage& best = fit.viscous ? viscous_stage : coulomb;
  fit.iterations = s1.iterations + coulomb.iterations + viscous_stage.iterations;
  fit.converged = true;
  fit.cg_identified = cg_free;

  std::size_t residuals = 0;
  for (const RunData& d : data) residuals += static_cast<std::size_t>(d.residuals());
  std::size_t params = 5 * runs.size() + (cg_free ? 4 : 3);
  const double dof = static_cast<double>(residuals) - static_cast<double>(params);
  fit.chi2_per_dof = best.chi2 / std::max(dof, 1.0);
  fit.residual_lag1_autocorrelation = best.rho;
  const Eigen::MatrixXd cov = best.covariance * std::max(1.0, fit.chi2_per_dof);

  const double M = body.body_mass_kg;
  fit.swing_inertia_kgm2 = sc.inertia * best.x[0];
  fit.swing_inertia_kgm2_stddev = sc.inertia * std::sqrt(cov(0, 0));
  fit.gravity_moment_Nm = sc.moment * best.x[1];
  fit.gravity_moment_Nm_stddev = sc.moment * std::sqrt(std::max(cov(1, 1), 0.0));
  fit.friction_torque_Nm = sc.friction * best.x[2];
  fit.friction_torque_Nm_stddev = sc.friction * std::sqrt(cov(2, 2));
  fit.viscous_friction_Nm_s_per_rad = fit.viscous ? sc.viscous * best.x[3] : 0;
  fit.viscous_friction_Nm_s_per_rad_stddev = fit.viscous ? sc.viscous * std::sqrt(cov(3, 3)) : 0;
  fit.gyro_used =
      std::any_of(data.begin(), data.end(), [](const RunData& d) { return d.has_gyro; });
  fit.gyro_scale = best.x[4];
  fit.gyro_scale_stddev = fit.gyro_used ? std::sqrt(cov(4, 4)) : 0;

  // l = S / (M g); I_axle = I_s - J_d; I = I_axle - M l^2, with
  // dI/dI_s = 1, dI/dS = -2 l / g (and J_d's own deviation).
  const double l = cg_free ? fit.gravity_moment_Nm / (M * g) : *body.cg_distance_m;
  fit.cg_distance_m = l;
  fit.cg_distance_m_stddev = cg_free ? fit.gravity_moment_Nm_stddev / (M * g) : 0;
  fit.axle_inertia_kgm2 = fit.swing_inertia_kgm2 - body.drive_inertia_kgm2;
  const double jd2 = body.drive_inertia_kgm2_stddev * body.drive_inertia_kgm2_stddev;
  fit.axle_inertia_kgm2_stddev =
      std::sqrt(fit.swing_inertia_kgm2_stddev * fit.swing_inertia_kgm2_stddev + jd2);
  fit.inertia_kgm2 = fit.axle_inertia_kgm2 - M * l * l;
  {
    const double a = sc.inertia, b = -2 * l / g * sc.moment;  // d I / d x0, d I / d x1
    const double var =
        a * a * cov(0, 0) + (cg_free ? b * b * cov(1, 1) + 2 * a * b * cov(0, 1) : 0) + jd2;
    fit.inertia_kgm2_stddev = std::sqrt(std::max(var, 0.0));
  }
  for (std::size_t k = 0; k < data.size(); ++k) {
    SwingRunFit& f = fits[k];
    const RunData& d = data[k];
    const SwingRun& r = runs[k];
    evaluate(d, best.x, best.y[k], sc, body, o, f);
    f.name = r.name;
    f.added_mass_kg = r.added_mass_kg;
    f.added_mass_distance_m = r.added_mass_distance_m;
    f.first_row = d.window.first;
    f.last_row = d.window.last;
    f.start_s = r.t_s[d.window.first];
    f.end_s = r.t_s[d.window.last];
    f.theta_start_rad = best.y[k][0];
    f.theta_dot_start_rad_s = best.y[k][1];
    // The deflection it was held at (its first row), through the fitted
    // encoder zero.
    {
      double theta0 = 0;
      int encs = 0;
      if (d.has_left) theta0 += r.enc_left_rad[0] + best.y[k][2], ++encs;
      if (d.has_right) theta0 += r.enc_right_rad[0] + best.y[k][3], ++encs;
      f.deflection_rad = std::abs(std::remainder(theta0 / encs - kPi, 2 * kPi));
    }
    f.gyro_bias_rad_s = d.has_gyro ? best.y[k][4] : 0;
    f.zero_crossings = static_cast<int>(d.window.crossing_s.size());
    f.period_s = d.window.period_s;
    f.enc_sigma_rad = d.enc_sigma;
    f.encoder_quantum_rad = r.encoder_quantum_rad;
    f.gyro_sigma_rad_s = d.has_gyro ? d.gyro_sigma : 0;
    f.wheel_disagreement_rad = wheel_disagreement(r, d.window);
    if (f.enc_rms_rad > kModelMismatchCounts * r.encoder_quantum_rad) {
      fit.warnings.push_back(fmt::format(
          "{}: the encoders differ from the pendulum by {:.2f} counts RMS (quantisation alone "
          "gives 0.29): the swing is not a rigid pendulum on a still axle; check that the "
          "holder does not move and that nothing touches the body",
          r.name, f.enc_rms_rad / r.encoder_quantum_rad));
    }
  }
  fit.runs = std::move(fits);
  if (!(fit.gravity_moment_Nm > 0) || !(l > 0)) {
    throw Error(fmt::format(
        "the swings give M g l = {:.4g} N m: not a body hanging below its axle; check "
        "added_mass_kg and added_mass_distance_m, and that the body swings below the axle",
        fit.gravity_moment_Nm));
  }
  if (!(fit.inertia_kgm2 > 0)) {
    throw Error(fmt::format(
        "the swing gives I = {:.4g} kg m^2 <= 0: its inertia about the axle, {:.4g} kg m^2, is "
        "less than M l^2 = {:.4g} plus the drives' J_d = {:.4g}; body.mass_kg, l or the "
        "drop-weight J is too large, or the wheels were not clamped",
        fit.inertia_kgm2, fit.swing_inertia_kgm2, M * l * l, body.drive_inertia_kgm2));
  }
  if (cg_free && fit.cg_distance_m_stddev > 0.05 * l) {
    fit.warnings.push_back(fmt::format(
        "l is known to only {:.0f} %: the added mass changes the swing too little; add more "
        "mass, further from the axle",
        100 * fit.cg_distance_m_stddev / l));
  }
  return fit;
}

SwingEffect swing_effect(const RobotParams& robot, const SwingFit& fit, double ts_s,
                         const LqrWeights& weights) {
  SwingEffect e;
  e.files = e.measured = robot;
  e.measured.body_inertia_kgm2 = fit.inertia_kgm2;
  e.measured.body_cg_distance_m = fit.cg_distance_m;
  e.before = design_balance_controller(e.files, ts_s, weights);
  e.after = design_balance_controller(e.measured, ts_s, weights);
  try {
    e.files_gains_on_measured = loop_margins(e.after.Ad, e.after.Bd, e.before.K, ts_s);
  } catch (const Error&) {
    e.files_gains_on_measured = std::nullopt;  // the closed loop is not stable
  }
  return e;
}

}  // namespace boram
