// The result of sampling a closed loop's robustness: the plant values drawn
// around their files' values, each sample's outcome and the worst
// (workflow/closed_loop.hpp draws and runs them).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace boram {

// One plant value that the files give with a standard deviation: an
// identified value's (`motor.*_stddev`, written by the fits) or a hand-written
// tolerance (`body.mass_kg_stddev`, ...).
struct UncertainValue {
  std::string key;  // "motor.torque_constant_Nm_per_A", ...
  double nominal = 0;
  double stddev = 0;
};

struct RobustnessSample {
  std::vector<double> values;  // in the order of RobustnessResult::values
  // With the perturbations drawn too: in the order of
  // RobustnessResult::perturbation_keys.
  std::vector<double> perturbations;
  bool stayed_up = true;
  double fall_time_s = 0;  // NaN when it stayed up
  double max_abs_theta_rad = 0;
};

struct RobustnessResult {
  std::vector<UncertainValue> values;
  // K and R drawn with this correlation (the motor fit's,
  // provenance.motor.K_R_correlation), else independently.
  double K_R_correlation = 0;
  // What a real robot has, drawn uniformly within [low, high] for each sample
  // (workflow/perturbations.hpp, perturbation_ranges); empty without.
  std::vector<std::string> perturbation_keys;
  std::vector<double> perturbation_low, perturbation_high;
  std::vector<RobustnessSample> samples;
  std::size_t stayed_up = 0;
  // The sample that fell first, or, when none fell, the one that leaned
  // furthest.
  std::size_t worst = 0;
};

}  // namespace boram
