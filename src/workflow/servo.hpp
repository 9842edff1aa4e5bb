// The servo check on the hardware as `boram servo --compare` runs it
// (docs/servo.md): a servo log (the logging firmware's position loop on each
// wheel, experiment servo) in SI units, and the identified model's
// simulation of the same loop, controller, step and sample period set beside
// it, wheel by wheel, with the fit of the angle (the paper's Figures 17 and
// 19 as a number).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "core/servo.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"

namespace boram::workflow {

// One servo log in SI units (core/servo.hpp's ServoRun). boram::Error
// naming the log and key when the experiment is not servo or a key is
// missing or bad.
ServoRun servo_run(const Log& log);

struct ServoComparison {
  ServoRun run;
  std::array<ServoWheelComparison, 2> wheels;
  std::string plant_drive;  // as `boram simulate` names it
  bool linear = false;
  std::vector<std::string> warnings;  // the supply differs; a poor fit and its likely cause
};

// Simulates the log's loop on the parameter files' motor (the plant of
// `boram simulate`, or the linear model alone), at the log's sample period,
// encoder counts and supply, and compares each wheel.
ServoComparison compare_servo(const Log& log, const ParamSet& params, bool linear);

}  // namespace boram::workflow
