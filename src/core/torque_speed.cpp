// The only translation unit of the torque-speed fits that sees Ceres.
#include "core/torque_speed.hpp"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <optional>

#include "core/constants.hpp"
#include "core/drop_weight.hpp"
#include "core/error.hpp"
#include "core/least_squares.hpp"

namespace boram {
namespace {

constexpr double kDutyTolerance = 1e-4;  // duties closer than this are the same step
constexpr std::size_t kMinStepRows = 10;
constexpr double kRestWindow_s = 0.05;  // the wheel must be still this long before a step
constexpr double kMinLagCounts = 4;     // see fit_step
constexpr double kMinMoveCounts = 3;    // a step the wheel moves less in is inside the dead band
// A dead-band step whose eq. 26 stall torque exceeds tau_f by more than this
// factor is warned about (fit_torque_speed).
constexpr double kDeadBandTorqueMargin = 1.2;
// A step the log begins with: see check_not_mid_spin_up and check_not_coasting.
constexpr double kCoastingSigmas = 5;
constexpr double kCoastingFraction = 0.02;
constexpr double kMidSpinUpSsrRatio = 0.35;
constexpr std::size_t kMaxRestRows = 0;  // rest rows included in a step's fit (see fit_step)

// ---- Model terms (one functor each) -----------------------------------------

// Spin-up from rest at t0 (the solution of eq. 26 with J_eff w_dot = tau - s tau_f + tau_g):
//   theta(t) = theta0 + w_inf (tau - T (1 - e^(-tau/T))),  tau = t - t0 > 0
//   theta(t) = theta0                                   ,  tau <= 0
template <typename T>
T spin_up_angle(const T& w_inf, const T& time_constant, const T& theta0, const T& t0, double t_s) {
  T tau = t_s - t0;
  if (tau <= T(0)) return theta0;
  return theta0 + w_inf * (tau + time_constant * ceres::expm1(-tau / time_constant));
}

// Per-step fit: w_inf and T free (J and tau_f known).
struct SpinUpResidual {
  template <typename T>
  bool operator()(const T* const speed_and_time_constant, const T* const theta0, const T* const t0,
                  T* residual) const {
    residual[0] = spin_up_angle(speed_and_time_constant[0], speed_and_time_constant[1], theta0[0],
                                t0[0], t_s) -
                  angle_rad;
    return true;
  }
  static ceres::CostFunction* Create(double t_s, double angle_rad) {
    return new ceres::AutoDiffCostFunction<SpinUpResidual, 1, 2, 1, 1>(
        new SpinUpResidual{t_s, angle_rad});
  }
  const double t_s, angle_rad;
};

// Joint fit, torque-speed step: the same spin-up with w_inf and T from the
// shared [J, tau_f, K, R]: b = K^2/R, w_inf = ((K/R) v + tau_g - s tau_f) / b,
// T = (J + m r_p^2) / b (eq. 26). Weighted by 1/(encoder resolution). The
// shared block x holds [J, tau_f, K, R] divided by `scale` (well conditioned).
struct JointSpinUpResidual {
  template <typename T>
  bool operator()(const T* const x, const T* const theta0, const T* const t0, T* residual) const {
    T J = x[0] * scale[0];
    T tau_f = x[1] * scale[1];
    T K = x[2] * scale[2];
    T R = x[3] * scale[3];
    T b = K * K / R;
    T w_inf = (K * voltage_V / R + load_torque_Nm - direction * tau_f) / b;
    T time_constant = (J + load_inertia_kgm2) / b;
    residual[0] = (spin_up_angle(w_inf, time_constant, theta0[0], t0[0], t_s) - angle_rad) * weight;
    return true;
  }
  static ceres::CostFunction* Create(const JointSpinUpResidual& r) {
    return new ceres::AutoDiffCostFunction<JointSpinUpResidual, 1, 4, 1, 1>(
        new JointSpinUpResidual(r));
  }
  double t_s, angle_rad, weight, voltage_V, direction, load_torque_Nm, load_inertia_kgm2;
  std::array<double, 4> scale;
};

// The hanging weight's torque m g r_p and inertia m r_p^2 about the wheel.
double weight_torque(const DropWeightSetup& s) {
  return s.load_mass_kg * s.gravity_m_s2 * s.pulley_radius_m;
}
double weight_inertia(const DropWeightSetup& s) {
  return s.load_mass_kg * s.pulley_radius_m * s.pulley_radius_m;
}

// The drop-weight fit's parameters p = [c, t0, td, a1, a2]
// (core/drop_weight.hpp) of a run with inertia J and friction tau_f, with
// `c_times` = [c, t0, td]: a1 and a2 from eqs. 23-25,
//   a1 = (m g r_p - tau_f) / (J + m r_p^2),   a2 = -tau_f / J.
DropWeightParams joint_drop_params(const double* c_times, double J, double tau_f,
                                   const DropWeightSetup& s) {
  DropWeightParams q;
  q << c_times[0], c_times[1], c_times[2], (weight_torque(s) - tau_f) / (J + weight_inertia(s)),
      -tau_f / J;
  return q;
}

// Joint fit, drop-weight run: the drop-weight fit's own piecewise model
// (core/drop_weight.hpp, in the direction of motion) with a1 and a2 from the
// shared J and tau_f (joint_drop_params). Analytic derivatives:
// drop_weight_angle's gradient and the chain rule.
class JointDropWeightCost : public ceres::SizedCostFunction<1, 4, 1, 2> {
 public:
  JointDropWeightCost(double t_s, double angle_rad, double weight, double direction,
                      const DropWeightSetup& setup, const std::array<double, 4>& scale)
      : t_s_(t_s), angle_(direction * angle_rad), weight_(weight), setup_(setup), scale_(scale) {}

  // x: [J, tau_f, K, R] / scale; c: the rest angle; times: [t_release, t_detach].
  bool Evaluate(double const* const* p, double* residual, double** jacobians) const override {
    const double J = p[0][0] * scale_[0], tau_f = p[0][1] * scale_[1];
    const double c_times[3] = {p[1][0], p[2][0], p[2][1]};
    const DropWeightParams q = joint_drop_params(c_times, J, tau_f, setup_);
    DropWeightParams g;
    residual[0] =
        (drop_weight_angle(t_s_, q, jacobians != nullptr ? &g : nullptr) - angle_) * weight_;
    if (jacobians == nullptr) return true;
    if (jacobians[0] != nullptr) {
      const double mr2 = weight_inertia(setup_), drive = weight_torque(setup_);
      const double da1_dJ = -(drive - tau_f) / ((J + mr2) * (J + mr2));
      const double da1_dtau = -1 / (J + mr2);
      const double da2_dJ = tau_f / (J * J), da2_dtau = -1 / J;
      jacobians[0][0] = weight_ * (g(3) * da1_dJ + g(4) * da2_dJ) * scale_[0];
      jacobians[0][1] = weight_ * (g(3) * da1_dtau + g(4) * da2_dtau) * scale_[1];
      jacobians[0][2] = jacobians[0][3] = 0;
    }
    if (jacobians[1] != nullptr) jacobians[1][0] = weight_ * g(0);
    if (jacobians[2] != nullptr) {
      jacobians[2][0] = weight_ * g(1);
      jacobians[2][1] = weight_ * g(2);
    }
    return true;
  }

 private:
  double t_s_, angle_, weight_;
  DropWeightSetup setup_;
  std::array<double, 4> scale_;
};

// ---- Steps --------------------------------------------------------------------

std::string step_name(const TorqueSpeedRun& run, std::size_t index, const DutyStep& s) {
  return fmt::format("{}: step {} at t = {:.3f} s (duty {:.3f})", run.source, index + 1,
                     run.t_s[s.first], s.duty);
}

// A step's speed at its first row, w0 of the Taylor polynomial of its first
// rows (check_not_coasting), and its standard deviation.
struct InitialSpeed {
  double speed_rad_s = 0, stddev_rad_s = 0;
  double window_s = 0;          // the rows fitted span [start_s, start_s + window_s]
  double late_speed_rad_s = 0;  // the step's speed late in the step
};

// The rows of one step's fit and what the data say about it.
struct StepData {
  std::string name;
  DutyStep step;
  std::size_t fit_first = 0, fit_last = 0;  // rows fitted, inclusive
  double voltage_V = 0;
  double start_s = 0, duration_s = 0;
  double direction = 0;  // sign of the motion seen
  double period_s = 0;   // median sample period around the step
  // A step the log shows no rest before: its speed at the first row, from
  // its first rows (check_not_coasting).
  std::optional<InitialSpeed> initial;
  // Inside the dead band: the wheel moved under kMinMoveCounts in the step.
  bool still = false;
  double moved_counts = 0;
};

// Whether the log shows the wheel before the step for kRestWindow_s (and 3
// rows): else only the step's own rows can say that it started from rest.
bool rest_seen_before(const TorqueSpeedRun& run, const StepData& d) {
  return d.step.first >= 3 && run.t_s[d.step.first] - run.t_s.front() >= kRestWindow_s;
}

StepData prepare_step(const TorqueSpeedRun& run, std::size_t index, const DutyStep& s) {
  StepData d;
  d.name = step_name(run, index, s);
  d.step = s;
  d.voltage_V = s.duty * run.supply_V;
  d.start_s = run.t_s[s.first];
  std::size_t last = std::min(s.end, run.t_s.size() - 1);
  d.duration_s = (s.end < run.t_s.size() ? run.t_s[s.end] : run.t_s.back()) - d.start_s;
  const double q = run.encoder_resolution_rad;
  std::size_t rows = s.end - s.first;
  if (rows < kMinStepRows) {
    throw Error(fmt::format("{}: too short a step: {} rows, at least {} needed", d.name, rows,
                            kMinStepRows));
  }
  d.period_s = d.duration_s / static_cast<double>(std::max<std::size_t>(rows, 1));
  // From rest: still over the rows of the last kRestWindow_s (or 3 rows) before it.
  const double at_start = run.angle_rad[s.first];
  std::size_t fit_first = s.first;
  for (std::size_t i = s.first; i-- > 0;) {
    bool in_window = run.t_s[i] >= d.start_s - kRestWindow_s || s.first - i <= 3;
    if (!in_window) break;
    if (std::abs(run.angle_rad[i] - at_start) > 1.01 * q) {
      throw Error(fmt::format(
          "{}: does not start from rest: the wheel turned {:.3f} rad in the {:.3f} s before it "
          "(each step must start with the wheel still; leave a rest at duty 0 before it)",
          d.name, at_start - run.angle_rad[i], d.start_s - run.t_s[i]));
    }
    if (s.first - i <= kMaxRestRows) fit_first = i;
  }
  d.fit_first = fit_first;
  d.fit_last = last;
  double moved = run.angle_rad[last] - at_start;
  d.moved_counts = moved / q;
  // Inside the dead band: evidence that the drive's torque at this duty is
  // at most the friction, not a spin-up to fit (prepare_steps refuses a run
  // whose every step is so).
  d.still = std::abs(moved) < kMinMoveCounts * q;
  d.direction = moved > 0 ? 1 : -1;
  return d;
}

// Starting values from the data: the late part of the step is nearly the
// line theta0 + w_inf (t - t0 - T).
void initial_spin_up(const TorqueSpeedRun& run, const StepData& d, double& w_inf, double& T) {
  std::size_t a = d.step.first + (d.fit_last - d.step.first) * 2 / 3;
  std::size_t b = d.fit_last;
  double n = 0, st = 0, sa = 0, stt = 0, sta = 0;
  for (std::size_t i = a; i <= b; ++i) {
    n += 1;
    st += run.t_s[i];
    sa += run.angle_rad[i];
    stt += run.t_s[i] * run.t_s[i];
    sta += run.t_s[i] * run.angle_rad[i];
  }
  double den = n * stt - st * st;
  w_inf = den > 0 ? (n * sta - st * sa) / den : 0;
  if (!(std::abs(w_inf) > 0) || w_inf * d.direction <= 0) {
    w_inf = (run.angle_rad[b] - run.angle_rad[d.step.first]) / d.duration_s;
  }
  double intercept = (sa - w_inf * st) / n;
  double crossing = (run.angle_rad[d.step.first] - intercept) / w_inf;  // t where the line = theta0
  T = crossing - d.start_s;
  if (!(T > 2 * d.period_s) || T > d.duration_s) T = d.duration_s / 5;
}

void check_converged(const SolveSummary& summary, const std::string& name) {
  if (!summary.converged || !summary.usable) {
    throw Error(fmt::format("{}: the fit did not converge after {} iterations ({})", name,
                            summary.steps(), summary.message),
                ErrorKind::kFitFailed);
  }
}

// Covariance of the given blocks (concatenated, in order), times `scale`.
Eigen::MatrixXd block_covariance(ceres::Problem& problem, const std::vector<double*>& blocks,
                                 const std::vector<int>& sizes, const std::string& name,
                                 double scale = 1.0) {
  std::optional<Eigen::MatrixXd> C = parameter_covariance(problem, blocks, sizes, scale);
  if (!C) {
    throw Error(
        fmt::format("{}: the fitted parameters are not identifiable from the data (singular "
                    "covariance)",
                    name),
        ErrorKind::kFitFailed);
  }
  return *C;
}

double load_torque(const TorqueSpeedRun& run, double g) {
  return run.load_torque_sign * run.load_mass_kg * g * run.pulley_radius_m;
}
double load_inertia(const TorqueSpeedRun& run) {
  return run.load_mass_kg * run.pulley_radius_m * run.pulley_radius_m;
}

void check_run(const TorqueSpeedRun& run) {
  if (run.t_s.size() != run.angle_rad.size() || run.t_s.size() != run.duty.size()) {
    throw Error(fmt::format("{}: the time, encoder and duty columns differ in length", run.source));
  }
  if (!(run.supply_V > 0) || !std::isfinite(run.supply_V)) {
    throw Error(fmt::format("{}: the supply voltage must be positive (metadata supply_V), got {}",
                            run.source, run.supply_V));
  }
  if (!(run.encoder_resolution_rad > 0)) {
    throw Error(fmt::format("{}: the encoder resolution must be positive", run.source));
  }
  if (run.load_mass_kg < 0 || run.pulley_radius_m < 0 ||
      (run.load_mass_kg > 0) != (run.pulley_radius_m > 0)) {
    throw Error(fmt::format(
        "{}: a hanging load needs both load_mass_kg and pulley_radius_m positive (got {} kg, {} m)",
        run.source, run.load_mass_kg, run.pulley_radius_m));
  }
}

void check_mechanics(const Mechanics& m, const std::string& where) {
  if (!(m.inertia_kgm2 > 0) || !std::isfinite(m.inertia_kgm2)) {
    throw Error(
        fmt::format("{}: the inertia J must be positive, got {} kg m^2", where, m.inertia_kgm2));
  }
  if (!(m.friction_torque_Nm >= 0) || !std::isfinite(m.friction_torque_Nm)) {
    throw Error(fmt::format("{}: the friction torque tau_f must not be negative, got {} N m", where,
                            m.friction_torque_Nm));
  }
}

// The line and the constants of one step from (w_inf, T) and their covariance,
// with J and tau_f's own uncertainties propagated (first order).
void fill_curve(TorqueSpeedCurve& c, const StepData& d, double w_inf, double T,
                const Eigen::Matrix2d& cov_wT, const TorqueSpeedRun& run, const Mechanics& m) {
  const double J_eff = m.inertia_kgm2 + load_inertia(run);
  const double s = w_inf > 0 ? 1 : -1;
  const double v = d.voltage_V;
  const double b = J_eff / T;  // K^2/R
  const double intercept = b * w_inf + s * m.friction_torque_Nm - load_torque(run, m.gravity_m_s2);
  MotorConstants k = constants_from_line(-b, intercept, v);
  // d(b, intercept) / d(w_inf, T, J, tau_f)
  Eigen::Matrix<double, 2, 4> G;
  G << 0, -J_eff / (T * T), 1 / T, 0,  //
      b, -w_inf * J_eff / (T * T), w_inf / T, s;
  Eigen::Matrix4d in = Eigen::Matrix4d::Zero();
  in.topLeftCorner<2, 2>() = cov_wT;
  in(2, 2) = m.inertia_kgm2_stddev * m.inertia_kgm2_stddev;
  in(3, 3) = m.friction_torque_Nm_stddev * m.friction_torque_Nm_stddev;
  Eigen::Matrix2d cov_bc = G * in * G.transpose();
  // d(K, R) / d(b, intercept): K = b v / c, R = b v^2 / c^2.
  Eigen::Matrix2d H;
  H << v / intercept, -b * v / (intercept * intercept),  //
      v * v / (intercept * intercept), -2 * b * v * v / (intercept * intercept * intercept);
  Eigen::Matrix2d cov_KR = H * cov_bc * H.transpose();
  c.slope_Nm_s_per_rad = -b;
  c.slope_Nm_s_per_rad_stddev = std::sqrt(cov_bc(0, 0));
  c.intercept_Nm = intercept;
  c.intercept_Nm_stddev = std::sqrt(cov_bc(1, 1));
  c.K_Nm_per_A = k.K_Nm_per_A;
  c.K_Nm_per_A_stddev = std::sqrt(cov_KR(0, 0));
  c.R_ohm = k.R_ohm;
  c.R_ohm_stddev = std::sqrt(cov_KR(1, 1));
  c.time_constant_s = T;
  c.time_constant_s_stddev = std::sqrt(cov_wT(1, 1));
  c.final_speed_rad_s = w_inf;
  c.final_speed_rad_s_stddev = std::sqrt(cov_wT(0, 0));
}

void check_physical(const TorqueSpeedCurve& c, const std::string& name) {
  if (!std::isfinite(c.K_Nm_per_A) || !std::isfinite(c.R_ohm)) {
    throw Error(
        fmt::format("{}: non-physical result: K = {}, R = {}", name, c.K_Nm_per_A, c.R_ohm));
  }
  if (c.K_Nm_per_A <= 0 || c.R_ohm <= 0) {
    throw Error(fmt::format(
        "{}: non-physical result: K = {:.4g} N m/A, R = {:.4g} ohm (the drive torque K v / R = "
        "{:.4g} N m has the wrong sign: the wheel turned against the duty, or J, tau_f or the "
        "load are wrong; check the motor's and encoder's polarity)",
        name, c.K_Nm_per_A, c.R_ohm, c.intercept_Nm));
  }
}

TorqueSpeedCurve curve_header(const TorqueSpeedRun& run, const StepData& d) {
  TorqueSpeedCurve c;
  c.source = run.source;
  c.pwm_hz = run.pwm_hz;
  c.duty = d.step.duty;
  c.voltage_V = d.voltage_V;
  c.start_s = d.start_s;
  c.duration_s = d.duration_s;
  c.samples = d.fit_last - d.fit_first + 1;
  return c;
}

// A step the log does not show a rest before (it begins less than
// kRestWindow_s, or 3 rows, before the step) must show in its own rows that
// it started from rest. Over the step's first rows, a short time after the
// step against its time constant, any spin-up is its Taylor series
// theta = theta0 + w0 tau + a tau^2 / 2 + j tau^3 / 6 (tau = t - start_s),
// whatever the drive: from rest, w0 = 0. The window: a third of the
// time constant the late part's line gives (at most a fifteenth of the
// step), and a third of the acceleration's own time scale |a / j| when that
// is shorter: an L293D's spin-up is not eq. 26's exponential (a fast rise,
// then a slow creep to the final speed, whose line lags by far more than the
// rise takes), and a quadratic over the late line's window reads the rise's
// bend as an initial speed (a fast motor from rest at 7 % of its final
// speed). Least squares gives w0 and its deviation (the residual's, at least
// the encoder's quantisation q / sqrt(12)). Refused when w0 is significant
// (kCoastingSigmas), large enough to bias the fit (kCoastingFraction of the
// step's speed late in the step), and more than the encoder could fake
// (kCoastingMinCounts over the window).
constexpr std::size_t kCoastingMinRows = 10;
constexpr double kCoastingMinCounts = 3;
constexpr double kTaylorTermSigmas = 3;  // a Taylor term the rows measure

// The Taylor polynomial of `degree` fitted over rows [first, last] (tau = t -
// start_s): its coefficients [theta0, w0, a, j...] and w0's standard
// deviation.
struct TaylorFit {
  Eigen::VectorXd p, sd;  // coefficients and their standard deviations
  double w0_sd = 0;
};
TaylorFit fit_taylor(const TorqueSpeedRun& run, std::size_t first, std::size_t last, double start_s,
                     int degree) {
  const auto n = static_cast<Eigen::Index>(last - first + 1);
  const Eigen::Index k = degree + 1;
  Eigen::MatrixXd A(n, k);
  Eigen::VectorXd y(n);
  for (Eigen::Index r = 0; r < n; ++r) {
    const std::size_t i = first + static_cast<std::size_t>(r);
    const double tau = run.t_s[i] - start_s;
    double term = 1, factorial = 1;
    for (Eigen::Index c = 0; c < k; ++c) {
      if (c > 0) factorial *= static_cast<double>(c);
      A(r, c) = term / factorial;
      term *= tau;
    }
    y(r) = run.angle_rad[i];
  }
  const Eigen::MatrixXd AtA = A.transpose() * A;
  TaylorFit f;
  f.p = AtA.ldlt().solve(A.transpose() * y);
  const double rms =
      std::sqrt((A * f.p - y).squaredNorm() / std::max(static_cast<double>(n - k), 1.0));
  const double sigma = std::max(rms, run.encoder_resolution_rad / std::sqrt(12.0));
  f.sd = sigma * AtA.inverse().diagonal().cwiseSqrt();
  f.w0_sd = f.sd(1);
  return f;
}

// The last row of the window [start_s, start_s + window_s], at least
// kCoastingMinRows rows.
std::size_t window_last(const TorqueSpeedRun& run, const StepData& d, double window_s) {
  std::size_t last = d.step.first;
  while (last < d.fit_last && (run.t_s[last + 1] - d.start_s <= window_s ||
                               last + 1 - d.step.first < kCoastingMinRows)) {
    ++last;
  }
  return last;
}

// A step the log begins with (no rest seen before it) fitted again with its
// start t0 free to lie before the log: a wheel captured part way through a
// spin-up fits far better so (the spin-up from rest must then bend where the
// log begins). Refused when that fit leaves under kMidSpinUpSsrRatio of the
// from-rest fit's squared residual and puts the wheel above
// kCoastingFraction of its final speed at the step's first row, fits the
// step's first rows (check_not_coasting's window) better than the from-rest
// fit, and gives the wheel at that row a speed that agrees (within
// kCoastingSigmas of their deviation) with those rows' own w0. A
// drive whose spin-up is not eq. 26's exponential also gains, by moving t0
// far back (a fast motor on an L293D: to 34 % with the wheel at 75 % of its
// final speed), but its first rows show the wheel starting still, so that
// fit is a misfit of the drive, not a wheel already turning. The parameters
// and t0's bound are left as the from-rest fit had them.
void check_not_mid_spin_up(ceres::Problem& problem, const SolveSummary& from_rest,
                           const TorqueSpeedRun& run, const StepData& d, double t_lo, double* wT,
                           double* theta0, double* t0) {
  const std::array<double, 2> wT_rest = {wT[0], wT[1]};
  const double theta0_rest = *theta0, t0_rest = *t0;
  problem.SetParameterLowerBound(t0, 0, d.start_s - d.duration_s);
  const SolveSummary summary = solve_least_squares(problem);
  const double before_s = d.start_s - *t0;
  const double speed_fraction = -std::expm1(-before_s / wT[1]);
  // Over the step's first rows (check_not_coasting's window), where a wheel
  // from rest and one already turning differ, the earlier start must fit
  // better too.
  double early_rest = 0, early_before = 0;
  const std::size_t early_last =
      window_last(run, d, d.initial ? d.initial->window_s : d.duration_s / 15);
  for (std::size_t i = d.step.first; i <= early_last; ++i) {
    const double rest = spin_up_angle(wT_rest[0], wT_rest[1], theta0_rest, t0_rest, run.t_s[i]);
    const double before = spin_up_angle(wT[0], wT[1], *theta0, *t0, run.t_s[i]);
    early_rest += (rest - run.angle_rad[i]) * (rest - run.angle_rad[i]);
    early_before += (before - run.angle_rad[i]) * (before - run.angle_rad[i]);
  }
  // And the speed it gives the wheel at the first row must agree with the
  // first rows' own (check_not_coasting's w0, within kCoastingSigmas).
  const bool rows_agree = !d.initial || std::abs(wT[0] * speed_fraction - d.initial->speed_rad_s) <=
                                            kCoastingSigmas * d.initial->stddev_rad_s;
  const bool explains =
      summary.converged && summary.final_cost < kMidSpinUpSsrRatio * from_rest.final_cost &&
      speed_fraction > kCoastingFraction && early_before < early_rest && rows_agree;
  if (explains) {
    throw Error(fmt::format(
        "{}: does not start from rest: the log begins with the step, and a spin-up that began "
        "{:.3f} s before the log's first row fits it with {:.0f} % of the squared residual of "
        "one from rest, the wheel already at {:.0f} % of its final speed {:.3f} rad/s when the "
        "log begins; start the capture with the wheel still, with a rest at duty 0 before the "
        "first step",
        d.name, before_s, 100 * summary.final_cost / from_rest.final_cost, 100 * speed_fraction,
        wT[0]));
  }
  wT[0] = wT_rest[0];
  wT[1] = wT_rest[1];
  *theta0 = theta0_rest;
  *t0 = t0_rest;
  problem.SetParameterLowerBound(t0, 0, t_lo);
}

TorqueSpeedCurve fit_step(const TorqueSpeedRun& run, const StepData& d, const Mechanics& m,
                          int max_iterations = 200) {
  double wT[2];
  initial_spin_up(run, d, wT[0], wT[1]);
  double theta0 = run.angle_rad[d.step.first];
  double t0 = d.start_s;
  ceres::Problem problem;
  for (std::size_t i = d.fit_first; i <= d.fit_last; ++i) {
    problem.AddResidualBlock(SpinUpResidual::Create(run.t_s[i], run.angle_rad[i]), nullptr, wT,
                             &theta0, &t0);
  }
  problem.SetParameterLowerBound(wT, 1, 1e-6 * d.duration_s);
  problem.SetParameterUpperBound(wT, 1, 100 * d.duration_s);
  double t_lo = d.fit_first < d.step.first ? run.t_s[d.fit_first] : d.start_s - d.period_s;
  problem.SetParameterLowerBound(&t0, 0, t_lo);
  problem.SetParameterUpperBound(&t0, 0, d.start_s + 0.25 * d.duration_s);
  SolverSettings settings;
  settings.max_iterations = max_iterations;
  const SolveSummary summary = solve_least_squares(problem, settings);
  check_converged(summary, d.name);
  if (!rest_seen_before(run, d))
    check_not_mid_spin_up(problem, summary, run, d, t_lo, wT, &theta0, &t0);

  TorqueSpeedCurve c = curve_header(run, d);
  c.iterations = summary.iterations;
  const double n = static_cast<double>(c.samples);
  const double ssr = summary.chi2();
  c.rmse_rad = std::sqrt(ssr / n);
  c.start_offset_s = t0 - d.start_s;
  if (wT[0] * d.direction <= 0) {
    throw Error(fmt::format("{}: the fit did not converge to a spin-up in the direction the wheel "
                            "turned (final speed {:.4g} rad/s)",
                            d.name, wT[0]),
                ErrorKind::kFitFailed);
  }
  const Eigen::Matrix2d cov_wT =
      block_covariance(problem, {wT}, {2}, d.name, residual_variance(summary.final_cost, n, 4));
  fill_curve(c, d, wT[0], wT[1], cov_wT, run, m);
  // Too short: the spin-up must get near its steady speed, else w_inf and T
  // (and so the slope) are not separated. Shorter than one time constant is
  // refused outright; shorter than three when the slope is left uncertain.
  const double slope_rel_sd = c.slope_Nm_s_per_rad_stddev / std::abs(c.slope_Nm_s_per_rad);
  if (d.duration_s < wT[1] || (d.duration_s < 3 * wT[1] && slope_rel_sd > 0.02)) {
    throw Error(fmt::format(
        "{}: too short a step: it lasts {:.3f} s for a fitted time constant of {:.3f} s, which "
        "leaves the slope uncertain to {:.1f} % (the wheel must get close to its steady speed; "
        "make the step longer)",
        d.name, d.duration_s, wT[1], 100 * slope_rel_sd));
  }
  // The spin-up's lag behind its final line, w_inf T, is what separates it
  // from a wheel already turning at that speed, and what measures T. Under
  // kMinLagCounts of the encoder it is neither.
  const double lag_counts = std::abs(wT[0] * wT[1]) / run.encoder_resolution_rad;
  if (lag_counts < kMinLagCounts) {
    throw Error(fmt::format(
        "{}: the spin-up cannot be resolved: it lags its final speed of {:.3f} rad/s by {:.2f} "
        "encoder counts (fitted time constant {:.4f} s), under the {:.0f} needed to measure "
        "it; the wheel was most likely already turning when the step began (start the capture "
        "with the wheel still), else the encoder is too coarse for this motor (add inertia or "
        "use a finer encoder)",
        d.name, wT[0], lag_counts, wT[1], kMinLagCounts));
  }
  check_physical(c, d.name);
  return c;
}

// The step's initial speed from its first rows (see check_not_coasting).
InitialSpeed measure_initial_speed(const TorqueSpeedRun& run, const StepData& d) {
  double w_late = 0, T = 0;
  initial_spin_up(run, d, w_late, T);
  std::size_t last = window_last(run, d, std::min(T / 3, d.duration_s / 15));
  TaylorFit fit = fit_taylor(run, d.step.first, last, d.start_s, 3);
  // The bend of the acceleration, j, when the rows measure it: a window of a
  // third of the acceleration's own time scale |a / j| at most.
  const double a = fit.p(2), j = fit.p(3);
  const bool bends = std::abs(j) > kTaylorTermSigmas * fit.sd(3);
  if (bends && a * j < 0 && std::abs(a / j) / 3 < run.t_s[last] - d.start_s) {
    last = window_last(run, d, std::abs(a / j) / 3);
    fit = fit_taylor(run, d.step.first, last, d.start_s, 3);
  }
  // Where the rows do not measure j, the quadratic (a more precise w0).
  if (!(std::abs(fit.p(3)) > kTaylorTermSigmas * fit.sd(3))) {
    fit = fit_taylor(run, d.step.first, last, d.start_s, 2);
  }
  InitialSpeed s;
  s.speed_rad_s = fit.p(1);
  s.stddev_rad_s = fit.w0_sd;
  s.window_s = run.t_s[last] - d.start_s;
  s.late_speed_rad_s = w_late;
  return s;
}

InitialSpeed check_not_coasting(const TorqueSpeedRun& run, const StepData& d) {
  const InitialSpeed s = measure_initial_speed(run, d);
  const double w0 = s.speed_rad_s, w0_sd = s.stddev_rad_s, w_late = s.late_speed_rad_s;
  if (std::abs(w0) > kCoastingSigmas * w0_sd &&
      std::abs(w0) > kCoastingFraction * std::abs(w_late) &&
      std::abs(w0) * s.window_s > kCoastingMinCounts * run.encoder_resolution_rad) {
    throw Error(fmt::format(
        "{}: does not start from rest: the log begins {:.3f} s before the step, too soon to "
        "see the wheel still, and the step's first {:.3f} s show the wheel already turning at "
        "{:.3f} +- {:.3f} rad/s ({:.0f} % of its speed late in the step, {:.3f} rad/s); "
        "start the capture with the wheel still, with a rest at duty 0 before the first step",
        d.name, d.start_s - run.t_s.front(), s.window_s, w0, w0_sd, 100 * std::abs(w0 / w_late),
        w_late));
  }
  return s;
}

std::vector<StepData> prepare_steps(const TorqueSpeedRun& run) {
  check_run(run);
  std::vector<DutyStep> steps = find_duty_steps(run.duty);
  if (steps.empty()) {
    throw Error(
        fmt::format("{}: no step found: the duty column is zero throughout (a torque-speed "
                    "log holds constant-duty steps, each from rest)",
                    run.source));
  }
  std::vector<StepData> out;
  for (std::size_t i = 0; i < steps.size(); ++i) {
    out.push_back(prepare_step(run, i, steps[i]));
    if (!out.back().still && !rest_seen_before(run, out.back())) {
      out.back().initial = check_not_coasting(run, out.back());
    }
  }
  if (std::all_of(out.begin(), out.end(), [](const StepData& d) { return d.still; })) {
    const StepData& top =
        *std::max_element(out.begin(), out.end(), [](const StepData& a, const StepData& b) {
          return std::abs(a.step.duty) < std::abs(b.step.duty);
        });
    throw Error(fmt::format(
        "{}: the motor never moves: none of its {} step{} turns the wheel {:.0f} encoder counts "
        "(at the largest duty, {:.3f}, {:.0f} counts in {:.3f} s); every duty is inside the dead "
        "band (too low to overcome friction), or the wheel or encoder is not connected",
        run.source, out.size(), out.size() == 1 ? "" : "s", kMinMoveCounts, top.step.duty,
        top.moved_counts, top.duration_s));
  }
  return out;
}

// ---- Joint fit helpers --------------------------------------------------------

EncoderTrace encoder_trace(const DropWeightRun& r) {
  EncoderTrace e;
  e.t_s = r.t_s;
  e.counts = r.counts;
  e.counts_per_rev = r.encoder_cpr;
  return e;
}

DropWeightSetup setup_of(const DropWeightRun& r, double g) {
  DropWeightSetup s;
  s.load_mass_kg = r.load_mass_kg;
  s.pulley_radius_m = r.pulley_radius_m;
  s.gravity_m_s2 = g;
  return s;
}

// The joint problem's parameters: x = [J, tau_f, K, R] / scale, shared, and
// the nuisance parameters, each drop-weight run's [c, t_release, t_detach]
// and each step's [theta0, t0].
struct JointParameters {
  std::array<double, 4> scale{};
  double x[4] = {1, 1, 1, 1};
  std::vector<std::array<double, 3>> drops;
  std::vector<std::array<double, 2>> steps;
  std::size_t residuals = 0;
};

void check_joint_inputs(const std::vector<DropWeightRun>& drops,
                        const std::vector<TorqueSpeedRun>& runs) {
  if (runs.empty()) throw Error("the joint fit needs at least one torque-speed log");
  bool loaded = std::any_of(runs.begin(), runs.end(),
                            [](const TorqueSpeedRun& r) { return r.load_mass_kg > 0; });
  if (drops.empty() && !loaded) {
    throw Error(
        "the joint fit needs a drop-weight log or a loaded torque-speed log: from unloaded "
        "spin-ups alone J, tau_f and R are only known up to a common factor");
  }
}

// Each drop-weight run's phases by the drop-weight fit's detection
// (core/drop_weight.hpp): the starting values of its nuisance parameters.
std::vector<DropWeightPhases> detect_phases(const std::vector<DropWeightRun>& drops) {
  std::vector<DropWeightPhases> inits;
  for (const DropWeightRun& r : drops) {
    if (!(r.load_mass_kg > 0) || !(r.pulley_radius_m > 0)) {
      throw Error(
          fmt::format("{}: a drop-weight run needs a positive load_mass_kg and "
                      "pulley_radius_m, got {} kg and {} m",
                      r.source, r.load_mass_kg, r.pulley_radius_m));
    }
    try {
      inits.push_back(detect_drop_weight_phases(encoder_trace(r)));
    } catch (const Error& e) {
      throw e.within(r.source);
    }
  }
  return inits;
}

// J and tau_f to start from: `start`'s, else from the first drop-weight run's
// accelerations (eqs. 23-25). Their deviations are zeroed: the per-step fits
// under them must not propagate an uncertainty.
Mechanics starting_mechanics(const Mechanics& start, const std::vector<DropWeightRun>& drops,
                             const std::vector<DropWeightPhases>& inits) {
  Mechanics m0 = start;
  if (!(m0.inertia_kgm2 > 0)) {
    if (drops.empty()) {
      throw Error("the joint fit needs a starting J: no drop-weight run to take it from");
    }
    const DropWeightRun& r = drops.front();
    const DropWeightPhases& d = inits.front();
    try {
      DropWeightTorques k =
          drop_weight_torques(d.accel_rad_s2, d.decel_rad_s2, setup_of(r, start.gravity_m_s2));
      m0.inertia_kgm2 = k.inertia_kgm2;
      m0.friction_torque_Nm = k.friction_torque_Nm;
    } catch (const Error& e) {
      throw e.within(r.source);
    }
    if (!(m0.inertia_kgm2 > 0) || !(m0.friction_torque_Nm >= 0)) {
      throw Error(
          fmt::format("{}: cannot estimate J and tau_f from this drop-weight run (a1 = "
                      "{:.4g}, a2 = {:.4g} rad/s^2)",
                      r.source, d.accel_rad_s2, d.decel_rad_s2));
    }
  }
  m0.inertia_kgm2_stddev = m0.friction_torque_Nm_stddev = 0;
  return m0;
}

// Each run's steps, and the scale of x: the starting J and tau_f, and the
// median K and R of per-step fits under them.
std::vector<std::vector<StepData>> prepare_joint_steps(const std::vector<TorqueSpeedRun>& runs,
                                                       const Mechanics& m0,
                                                       std::array<double, 4>& scale) {
  std::vector<std::vector<StepData>> steps;
  std::vector<double> Ks, Rs;
  for (const TorqueSpeedRun& r : runs) {
    // Dead-band steps say nothing of the spin-up the joint fit models.
    std::vector<StepData> moving = prepare_steps(r);
    moving.erase(
        std::remove_if(moving.begin(), moving.end(), [](const StepData& d) { return d.still; }),
        moving.end());
    steps.push_back(std::move(moving));
    for (const StepData& d : steps.back()) {
      TorqueSpeedCurve c = fit_step(r, d, m0);
      Ks.push_back(c.K_Nm_per_A);
      Rs.push_back(c.R_ohm);
    }
  }
  std::sort(Ks.begin(), Ks.end());
  std::sort(Rs.begin(), Rs.end());
  scale = {m0.inertia_kgm2, std::max(m0.friction_torque_Nm, 1e-6), Ks[Ks.size() / 2],
           Rs[Rs.size() / 2]};
  return steps;
}

// One residual per row of every drop-weight run (JointDropWeightCost), its
// release time bounded to the log.
void add_drop_weight_rows(ceres::Problem& problem, JointParameters& jp,
                          const std::vector<DropWeightRun>& drops,
                          const std::vector<DropWeightPhases>& inits, double g) {
  jp.drops.resize(drops.size());
  for (std::size_t k = 0; k < drops.size(); ++k) {
    const DropWeightRun& r = drops[k];
    const DropWeightPhases& d = inits[k];
    jp.drops[k] = {d.initial_angle_rad, d.release_time_s, d.detach_time_s};
    double* p = jp.drops[k].data();
    const double q = kTwoPi / r.encoder_cpr;
    for (std::size_t i = 0; i < r.t_s.size(); ++i) {
      problem.AddResidualBlock(
          new JointDropWeightCost(r.t_s[i], static_cast<double>(r.counts[i]) * q, 1 / q,
                                  d.direction, setup_of(r, g), jp.scale),
          nullptr, jp.x, p, p + 1);
      ++jp.residuals;
    }
    problem.SetParameterLowerBound(p + 1, 0, r.t_s.front() - 1);
    problem.SetParameterUpperBound(p + 1, 0, r.t_s.back());
  }
}

// One residual per fitted row of every torque-speed step (JointSpinUpResidual),
// its start bounded as in fit_step.
void add_spin_up_rows(ceres::Problem& problem, JointParameters& jp,
                      const std::vector<TorqueSpeedRun>& runs,
                      const std::vector<std::vector<StepData>>& steps, double g) {
  std::size_t total_steps = 0;
  for (const auto& s : steps) total_steps += s.size();
  jp.steps.reserve(total_steps);  // the problem keeps pointers into it
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const TorqueSpeedRun& r = runs[k];
    for (const StepData& d : steps[k]) {
      jp.steps.push_back({r.angle_rad[d.step.first], d.start_s});
      double* p = jp.steps.back().data();
      for (std::size_t i = d.fit_first; i <= d.fit_last; ++i) {
        JointSpinUpResidual res{r.t_s[i],        r.angle_rad[i], 1 / r.encoder_resolution_rad,
                                d.voltage_V,     d.direction,    load_torque(r, g),
                                load_inertia(r), jp.scale};
        problem.AddResidualBlock(JointSpinUpResidual::Create(res), nullptr, jp.x, p, p + 1);
        ++jp.residuals;
      }
      double t_lo = d.fit_first < d.step.first ? r.t_s[d.fit_first] : d.start_s - d.period_s;
      problem.SetParameterLowerBound(p + 1, 0, t_lo);
      problem.SetParameterUpperBound(p + 1, 0, d.start_s + 0.25 * d.duration_s);
    }
  }
}

// Solves the joint problem; on return jp.x holds [J, tau_f, K, R] (unscaled)
// and `out` their values, covariance (scaled by the residual variance) and
// iterations. Throws when it does not converge, its covariance is singular
// or a value is not positive.
void solve_joint(ceres::Problem& problem, JointParameters& jp, JointFit& out) {
  double* x = jp.x;
  for (int i = 0; i < 4; ++i) problem.SetParameterLowerBound(x, i, 1e-3);
  SolverSettings settings;
  settings.linear = SolverSettings::Linear::kSparseIfAvailable;
  const SolveSummary summary = solve_least_squares(problem, settings);
  check_converged(summary, "joint fit");
  Eigen::MatrixXd C = block_covariance(problem, {x}, {4}, "joint fit");
  const Eigen::Vector4d S(jp.scale[0], jp.scale[1], jp.scale[2], jp.scale[3]);
  C = S.asDiagonal() * C * S.asDiagonal();
  for (int i = 0; i < 4; ++i) x[i] *= jp.scale[i];
  const double parameters = static_cast<double>(4 + 3 * jp.drops.size() + 2 * jp.steps.size());
  out.values = Eigen::Vector4d(x[0], x[1], x[2], x[3]);
  out.covariance =
      C * residual_variance(summary.final_cost, static_cast<double>(jp.residuals), parameters);
  out.iterations = summary.iterations;
  for (int i = 0; i < 4; ++i) {
    if (!(x[i] > 0) || !std::isfinite(x[i])) {
      throw Error(fmt::format("joint fit: non-physical result J = {}, tau_f = {}, K = {}, R = {}",
                              x[0], x[1], x[2], x[3]));
    }
  }
}

// Each drop-weight run's residual RMS (rad) under the joint J and tau_f;
// returns their sum of squares.
double drop_weight_residuals(const std::vector<DropWeightRun>& drops,
                             const std::vector<DropWeightPhases>& inits, const JointParameters& jp,
                             double g, JointFit& out) {
  double sum_sq = 0;
  for (std::size_t k = 0; k < drops.size(); ++k) {
    const DropWeightRun& r = drops[k];
    const double q = kTwoPi / r.encoder_cpr;
    const DropWeightParams dp =
        joint_drop_params(jp.drops[k].data(), jp.x[0], jp.x[1], setup_of(r, g));
    double ss = 0;
    for (std::size_t i = 0; i < r.t_s.size(); ++i) {
      double e = drop_weight_angle(r.t_s[i], dp) -
                 inits[k].direction * static_cast<double>(r.counts[i]) * q;
      ss += e * e;
    }
    sum_sq += ss;
    out.drop_weight_rmse_rad.push_back(std::sqrt(ss / static_cast<double>(r.t_s.size())));
  }
  return sum_sq;
}

// One step's line and spin-up under the joint values (eq. 26), its start
// theta0, t0 = `pr`; adds its sum of squared residuals to `sum_sq`.
TorqueSpeedCurve joint_curve(const TorqueSpeedRun& r, const StepData& d,
                             const std::array<double, 2>& pr, const JointFit& fit, double g,
                             double& sum_sq) {
  const double J = fit.values[0], tau_f = fit.values[1], K = fit.values[2], R = fit.values[3];
  const Eigen::Matrix2d cov_KR = fit.covariance.bottomRightCorner<2, 2>();
  TorqueSpeedCurve c = curve_header(r, d);
  double b = K * K / R;
  double v = d.voltage_V;
  c.slope_Nm_s_per_rad = -b;
  c.intercept_Nm = K * v / R;
  Eigen::Matrix2d G;  // d(slope, intercept) / d(K, R)
  G << -2 * K / R, K * K / (R * R), v / R, -K * v / (R * R);
  Eigen::Matrix2d cl = G * cov_KR * G.transpose();
  c.slope_Nm_s_per_rad_stddev = std::sqrt(cl(0, 0));
  c.intercept_Nm_stddev = std::sqrt(cl(1, 1));
  c.K_Nm_per_A = K;
  c.K_Nm_per_A_stddev = std::sqrt(fit.covariance(2, 2));
  c.R_ohm = R;
  c.R_ohm_stddev = std::sqrt(fit.covariance(3, 3));
  c.time_constant_s = (J + load_inertia(r)) / b;
  c.final_speed_rad_s = (c.intercept_Nm + load_torque(r, g) - d.direction * tau_f) / b;
  c.start_offset_s = pr[1] - d.start_s;
  double ss = 0;
  for (std::size_t i = d.fit_first; i <= d.fit_last; ++i) {
    double e = spin_up_angle(c.final_speed_rad_s, c.time_constant_s, pr[0], pr[1], r.t_s[i]) -
               r.angle_rad[i];
    ss += e * e;
  }
  sum_sq += ss;
  c.rmse_rad = std::sqrt(ss / static_cast<double>(c.samples));
  c.iterations = fit.iterations;
  return c;
}

}  // namespace

// ---- Public functions ---------------------------------------------------------

std::vector<DutyStep> find_duty_steps(const std::vector<double>& duty) {
  std::vector<DutyStep> out;
  std::size_t i = 0;
  while (i < duty.size()) {
    if (std::abs(duty[i]) <= kDutyTolerance) {
      ++i;
      continue;
    }
    DutyStep s;
    s.first = i;
    while (i < duty.size() && std::abs(duty[i] - duty[s.first]) <= kDutyTolerance) ++i;
    s.end = i;
    s.duty = duty[s.first];  // as logged
    out.push_back(s);
  }
  return out;
}

MotorConstants constants_from_line(double slope, double intercept, double voltage_V) {
  // Eq. 26: slope = -K^2/R, intercept = K v / R.
  MotorConstants k;
  k.K_Nm_per_A = -slope * voltage_V / intercept;
  k.R_ohm = k.K_Nm_per_A * voltage_V / intercept;
  return k;
}

double slope_spread(const std::vector<TorqueSpeedCurve>& curves) {
  if (curves.empty()) return 0;
  double mean = 0;
  for (const auto& c : curves) mean += c.slope_Nm_s_per_rad;
  mean /= static_cast<double>(curves.size());
  double var = 0;
  for (const auto& c : curves) var += (c.slope_Nm_s_per_rad - mean) * (c.slope_Nm_s_per_rad - mean);
  var /= static_cast<double>(curves.size());
  return std::sqrt(var) / std::abs(mean);
}

std::size_t reference_curve(const std::vector<TorqueSpeedCurve>& curves,
                            std::optional<double> reference_duty) {
  if (curves.empty()) throw Error("no torque-speed curve to choose a reference from");
  std::size_t best = 0;
  for (std::size_t i = 1; i < curves.size(); ++i) {
    if (reference_duty) {
      if (std::abs(curves[i].duty - *reference_duty) <
          std::abs(curves[best].duty - *reference_duty))
        best = i;
    } else if (std::abs(curves[i].slope_Nm_s_per_rad) < std::abs(curves[best].slope_Nm_s_per_rad)) {
      best = i;
    }
  }
  if (reference_duty && std::abs(curves[best].duty - *reference_duty) > 0.005) {
    std::string duties;
    for (const auto& c : curves)
      duties += fmt::format("{}{:.3f}", duties.empty() ? "" : ", ", c.duty);
    throw Error(fmt::format("no curve at that duty (the curves' duties: {})", duties));
  }
  return best;
}

std::optional<std::string> curves_disagreement(const std::vector<TorqueSpeedCurve>& curves,
                                               const std::string& source) {
  if (curves.size() < 2) return std::nullopt;
  // The largest distance between two curves' K, and between two R, in
  // combined standard deviations, and each one's range.
  double z = 0;
  double k_lo = curves[0].K_Nm_per_A, k_hi = k_lo, r_lo = curves[0].R_ohm, r_hi = r_lo;
  for (std::size_t i = 0; i < curves.size(); ++i) {
    const TorqueSpeedCurve& a = curves[i];
    k_lo = std::min(k_lo, a.K_Nm_per_A);
    k_hi = std::max(k_hi, a.K_Nm_per_A);
    r_lo = std::min(r_lo, a.R_ohm);
    r_hi = std::max(r_hi, a.R_ohm);
    for (std::size_t j = i + 1; j < curves.size(); ++j) {
      const TorqueSpeedCurve& b = curves[j];
      const double sk = std::hypot(a.K_Nm_per_A_stddev, b.K_Nm_per_A_stddev);
      const double sr = std::hypot(a.R_ohm_stddev, b.R_ohm_stddev);
      if (sk > 0) z = std::max(z, std::abs(a.K_Nm_per_A - b.K_Nm_per_A) / sk);
      if (sr > 0) z = std::max(z, std::abs(a.R_ohm - b.R_ohm) / sr);
    }
  }
  const double spread = std::max((k_hi - k_lo) / k_lo, (r_hi - r_lo) / r_lo);
  if (z <= kCurvesAgreeSigmas || spread <= kCurvesAgreeRelative) return std::nullopt;
  return fmt::format(
      "{}: the {} curves disagree far beyond their uncertainties (K {:.4g} to {:.4g} N m/A, R "
      "{:.4g} to {:.4g} ohm, up to {:.0f} standard deviations apart): eq. 26 with v = duty x "
      "supply does not describe this drive (the L293D's drop and clamp diodes, and a current "
      "that stops within each PWM period, give the motor another voltage), so K and R depend on "
      "which curve is the reference; fit the motor with its drive (boram fit motor)",
      source, curves.size(), k_lo, k_hi, r_lo, r_hi, z);
}

TorqueSpeedFit fit_torque_speed(const TorqueSpeedRun& run, const Mechanics& mech,
                                const TorqueSpeedOptions& options) {
  check_mechanics(mech, run.source);
  TorqueSpeedFit fit;
  std::vector<const StepData*> still;
  const std::vector<StepData> steps = prepare_steps(run);
  for (const StepData& d : steps) {
    if (d.still) {
      still.push_back(&d);
      continue;
    }
    TorqueSpeedCurve c = fit_step(run, d, mech, options.max_iterations);
    if (c.rmse_rad > 3 * run.encoder_resolution_rad) {
      fit.warnings.push_back(fmt::format(
          "{}: residual RMS {:.4g} rad is {:.1f} encoder counts: the spin-up is not the ideal "
          "motor's (nonlinear drive, slipping, or a wrong J or load)",
          d.name, c.rmse_rad, c.rmse_rad / run.encoder_resolution_rad));
    }
    fit.curves.push_back(c);
  }
  if (std::optional<std::string> why = curves_disagreement(fit.curves, run.source)) {
    fit.warnings.push_back(*why);
  }
  // Each dead-band step against the reference curve's eq. 26: its stall
  // torque K v / R at most tau_f, else the drive gives less than duty x
  // supply there.
  const TorqueSpeedCurve& ref = fit.curves[reference_curve(fit.curves)];
  for (const StepData* d : still) {
    DeadBandStep b;
    b.source = run.source;
    b.name = d->name;
    b.pwm_hz = run.pwm_hz;
    b.duty = d->step.duty;
    b.voltage_V = d->voltage_V;
    b.start_s = d->start_s;
    b.duration_s = d->duration_s;
    b.moved_counts = d->moved_counts;
    fit.dead_band_steps.push_back(b);
    const double stall_Nm = ref.K_Nm_per_A * std::abs(d->voltage_V) / ref.R_ohm;
    if (stall_Nm > kDeadBandTorqueMargin * mech.friction_torque_Nm) {
      fit.warnings.push_back(fmt::format(
          "{}: inside the dead band ({:.0f} encoder counts in {:.3f} s), though eq. 26 with the "
          "reference curve's K = {:.4g} N m/A and R = {:.4g} ohm gives it a stall torque K v / R "
          "= {:.4g} N m, {:.1f} times the friction tau_f = {:.4g} N m: the drive gives the motor "
          "less than duty x supply at this duty (the L293D's drops and decay); the step is kept "
          "as dead-band evidence, not fitted, and boram fit motor models it with the drive",
          d->name, d->moved_counts, d->duration_s, ref.K_Nm_per_A, ref.R_ohm, stall_Nm,
          stall_Nm / std::max(mech.friction_torque_Nm, 1e-300), mech.friction_torque_Nm));
    }
  }
  return fit;
}

JointFit fit_joint(const std::vector<DropWeightRun>& drops, const std::vector<TorqueSpeedRun>& runs,
                   const Mechanics& start) {
  check_joint_inputs(drops, runs);
  const double g = start.gravity_m_s2;
  const std::vector<DropWeightPhases> inits = detect_phases(drops);
  const Mechanics m0 = starting_mechanics(start, drops, inits);
  JointParameters jp;
  const std::vector<std::vector<StepData>> steps = prepare_joint_steps(runs, m0, jp.scale);

  ceres::Problem problem;
  add_drop_weight_rows(problem, jp, drops, inits, g);
  add_spin_up_rows(problem, jp, runs, steps, g);
  JointFit out;
  solve_joint(problem, jp, out);

  // Residual RMS in rad, overall and per log; each step as a curve.
  double sum_sq = drop_weight_residuals(drops, inits, jp, g, out);
  std::size_t sp = 0;
  for (std::size_t k = 0; k < runs.size(); ++k) {
    for (const StepData& d : steps[k]) {
      out.curves.push_back(joint_curve(runs[k], d, jp.steps[sp++], out, g, sum_sq));
    }
  }
  out.rmse_rad = std::sqrt(sum_sq / static_cast<double>(jp.residuals));
  return out;
}

}  // namespace boram
