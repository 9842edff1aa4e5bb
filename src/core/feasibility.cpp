#include "core/feasibility.hpp"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "core/balance_mechanics.hpp"
#include "core/balance_model.hpp"
#include "core/drive_inverse.hpp"
#include "core/drive_model.hpp"
#include "core/error.hpp"
#include "core/least_squares.hpp"

namespace boram {
namespace {

void require(bool ok, const std::string& what, double value) {
  if (!ok) throw Error(fmt::format("{} (got {})", what, value));
}

// The equations of motion (see the header): core/balance_mechanics.hpp, with
// eq. 26 for each motor and smoothed Coulomb friction. T is double or a
// ceres::Jet.
template <typename T>
void derivative(const FeasibilityPlant& p, const T* z, const T& u, double cg, double body_rate,
                double ws, T* dz) {
  using std::tanh;
  const RobotParams& q = p.robot;
  const BalanceMassTerms k = balance_mass_terms(q);
  const double r = q.wheel_radius_m, tau_f = q.friction_torque_Nm;
  const double b = p.viscous_friction_Nm_s_per_rad;
  const T theta_rate = z[3] + body_rate;
  const T w_enc = z[2] / r - theta_rate;  // eq. 22
  T torque = T(0);
  for (std::size_t i = 0; i < 2; ++i) {
    const double K = p.K_Nm_per_A[i], R = p.R_ohm[i];
    torque += (K / R) * u - (K * K / R) * w_enc;  // eq. 26 with eq. 6
    torque += -tau_f * tanh(w_enc / ws) - b * w_enc;
  }
  dz[0] = z[2];
  dz[1] = theta_rate;
  balance_accelerations(k, z[1] + cg, z[3], torque, 0.0, dz[2], dz[3]);
}

// The disturbances of one RK4 step, at its midpoint (the scenario's edges
// fall on the knots and substeps when they are multiples of the substep).
struct StepDisturbance {
  double cg = 0, body_rate = 0;
};

// One interval: `substeps` RK4 steps of h with input u held.
template <typename T>
void integrate(const FeasibilityPlant& p, const T* z0, const T& u,
               const std::vector<StepDisturbance>& d, double h, double ws, T* z1) {
  T z[4], k1[4], k2[4], k3[4], k4[4], y[4];
  for (int j = 0; j < 4; ++j) z[j] = z0[j];
  for (const StepDisturbance& s : d) {
    derivative(p, z, u, s.cg, s.body_rate, ws, k1);
    for (int j = 0; j < 4; ++j) y[j] = z[j] + 0.5 * h * k1[j];
    derivative(p, y, u, s.cg, s.body_rate, ws, k2);
    for (int j = 0; j < 4; ++j) y[j] = z[j] + 0.5 * h * k2[j];
    derivative(p, y, u, s.cg, s.body_rate, ws, k3);
    for (int j = 0; j < 4; ++j) y[j] = z[j] + h * k3[j];
    derivative(p, y, u, s.cg, s.body_rate, ws, k4);
    for (int j = 0; j < 4; ++j) z[j] = z[j] + h / 6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
  }
  for (int j = 0; j < 4; ++j) z1[j] = z[j];
}

// Residual scales: a defect of 1e-3 m, rad, m/s or 1e-2 rad/s weighs 1.
constexpr std::array<double, 4> kScale = {1e-3, 1e-3, 1e-3, 1e-2};

struct Defect {
  const FeasibilityPlant* p;
  std::vector<StepDisturbance> d;
  double h, ws;
  template <typename T>
  bool operator()(const T* z0, const T* u, const T* z1, T* res) const {
    T f[4];
    integrate(*p, z0, u[0], d, h, ws, f);
    for (int j = 0; j < 4; ++j) res[j] = (z1[j] - f[j]) / kScale[static_cast<std::size_t>(j)];
    return true;
  }
};

// Rest at the shifted equilibrium: theta = target, no speed, no input.
struct Terminal {
  double target;
  template <typename T>
  bool operator()(const T* z, const T* u, T* res) const {
    res[0] = (z[1] - target) / kScale[1];
    res[1] = z[2] / kScale[2];
    res[2] = z[3] / kScale[3];
    res[3] = u[0] / 1e-2;  // V
    return true;
  }
};

struct InputCost {
  double w;
  template <typename T>
  bool operator()(const T* u, const T* u_next, T* res) const {
    res[0] = w * u[0];
    res[1] = w * (u_next[0] - u[0]);
    return true;
  }
};

// One start: the knots and inputs (initial guess in, solution out).
struct Attempt {
  std::vector<std::array<double, 4>> z;
  std::vector<double> u;
  double max_defect = 0, terminal_error = 0, outside_box = 0;
  bool converged = false;
  int iterations = 0;
  double time_s = 0;
};

SolverSettings solver_settings(int max_iterations) {
  SolverSettings o;
  o.linear = SolverSettings::Linear::kSparse;
  o.max_iterations = max_iterations;
  o.function_tolerance = 1e-14;
  o.gradient_tolerance = 1e-14;
  o.parameter_tolerance = 1e-12;
  return o;
}

struct Setup {
  const FeasibilityPlant* plant;
  std::vector<std::vector<StepDisturbance>> dist;  // per interval
  double h = 0, ws = 0, target = 0, theta_max = 0;
  double interval = 0;          // knot spacing
  std::array<double, 3> box{};  // the terminal box: theta - target, x_dot, theta_dot
  std::size_t n = 0;            // intervals
};

// Evaluates the defects and the terminal residuals in SI units.
void measure(const Setup& s, Attempt& a) {
  a.max_defect = 0;
  for (std::size_t i = 0; i < s.n; ++i) {
    std::array<double, 4> f{};
    integrate(*s.plant, a.z[i].data(), a.u[i], s.dist[i], s.h, s.ws, f.data());
    for (std::size_t j = 0; j < 4; ++j) {
      a.max_defect = std::max(a.max_defect, std::abs(a.z[i + 1][j] - f[j]));
    }
  }
  const std::array<double, 4>& e = a.z[s.n];
  a.terminal_error = std::max({std::abs(e[1] - s.target), std::abs(e[2]), std::abs(e[3])});
  // Outside the terminal box (the bounds hold it; a guard all the same).
  a.outside_box = std::max({std::abs(e[1] - s.target) - s.box[0], std::abs(e[2]) - s.box[1],
                            std::abs(e[3]) - s.box[2], 0.0});
}

// Puts a start within the bounds (Ceres starts inside them).
void clamp_to_bounds(const Setup& s, Attempt& a) {
  for (std::size_t i = 1; i <= s.n; ++i) {
    a.z[i][1] = std::clamp(a.z[i][1], -s.theta_max, s.theta_max);
  }
  for (double& u : a.u) u = std::clamp(u, -s.plant->max_backward_V, s.plant->max_forward_V);
  std::array<double, 4>& e = a.z[s.n];
  e[1] = std::clamp(e[1], s.target - s.box[0], s.target + s.box[0]);
  e[2] = std::clamp(e[2], -s.box[1], s.box[1]);
  e[3] = std::clamp(e[3], -s.box[2], s.box[2]);
}

// One start: first the defects alone from the start itself (a rollout obeys
// the dynamics already: only the terminal box may be missing), then, when
// that is not feasible, the regularised solve and the defects again.
void solve_attempt(const Setup& s, const FeasibilityOptions& o, Attempt& a) {
  clamp_to_bounds(s, a);
  const Attempt start = a;
  for (int phase = 1; phase < 4; ++phase) {
    if (phase == 2) {
      measure(s, a);
      if (a.converged && std::max(a.max_defect, a.outside_box) <= o.tolerance) return;
      const int iterations = a.iterations;
      const double time_s = a.time_s;
      a = start;  // the regularised solve from the start again
      a.iterations = iterations;
      a.time_s = time_s;
    }
    ceres::Problem problem;
    for (std::size_t i = 0; i < s.n; ++i) {
      auto* cost = new ceres::AutoDiffCostFunction<Defect, 4, 4, 1, 4>(
          new Defect{s.plant, s.dist[i], s.h, s.ws});
      problem.AddResidualBlock(cost, nullptr, a.z[i].data(), &a.u[i], a.z[i + 1].data());
      problem.SetParameterLowerBound(&a.u[i], 0, -s.plant->max_backward_V);
      problem.SetParameterUpperBound(&a.u[i], 0, s.plant->max_forward_V);
    }
    if (phase == 2) {  // towards exact rest; the second solve keeps the box only
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<Terminal, 4, 4, 1>(new Terminal{s.target}), nullptr,
          a.z[s.n].data(), &a.u[s.n - 1]);
    }
    if (phase == 2 && o.input_weight > 0) {
      const double w = o.input_weight / std::max(s.plant->max_forward_V, 1e-9);
      for (std::size_t i = 0; i + 1 < s.n; ++i) {
        problem.AddResidualBlock(
            new ceres::AutoDiffCostFunction<InputCost, 2, 1, 1>(new InputCost{w}), nullptr, &a.u[i],
            &a.u[i + 1]);
      }
    }
    problem.SetParameterBlockConstant(a.z[0].data());
    for (std::size_t i = 1; i <= s.n; ++i) {
      problem.SetParameterLowerBound(a.z[i].data(), 1, -s.theta_max);
      problem.SetParameterUpperBound(a.z[i].data(), 1, s.theta_max);
    }
    double* end = a.z[s.n].data();
    problem.SetParameterLowerBound(end, 1, std::max(s.target - s.box[0], -s.theta_max));
    problem.SetParameterUpperBound(end, 1, std::min(s.target + s.box[0], s.theta_max));
    problem.SetParameterLowerBound(end, 2, -s.box[1]);
    problem.SetParameterUpperBound(end, 2, s.box[1]);
    problem.SetParameterLowerBound(end, 3, -s.box[2]);
    problem.SetParameterUpperBound(end, 3, s.box[2]);
    const SolveSummary summary = solve_least_squares(problem, solver_settings(o.max_iterations));
    a.iterations += summary.iterations;
    a.time_s += summary.time_s;
    a.converged = summary.converged;
  }
  measure(s, a);
}

// A start from a rollout of the saturated LQR designed (core/balance_model)
// on the oracle's robot about the shifted equilibrium, knots clamped to the
// fall threshold; or, when that cannot be designed, standing still.
Attempt lqr_guess(const Setup& s, const std::array<double, 4>& z0, const Eigen::Vector4d& weight) {
  Attempt a;
  a.z.assign(s.n + 1, z0);
  a.u.assign(s.n, 0.0);
  RobotParams q = s.plant->robot;
  q.torque_constant_Nm_per_A = 0.5 * (s.plant->K_Nm_per_A[0] + s.plant->K_Nm_per_A[1]);
  q.resistance_ohm = 0.5 * (s.plant->R_ohm[0] + s.plant->R_ohm[1]);
  BalanceDesign design;
  try {
    LqrWeights w;
    w.q = weight;
    design = design_balance_controller(q, s.interval, w);
  } catch (const Error&) {
    return a;
  }
  std::array<double, 4> z = z0;
  for (std::size_t i = 0; i < s.n; ++i) {
    // The rate as a gyro sees it: with the scenario's body-rate pulse.
    const Eigen::Vector4d e(z[0] - z0[0], z[1] - s.target, z[2],
                            z[3] + s.dist[i].front().body_rate);
    const double u =
        std::clamp(-(design.K * e)(0), -s.plant->max_backward_V, s.plant->max_forward_V);
    a.u[i] = u;
    std::array<double, 4> next{};
    integrate(*s.plant, z.data(), u, s.dist[i], s.h, s.ws, next.data());
    next[1] = std::clamp(next[1], -s.theta_max, s.theta_max);
    if (!std::isfinite(next[0] + next[1] + next[2] + next[3])) next = z;
    z = next;
    a.z[i + 1] = z;
  }
  return a;
}

// A start that moves the body linearly from where it is to the target over
// the first half of the horizon, standing still, with no input.
Attempt ramp_guess(const Setup& s, const std::array<double, 4>& z0) {
  Attempt a;
  a.z.assign(s.n + 1, {z0[0], 0, 0, 0});
  a.z[0] = z0;
  a.u.assign(s.n, 0.0);
  const std::size_t half = std::max<std::size_t>(1, s.n / 2);
  for (std::size_t i = 1; i <= s.n; ++i) {
    const double f = std::min(1.0, static_cast<double>(i) / static_cast<double>(half));
    a.z[i][1] = z0[1] + f * (s.target - z0[1]);
  }
  return a;
}

}  // namespace

std::string to_string(FeasibilityStatus s) {
  switch (s) {
    case FeasibilityStatus::kFeasible:
      return "feasible";
    case FeasibilityStatus::kInfeasible:
      return "infeasible";
    case FeasibilityStatus::kUndetermined:
      break;
  }
  return "undetermined";
}

FeasibilityPlant feasibility_plant(const RobotParams& robot, const SimulationParams& sim) {
  FeasibilityPlant p;
  p.robot = robot;
  p.viscous_friction_Nm_s_per_rad = sim.drive.viscous_friction_Nm_s_per_rad;
  require(robot.supply_V > 0, "supply voltage [V] must be positive", robot.supply_V);
  double forward = std::numeric_limits<double>::infinity(), backward = forward;
  for (std::size_t w = 0; w < 2; ++w) {
    const WheelDifference& d = sim.wheel[w];
    p.K_Nm_per_A[w] = d.torque_constant_Nm_per_A.value_or(robot.torque_constant_Nm_per_A);
    p.R_ohm[w] = d.resistance_ohm.value_or(robot.resistance_ohm);
    require(p.K_Nm_per_A[w] > 0, "torque constant K [N m/A] must be positive", p.K_Nm_per_A[w]);
    require(p.R_ohm[w] > 0, "resistance R [ohm] must be positive", p.R_ohm[w]);
    const double drop = d.driver_drop_V.value_or(sim.drive.driver_drop_V);
    const double asym = d.drop_asymmetry_V.value_or(sim.drive.drop_asymmetry_V);
    double duty = 1.0;
    if (sim.drive.voltage_limit_V > 0)
      duty = std::min(1.0, sim.drive.voltage_limit_V / robot.supply_V);
    double f = 0, b = 0;
    if (sim.drive.averaged_hbridge && !sim.drive.switching) {
      HBridge h = sim.drive.hbridge;
      if (d.driver_drop_V) h.driver_drop_V = *d.driver_drop_V;
      if (d.diode_drop_V) h.diode_drop_V = *d.diode_drop_V;
      if (d.drop_asymmetry_V) h.drop_asymmetry_V = *d.drop_asymmetry_V;
      const MotorElectrical m{p.K_Nm_per_A[w], p.R_ohm[w]};
      const double hz = robot.pwm_hz > 0 ? robot.pwm_hz : 31370;
      f = hbridge_mean_voltage_V(m, h, duty, hz, robot.supply_V, 0);
      b = -hbridge_mean_voltage_V(m, h, -duty, hz, robot.supply_V, 0);
    } else {
      f = duty * std::max(robot.supply_V - (drop + asym / 2), 0.0);
      b = duty * std::max(robot.supply_V - (drop - asym / 2), 0.0);
    }
    forward = std::min(forward, f);
    backward = std::min(backward, b);
  }
  p.max_forward_V = forward;
  p.max_backward_V = backward;
  require(forward > 0 && backward > 0,
          "the drive delivers no voltage at full duty in one direction [V]",
          std::min(forward, backward));
  const RobotParams& q = robot;
  require(q.body_mass_kg > 0, "body mass M [kg] must be positive", q.body_mass_kg);
  require(q.body_inertia_kgm2 > 0, "body inertia I [kg m^2] must be positive", q.body_inertia_kgm2);
  require(q.body_cg_distance_m > 0, "centre-of-gravity distance l [m] must be positive",
          q.body_cg_distance_m);
  require(q.wheel_mass_kg >= 0, "wheel mass m [kg] must not be negative", q.wheel_mass_kg);
  require(q.wheel_radius_m > 0, "wheel radius r [m] must be positive", q.wheel_radius_m);
  require(q.motor_inertia_kgm2 > 0, "actuator inertia J [kg m^2] must be positive",
          q.motor_inertia_kgm2);
  require(q.friction_torque_Nm >= 0, "friction torque [N m] must not be negative",
          q.friction_torque_Nm);
  require(q.gravity_m_s2 > 0, "gravity g [m/s^2] must be positive", q.gravity_m_s2);
  return p;
}

std::array<double, 4> feasibility_derivative(const FeasibilityPlant& plant,
                                             const std::array<double, 4>& z, double u_V,
                                             double cg_offset_rad, double body_rate_rad_s,
                                             double ws) {
  std::array<double, 4> dz{};
  derivative(plant, z.data(), u_V, cg_offset_rad, body_rate_rad_s, ws, dz.data());
  return dz;
}

FeasibilityResult solve_feasibility(const FeasibilityPlant& plant, const Scenario& scenario,
                                    const std::array<double, 4>& z_before,
                                    const FeasibilityOptions& o) {
  check_scenario(scenario);
  require(o.interval_s > 0 && o.interval_s <= 0.1, "interval_s [s] must be in (0, 0.1]",
          o.interval_s);
  require(o.substeps >= 1 && o.substeps <= 100, "substeps must be in [1, 100]", o.substeps);
  require(o.fall_threshold_rad > 0 && o.fall_threshold_rad < kPi / 2,
          "the fall threshold [rad] must be in (0, pi/2)", o.fall_threshold_rad);
  require(o.friction_smoothing_rad_s > 0, "the friction smoothing [rad/s] must be positive",
          o.friction_smoothing_rad_s);
  require(o.tolerance > 0 && o.infeasible_above >= o.tolerance,
          "the tolerances must be positive, infeasible_above >= tolerance", o.tolerance);
  require(o.max_iterations > 0, "max_iterations must be positive", o.max_iterations);
  for (double v : z_before) require(std::isfinite(v), "the state must be finite", v);
  const double t0 = scenario.theta_step_time_s;
  const double horizon = o.horizon_s > 0 ? o.horizon_s : scenario.duration_s - t0;
  require(horizon >= 10 * o.interval_s && horizon <= 60,
          "the horizon [s] must be 10 intervals to 60 s (is the theta step within the run?)",
          horizon);

  Setup s;
  s.plant = &plant;
  s.n = static_cast<std::size_t>(std::lround(horizon / o.interval_s));
  s.interval = horizon / static_cast<double>(s.n);
  s.h = s.interval / o.substeps;
  s.ws = o.friction_smoothing_rad_s;
  s.theta_max = o.fall_threshold_rad;
  s.dist.resize(s.n);
  for (std::size_t i = 0; i < s.n; ++i) {
    for (int k = 0; k < o.substeps; ++k) {
      const double t =
          t0 + (static_cast<double>(i * static_cast<std::size_t>(o.substeps)) + k + 0.5) * s.h;
      const ScenarioDisturbance d = scenario_disturbance(scenario, t);
      s.dist[i].push_back({d.cg_offset_rad, d.body_rate_rad_s});
    }
  }
  s.target = -scenario_disturbance(scenario, t0 + horizon).cg_offset_rad;
  s.box = {o.terminal_theta_rad, o.terminal_x_dot_m_s, o.terminal_theta_dot_rad_s};
  std::array<double, 4> z0 = z_before;
  // A knock that is a jump moves the first knot; one over theta_step_duration_s
  // is the scenario's body-rate pulse, in the dynamics like the others.
  if (knock_is_a_jump(scenario)) z0[1] += scenario.theta_step_rad;

  FeasibilityResult out;
  out.max_forward_V = plant.max_forward_V;
  out.max_backward_V = plant.max_backward_V;
  out.start_s = t0;
  out.horizon_s = horizon;
  out.interval_s = horizon / static_cast<double>(s.n);
  out.terminal_theta_target_rad = s.target;
  if (!(std::abs(z0[1]) < o.fall_threshold_rad)) {
    out.status = FeasibilityStatus::kInfeasible;
    out.reason = fmt::format("|theta| = {:.4g} rad at the start is past the fall threshold {} rad",
                             std::abs(z0[1]), o.fall_threshold_rad);
    return out;
  }

  Attempt best;
  bool have_best = false, all_converged = true;
  auto violation = [](const Attempt& a) { return std::max(a.max_defect, a.outside_box); };
  // Rollouts of LQRs of three weightings (the default first: what a designed
  // loop would do), then a ramp.
  const std::array<Eigen::Vector4d, 3> weights = {Eigen::Vector4d(100, 100, 1, 1),
                                                  Eigen::Vector4d(1, 100, 1, 1),
                                                  Eigen::Vector4d(10, 1000, 1, 10)};
  for (std::size_t start = 0; start <= weights.size(); ++start) {
    Attempt a = start < weights.size() ? lqr_guess(s, z0, weights[start]) : ramp_guess(s, z0);
    solve_attempt(s, o, a);
    ++out.starts;
    out.iterations += a.iterations;
    out.solve_time_s += a.time_s;
    all_converged = all_converged && a.converged;
    if (!have_best || violation(a) < violation(best)) {
      best = std::move(a);
      have_best = true;
    }
    if (violation(best) <= o.tolerance) break;
  }
  out.converged = best.converged;
  out.max_defect = best.max_defect;
  out.terminal_error = best.terminal_error;
  const double v = violation(best);
  if (v <= o.tolerance && std::isfinite(v) && best.converged) {
    out.status = FeasibilityStatus::kFeasible;
    out.reason = fmt::format(
        "an input within [-{:.3g}, {:.3g}] V brings the robot nearly to rest at theta = {:.4g} "
        "rad (within {:.3g} rad, {:.3g} m/s, {:.3g} rad/s); defects at most {:.2g} (tolerance "
        "{:.2g})",
        plant.max_backward_V, plant.max_forward_V, s.target, s.box[0], s.box[1], s.box[2], v,
        o.tolerance);
  } else if (all_converged && v > o.infeasible_above) {
    out.status = FeasibilityStatus::kInfeasible;
    out.reason = fmt::format(
        "from {} starts the solver converged to trajectories that violate the dynamics on the "
        "way to rest at theta = {:.4g} rad by {:.3g} at best (> {:.2g}): no input within "
        "[-{:.3g}, {:.3g}] V found that keeps |theta| < {} rad",
        out.starts, s.target, v, o.infeasible_above, plant.max_backward_V, plant.max_forward_V,
        o.fall_threshold_rad);
  } else {
    out.status = FeasibilityStatus::kUndetermined;
    out.reason = fmt::format(
        "the best start {} with a residual of {:.3g} (feasible <= {:.2g}, "
        "infeasible > {:.2g} when converged)",
        best.converged ? "converged" : "did not converge", v, o.tolerance, o.infeasible_above);
  }
  out.t_s.resize(s.n + 1);
  for (std::size_t i = 0; i <= s.n; ++i) {
    out.t_s[i] = t0 + out.interval_s * static_cast<double>(i);
    out.max_abs_theta_rad = std::max(out.max_abs_theta_rad, std::abs(best.z[i][1]));
    out.max_abs_x_dot_m_s = std::max(out.max_abs_x_dot_m_s, std::abs(best.z[i][2]));
  }
  for (double u : best.u) out.max_abs_voltage_V = std::max(out.max_abs_voltage_V, std::abs(u));
  out.terminal_state = best.z[s.n];
  out.state = std::move(best.z);
  out.input_V = std::move(best.u);
  return out;
}

TrackingResult track_on_plant(const FeasibilityResult& traj, const Scenario& scenario,
                              const RobotParams& robot, const SimulationParams& sim,
                              const BalanceDesign& feedback, const DriveInverse& inverse) {
  require(!traj.input_V.empty() && traj.state.size() == traj.input_V.size() + 1,
          "the trajectory has no intervals", static_cast<double>(traj.input_V.size()));
  require(std::abs(feedback.ts_s - traj.interval_s) < 1e-9,
          "the feedback's sample time [s] must be the trajectory's interval", feedback.ts_s);
  Apparatus apparatus;
  apparatus.kind = ApparatusKind::kBalance;
  Plant plant(robot, sim, apparatus);
  PlantState init;
  init.x_m = traj.state[0][0];
  init.theta_rad = traj.state[0][1];
  init.x_dot_m_s = traj.state[0][2];
  init.theta_dot_rad_s = traj.state[0][3];
  plant.set_state(init);
  TrackingResult out;
  constexpr int kChunks = 20;  // disturbances looked up every interval / 20
  for (std::size_t k = 0; k < traj.input_V.size() && !plant.fallen(); ++k) {
    const PlantState& st = plant.state();
    const Eigen::Vector4d e(st.x_m - traj.state[k][0], st.theta_rad - traj.state[k][1],
                            st.x_dot_m_s - traj.state[k][2], st.theta_dot_rad_s - traj.state[k][3]);
    const double v = traj.input_V[k] - (feedback.K * e)(0);
    out.max_abs_voltage_V = std::max(out.max_abs_voltage_V, std::abs(v));
    const double duty = drive_inverse_duty(inverse, v);
    const DriveInput input = DriveInput::duties(duty, duty);
    const double t0 = traj.t_s[k], h = (traj.t_s[k + 1] - t0) / kChunks;
    for (int c = 0; c < kChunks && !plant.fallen(); ++c) {
      const ScenarioDisturbance d = scenario_disturbance(scenario, t0 + (c + 0.5) * h);
      plant.set_cg_offset(d.cg_offset_rad);
      plant.set_body_rate_disturbance(d.body_rate_rad_s);
      plant.step(h, input);
      out.max_abs_theta_rad = std::max(out.max_abs_theta_rad, std::abs(plant.state().theta_rad));
    }
  }
  // Then the same feedback holds the rest at the shifted equilibrium (the last
  // knot's x) for kTrackingHold_s, the
  // centre of gravity where the scenario left it, no more pulses.
  const std::array<double, 4> end = {traj.state.back()[0], traj.terminal_theta_target_rad, 0, 0};
  const double cg_end = scenario_disturbance(scenario, traj.t_s.back()).cg_offset_rad;
  plant.set_cg_offset(cg_end);
  plant.set_body_rate_disturbance(0);
  const auto hold = static_cast<long>(std::lround(kTrackingHold_s / traj.interval_s));
  for (long k = 0; k < hold && !plant.fallen(); ++k) {
    const PlantState& st = plant.state();
    const Eigen::Vector4d e(st.x_m - end[0], st.theta_rad - end[1], st.x_dot_m_s - end[2],
                            st.theta_dot_rad_s - end[3]);
    const double v = -(feedback.K * e)(0);
    out.max_abs_voltage_V = std::max(out.max_abs_voltage_V, std::abs(v));
    const double duty = drive_inverse_duty(inverse, v);
    plant.step(traj.interval_s, DriveInput::duties(duty, duty));
    out.max_abs_theta_rad = std::max(out.max_abs_theta_rad, std::abs(plant.state().theta_rad));
  }
  const PlantState& f = plant.state();
  out.stayed_up = !plant.fallen();
  out.final_state = {f.x_m, f.theta_rad, f.x_dot_m_s, f.theta_dot_rad_s};
  out.final_theta_error_rad = f.theta_rad - traj.terminal_theta_target_rad;
  out.settled = out.stayed_up && std::abs(out.final_theta_error_rad) < 0.01 &&
                std::abs(f.x_dot_m_s) < 0.01 && std::abs(f.theta_dot_rad_s) < 0.05;
  return out;
}

HBridge plant_hbridge(const SimulationParams& sim) {
  if (sim.drive.averaged_hbridge && !sim.drive.switching) return sim.drive.hbridge;
  HBridge h;
  h.decay = sim.drive.slow_decay ? DecayMode::kSlow : DecayMode::kFast;
  if (sim.drive.chip == BridgeChip::kTb6612) {
    h.decay = DecayMode::kShortBrake;
    h.on_resistance_ohm = sim.drive.on_resistance_ohm;
  }
  h.driver_drop_V = sim.drive.driver_drop_V;
  h.diode_drop_V = sim.drive.diode_drop_V;
  h.drop_asymmetry_V = sim.drive.drop_asymmetry_V;
  // The average model (no switching) carries no current with the enable pin
  // low: the inverse without inductance (offset 0, gain 1 / V_on).
  h.inductance_H = sim.drive.switching ? sim.drive.inductance_H : 0;
  return h;
}

PhysicalLimit find_physical_limit(const FeasibilityPlant& plant, EnvelopeKind kind,
                                  const FeasibilityOptions& options, double resolution) {
  require(resolution > 0, "the relative resolution must be positive", resolution);
  const double cap = kind == EnvelopeKind::kPush ? 100 : 1.4;
  double size = kind == EnvelopeKind::kPush ? 0.5 : 0.05;
  PhysicalLimit out;
  auto trial = [&](double a) {
    const FeasibilityResult r =
        solve_feasibility(plant, envelope_scenario(kind, a), {0, 0, 0, 0}, options);
    ++out.solves;
    out.solve_time_s += r.solve_time_s;
    return r.status;
  };
  // Doubling until a size is not shown feasible.
  for (;;) {
    const FeasibilityStatus st = trial(size);
    if (st == FeasibilityStatus::kFeasible) {
      out.largest_feasible = size;
      if (size >= cap) {
        out.capped = true;
        return out;
      }
      size = std::min(2 * size, cap);
      continue;
    }
    out.smallest_not_feasible = size;
    out.upper_infeasible = st == FeasibilityStatus::kInfeasible;
    break;
  }
  while (out.smallest_not_feasible > (1 + resolution) * out.largest_feasible) {
    const double mid = out.largest_feasible > 0
                           ? std::sqrt(out.largest_feasible * out.smallest_not_feasible)
                           : out.smallest_not_feasible / 2;
    if (out.largest_feasible == 0 && mid < 1e-4) break;
    const FeasibilityStatus st = trial(mid);
    if (st == FeasibilityStatus::kFeasible) {
      out.largest_feasible = mid;
    } else {
      out.smallest_not_feasible = mid;
      out.upper_infeasible = st == FeasibilityStatus::kInfeasible;
    }
  }
  return out;
}

double stall_cg_limit_rad(const FeasibilityPlant& p) {
  const RobotParams& q = p.robot;
  const BalanceMassTerms k = balance_mass_terms(q);
  const double r = q.wheel_radius_m;
  const double u = std::min(p.max_forward_V, p.max_backward_V);
  const double stall =
      (p.K_Nm_per_A[0] / p.R_ohm[0] + p.K_Nm_per_A[1] / p.R_ohm[1]) * u - 2 * q.friction_torque_Nm;
  if (stall <= 0) return 0;
  // The body held at psi (th_dd = 0, th_d = 0) by the stall torque T: the x
  // equation of core/balance_mechanics.hpp gives x_dd = T / (r m_x), and the
  // theta equation then asks T (1 + (M l cos psi - 2 J_d / r) / (r m_x)) >=
  // M g l sin psi. Largest psi in [0, pi/2] where it holds: the left side falls
  // and the right rises with psi, so bisect.
  auto margin = [&](double psi) {
    const double a12 = k.body_moment_kg_m * std::cos(psi) - k.drive_coupling_kg_m;
    return stall * (1 + a12 / (r * k.mass_x_kg)) - k.gravity_moment_Nm * std::sin(psi);
  };
  if (margin(kPi / 2) >= 0) return kPi / 2;
  double lo = 0, hi = kPi / 2;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (margin(mid) >= 0 ? lo : hi) = mid;
  }
  return lo;
}

}  // namespace boram
