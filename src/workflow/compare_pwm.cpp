#include "workflow/compare_pwm.hpp"

#include <fmt/format.h>

#include <cmath>
#include <map>

#include "core/error.hpp"
#include "workflow/motor_model.hpp"
#include "workflow/wheel.hpp"

namespace boram::workflow {

PwmComparison compare_pwm(const std::vector<TorqueSpeedCurve>& curves,
                          const std::vector<DeadBandStep>& dead_band_steps) {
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
  for (const DeadBandStep& b : dead_band_steps) {
    // A run's dead-band steps share its curves' frequency (fit_torque_speed
    // refuses a run with no curve).
    auto f = by_hz.find(std::llround(b.pwm_hz));
    if (f != by_hz.end()) f->second.dead_band_steps.push_back(b);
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
  out.smallest_spread = out.recommended;
  return out;
}

void validate_pwm(PwmComparison& cmp, const std::vector<Log>& torque_speed_logs,
                  const std::vector<Log>& validation_logs, const ParamSet* params,
                  const PwmValidationRequest& request) {
  std::map<long long, std::vector<MotorRun>> runs, held_out;
  std::vector<std::string> run_warnings;
  auto add = [&](const Log& log, std::map<long long, std::vector<MotorRun>>& to) {
    MotorRun r = motor_run(log, choose_wheel(log, request.wheel), params, &run_warnings);
    to[std::llround(r.pwm_hz)].push_back(std::move(r));
  };
  for (const Log& log : torque_speed_logs) add(log, runs);
  for (const Log& log : validation_logs) add(log, held_out);
  for (const auto& [hz, v] : held_out) {
    bool known = false;
    for (const PwmFrequency& f : cmp.frequencies) known |= std::llround(f.pwm_hz) == hz;
    if (!known) {
      cmp.warnings.push_back(fmt::format(
          "{}: a validation log at {} Hz, where no torque-speed log was taken: not used",
          v.front().source, hz));
    }
  }
  std::optional<std::size_t> best;
  std::string why_not;
  for (std::size_t i = 0; i < cmp.frequencies.size(); ++i) {
    PwmFrequency& f = cmp.frequencies[i];
    const long long hz = std::llround(f.pwm_hz);
    CrossValidationOptions options;
    options.motor.structures = request.structures;
    if (auto h = held_out.find(hz); h != held_out.end()) options.held_out = h->second;
    try {
      if (runs[hz].empty()) throw Error("no torque-speed run at this frequency");
      f.validation = cross_validate(runs[hz], request.mech, options);
      if (!best || f.validation->pooled.fit_percent >
                       cmp.frequencies[*best].validation->pooled.fit_percent) {
        best = i;
      }
    } catch (const Error& e) {
      f.validation_refused = e.what();
      why_not += fmt::format("{}{:g} Hz: {}", why_not.empty() ? "" : "; ", f.pwm_hz, e.what());
    }
  }
  if (why_not.empty() && best) {
    // Fits within kValidatedFitTie_percent of the best are not told apart by
    // two folds of one run: among them, the paper's rule (the smallest slope
    // spread) decides.
    const double top = cmp.frequencies[*best].validation->pooled.fit_percent;
    std::optional<std::size_t> pick;
    std::size_t tied = 0;
    for (std::size_t i = 0; i < cmp.frequencies.size(); ++i) {
      const PwmFrequency& f = cmp.frequencies[i];
      if (f.validation->pooled.fit_percent < top - kValidatedFitTie_percent) continue;
      ++tied;
      if (!pick || f.slope_spread < cmp.frequencies[*pick].slope_spread) pick = i;
    }
    cmp.recommended = pick;
    cmp.recommended_by = tied > 1 ? "validated_fit_tie_slope_spread" : "validated_fit";
    std::string methods;
    bool mixed = false;
    for (const PwmFrequency& f : cmp.frequencies) {
      mixed |= f.validation->method != cmp.frequencies.front().validation->method;
      methods +=
          fmt::format("{}{:g} Hz: {}", methods.empty() ? "" : ", ", f.pwm_hz, f.validation->method);
    }
    if (mixed) {
      cmp.warnings.push_back(fmt::format(
          "the frequencies were validated differently ({}): give a validation log at every "
          "frequency, or none, for fits that compare alike",
          methods));
    }
  } else {
    cmp.recommended = cmp.smallest_spread;
    cmp.recommended_by = "slope_spread";
    cmp.warnings.push_back(
        fmt::format("recommending by the slope spread: the motor model could not be "
                    "cross-validated at every frequency ({})",
                    why_not));
  }
}

std::size_t recommended_reference(const PwmComparison& comparison,
                                  const std::vector<TorqueSpeedCurve>& curves) {
  if (comparison.recommended) {
    const PwmFrequency& f = comparison.frequencies[*comparison.recommended];
    const TorqueSpeedCurve& r = f.curves[f.reference];
    for (std::size_t i = 0; i < curves.size(); ++i) {
      const TorqueSpeedCurve& c = curves[i];
      if (c.source == r.source && c.start_s == r.start_s && c.duty == r.duty) return i;
    }
  }
  return reference_curve(curves);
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
