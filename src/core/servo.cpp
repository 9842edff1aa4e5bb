#include "core/servo.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.hpp"

namespace boram {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// prod (z - r_i) as coefficients of z^n, z^(n-1), ..., 1.
std::vector<double> poly(const std::vector<double>& roots) {
  std::vector<double> c = {1};
  for (double r : roots) {
    std::vector<double> next(c.size() + 1, 0);
    for (std::size_t i = 0; i < c.size(); ++i) {
      next[i] += c[i];
      next[i + 1] -= r * c[i];
    }
    c = next;
  }
  return c;
}

// The step's metrics from the angle at the samples.
void metrics(ServoResponse& r, double step) {
  const std::size_t n = r.t_s.size();
  double peak = 0;
  for (double th : r.theta_rad) peak = std::max(peak, th / step);
  r.overshoot_percent = std::max(0.0, 100 * (peak - 1));
  auto crossing = [&](double level) {
    for (std::size_t k = 1; k < n; ++k) {
      const double a = r.theta_rad[k - 1] / step, b = r.theta_rad[k] / step;
      if (a < level && b >= level) {
        return r.t_s[k - 1] + (r.t_s[k] - r.t_s[k - 1]) * (level - a) / (b - a);
      }
    }
    return kNaN;
  };
  r.rise_time_s = crossing(0.9) - crossing(0.1);
  std::size_t last_out = n;
  for (std::size_t k = 0; k < n; ++k) {
    if (std::abs(r.theta_rad[k] - step) > 0.02 * std::abs(step)) last_out = k;
  }
  if (last_out == n) {
    r.settling_time_s = 0;
  } else if (last_out + 1 >= n) {
    r.settling_time_s = kNaN;  // still outside at the end
  } else {
    r.settling_time_s = r.t_s[last_out + 1];
  }
  r.final_error_rad = n ? step - r.theta_rad.back() : 0;
}

}  // namespace

DifferenceEquation difference_equation(const ServoController& c) {
  if (c.zeros.size() > c.poles.size()) {
    throw Error(
        fmt::format("the controller has {} zeros and {} poles: it must not have more "
                    "zeros than poles (it could not be computed from past samples)",
                    c.zeros.size(), c.poles.size()));
  }
  bool finite = std::isfinite(c.gain);
  for (double v : c.zeros) finite = finite && std::isfinite(v);
  for (double v : c.poles) finite = finite && std::isfinite(v);
  if (!finite) throw Error("the controller's gain, zeros and poles must be finite");
  const std::size_t n = c.poles.size();
  DifferenceEquation d;
  d.a = poly(c.poles);  // z^n + a1 z^(n-1) + ...: divided by z^n, 1 + a1 z^-1 + ...
  const std::vector<double> num = poly(c.zeros);
  d.b.assign(n + 1, 0);
  // gain prod(z - z_i) is of degree m <= n: divided by z^n it starts at z^-(n-m).
  const std::size_t shift = n - c.zeros.size();
  for (std::size_t i = 0; i < num.size(); ++i) d.b[i + shift] = c.gain * num[i];
  return d;
}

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
    const double applied = o.linear ? u : std::clamp(u, -supply, supply);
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
      in.motor[w].coast = false;
      in.motor[w].duty = applied / supply;
      plant->step(o.ts_s, in);
    }
  }
  r.saturated_fraction = static_cast<double>(saturated) / static_cast<double>(r.t_s.size());
  metrics(r, o.step_rad);
  return r;
}

namespace {

// The design's cost: the settling time, plus penalties for overshoot over the
// spec, voltage over the supply and not settling at all.
double cost(const ServoResponse& r, const ServoSpec& spec, double supply, double duration) {
  double c = std::isfinite(r.settling_time_s) ? r.settling_time_s : 2 * duration;
  c += 0.5 * duration * std::max(0.0, r.overshoot_percent - spec.overshoot_percent);
  c += 2 * duration * std::max(0.0, r.peak_abs_voltage_V / supply - 1);
  if (!r.margins) c += 10 * duration;
  return c;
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
  ServoDesign best;
  double best_cost = std::numeric_limits<double>::infinity();
  int evaluations = 0;
  auto evaluate = [&](double log_gain, double zero, double pole) {
    ServoController c{std::exp(log_gain), {zero}, {pole}};
    ++evaluations;
    if (std::abs(zero) >= 1 || std::abs(pole) >= 1) return std::numeric_limits<double>::infinity();
    const ServoResponse r = simulate_servo(robot, coarse, c, run);
    const double v = cost(r, spec, supply, run.duration_s);
    if (v < best_cost) {
      best_cost = v;
      best.controller = c;
      best.response = r;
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
  best.response = simulate_servo(robot, sim, best.controller, run);
  const ServoResponse& r = best.response;
  const bool overshoot_ok = r.overshoot_percent <= spec.overshoot_percent + 1e-9;
  const bool settled_ok =
      std::isfinite(r.settling_time_s) && r.settling_time_s <= spec.settling_time_s;
  const bool supply_ok = r.peak_abs_voltage_V <= supply * (1 + 1e-9);
  best.meets = overshoot_ok && settled_ok && supply_ok && r.margins.has_value();
  if (!best.meets) {
    best.why_not = fmt::format(
        "the best lead-lag found settles in {} with {:.1f} % overshoot, asking {:.2f} V of the "
        "{:.2f} V supply",
        std::isfinite(r.settling_time_s) ? fmt::format("{:.3f} s", r.settling_time_s)
                                         : std::string("never (within the run)"),
        r.overshoot_percent, r.peak_abs_voltage_V, supply);
  }
  return best;
}

}  // namespace boram
