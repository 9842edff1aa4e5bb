// The only translation unit of the motor-and-drive fit that sees Ceres.
#include "core/motor_model_fit.hpp"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <utility>

#include "core/error.hpp"
#include "core/least_squares.hpp"

namespace boram {
namespace {

constexpr double kQuantumSigma = 0.28867513459481287;  // 1/sqrt(12): one count, uniform
// The wheel simulation's longest RK4 step: against the mechanical time
// constant J R / K^2 (0.1 to 0.5 s) its error is below 1e-7 of the angle.
constexpr double kMaxStep_s = 2.5e-3;

// The solver's ln K and ln R bounds: K from 1e-4 to 100 N m/A, R from 1 mohm
// to 1 Mohm, far beyond any motor this fits, so that a drive that cannot
// describe the runs stops at a bound (and is named so) instead of stepping
// to R = e^-1100 = 0.
constexpr double kLnKRange[2] = {-9.210340371976184, 4.605170185988092};
constexpr double kLnRRange[2] = {-6.907755278982137, 13.815510557964274};

// Where the drop's asymmetry sits among an H-bridge's parameters.
constexpr std::size_t kAsymmetry = 5;
// Where the brake's dead zone starts: below the L293D's V_CE(sat) + V_F
// (about 1.2 V), in the equivalent drop-free motor's volts.
constexpr double kBrakeStart_V = 0.6;
// The smallest physical dead zone of a bipolar brake: one silicon clamp
// diode's forward voltage at a few milliamperes (refuse_unphysical_brake).
constexpr double kMinBrakeDeadZone_V = 0.5;

bool is_hbridge(DriveStructure s) {
  return s == DriveStructure::kSlowDecay || s == DriveStructure::kFastDecay;
}

// An H-bridge's parameters: [ln K, ln R, drop_V, diode_V, ln L], then the
// drop's asymmetry (per direction), then the brake's dead zone (brake_drop_V,
// HBridge::brake_drop_V), each only when asked for.
std::size_t parameter_count(DriveStructure s, bool per_direction = false, bool brake = false) {
  switch (s) {
    case DriveStructure::kIdeal:
    case DriveStructure::kShortBrake:
      return 2;
    case DriveStructure::kResistiveDrop:
      return 3;
    default:
      return 5 + (per_direction ? 1 : 0) + (brake ? 1 : 0);
  }
}

// Where the brake's dead zone sits (the last H-bridge parameter).
std::size_t brake_index(bool per_direction) { return per_direction ? 6 : 5; }

// Parameters in the solver's space: [ln K, ln R, drop_V, diode_V, ln L,
// asymmetry_V]; the last only `per_direction` (H-bridge structures). With
// `tau_parameter` the fifth is ln(L/R), the electrical time constant,
// instead of ln L.
WheelModel model_of(DriveStructure s, const double* p, const WheelMechanics& mech, double supply_V,
                    bool tau_parameter = false, bool per_direction = false,
                    double on_resistance_ohm = 0, bool brake = false) {
  WheelModel w;
  w.motor.K_Nm_per_A = std::exp(p[0]);
  w.motor.R_ohm = std::exp(p[1]);
  w.inertia_kgm2 = mech.inertia_kgm2;
  w.friction_torque_Nm = mech.friction_torque_Nm;
  w.viscous_friction_Nm_s_per_rad = mech.viscous_friction_Nm_s_per_rad;
  w.supply_V = supply_V;
  switch (s) {
    case DriveStructure::kIdeal:
      w.drive.ideal = true;
      break;
    case DriveStructure::kShortBrake:
      w.drive.decay = DecayMode::kShortBrake;
      w.drive.on_resistance_ohm = on_resistance_ohm;
      w.drive.driver_drop_V = 0;
      break;
    case DriveStructure::kResistiveDrop:
      w.drive.driver_drop_V = p[2];
      w.drive.diode_drop_V = 0;
      w.drive.inductance_H = 0;
      break;
    case DriveStructure::kSlowDecay:
    case DriveStructure::kFastDecay:
      w.drive.decay = s == DriveStructure::kSlowDecay ? DecayMode::kSlow : DecayMode::kFast;
      w.drive.driver_drop_V = p[2];
      w.drive.diode_drop_V = p[3];
      w.drive.inductance_H = std::exp(tau_parameter ? p[1] + p[4] : p[4]);
      if (per_direction) w.drive.drop_asymmetry_V = p[kAsymmetry];
      if (brake) w.drive.brake_drop_V = p[brake_index(per_direction)];
      break;
  }
  return w;
}

std::vector<char> segment_starts(const std::vector<double>& duty) {
  std::vector<char> reset(duty.size(), 0);
  for (std::size_t i = 1; i < duty.size(); ++i) reset[i] = duty[i] != duty[i - 1];
  return reset;
}

std::vector<double> relative(const std::vector<double>& a) {
  std::vector<double> out(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) out[i] = a[i] - a.front();
  return out;
}

// Output error of every row of every run, in units of the quantisation's
// standard deviation (q / sqrt(12)): the simulated angle (reset to the
// measured one at each change of duty, the rate carried on) minus the
// encoder's.
struct RunsResidual {
  bool operator()(double const* const* parameters, double* residual) const {
    const double* p = parameters[0];
    std::size_t k = 0;
    for (std::size_t r = 0; r < runs->size(); ++r) {
      const MotorRun& run = (*runs)[r];
      WheelModel w = model_of(structure, p, mech, run.supply_V, tau_parameter, per_direction,
                              on_resistance_ohm, brake);
      // A trial point whose K or R the exponential took out of range (a
      // step of ln R to -1100: R = 0) is a failed evaluation, as is any
      // model the simulation refuses: Ceres shortens the step, and the fit
      // does not end with the simulation's error.
      if (!(w.motor.K_Nm_per_A > 0) || !(w.motor.R_ohm > 0) || !std::isfinite(w.motor.K_Nm_per_A) ||
          !std::isfinite(w.motor.R_ohm)) {
        return false;
      }
      WheelTrace t;
      try {
        t = simulate_wheel(w, run.t_s, run.duty, pwm[r], run.zero_duty, max_step_s, 0, &resets[r],
                           &measured[r]);
      } catch (const Error&) {
        return false;
      }
      const double scale = 1 / (run.encoder_resolution_rad * kQuantumSigma);
      // Each segment's angle offset is a nuisance parameter, eliminated in
      // closed form (variable projection): the least-squares offset is the
      // segment's mean residual. The reset to a quantised reading would
      // otherwise carry up to a count of error through the whole segment.
      const std::vector<char>& starts = resets[r];
      std::size_t first = 0;
      const std::size_t n = run.t_s.size();
      for (std::size_t i = 1; i <= n; ++i) {
        if (i < n && !starts[i]) continue;
        double mean = 0;
        for (std::size_t j = first; j < i; ++j) mean += t.angle_rad[j] - measured[r][j];
        mean /= static_cast<double>(i - first);
        for (std::size_t j = first; j < i; ++j) {
          residual[k++] = (t.angle_rad[j] - measured[r][j] - mean) * scale;
        }
        first = i;
      }
    }
    // A trial step the model cannot simulate (an overflowing exponential at
    // far-off parameters) is a failed evaluation: Ceres shortens the step.
    for (std::size_t i = 0; i < k; ++i) {
      if (!std::isfinite(residual[i])) return false;
    }
    return true;
  }
  const std::vector<MotorRun>* runs;
  std::vector<std::vector<double>> pwm, measured;
  std::vector<std::vector<char>> resets;
  DriveStructure structure;
  WheelMechanics mech;
  double max_step_s;
  bool tau_parameter = false;    // model_of's
  bool per_direction = false;    // model_of's
  double on_resistance_ohm = 0;  // model_of's
  bool brake = false;            // model_of's
};

// Whether a run brakes a turning wheel: a stretch of zero duty (the brake,
// not a coast) of at least 20 rows over which the wheel turns 3 counts or
// more (a short brake stops the bundled wheel from full speed in about 20).
// Only then can the runs tell a short brake from one with a dead zone.
bool brakes_a_turning_wheel(const std::vector<MotorRun>& runs) {
  for (const MotorRun& r : runs) {
    if (r.zero_duty != ZeroDuty::kBrake) continue;
    for (std::size_t i = 0; i < r.duty.size();) {
      std::size_t j = i;
      while (j < r.duty.size() && r.duty[j] == r.duty[i]) ++j;
      if (r.duty[i] == 0 && j - i >= 20 &&
          std::abs(r.angle_rad[j - 1] - r.angle_rad[i]) >= 3 * r.encoder_resolution_rad) {
        return true;
      }
      i = j;
    }
  }
  return false;
}

void check_runs(const std::vector<MotorRun>& runs, const WheelMechanics& mech) {
  if (runs.empty()) throw Error("the motor fit needs at least one run");
  if (!(mech.inertia_kgm2 > 0) || !std::isfinite(mech.inertia_kgm2)) {
    throw Error(fmt::format("the inertia J must be positive, got {}", mech.inertia_kgm2));
  }
  if (!(mech.friction_torque_Nm >= 0) || !(mech.viscous_friction_Nm_s_per_rad >= 0)) {
    throw Error("the friction torque and the viscous friction must not be negative");
  }
  for (const MotorRun& r : runs) {
    if (r.t_s.size() != r.angle_rad.size() || r.t_s.size() != r.duty.size()) {
      throw Error(fmt::format("{}: the time, encoder and duty columns differ in length", r.source));
    }
    if (r.t_s.size() < 20) throw Error(fmt::format("{}: too few rows to fit", r.source));
    if (!(r.supply_V > 0)) {
      throw Error(
          fmt::format("{}: the supply voltage must be positive, got {}", r.source, r.supply_V));
    }
    if (!(r.pwm_hz > 0)) {
      throw Error(fmt::format("{}: the PWM frequency must be known and positive", r.source));
    }
    if (!(r.encoder_resolution_rad > 0)) {
      throw Error(fmt::format("{}: the encoder resolution must be positive", r.source));
    }
    auto [lo, hi] = std::minmax_element(r.angle_rad.begin(), r.angle_rad.end());
    if (*hi - *lo < 10 * r.encoder_resolution_rad) {
      throw Error(fmt::format("{}: the wheel barely moved ({:.0f} counts): nothing to fit",
                              r.source, (*hi - *lo) / r.encoder_resolution_rad));
    }
  }
}

// Starting K and R from the run with the largest duty segment: its late speed
// (no-load, ideal drive: w = duty supply / K) and the time it took to reach
// 63 % of it (T = J R / K^2).
void initial_motor(const std::vector<MotorRun>& runs, const WheelMechanics& mech, double& K,
                   double& R) {
  K = 0;
  for (const MotorRun& r : runs) {
    std::size_t best_first = 0, best_end = 0;
    double best_duty = 0;
    for (std::size_t i = 0; i < r.duty.size();) {
      std::size_t j = i;
      while (j < r.duty.size() && r.duty[j] == r.duty[i]) ++j;
      if (std::abs(r.duty[i]) > std::abs(best_duty) && j - i >= 20) {
        best_duty = r.duty[i];
        best_first = i;
        best_end = j;
      }
      i = j;
    }
    if (best_duty == 0) continue;
    const std::size_t late = best_first + (best_end - best_first) * 2 / 3;
    const double w_ss =
        (r.angle_rad[best_end - 1] - r.angle_rad[late]) / (r.t_s[best_end - 1] - r.t_s[late]);
    if (!(std::abs(w_ss) > 0) || w_ss * best_duty <= 0) continue;
    double t63 = r.t_s[best_end - 1] - r.t_s[best_first];
    for (std::size_t i = best_first + 5; i + 5 < best_end; ++i) {
      const double w = (r.angle_rad[i + 5] - r.angle_rad[i - 5]) / (r.t_s[i + 5] - r.t_s[i - 5]);
      if (std::abs(w) >= 0.632 * std::abs(w_ss)) {
        t63 = r.t_s[i] - r.t_s[best_first];
        break;
      }
    }
    K = std::abs(best_duty) * r.supply_V / std::abs(w_ss);
    R = K * K * std::max(t63, 1e-3) / mech.inertia_kgm2;
    return;
  }
  K = 1;
  R = 100;
}

SolverSettings solver_settings(int max_iterations) {
  SolverSettings o;
  o.max_iterations = max_iterations;
  // The simulated cost is smooth to about 1e-9 of itself (a wheel stops or starts
  // at a step boundary): asking for more makes the solver crawl.
  o.function_tolerance = 1e-10;
  o.gradient_tolerance = 1e-12;
  o.parameter_tolerance = 1e-9;
  return o;
}

double lag1_autocorrelation(const std::vector<double>& e) {
  if (e.size() < 3) return 0;
  const double mean = std::accumulate(e.begin(), e.end(), 0.0) / static_cast<double>(e.size());
  double num = 0, den = 0;
  for (std::size_t i = 0; i < e.size(); ++i) {
    den += (e[i] - mean) * (e[i] - mean);
    if (i > 0) num += (e[i] - mean) * (e[i - 1] - mean);
  }
  return den > 0 ? num / den : 0;
}

std::vector<std::string> value_names(DriveStructure s, bool per_direction, bool brake) {
  std::vector<std::string> all = {"K_Nm_per_A", "R_ohm", "driver_drop_V", "diode_drop_V",
                                  "inductance_H"};
  all.resize(parameter_count(s));
  if (!is_hbridge(s)) return all;
  if (per_direction) all.push_back("driver_drop_asymmetry_V");
  if (brake) all.push_back("brake_drop_V");
  return all;
}

// The sum of squared residuals of `x` (the solver's space) over the runs.
double cost_at(const std::vector<MotorRun>& runs, const WheelMechanics& mech, DriveStructure s,
               const std::vector<double>& x) {
  RunsResidual r;
  r.runs = &runs;
  r.structure = s;
  r.mech = mech;
  r.max_step_s = kMaxStep_s;
  std::size_t n = 0;
  for (const MotorRun& run : runs) {
    r.pwm.emplace_back(run.t_s.size(), run.pwm_hz);
    r.measured.push_back(relative(run.angle_rad));
    r.resets.push_back(segment_starts(run.duty));
    n += run.t_s.size();
  }
  std::vector<double> res(n);
  const double* blocks[] = {x.data()};
  if (!r(blocks, res.data())) return std::numeric_limits<double>::infinity();
  double ss = 0;
  for (double e : res) ss += e * e;
  return std::isfinite(ss) ? ss : std::numeric_limits<double>::infinity();
}

StructureFit fit_structure(const std::vector<MotorRun>& runs, const WheelMechanics& mech,
                           const MotorModelOptions& options, DriveStructure s,
                           std::vector<double> start, bool hold_inductance,
                           bool per_direction = false, bool brake = false);

// The best point of a grid over the electrical time constant L/R from 5 us
// to 2 ms, 5 % apart, at `x`'s other parameters: the cost is sharp and has
// several basins in L (where discontinuous conduction sets in at each duty's
// steady speed).
std::vector<double> best_on_tau_grid(const std::vector<MotorRun>& runs, const WheelMechanics& mech,
                                     DriveStructure s, const std::vector<double>& x) {
  std::vector<double> best = x;
  double best_cost = std::numeric_limits<double>::infinity();
  for (double tau_e = 5e-6; tau_e < 2e-3; tau_e *= 1.05) {
    std::vector<double> y = x;
    y[4] = x[1] + std::log(tau_e);
    const double c = cost_at(runs, mech, s, y);
    if (c < best_cost) {
      best_cost = c;
      best = std::move(y);
    }
  }
  return best;
}

// Starting points for an H-bridge structure (drop held at zero), from two
// bases. The first: the continuous-conduction average model fitted from the
// ideal drive's K and R, with the electrical time constant held large
// (tau_e = 10 ms, far above any PWM period), so the drive is affine in
// duty, (K/R) (duty (supply + V_off) - V_off) - (K^2/R) w, and K, R and the
// off-path voltage are fitted alone. The second: the raw K and R of the
// largest step (its no-load speed and its time to 63 %), with 0.7 V diodes,
// for runs where the average model is far from the truth (strong
// discontinuous conduction; fast decay, whose average voltage is negative
// at small duties) and its fit runs off to a degenerate R. From each base,
// the time constant that best explains the rest comes from a grid; the full
// fit starts from both, and the better fit is kept (better_fit).
std::vector<std::vector<double>> hbridge_start(const std::vector<MotorRun>& runs,
                                               const WheelMechanics& mech,
                                               const MotorModelOptions& options, DriveStructure s,
                                               double K_ideal, double R_ideal, double K_step,
                                               double R_step) {
  const double supply = runs.front().supply_V;
  const double diode = 0.7;
  const double v_off = s == DriveStructure::kSlowDecay ? diode : supply + 2 * diode;
  const double K = K_ideal * (supply + v_off) / supply, R = K * K * R_ideal / (K_ideal * K_ideal);
  std::vector<double> x = {std::log(K), std::log(R), 0, diode, std::log(R * 1e-2)};
  StructureFit ccm = fit_structure(runs, mech, options, s, x, true);
  if (ccm.converged) x = ccm.solver_parameters;
  const std::vector<double> step = {std::log(K_step), std::log(R_step), 0, diode,
                                    std::log(R_step * 1e-2)};
  return {best_on_tau_grid(runs, mech, s, x), best_on_tau_grid(runs, mech, s, step)};
}

// Whether `a` is the better of two fits of one structure from different
// starts: converged before not, then off the diode's and the inductance's
// bounds (a real clamp diode conducts at a positive voltage; a solution on a
// bound is a start that ran away), then the smaller cost.
bool better_fit(const StructureFit& a, const StructureFit& b) {
  if (a.converged != b.converged) return a.converged;
  auto on_bound = [](const StructureFit& f) {
    if (f.solver_parameters.size() < 5) return false;
    const double diode = f.solver_parameters[3], lnL = f.solver_parameters[4];
    return diode < 1e-6 || diode > 3.0 - 1e-6 || lnL < std::log(1e-6) + 1e-6 ||
           lnL > std::log(1e3) - 1e-6;
  };
  if (on_bound(a) != on_bound(b)) return !on_bound(a);
  return a.rss < b.rss;
}

// Values and standard deviations in SI (K, R and L are fitted as logs), and
// their correlation, from the solver's parameters and covariance.
void fill_values(StructureFit& f) {
  const std::vector<double>& x = f.solver_parameters;
  const Eigen::MatrixXd& cov = f.solver_covariance;
  const std::size_t k = x.size();
  std::vector<std::string> names = value_names(f.structure, f.per_direction, f.brake_dead_zone);
  f.values.clear();
  for (std::size_t i = 0; i < k; ++i) {
    const auto ii = static_cast<Eigen::Index>(i);
    const bool log_space = i == 0 || i == 1 || i == 4;
    const double value = log_space ? std::exp(x[i]) : x[i];
    const double sd = std::sqrt(std::max(cov(ii, ii), 0.0)) * (log_space ? value : 1.0);
    f.values.push_back({names[i], value, sd});
  }
  f.correlation =
      Eigen::MatrixXd::Identity(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(k));
  for (Eigen::Index i = 0; i < cov.rows(); ++i) {
    for (Eigen::Index j = 0; j < cov.cols(); ++j) {
      const double den = std::sqrt(cov(i, i) * cov(j, j));
      if (i != j && den > 0) f.correlation(i, j) = cov(i, j) / den;
    }
  }
}

StructureFit fit_structure(const std::vector<MotorRun>& runs, const WheelMechanics& mech,
                           const MotorModelOptions& options, DriveStructure s,
                           std::vector<double> start, bool hold_inductance, bool per_direction,
                           bool brake) {
  per_direction = per_direction && is_hbridge(s);
  brake = brake && is_hbridge(s);
  const std::size_t k = parameter_count(s, per_direction, brake);
  start.resize(k);
  auto cost = std::make_unique<RunsResidual>();
  cost->runs = &runs;
  cost->structure = s;
  cost->mech = mech;
  cost->max_step_s = kMaxStep_s;
  cost->per_direction = per_direction;
  cost->on_resistance_ohm = options.driver_on_resistance_ohm;
  cost->brake = brake;
  std::size_t n = 0;
  for (const MotorRun& r : runs) {
    cost->pwm.emplace_back(r.t_s.size(), r.pwm_hz);
    cost->measured.push_back(relative(r.angle_rad));
    cost->resets.push_back(segment_starts(r.duty));
    n += r.t_s.size();
  }
  const std::size_t n_res = n;
  RunsResidual* functor = cost.release();
  auto* fn = new ceres::DynamicNumericDiffCostFunction<RunsResidual, ceres::CENTRAL>(
      functor, ceres::TAKE_OWNERSHIP);
  fn->AddParameterBlock(static_cast<int>(k));
  fn->SetNumResiduals(static_cast<int>(n_res));
  // With the inductance held, what is held is the electrical time constant
  // L/R (the solver's last parameter is then ln(L/R)): a held L would let R
  // wander to where tau_e is no longer far above the PWM period.
  functor->tau_parameter = hold_inductance && k >= 5;
  std::vector<double> x = start;
  if (functor->tau_parameter) x[4] = start[4] - start[1];
  ceres::Problem problem;
  problem.AddResidualBlock(fn, nullptr, x.data());
  const double supply = runs.front().supply_V;
  // K and R within physical bounds (kLnKRange, kLnRRange): a drive that
  // cannot describe the runs otherwise runs off to R -> 0 or K -> infinity.
  x[0] = std::clamp(x[0], kLnKRange[0], kLnKRange[1]);
  x[1] = std::clamp(x[1], kLnRRange[0], kLnRRange[1]);
  problem.SetParameterLowerBound(x.data(), 0, kLnKRange[0]);
  problem.SetParameterUpperBound(x.data(), 0, kLnKRange[1]);
  problem.SetParameterLowerBound(x.data(), 1, kLnRRange[0]);
  problem.SetParameterUpperBound(x.data(), 1, kLnRRange[1]);
  // The drive's scaling symmetry: (K, R, L, every drive voltage) -> (c K,
  // c^2 R, c^2 L, c V) leaves the torque unchanged at every duty and speed,
  // and V_on = supply - drop absorbs c. Without a measured K the drop is held
  // at zero: the fit is of the equivalent motor behind a drop-free drive, and
  // a measured K then moves it along the symmetry (pin_measured_K).
  // With the drop per direction, what is held is the mean of the two
  // directions' drops; their difference is fitted.
  const bool hold_drop = k >= 5;
  if (hold_drop) {
    x[2] = 0;
    std::vector<int> held = {2};
    if (hold_inductance) held.push_back(4);
    problem.SetManifold(x.data(), new ceres::SubsetManifold(static_cast<int>(k), held));
  }
  if (k >= 3 && !hold_drop) {
    problem.SetParameterLowerBound(x.data(), 2, 0);
    problem.SetParameterUpperBound(x.data(), 2, 0.8 * supply);
  }
  if (k >= 5) {
    problem.SetParameterLowerBound(x.data(), 3, 0);
    problem.SetParameterUpperBound(x.data(), 3, 3.0);
    problem.SetParameterLowerBound(x.data(), 4, std::log(1e-6));
    problem.SetParameterUpperBound(x.data(), 4, std::log(1e3));
  }
  if (per_direction) {
    // Two channels of one chip: their drops differ by tenths of a volt, not
    // by a large part of the supply.
    problem.SetParameterLowerBound(x.data(), kAsymmetry, -0.25 * supply);
    problem.SetParameterUpperBound(x.data(), kAsymmetry, 0.25 * supply);
  }
  if (brake) {
    // A sink transistor and a diode: about a volt, never a large part of the
    // supply.
    const auto b = static_cast<int>(brake_index(per_direction));
    problem.SetParameterLowerBound(x.data(), b, 0);
    problem.SetParameterUpperBound(x.data(), b, 0.5 * supply);
  }
  // The ideal drive on a run it cannot describe crawls (two cheap parameters):
  // it gets more iterations.
  const int iterations = s == DriveStructure::kIdeal || s == DriveStructure::kShortBrake
                             ? 5 * options.max_iterations
                             : options.max_iterations;
  const SolveSummary summary = solve_least_squares(problem, solver_settings(iterations));

  StructureFit f;
  f.structure = s;
  f.per_direction = per_direction;
  f.brake_dead_zone = brake;
  f.iterations = summary.steps();
  f.converged = summary.converged && summary.usable;
  if (!f.converged) {
    f.message =
        fmt::format("did not converge after {} iterations ({})", f.iterations, summary.message);
  }
  const bool K_bound = x[0] <= kLnKRange[0] + 1e-6 || x[0] >= kLnKRange[1] - 1e-6;
  const bool R_bound = x[1] <= kLnRRange[0] + 1e-6 || x[1] >= kLnRRange[1] - 1e-6;
  if (f.converged && (K_bound || R_bound)) {
    f.converged = false;
    f.message = fmt::format(
        "ran to the bound {} = {:.4g} {} (K within [{:g}, {:g}] N m/A, R within [{:g}, {:g}] "
        "ohm): this drive does not describe the runs",
        K_bound ? "K" : "R", std::exp(K_bound ? x[0] : x[1]), K_bound ? "N m/A" : "ohm",
        std::exp(kLnKRange[0]), std::exp(kLnKRange[1]), std::exp(kLnRRange[0]),
        std::exp(kLnRRange[1]));
  }
  f.model = model_of(s, x.data(), mech, supply, functor->tau_parameter, per_direction,
                     options.driver_on_resistance_ohm, brake);
  // Residuals at the solution.
  std::vector<double> res(n_res);
  const double* blocks[] = {x.data()};
  if (!(*functor)(blocks, res.data())) {
    f.converged = false;
    f.message = "the model cannot be simulated at the solver's final parameters";
  }
  double rss_sigma = 0;
  for (std::size_t i = 0; i < n; ++i) rss_sigma += res[i] * res[i];
  f.samples = n;
  f.rss = rss_sigma * kQuantumSigma * kQuantumSigma;  // in counts^2
  f.rmse_counts = std::sqrt(f.rss / static_cast<double>(n));
  f.drop_held = hold_drop;
  const double dn = static_cast<double>(n);
  const double dk = static_cast<double>(k) - (hold_drop ? 1 : 0) - (hold_inductance ? 1 : 0);
  double segments = 0;
  for (const auto& starts : functor->resets) {
    segments += 1 + static_cast<double>(std::count(starts.begin() + 1, starts.end(), 1));
  }
  const double ll = dn * std::log(std::max(f.rss / dn, 1e-300));
  f.bic = ll + dk * std::log(dn);
  f.aic = ll + 2 * dk;
  f.residual_lag1_autocorrelation = lag1_autocorrelation({res.begin(), res.begin() + n});
  const double rho = std::clamp(f.residual_lag1_autocorrelation, 0.0, 0.999);
  f.covariance_inflation = (1 + rho) / (1 - rho);

  // Covariance from the Jacobian at the solution, (J^T J)^-1 over the free
  // parameters (the held ones get none), scaled by the reduced chi-square and
  // by the residuals' correlation: neighbouring samples of an output error
  // are not independent, so n of them carry the information of
  // n (1 - rho) / (1 + rho) (an AR(1) residual). Computed here rather than by
  // ceres::Covariance, whose ambient-space blocks under a SubsetManifold mix
  // Eigen allocations with the library's (AddressSanitizer: a free of memory
  // that malloc did not give).
  Eigen::MatrixXd cov =
      Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(k));
  std::vector<int> free_index;
  for (std::size_t i = 0; i < k; ++i) {
    const bool held = hold_drop && (i == 2 || (hold_inductance && i == 4));
    if (!held) free_index.push_back(static_cast<int>(i));
  }
  bool have_cov = false;
  if (f.converged || !hold_inductance) {
    const Linearisation lin = linearise(problem);
    const auto m = static_cast<Eigen::Index>(free_index.size());
    if (lin.finite && lin.jtj.cols() == m) {
      // The pseudo-inverse (ceres::Covariance's DENSE_SVD with null_space_rank
      // -1): directions the runs do not determine (relative eigenvalue below
      // 1e-14) are dropped.
      if (const std::optional<Eigen::MatrixXd> pinv = pseudo_inverse(lin.jtj)) {
        const Eigen::MatrixXd& C = *pinv;
        const double scale = rss_sigma / std::max(dn - dk - segments, 1.0) * f.covariance_inflation;
        for (Eigen::Index i = 0; i < m; ++i) {
          for (Eigen::Index j = 0; j < m; ++j) {
            cov(free_index[static_cast<std::size_t>(i)], free_index[static_cast<std::size_t>(j)]) =
                C(i, j) * scale;
          }
        }
        have_cov = true;
      }
    }
  }
  if (!have_cov && f.converged) {
    f.converged = false;
    f.message = "the parameters are not identifiable from these runs (singular information)";
  }
  if (functor->tau_parameter) x[4] += x[1];  // back to ln L
  f.solver_parameters = x;
  f.solver_covariance = cov;
  fill_values(f);
  return f;
}

// Moves a fit of the equivalent drop-free motor along the drive's scaling
// symmetry to the measured K: with c = K_m / K_eq,
//   K = c K_eq, R = c^2 R_eq, L = c^2 L_eq, V_on = c supply (drop = supply (1 - c)),
//   V_off = c V_off_eq (slow: diode + drop/2; fast: supply + 2 diode),
// which leaves the torque at every duty and speed, and so every residual,
// unchanged. The covariance follows to first order, with K_m's own variance.
void pin_measured_K(StructureFit& f, DriveStructure target, double K_m, double K_m_stddev,
                    const WheelMechanics& mech, double supply_V) {
  const std::vector<double> x = f.solver_parameters;
  const std::size_t k_in = x.size();
  const std::size_t k_out = parameter_count(target, f.per_direction, f.brake_dead_zone);
  auto map = [&](const std::vector<double>& p, double lnK_m) {
    const double lnc = lnK_m - p[0], c = std::exp(lnc);
    std::vector<double> q(k_out);
    q[0] = lnK_m;
    q[1] = p[1] + 2 * lnc;
    if (k_out >= 3) q[2] = supply_V * (1 - c);
    if (k_out >= 5) {
      q[3] = target == DriveStructure::kSlowDecay ? c * p[3] - q[2] / 2
                                                  : (c * (supply_V + 2 * p[3]) - supply_V) / 2;
      q[4] = p[4] + 2 * lnc;
    }
    // Each direction's V_on = supply - drop scales by c, and so does their
    // difference.
    if (f.per_direction) q[kAsymmetry] = c * p[kAsymmetry];
    // So does the brake's dead zone.
    if (f.brake_dead_zone) q[brake_index(f.per_direction)] = c * p[brake_index(f.per_direction)];
    return q;
  };
  const double lnK_m = std::log(K_m);
  const std::vector<double> y = map(x, lnK_m);
  // Jacobian of the map over [x, ln K_m].
  Eigen::MatrixXd G(static_cast<Eigen::Index>(k_out), static_cast<Eigen::Index>(k_in + 1));
  for (std::size_t j = 0; j <= k_in; ++j) {
    std::vector<double> a = x, b = x;
    double la = lnK_m, lb = lnK_m;
    const double h = 1e-7;
    if (j < k_in) {
      a[j] += h;
      b[j] -= h;
    } else {
      la += h;
      lb -= h;
    }
    const std::vector<double> ya = map(a, la), yb = map(b, lb);
    for (std::size_t i = 0; i < k_out; ++i) {
      G(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = (ya[i] - yb[i]) / (2 * h);
    }
  }
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(k_in + 1),
                                            static_cast<Eigen::Index>(k_in + 1));
  C.topLeftCorner(static_cast<Eigen::Index>(k_in), static_cast<Eigen::Index>(k_in)) =
      f.solver_covariance;
  const double rel = K_m_stddev / K_m;
  C(static_cast<Eigen::Index>(k_in), static_cast<Eigen::Index>(k_in)) = rel * rel;
  f.structure = target;
  f.solver_parameters = y;
  f.solver_covariance = G * C * G.transpose();
  f.drop_held = false;
  f.model = model_of(target, y.data(), mech, supply_V, false, f.per_direction,
                     f.model.drive.on_resistance_ohm, f.brake_dead_zone);
  const double c = std::exp(lnK_m - x[0]);
  // The weaker direction's drop, when it is fitted per direction.
  const bool negative_drop =
      c > 1 + 1e-9 || (f.per_direction && y[2] - std::abs(y[kAsymmetry]) / 2 < 0);
  if (negative_drop || (k_out >= 5 && y[3] < 0)) {
    f.converged = false;
    f.message = fmt::format(
        "the measured K = {:.5g} N m/A does not fit this drive: it needs a negative {} (the "
        "runs' equivalent drop-free motor has K = {:.5g}); check the divider gain of the "
        "back-emf run",
        K_m, negative_drop ? "driver drop" : "diode drop", std::exp(x[0]));
  }
  fill_values(f);
}

// A brake dead zone is a sink transistor and a clamp diode in series: a
// silicon diode alone conducts from about 0.5 V. A smaller one fitted (a
// better residual by a hundredth, which the BIC takes at this many samples)
// is no L293D's brake but a short with something else unmodelled: the
// candidate is refused, not chosen. The equivalent drop-free motor's volts
// are at least the real ones (c <= 1), so the test holds before and after
// a measured K moves the fit.
void refuse_unphysical_brake(StructureFit& f) {
  if (!f.converged || !f.brake_dead_zone) return;
  const double v = f.model.drive.brake_drop_V;
  if (v >= kMinBrakeDeadZone_V) return;
  f.converged = false;
  f.message = fmt::format(
      "the brake's dead zone came out at {:.3f} V, below any sink transistor and clamp diode "
      "({:.1f} V): the brake is a short",
      v, kMinBrakeDeadZone_V);
}

// d(f)/d(x) by central differences in the solver's space.
template <typename F>
Eigen::VectorXd gradient(const F& f, const std::vector<double>& x) {
  Eigen::VectorXd g(static_cast<Eigen::Index>(x.size()));
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double h = 1e-6 * std::max(1.0, std::abs(x[i]));
    std::vector<double> a = x, b = x;
    a[i] += h;
    b[i] -= h;
    g(static_cast<Eigen::Index>(i)) = (f(a) - f(b)) / (2 * h);
  }
  return g;
}

Identifiability identifiability_of(const StructureFit& f, const WheelMechanics& mech, double pwm_hz,
                                   double supply_V, bool K_measured) {
  Identifiability id;
  id.K_measured = K_measured;
  const Eigen::MatrixXd& C = f.solver_covariance;
  const std::vector<double>& x = f.solver_parameters;
  id.K_R_correlation = f.correlation.rows() >= 2 ? f.correlation(0, 1) : 0;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(f.correlation);
  const double lo = eig.eigenvalues().minCoeff(), hi = eig.eigenvalues().maxCoeff();
  id.condition_number = lo > 0 ? hi / lo : std::numeric_limits<double>::infinity();
  id.K_relative_stddev = f.values[0].stddev / f.values[0].value;
  id.R_relative_stddev = f.values[1].stddev / f.values[1].value;
  // The stall torque's slope between half and full duty in `direction`.
  auto torque_per_volt_in = [&](const std::vector<double>& p, double direction) {
    return stall_torque_per_volt_Nm_per_V(
        model_of(f.structure, p.data(), mech, supply_V, false, f.per_direction,
                 f.model.drive.on_resistance_ohm, f.brake_dead_zone),
        pwm_hz, direction);
  };
  auto torque_per_volt = [&](const std::vector<double>& p) { return torque_per_volt_in(p, 1); };
  auto torque_per_volt_backward = [&](const std::vector<double>& p) {
    return torque_per_volt_in(p, -1);
  };
  // K^2 / R, and through a MOSFET bridge's switches K^2 / (R + R_on).
  const double R_series =
      f.structure == DriveStructure::kShortBrake ? f.model.drive.on_resistance_ohm : 0.0;
  auto damping = [&](const std::vector<double>& p) {
    return std::exp(2 * p[0]) / (std::exp(p[1]) + R_series);
  };
  id.torque_per_volt_Nm_per_V = torque_per_volt(x);
  Eigen::VectorXd g = gradient(torque_per_volt, x);
  id.torque_per_volt_Nm_per_V_stddev = std::sqrt(std::max(g.dot(C * g), 0.0));
  id.torque_per_volt_backward_Nm_per_V = torque_per_volt_backward(x);
  g = gradient(torque_per_volt_backward, x);
  id.torque_per_volt_backward_Nm_per_V_stddev = std::sqrt(std::max(g.dot(C * g), 0.0));
  id.damping_Nm_s_per_rad = damping(x);
  g = gradient(damping, x);
  id.damping_Nm_s_per_rad_stddev = std::sqrt(std::max(g.dot(C * g), 0.0));
  const double K = f.values[0].value, R = f.values[1].value;
  if (!K_measured && f.structure != DriveStructure::kIdeal &&
      f.structure != DriveStructure::kShortBrake) {
    // The drive's scaling symmetry (docs/drive-model.md): the runs fix the
    // equivalent drop-free motor; a real drop V_d scales it by (Vs - V_d)/Vs.
    id.K_and_R_rest_on_structure = true;
    id.K_and_R_undetermined = true;
    const double c_min = std::max(supply_V - kMaxDriverDrop_V, 0.0) / supply_V;
    id.K_interval_Nm_per_A[0] = K * c_min;
    id.K_interval_Nm_per_A[1] = K;
    id.R_interval_ohm[0] = R * c_min * c_min;
    id.R_interval_ohm[1] = R;
    const double c = (supply_V - 1.0) / supply_V;
    id.explanation = fmt::format(
        "K and R are not separately determined by encoder runs: the drive's drop trades off "
        "exactly against them ((K, R, L, drive voltages) -> (c K, c^2 R, c^2 L, c V) gives the "
        "same torque everywhere). The runs fix the torque per volt ({:.5g} +- {:.2g} N m/V) and "
        "the damping K^2/R ({:.5g} +- {:.2g} N m s/rad); the K = {:.5g} N m/A and R = {:.5g} ohm "
        "reported are those of the equivalent motor behind a drop-free drive, upper bounds of "
        "the true ones. For the driver's real drop V_d: K = {:.5g} (Vs - V_d)/Vs, R = {:.5g} "
        "((Vs - V_d)/Vs)^2 (V_d = 1.0 V: K = {:.4g}, R = {:.4g}). The controller needs only the "
        "two combinations. To pin K, measure it from the back-emf (boram fit back-emf, "
        "docs/drive-model.md) and fit again.",
        id.torque_per_volt_Nm_per_V, id.torque_per_volt_Nm_per_V_stddev, id.damping_Nm_s_per_rad,
        id.damping_Nm_s_per_rad_stddev, K, R, K, R, K * c, R * c * c);
  } else {
    // With a measured K, R follows from it and the damping, so K and R are
    // correlated through K's own uncertainty; what matters is how well each
    // is known.
    id.K_and_R_rest_on_structure = (!K_measured && std::abs(id.K_R_correlation) > 0.95) ||
                                   id.K_relative_stddev > 0.05 || id.R_relative_stddev > 0.05;
    const char* how = K_measured ? "with the measured K"
                      : f.structure == DriveStructure::kShortBrake
                          ? "with the MOSFET bridge's short-brake drive (no drop; its "
                            "on-resistance from the data sheet, subtracted from the R the runs "
                            "see)"
                          : "with the paper's ideal drive";
    if (id.K_and_R_rest_on_structure) {
      id.explanation = fmt::format(
          "K and R are not separately determined by these runs {} (correlation {:.3f}, K +- "
          "{:.1f} %, R +- {:.1f} %)",
          how, id.K_R_correlation, 100 * id.K_relative_stddev, 100 * id.R_relative_stddev);
    } else {
      id.explanation = fmt::format(
          "K and R are determined {} (correlation {:.3f}, K +- {:.2f} %, R +- {:.2f} %)", how,
          id.K_R_correlation, 100 * id.K_relative_stddev, 100 * id.R_relative_stddev);
    }
  }
  return id;
}

// The encoder's quantisation is not noise: the same wheel with its encoder's
// edges a fraction of a count elsewhere gives other counts, and the fit other
// values, by far more than the residuals' statistics say (the bundled run at
// 31.37 kHz: K^2/R from -0.79 % to +0.71 % over seven encoder phases, against
// a sigma of 0.10 %). So a parametric bootstrap over the unknown phase: the
// chosen model's own run, simulated open loop from rest under each run's
// duties, quantised with its edges at `replicates` phases spread over a
// count, and fitted again from the solution (the structure, its flags and a
// measured K as chosen). The replicates' sample covariance in the solver's
// space is added to the statistical one.
void add_quantisation_covariance(StructureFit& best, const StructureFit* unpinned_fit,
                                 const StructureFit* ideal_fit, const std::vector<MotorRun>& runs,
                                 const WheelMechanics& mech, const MotorModelOptions& options) {
  if (!best.converged) return;
  // Where the refits start, and what they fit before a measured K moves
  // them: the resistive drop is the ideal drive moved.
  DriveStructure fit_as = best.structure;
  const StructureFit* from = unpinned_fit != nullptr ? unpinned_fit : &best;
  if (best.structure == DriveStructure::kResistiveDrop) {
    if (ideal_fit == nullptr) return;
    fit_as = DriveStructure::kIdeal;
    from = ideal_fit;
  }
  const bool pin = options.measured_K_Nm_per_A.has_value() &&
                   (is_hbridge(best.structure) || best.structure == DriveStructure::kResistiveDrop);
  const int n = options.quantisation_replicates;
  std::vector<std::vector<double>> replicas;
  for (int b = 0; b < n; ++b) {
    const double phase = (b + 0.5) / n;
    std::vector<MotorRun> quantised = runs;
    for (MotorRun& r : quantised) {
      const WheelTrace t = simulate_run(best.model, r, false);
      const double q = r.encoder_resolution_rad;
      for (std::size_t i = 0; i < r.angle_rad.size(); ++i) {
        r.angle_rad[i] = q * std::floor(phase + t.angle_rad[i] / q);
      }
    }
    StructureFit f = fit_structure(quantised, mech, options, fit_as, from->solver_parameters, false,
                                   best.per_direction, best.brake_dead_zone);
    if (!f.converged) continue;
    if (pin) {
      pin_measured_K(f, best.structure, *options.measured_K_Nm_per_A,
                     options.measured_K_Nm_per_A_stddev, mech, runs.front().supply_V);
      if (!f.converged) continue;
    }
    if (f.solver_parameters.size() != best.solver_parameters.size()) continue;
    replicas.push_back(f.solver_parameters);
  }
  if (replicas.size() < 2) return;
  const auto k = static_cast<Eigen::Index>(best.solver_parameters.size());
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(k);
  for (const std::vector<double>& y : replicas)
    mean += Eigen::Map<const Eigen::VectorXd>(y.data(), k);
  mean /= static_cast<double>(replicas.size());
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(k, k);
  for (const std::vector<double>& y : replicas) {
    const Eigen::VectorXd d = Eigen::Map<const Eigen::VectorXd>(y.data(), k) - mean;
    cov += d * d.transpose();
  }
  cov /= static_cast<double>(replicas.size() - 1);
  best.solver_covariance += cov;
  best.quantisation_replicates = static_cast<int>(replicas.size());
  fill_values(best);
}

}  // namespace

std::string to_string(DriveStructure s) {
  switch (s) {
    case DriveStructure::kIdeal:
      return "ideal";
    case DriveStructure::kResistiveDrop:
      return "resistive-drop";
    case DriveStructure::kSlowDecay:
      return "h-bridge-slow-decay";
    case DriveStructure::kFastDecay:
      return "h-bridge-fast-decay";
    case DriveStructure::kShortBrake:
      return "mosfet-short-brake";
  }
  return "?";
}

std::string label(const StructureFit& f) {
  return to_string(f.structure) + (f.per_direction ? ", per direction" : "") +
         (f.brake_dead_zone ? ", brake dead zone" : "");
}

std::vector<SteadySegment> steady_segments(const MotorRun& run, double min_length_s) {
  std::vector<SteadySegment> out;
  const std::size_t n = std::min({run.t_s.size(), run.angle_rad.size(), run.duty.size()});
  std::size_t start = 0;
  for (std::size_t i = 1; i <= n; ++i) {
    if (i < n && run.duty[i] == run.duty[start]) continue;
    // Rows [start, i) hold one duty until t_s[i] (or the last row).
    const std::size_t last = i - 1;
    if (run.duty[start] != 0 && last > start && run.t_s[last] - run.t_s[start] >= min_length_s) {
      const double t_from = run.t_s[start] + 0.7 * (run.t_s[last] - run.t_s[start]);
      double st = 0, sa = 0, stt = 0, sta = 0, m = 0;
      for (std::size_t k = start; k <= last; ++k) {
        if (run.t_s[k] < t_from) continue;
        st += run.t_s[k];
        sa += run.angle_rad[k];
        stt += run.t_s[k] * run.t_s[k];
        sta += run.t_s[k] * run.angle_rad[k];
        m += 1;
      }
      const double det = m * stt - st * st;
      if (m >= 3 && det > 0)
        out.push_back({run.duty[start], run.pwm_hz, (m * sta - st * sa) / det});
    }
    start = i;
  }
  return out;
}

WheelTrace simulate_run(const WheelModel& model, const MotorRun& run, bool segment_reset) {
  std::vector<double> pwm(run.t_s.size(), run.pwm_hz);
  if (!segment_reset) return simulate_wheel(model, run.t_s, run.duty, pwm, run.zero_duty);
  std::vector<char> reset = segment_starts(run.duty);
  std::vector<double> measured = relative(run.angle_rad);
  return simulate_wheel(model, run.t_s, run.duty, pwm, run.zero_duty, 1e-3, 0, &reset, &measured);
}

MotorModelFit fit_motor_model(const std::vector<MotorRun>& runs, const WheelMechanics& mech,
                              const MotorModelOptions& options) {
  check_runs(runs, mech);
  if (options.measured_K_Nm_per_A &&
      !(*options.measured_K_Nm_per_A > 0 && options.measured_K_Nm_per_A_stddev > 0)) {
    throw Error("a measured K needs a positive value and a positive standard deviation");
  }
  double K0 = options.initial_K_Nm_per_A, R0 = options.initial_R_ohm;
  // The largest step's own K and R: the second base of every H-bridge start
  // (hbridge_start), whatever start the caller gave the ideal drive.
  double K_step = 0, R_step = 0;
  initial_motor(runs, mech, K_step, R_step);
  if (!(K0 > 0) || !(R0 > 0)) {
    K0 = K_step;
    R0 = R_step;
  }
  MotorModelFit out;
  // Each structure starts from the simpler one before it.
  const bool pinned = options.measured_K_Nm_per_A.has_value();
  const double supply = runs.front().supply_V;
  std::vector<double> start = {std::log(K0), std::log(R0), 0, 0.7, std::log(R0 * 50e-6)};
  std::optional<StructureFit> ideal;
  // Each H-bridge candidate's fit before a measured K moved it, in the order
  // of `out.candidates` (empty for the others): where its per-direction
  // variant starts.
  std::vector<std::optional<StructureFit>> unpinned;
  for (DriveStructure s : options.structures) {
    if (s == DriveStructure::kResistiveDrop) {
      // The ideal drive moved along the symmetry to the measured K.
      StructureFit f;
      f.structure = s;
      if (!pinned) {
        f.message =
            "not fitted: without a measured K it is the ideal drive rescaled (the drive's "
            "scaling symmetry)";
      } else if (!ideal || !ideal->converged) {
        f.message = "not fitted: it is the ideal drive's fit moved to the measured K";
      } else {
        f = *ideal;
        pin_measured_K(f, s, *options.measured_K_Nm_per_A, options.measured_K_Nm_per_A_stddev, mech,
                       supply);
      }
      out.candidates.push_back(std::move(f));
      unpinned.emplace_back();
      continue;
    }
    std::vector<std::vector<double>> from = {start};
    const bool two_parameters = s == DriveStructure::kIdeal || s == DriveStructure::kShortBrake;
    if (!two_parameters) {
      from = hbridge_start(runs, mech, options, s, std::exp(start[0]), std::exp(start[1]), K_step,
                           R_step);
    }
    StructureFit f;
    for (const std::vector<double>& x0 : from) {
      StructureFit g = fit_structure(runs, mech, options, s, x0, false);
      if (&x0 == &from.front() || better_fit(g, f)) f = std::move(g);
    }
    unpinned.emplace_back();
    if (two_parameters) {
      // The H-bridges start from it; the resistive drop rescales the ideal.
      if (s == DriveStructure::kIdeal) ideal = f;
      if (f.converged) {
        start[0] = f.solver_parameters[0];
        start[1] = f.solver_parameters[1];
      }
    } else {
      if (f.converged) unpinned.back() = f;
      if (pinned && f.converged) {
        pin_measured_K(f, s, *options.measured_K_Nm_per_A, options.measured_K_Nm_per_A_stddev, mech,
                       supply);
      }
    }
    out.candidates.push_back(std::move(f));
  }
  // The brake's dead zone: each H-bridge again, from its own solution, with
  // the brake through a sink transistor and a clamp diode (an L293D's, which
  // stops braking below about 1.2 V of back-emf) when the runs brake a
  // turning wheel; one more parameter, kept only when the BIC says so.
  if (options.brake_dead_zone && brakes_a_turning_wheel(runs)) {
    const std::size_t fitted = out.candidates.size();
    for (std::size_t i = 0; i < fitted; ++i) {
      if (!unpinned[i]) continue;
      const DriveStructure structure = unpinned[i]->structure;
      std::vector<double> x0 = unpinned[i]->solver_parameters;
      x0.push_back(kBrakeStart_V);
      StructureFit f = fit_structure(runs, mech, options, structure, x0, false, false, true);
      std::optional<StructureFit> before_pin;
      if (f.converged) before_pin = f;
      unpinned.push_back(std::move(before_pin));  // may move unpinned[i]
      if (pinned && f.converged) {
        pin_measured_K(f, structure, *options.measured_K_Nm_per_A,
                       options.measured_K_Nm_per_A_stddev, mech, supply);
      }
      refuse_unphysical_brake(f);
      out.candidates.push_back(std::move(f));
    }
  }
  // The smallest BIC among the converged candidates.
  auto choose = [&out] {
    bool any = false;
    for (std::size_t i = 0; i < out.candidates.size(); ++i) {
      const StructureFit& f = out.candidates[i];
      if (!f.converged) continue;
      if (!any || f.bic < out.candidates[out.chosen].bic) out.chosen = i;
      any = true;
    }
    return any;
  };
  bool any = choose();
  // Each direction's drop needs steps in each direction.
  std::size_t forward_rows = 0, backward_rows = 0;
  for (const MotorRun& r : runs) {
    for (double d : r.duty) (d > 0 ? forward_rows : backward_rows) += d != 0;
  }
  const bool both_directions = std::min(forward_rows, backward_rows) >= 100;
  if (any && options.per_direction && unpinned[out.chosen] && !both_directions) {
    out.warnings.push_back(fmt::format(
        "every step of the runs turns the wheel {}: the {} dead band and gain assume the "
        "drive's two directions alike (an L293D's two pairs of outputs can differ by tenths of "
        "a volt); add steps with negative duties to the experiment to measure them",
        backward_rows < forward_rows ? "forward" : "backward",
        backward_rows < forward_rows ? "backward" : "forward"));
  }
  if (any && options.per_direction && unpinned[out.chosen] && both_directions) {
    // The chosen H-bridge with a drop per direction, from its own solution
    // with equal drops: one more parameter, kept only when the BIC says the
    // runs' two directions differ by more than the noise.
    const StructureFit& base = *unpinned[out.chosen];
    std::vector<double> x0 = base.solver_parameters;
    x0.insert(x0.begin() + kAsymmetry, 0.0);
    StructureFit f =
        fit_structure(runs, mech, options, base.structure, x0, false, true, base.brake_dead_zone);
    const DriveStructure structure = base.structure;
    std::optional<StructureFit> before_pin;
    if (f.converged) before_pin = f;
    unpinned.push_back(std::move(before_pin));  // may move `base`
    if (pinned && f.converged) {
      pin_measured_K(f, structure, *options.measured_K_Nm_per_A, options.measured_K_Nm_per_A_stddev,
                     mech, supply);
    }
    out.candidates.push_back(std::move(f));
    choose();
  }
  if (!any) {
    std::string why;
    for (const StructureFit& f : out.candidates) {
      why += fmt::format("{}{}: {}", why.empty() ? "" : "; ", label(f), f.message);
    }
    throw Error(fmt::format("{}: the motor fit did not converge for any drive model ({})",
                            runs.front().source, why),
                ErrorKind::kFitFailed);
  }
  if (options.quantisation_replicates >= 2) {
    const bool have_unpinned = out.chosen < unpinned.size() && unpinned[out.chosen];
    add_quantisation_covariance(out.candidates[out.chosen],
                                have_unpinned ? &*unpinned[out.chosen] : nullptr,
                                ideal ? &*ideal : nullptr, runs, mech, options);
  }
  const StructureFit& best = out.candidates[out.chosen];
  out.identifiability =
      identifiability_of(best, mech, runs.front().pwm_hz, runs.front().supply_V, pinned);
  for (double sgn : {1.0, -1.0}) {
    out.dead_band_duty.push_back(hbridge_dead_band_duty(best.model.motor, best.model.drive,
                                                        runs.front().pwm_hz, runs.front().supply_V,
                                                        mech.friction_torque_Nm, sgn));
  }
  if (best.rmse_counts > 3) {
    out.warnings.push_back(fmt::format(
        "the chosen drive model ({}) leaves {:.1f} encoder counts RMS of output error: the "
        "runs hold behaviour no model here explains (a slipping wheel, a wrong J or tau_f, or "
        "a drive unlike an H-bridge)",
        label(best), best.rmse_counts));
  }
  return out;
}

}  // namespace boram
