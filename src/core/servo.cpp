#include "core/servo.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "core/error.hpp"

namespace boram {
namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

ServoPlant servo_plant(const RobotParams& p, double viscous, double ts) {
  const double K = p.torque_constant_Nm_per_A, R = p.resistance_ohm, J = p.motor_inertia_kgm2;
  if (!(K > 0) || !(R > 0) || !(J > 0)) {
    throw Error("the servo needs the motor's K, R and J positive");
  }
  ServoPlant s;
  s.a_per_s = (K * K / R + viscous) / J;
  s.g_rad_per_V_s2 = K / (R * J);
  const double a = s.a_per_s, g = s.g_rad_per_V_s2, e = std::exp(-a * ts);
  // Eq. 26 with the load J: w(t) = e^(-a t) w0 + (g/a)(1 - e^(-a t)) u.
  s.A << 1, (1 - e) / a, 0, e;
  s.B << g / a * (ts - (1 - e) / a), g / a * (1 - e);
  return s;
}

ServoResponse simulate_servo(const RobotParams& robot, const SimulationParams& sim,
                             const ServoController& controller, const ServoOptions& o) {
  if (!(o.ts_s > 0) || !(o.step_rad != 0) || !std::isfinite(o.step_rad) || !(o.duration_s > 0)) {
    throw Error("the servo's ts, step and duration must be positive (the step non-zero)");
  }
  const DifferenceEquation de = difference_equation(controller);
  const std::size_t n = de.a.size() - 1;
  const ServoPlant lin = servo_plant(robot, sim.drive.viscous_friction_Nm_s_per_rad, o.ts_s);
  ServoResponse r;

  // The linear loop: plant (theta, w), controller in controllable canonical
  // form; broken at the plant input it is u = -Kc x (core/margins.hpp).
  {
    const auto N = static_cast<Eigen::Index>(2 + n);
    Eigen::MatrixXd Ad = Eigen::MatrixXd::Zero(N, N);
    Eigen::VectorXd Bd = Eigen::VectorXd::Zero(N);
    Eigen::RowVectorXd Kc = Eigen::RowVectorXd::Zero(N);
    Ad.topLeftCorner(2, 2) = lin.A;
    Bd.head(2) = lin.B;
    const double b0 = de.b[0];
    // The controller's input is e = -theta (r = 0 for the loop), its output
    // y = Cc xc + b0 e; u = y = -Kc x.
    for (std::size_t i = 0; i < n; ++i) {
      const auto ii = static_cast<Eigen::Index>(i);
      Ad(2, 2 + ii) = -de.a[i + 1];
      if (i + 1 < n) Ad(3 + ii, 2 + ii) = 1;
      Kc(2 + ii) = -(de.b[i + 1] - de.a[i + 1] * b0);
    }
    if (n > 0) Ad(2, 0) = -1;  // xc1 += e = -theta
    Kc(0) = b0;                // -(b0 e) with e = -theta
    const Eigen::MatrixXd closed = Ad - Bd * Kc;
    Eigen::EigenSolver<Eigen::MatrixXd> eig(closed);
    for (Eigen::Index i = 0; i < N; ++i) r.closed_loop_poles.push_back(eig.eigenvalues()(i));
    try {
      r.margins = loop_margins(Ad, Bd, Kc, o.ts_s);
    } catch (const Error&) {
      r.margins = std::nullopt;  // the closed loop is not stable
    }
  }

  const auto steps = static_cast<std::size_t>(std::ceil(o.duration_s / o.ts_s - 1e-9));
  std::vector<double> e_hist(n + 1, 0), u_hist(n + 1, 0);
  const double supply = robot.supply_V;
  std::optional<Plant> plant;
  if (!o.linear) {
    Apparatus a;
    a.kind = ApparatusKind::kClamped;
    plant.emplace(robot, sim, a);
  }
  Eigen::Vector2d x = Eigen::Vector2d::Zero();
  const double q = 2 * kPi / sim.sensors.encoder_cpr;
  std::size_t saturated = 0;
  const auto w = static_cast<std::size_t>(o.wheel);
  for (std::size_t k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) * o.ts_s;
    double theta = 0, measured = 0;
    if (o.linear) {
      theta = measured = x(0);
    } else {
      theta = plant->state().wheel_rad[w];
      measured = static_cast<double>(plant->sense().encoder_counts[w]) * q;
    }
    // The difference equation on e = r - theta_measured.
    std::rotate(e_hist.rbegin(), e_hist.rbegin() + 1, e_hist.rend());
    std::rotate(u_hist.rbegin(), u_hist.rbegin() + 1, u_hist.rend());
    e_hist[0] = o.step_rad - measured;
    double u = 0;
    for (std::size_t j = 0; j <= n; ++j) u += de.b[j] * e_hist[j];
    for (std::size_t j = 1; j <= n; ++j) u -= de.a[j] * u_hist[j];
    u_hist[0] = u;
    // The nonlinear loop drives the motor as the firmware does: the request
    // clipped to the supply and rounded to the PWM's whole duty steps
    // (255 = the supply; onboard/boram_servo.c).
    const double applied =
        o.linear ? u : std::round(std::clamp(u, -supply, supply) / supply * 255) / 255 * supply;
    if (std::abs(u) > supply) ++saturated;
    r.t_s.push_back(t);
    r.reference_rad.push_back(o.step_rad);
    r.theta_rad.push_back(theta);
    r.measured_rad.push_back(measured);
    r.voltage_V.push_back(u);
    r.applied_V.push_back(applied);
    r.peak_abs_voltage_V = std::max(r.peak_abs_voltage_V, std::abs(u));
    if (k == steps) break;
    if (o.linear) {
      x = lin.A * x + lin.B * applied;
    } else {
      DriveInput in = DriveInput::coasting();
      in.pwm_hz = o.pwm_hz;
      in.motor[w].coast = false;
      in.motor[w].duty = applied / supply;
      plant->step(o.ts_s, in);
    }
  }
  r.saturated_fraction = static_cast<double>(saturated) / static_cast<double>(r.t_s.size());
  const StepMetrics m = step_metrics(r.t_s, r.theta_rad, o.step_rad);
  r.overshoot_percent = m.overshoot_percent;
  r.rise_time_s = m.rise_time_s;
  r.settling_time_s = m.settling_time_s;
  r.final_error_rad = m.final_error_rad;
  return r;
}

namespace {

// What a poor fit most likely means, from how the model's step differs from
// the wheel's.
std::string likely_cause_of(const ServoWheelComparison& c, double quantum_rad) {
  const StepMetrics &m = c.measured_metrics, &s = c.simulated_metrics;
  if (std::isfinite(m.rise_time_s) && std::isfinite(s.rise_time_s)) {
    if (s.rise_time_s < 0.8 * m.rise_time_s) {
      return fmt::format(
          "the model rises in {:.3f} s, the wheel in {:.3f} s: the model's motor is stronger "
          "than the wheel's. Likely the driver's voltage drop (an L293D loses 1-2 V; `boram fit "
          "motor` identifies the drive), or K/R overstated",
          s.rise_time_s, m.rise_time_s);
    }
    if (m.rise_time_s < 0.8 * s.rise_time_s) {
      return fmt::format(
          "the wheel rises in {:.3f} s, the model in {:.3f} s: the wheel's motor is stronger "
          "than the model's. Likely K/R understated, J overstated, or a supply above the log's",
          m.rise_time_s, s.rise_time_s);
    }
  }
  if (m.overshoot_percent > s.overshoot_percent + 5) {
    return fmt::format(
        "the wheel overshoots {:.1f} %, the model {:.1f} %: the wheel has less damping than the "
        "model (friction tau_f or viscous friction overstated)",
        m.overshoot_percent, s.overshoot_percent);
  }
  if (std::abs(m.final_error_rad - s.final_error_rad) > 1.5 * quantum_rad) {
    if (std::abs(m.final_error_rad) > std::abs(s.final_error_rad)) {
      return fmt::format(
          "the wheel sticks {:.3f} rad from the target, the model {:.3f} rad: the motor needs "
          "more voltage to turn than the model says. Likely the driver's voltage drop (an "
          "L293D loses 1-2 V; `boram fit motor` identifies the drive) or friction tau_f "
          "understated",
          m.final_error_rad, s.final_error_rad);
    }
    return fmt::format(
        "the wheel stops {:.3f} rad from the target, the model {:.3f} rad: the motor turns "
        "on less voltage than the model says (friction tau_f or the drive's drop overstated)",
        m.final_error_rad, s.final_error_rad);
  }
  if (s.overshoot_percent > m.overshoot_percent + 2) {
    return fmt::format(
        "the model overshoots {:.1f} %, the wheel {:.1f} %: the wheel is braked more than the "
        "model says (the drive's braking through its diodes, or friction, understated)",
        s.overshoot_percent, m.overshoot_percent);
  }
  return "no single cause stands out (check the log's counters, the encoder counts and the "
         "supply)";
}

}  // namespace

ServoWheelComparison compare_servo_wheel(const ServoRun& run, int wheel, RobotParams plant,
                                         SimulationParams sim, bool linear) {
  const std::vector<double>& y = run.angle_rad[static_cast<std::size_t>(wheel)];
  if (y.empty() || run.sample.size() != y.size() || run.t_s.size() != y.size()) {
    throw Error(fmt::format("{}: the servo run's samples and angles differ in number", run.name));
  }
  // The loop ran at the run's supply and counts: the capture scaled C(z) by them.
  plant.supply_V = run.supply_V;
  sim.sensors.encoder_cpr = run.encoder_cpr;
  ServoOptions o;
  o.ts_s = run.ts_s;
  o.step_rad = run.step_rad;
  o.duration_s = static_cast<double>(run.sample.back()) * run.ts_s;
  o.linear = linear;
  o.wheel = wheel;
  o.pwm_hz = run.pwm_hz;
  ServoWheelComparison c;
  c.wheel = wheel;
  c.simulated = simulate_servo(plant, sim, run.controller, o);
  // The model at the run's own samples (a lost frame is a gap, not a shift).
  std::vector<double> model;
  for (std::size_t k : run.sample) {
    const std::vector<double>& m = c.simulated.measured_rad;
    model.push_back(m.empty() ? 0 : m[std::min(k, m.size() - 1)]);
  }
  c.measured_metrics = step_metrics(run.t_s, y, run.step_rad);
  c.simulated_metrics = step_metrics(run.t_s, model, run.step_rad);
  double sq = 0;
  for (std::size_t k = 0; k < y.size(); ++k) sq += (y[k] - model[k]) * (y[k] - model[k]);
  c.rms_error_rad = std::sqrt(sq / static_cast<double>(y.size()));
  c.moved = !std::all_of(y.begin(), y.end(), [&](double v) { return v == y.front(); });
  if (!c.moved) {
    c.fit_percent = kNaN;
    return c;
  }
  c.fit_percent = fit_percent(y, model);  // NaN or -inf when the model diverges
  c.likely_cause = likely_cause_of(c, 2 * kPi / run.encoder_cpr);
  return c;
}

namespace {

// The design's cost: the settling time, plus penalties for overshoot over the
// spec, voltage over the supply and not settling at all.
double cost(const ServoResponse& r, const ServoSpec& spec, double supply, double duration,
            double step) {
  // A step that never settles costs twice the run, and more the further from
  // the target it ends: where no candidate settles (twice the friction
  // sticks most of them), the search still moves towards the target.
  double c = std::isfinite(r.settling_time_s)
                 ? r.settling_time_s
                 : 2 * duration + duration * std::min(1.0, std::abs(r.final_error_rad / step));
  c += 0.5 * duration * std::max(0.0, r.overshoot_percent - spec.overshoot_percent);
  c += 2 * duration * std::max(0.0, r.peak_abs_voltage_V / supply - 1);
  if (!r.margins) c += 10 * duration;
  return c;
}

}  // namespace

void scale_servo_friction(RobotParams& plant, SimulationParams& sim, double factor) {
  plant.friction_torque_Nm *= factor;
  sim.drive.viscous_friction_Nm_s_per_rad *= factor;
}

namespace {

bool meets_spec(const ServoResponse& r, const ServoSpec& spec, double supply) {
  const bool overshoot_ok = r.overshoot_percent <= spec.overshoot_percent + 1e-9;
  const bool settled_ok =
      std::isfinite(r.settling_time_s) && r.settling_time_s <= spec.settling_time_s;
  const bool supply_ok = r.peak_abs_voltage_V <= supply * (1 + 1e-9);
  return overshoot_ok && settled_ok && supply_ok && r.margins.has_value();
}

}  // namespace

ServoDesign design_servo(const RobotParams& robot, const SimulationParams& sim,
                         const ServoSpec& spec, const ServoOptions& o) {
  if (!(spec.overshoot_percent >= 0) || !(spec.settling_time_s > 0)) {
    throw Error("the design needs an overshoot >= 0 % and a settling time > 0 s");
  }
  ServoOptions run = o;
  run.linear = false;
  run.duration_s = std::max(1.5, 3 * spec.settling_time_s);
  const double supply = robot.supply_V;
  // The search runs a coarser plant (1 ms steps, Coulomb friction smoothed
  // over 0.01 rad/s instead of the plant's own width, which sets its
  // stiffness): ten times faster, and its sticking differs by less than a
  // count over a run. The design found is then judged on `sim` itself.
  SimulationParams coarse = sim;
  coarse.step_s = std::max(sim.step_s, 1e-3);
  coarse.drive.friction_smoothing_rad_s = std::max(sim.drive.friction_smoothing_rad_s, 0.01);
  // The coarse plant at each of the search's friction factors.
  struct FrictionPlant {
    RobotParams robot;
    SimulationParams sim;
  };
  std::vector<FrictionPlant> search_plants;
  for (double factor : kServoSearchFrictionFactors) {
    FrictionPlant p{robot, coarse};
    scale_servo_friction(p.robot, p.sim, factor);
    search_plants.push_back(p);
  }
  ServoDesign best;
  double best_cost = std::numeric_limits<double>::infinity();
  int evaluations = 0;
  // On the grid a candidate is dropped at the first friction where it is
  // already worse than the best; Nelder-Mead needs every cost whole.
  bool prune = true;
  auto evaluate = [&](double log_gain, double zero, double pole) {
    ServoController c{std::exp(log_gain), {zero}, {pole}};
    ++evaluations;
    if (std::abs(zero) >= 1 || std::abs(pole) >= 1) return std::numeric_limits<double>::infinity();
    // The worst over the friction: a design that meets the spec only where
    // friction stops the wheel is no design.
    double v = 0;
    for (const FrictionPlant& p : search_plants) {
      v = std::max(v, cost(simulate_servo(p.robot, p.sim, c, run), spec, supply, run.duration_s,
                           run.step_rad));
      if (prune && v >= best_cost) break;
    }
    if (v < best_cost) {
      best_cost = v;
      best.controller = c;
    }
    return v;
  };
  // The grid: the gain from the supply over the step (a proportional loop
  // that asks the full supply at the step) down and up a decade.
  const double g0 = std::log(supply / std::abs(o.step_rad));
  for (double dz : {0.0, 0.6, 0.85, 0.95}) {
    for (double dp : {-0.3, 0.2, 0.6, 0.85}) {
      for (int i = -6; i <= 2; ++i) evaluate(g0 + 0.4 * i, dz, dp);
    }
  }
  // Nelder-Mead from the grid's best.
  prune = false;
  using V = Eigen::Vector3d;
  std::vector<V> simplex = {
      V(std::log(best.controller.gain), best.controller.zeros[0], best.controller.poles[0])};
  simplex.push_back(simplex[0] + V(0.2, 0, 0));
  simplex.push_back(simplex[0] + V(0, 0.03, 0));
  simplex.push_back(simplex[0] + V(0, 0, 0.05));
  std::vector<double> f;
  for (const V& v : simplex) f.push_back(evaluate(v(0), v(1), v(2)));
  for (int it = 0; it < 60; ++it) {
    std::vector<std::size_t> idx = {0, 1, 2, 3};
    std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return f[a] < f[b]; });
    const std::size_t worst = idx[3];
    V centre = V::Zero();
    for (std::size_t i = 0; i < 3; ++i) centre += simplex[idx[i]] / 3;
    const V reflected = centre + (centre - simplex[worst]);
    const double fr = evaluate(reflected(0), reflected(1), reflected(2));
    if (fr < f[idx[0]]) {
      const V expanded = centre + 2 * (centre - simplex[worst]);
      const double fe = evaluate(expanded(0), expanded(1), expanded(2));
      simplex[worst] = fe < fr ? expanded : reflected;
      f[worst] = std::min(fe, fr);
    } else if (fr < f[idx[2]]) {
      simplex[worst] = reflected;
      f[worst] = fr;
    } else {
      const V contracted = centre + 0.5 * (simplex[worst] - centre);
      const double fc = evaluate(contracted(0), contracted(1), contracted(2));
      if (fc < f[worst]) {
        simplex[worst] = contracted;
        f[worst] = fc;
      } else {
        for (std::size_t i = 1; i < 4; ++i) {
          simplex[idx[i]] = simplex[idx[0]] + 0.5 * (simplex[idx[i]] - simplex[idx[0]]);
          f[idx[i]] = evaluate(simplex[idx[i]](0), simplex[idx[i]](1), simplex[idx[i]](2));
        }
      }
    }
  }
  best.evaluations = evaluations;
  // The design found, judged on the plant itself at every friction factor.
  best.meets = true;
  for (double factor : kServoFrictionFactors) {
    RobotParams r = robot;
    SimulationParams s = sim;
    scale_servo_friction(r, s, factor);
    ServoFrictionCase c;
    c.factor = factor;
    c.response = simulate_servo(r, s, best.controller, run);
    c.meets = meets_spec(c.response, spec, supply);
    best.meets = best.meets && c.meets;
    if (factor == 1) best.response = c.response;
    best.friction_cases.push_back(std::move(c));
  }
  std::string failures;
  for (const ServoFrictionCase& c : best.friction_cases) {
    if (c.meets) continue;
    const ServoResponse& r = c.response;
    failures += fmt::format(
        "{}{:g} times the identified friction: settling {}, {:.1f} % overshoot, {:.2f} V asked",
        failures.empty() ? "" : "; ", c.factor,
        std::isfinite(r.settling_time_s)
            ? fmt::format("{:.3f} s", r.settling_time_s)
            : fmt::format("never (it ends {:.3f} rad from the target)", r.final_error_rad),
        r.overshoot_percent, r.peak_abs_voltage_V);
  }
  if (!failures.empty()) {
    best.why_not = fmt::format(
        "a design must hold with the friction from none to twice the identified, and the best "
        "lead-lag found misses the spec at {} (supply {:.2f} V)",
        failures, supply);
  }
  return best;
}

}  // namespace boram
