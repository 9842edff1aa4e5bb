// The controller-design flags shared by `gains`, `simulate` and `report`
// (--ts, --q, --r, --lqi, --q-integral, --latency-s, --model), bound and checked in one place so
// that every command designs the LQR from the same options with the same defaults.
#pragma once

#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "cli/ranges.hpp"
#include "core/balance_model.hpp"
#include "core/error.hpp"

namespace boram::cli {

struct LqrOptions {
  double ts_s = 0.02;
  std::vector<double> q{100, 100, 1, 1};
  double r = 1;
  bool lqi = false;
  double q_integral = kDefaultIntegralWeight;
  double latency_s = 0;
  std::string model;  // --model: the design model's mechanics; empty: the files'
};

inline void add_lqr_options(CLI::App& sub, LqrOptions& o) {
  sub.add_option("--ts", o.ts_s, "Sample period of the controller, in seconds")
      ->capture_default_str()
      ->check(plausible("lqr.ts_s"));
  sub.add_option("--q", o.q,
                 "State weights q for Q = diag(q), comma-separated, in the state order "
                 "x [1/m^2], theta [1/rad^2], x_dot [s^2/m^2], theta_dot [s^2/rad^2]")
      ->delimiter(',')
      ->expected(4)
      ->default_str("100,100,1,1")
      ->check(plausible("lqr.q"));
  sub.add_option("--r", o.r, "Input weight R on the motor voltage, in 1/V^2")
      ->capture_default_str()
      ->check(plausible("lqr.r"));
  auto* lqi = sub.add_flag("--lqi", o.lqi,
                           "Integral action on the wheel position (LQI): the design's state "
                           "gains xi, the integral of x - x_ref, weighted by --q-integral");
  sub.add_option("--q-integral", o.q_integral,
                 "Weight on the integral of the wheel-position error with --lqi, in 1/(m^2 s^2)")
      ->capture_default_str()
      ->check(plausible("lqr.q_integral"))
      ->needs(lqi);
  sub.add_option("--latency-s", o.latency_s,
                 "Design for the motors driven this long after the sample (the firmware's "
                 "computation; the state gains the previous command), in seconds, below --ts; "
                 "0: none")
      ->capture_default_str()
      ->check(plausible("lqr.latency_s"));
  sub.add_option("--model", o.model,
                 "The design model's mechanics: drive-on-body (the rotor and gears, J minus the "
                 "wheel's own inertia, turn with the body's motor housings) or paper (the paper's "
                 "eqs. 18-19: the whole of J turns with the wheel); default: the files' "
                 "simulation.mechanics, else paper (docs/theory.md)")
      ->check(CLI::IsMember({"drive-on-body", "paper"}));
}

// The mechanics --model names, set on the robot a design is made for.
inline void apply_model(const LqrOptions& o, RobotParams& design_robot) {
  if (!o.model.empty()) design_robot.mechanics = balance_mechanics_of(o.model);
}

// The LQR weights of the options; throws boram::Error unless q has 4 weights.
inline LqrWeights lqr_weights(const LqrOptions& o) {
  if (o.q.size() != 4) {
    throw Error(
        fmt::format("--q: expected 4 weights (x, theta, x_dot, theta_dot), got {}", o.q.size()));
  }
  LqrWeights weights;
  weights.q = Eigen::Vector4d(o.q[0], o.q[1], o.q[2], o.q[3]);
  weights.r = o.r;
  weights.q_integral = o.lqi ? o.q_integral : 0;
  weights.latency_s = o.latency_s;
  return weights;
}

}  // namespace boram::cli
