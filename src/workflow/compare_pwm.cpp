#include "workflow/compare_pwm.hpp"

#include <fmt/format.h>

#include <cmath>
#include <map>

#include "core/error.hpp"

namespace boram::workflow {

PwmComparison compare_pwm(const std::vector<TorqueSpeedCurve>& curves) {
  if (curves.empty()) throw Error("the PWM comparison needs at least one torque-speed curve");
  std::map<long long, PwmFrequency> by_hz;
  for (const TorqueSpeedCurve& c : curves) {
    if (!(c.pwm_hz > 0)) {
      throw Error(
          fmt::format("{}: missing metadata 'pwm_hz' (and no drive.pwm_hz in the parameter "
                      "files): the comparison groups the curves by frequency",
                      c.source));
    }
    PwmFrequency& f = by_hz[std::llround(c.pwm_hz)];
    if (f.curves.empty()) f.pwm_hz = c.pwm_hz;
    f.curves.push_back(c);
  }
  PwmComparison out;
  for (auto& [hz, f] : by_hz) {
    f.reference = reference_curve(f.curves);
    f.slope_spread = f.curves.size() >= 2 ? slope_spread(f.curves) : NAN;
    if (f.curves.size() >= 2 &&
        (!out.recommended || f.slope_spread < out.frequencies[*out.recommended].slope_spread)) {
      out.recommended = out.frequencies.size();
    }
    out.frequencies.push_back(std::move(f));
  }
  return out;
}

bool several_pwm_frequencies(const std::vector<TorqueSpeedCurve>& curves) {
  std::map<long long, int> seen;
  for (const TorqueSpeedCurve& c : curves) {
    if (!(c.pwm_hz > 0)) return false;
    ++seen[std::llround(c.pwm_hz)];
  }
  return seen.size() >= 2;
}

std::vector<figures::PwmGroup> figure_groups(const PwmComparison& comparison) {
  std::vector<figures::PwmGroup> groups;
  for (std::size_t i = 0; i < comparison.frequencies.size(); ++i) {
    const PwmFrequency& f = comparison.frequencies[i];
    groups.push_back(
        {f.pwm_hz, f.curves, f.reference, f.slope_spread, comparison.recommended == i});
  }
  return groups;
}

}  // namespace boram::workflow
