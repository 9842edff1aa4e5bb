// `boram fit gear LIFT TORQUE_SPEED... --params P...`: the gear's efficiency
// from a lift (experiments/lift.toml) and the same wheel's unloaded step at
// the lift's duty, with the drop weight's J', tau_f' and fit motor's K^2/R
// and torque per volt from the parameter files (core/gear_efficiency.hpp,
// docs/drop-weight.md "Lifting the weight: the gear's efficiency").
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/gear_efficiency.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"

namespace boram::workflow {

struct GearAnalysis {
  std::string wheel;         // the lift's wheel ("left" or "right")
  double duty = 0;           // the lift's step
  std::string unloaded_log;  // the log whose step at that duty is the reference
  SteadySpeed lift, unloaded;
  GearInputs inputs;
  GearFit fit;
  // Where each input came from: the parameter files' "FILE:LINE" of each key.
  std::vector<std::pair<std::string, std::string>> sources;
  std::vector<std::string> warnings;
};

// Whether the log is a lift (a torque-speed log whose metadata hang a weight
// on a wheel: load_wheel, and load_mass_kg above 0): fit gear's input, which
// the motor fits and the report's torque-speed sections leave out.
bool is_lift_log(const Log& log);

// boram::Error (one line naming the log and its metadata line or the
// parameter file and key) when the lift log lacks its load, the lift or the
// unloaded step never reached a steady speed, no unloaded step matches the
// lift's duty on its wheel, a parameter is missing, or solve_gear refuses.
GearAnalysis analyse_gear(const Log& lift, const std::vector<Log>& unloaded,
                          const ParamSet& params);

}  // namespace boram::workflow
