#include "workflow/servo.hpp"

#include <fmt/format.h>

#include <cmath>
#include <utility>

#include "core/error.hpp"
#include "core/plant.hpp"
#include "workflow/closed_loop.hpp"

namespace boram::workflow {

ServoRun servo_run(const Log& log) {
  if (log.experiment != "servo") {
    throw Error(
        fmt::format("{}: experiment = '{}', not servo (docs/servo.md)", log.path, log.experiment));
  }
  ServoRun r;
  r.name = log.path;
  const auto text = log.meta("controller");
  if (!text) throw Error(fmt::format("{}: missing metadata 'controller'", log.path));
  try {
    r.controller = parse_controller(*text);
    difference_equation(r.controller);  // proper and finite
  } catch (const Error& e) {
    throw e.within(fmt::format("{}: metadata 'controller'", log.path));
  }
  r.step_rad = log.required_meta_number("step_rad");
  r.ts_s = log.required_meta_number("sample_period_s");
  r.supply_V = log.required_meta_number("supply_V");
  if (!(r.step_rad != 0) || !std::isfinite(r.step_rad)) {
    throw Error(fmt::format("{}: metadata 'step_rad' must be a non-zero number", log.path));
  }
  for (const auto& [key, value] :
       {std::pair<const char*, double>{"sample_period_s", r.ts_s}, {"supply_V", r.supply_V}}) {
    if (!(value > 0)) {
      throw Error(fmt::format("{}: metadata '{}' must be positive", log.path, key));
    }
  }
  if (log.t_s.size() < 3) {
    throw Error(
        fmt::format("{}: {} samples: a servo run needs at least 3", log.path, log.t_s.size()));
  }
  const std::size_t n = log.t_s.size();
  const std::pair<const char*, std::size_t> columns[] = {{"enc_left", log.enc_left.size()},
                                                         {"enc_right", log.enc_right.size()},
                                                         {"duty_left", log.duty_left.size()},
                                                         {"duty_right", log.duty_right.size()}};
  for (const auto& [column, size] : columns) {
    if (size != n) {
      throw Error(
          fmt::format("{}: a servo run needs the column '{}' (both wheels' counts and "
                      "duties)",
                      log.path, column));
    }
  }
  r.pwm_hz = log.meta_number("pwm_hz").value_or(0);
  r.encoder_cpr = log.encoder_cpr;
  r.t_s = log.t_s;
  // Each row's sample from the start: its frame's sequence number (capture
  // writes the firmware's tick), else its time; a lost frame is a gap.
  const bool has_seq = log.seq.size() == n;
  for (std::size_t k = 0; k < n; ++k) {
    const double index =
        has_seq ? static_cast<double>(log.seq[k]) : std::round(log.t_s[k] / r.ts_s);
    if (!(index >= 0) || (k > 0 && index <= static_cast<double>(r.sample.back()))) {
      throw Error(fmt::format(
          "{}: row {} is sample {} of the run: the samples must start at 0 or later and "
          "increase",
          log.path, k + 1, index));
    }
    r.sample.push_back(static_cast<std::size_t>(index));
  }
  const double q = 2 * kPi / log.encoder_cpr;
  for (std::size_t k = 0; k < n; ++k) {
    r.angle_rad[0].push_back(static_cast<double>(log.enc_left[k]) * q);
    r.angle_rad[1].push_back(static_cast<double>(log.enc_right[k]) * q);
    r.voltage_V[0].push_back(log.duty_left[k] * r.supply_V);
    r.voltage_V[1].push_back(log.duty_right[k] * r.supply_V);
  }
  return r;
}

ServoComparison compare_servo(const Log& log, const ParamSet& params, bool linear) {
  ServoComparison out;
  out.run = servo_run(log);
  out.linear = linear;
  const ServoRun& run = out.run;
  ClosedLoopSetup setup = closed_loop_setup(params, params);
  out.plant_drive = linear ? "linear" : setup.plant_drive;
  // The loop ran at the log's supply and counts: the capture scaled C(z) by them.
  if (std::abs(setup.plant_robot.supply_V - run.supply_V) > 1e-6 * run.supply_V) {
    out.warnings.push_back(fmt::format(
        "{}: the log's supply is {:g} V, the parameter files' {:g} V; the simulation uses the "
        "log's",
        run.name, run.supply_V, setup.plant_robot.supply_V));
  }
  const double quantum_rad = 2 * kPi / run.encoder_cpr;
  const std::size_t missing = run.sample.back() + 1 - run.sample.size();
  if (missing > 0) {
    out.warnings.push_back(fmt::format(
        "{}: {} of the run's {} samples are missing (lost frames): compared on the {} there",
        run.name, missing, run.sample.back() + 1, run.sample.size()));
  }
  for (int w = 0; w < 2; ++w) {
    ServoWheelComparison& c = out.wheels[static_cast<std::size_t>(w)];
    c = compare_servo_wheel(run, w, setup.plant_robot, setup.sim, linear);
    const char* name = w == 0 ? "left" : "right";
    if (!c.moved) {
      out.warnings.push_back(fmt::format(
          "{}: the {} wheel never moved: no fit (is its motor connected, its encoder wired?)",
          run.name, name));
    } else if (!std::isfinite(c.fit_percent)) {
      out.warnings.push_back(
          fmt::format("{}: the model's loop diverges on the {} wheel: it does not predict the run",
                      run.name, name));
    } else if (c.fit_percent < kServoFitWarnPercent && c.rms_error_rad > quantum_rad) {
      // Within a count RMS the model predicts the wheel as well as the
      // encoder can tell: where friction stops a wheel moves by a count with
      // the loop's timing, and that alone costs a 90 degree step 10 %.
      out.warnings.push_back(fmt::format(
          "{}: the model does not predict the {} wheel's step (fit {:.1f} %, below {:g} %; RMS "
          "error {:.2f} counts): {}",
          run.name, name, c.fit_percent, kServoFitWarnPercent, c.rms_error_rad / quantum_rad,
          c.likely_cause));
    }
  }
  return out;
}

}  // namespace boram::workflow
