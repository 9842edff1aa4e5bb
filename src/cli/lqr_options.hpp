// The controller-design flags shared by `gains`, `simulate` and `report`
// (--ts, --q, --r), bound and checked in one place so that every command
// designs the LQR from the same options with the same defaults.
#pragma once

#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <vector>

#include "cli/ranges.hpp"
#include "core/balance_model.hpp"
#include "core/error.hpp"

namespace boram::cli {

struct LqrOptions {
  double ts_s = 0.02;
  std::vector<double> q{100, 100, 1, 1};
  double r = 1;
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
  return weights;
}

}  // namespace boram::cli
