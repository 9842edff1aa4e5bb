// The PWM-frequency comparison (the paper's section 6.2 and Table 3, from
// data) as `boram compare-pwm` and `boram report` run it: the curves grouped
// by PWM frequency, each group's reference curve and relative slope spread
// (an ideal motor's slopes are all -K^2/R), and the recommended frequency.
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

#include "core/torque_speed.hpp"
#include "io/figures.hpp"

namespace boram::workflow {

struct PwmFrequency {
  double pwm_hz = 0;
  std::vector<TorqueSpeedCurve> curves;  // in the order given
  std::size_t reference = 0;             // reference_curve(curves): the smallest |slope|
  double slope_spread = 0;               // slope_spread(curves); NaN with fewer than two curves
};

struct PwmComparison {
  std::vector<PwmFrequency> frequencies;  // ascending frequency (grouped to the nearest Hz)
  // The frequency with the smallest slope spread among those with at least
  // two curves; nullopt when none has two.
  std::optional<std::size_t> recommended;
};

// boram::Error naming the curve's source when a curve's pwm_hz is unknown
// (not positive), or when `curves` is empty.
PwmComparison compare_pwm(const std::vector<TorqueSpeedCurve>& curves);

// True when every curve's pwm_hz is known and there are at least two
// frequencies: what the report needs to show the comparison.
bool several_pwm_frequencies(const std::vector<TorqueSpeedCurve>& curves);

// The comparison as the figure draws it (io/figures.hpp).
std::vector<figures::PwmGroup> figure_groups(const PwmComparison& comparison);

}  // namespace boram::workflow
