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
#include "workflow/motor_model.hpp"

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

// The wheel's own inertia J_w from the parameter files: wheel.inertia_kgm2,
// else a uniform disc of wheel.mass_kg and wheel.radius_m (as the simulator
// splits J, core/robot.hpp inertia_split); nullopt when they give neither.
// `where` gets the key(s) it came from.
std::optional<double> wheel_own_inertia_kgm2(const ParamSet& params, std::string* where);

// What fit motor's values mean for the gear (docs/drop-weight.md, "What fit
// motor says of the gear"): fit motor's model is a lossless gear, so its J,
// tau_f, R, K^2/R and torque per volt are those of a lossless plant with the
// same bench behaviour. With motor.gear_efficiency in the files (boram fit
// gear), the values at that eta; without it, the data do not fix eta, and
// each value's interval over eta in [motor.gear_efficiency_min (default
// kDefaultGearEfficiencyMin), 1].
struct GearReading {
  std::optional<double> eta;  // measured: motor.gear_efficiency
  double eta_stddev = 0;
  std::string eta_where;   // its FILE:LINE
  GearValues at_eta;       // with eta measured
  GearValueRange range;    // without it
  std::string range_from;  // "motor.gear_efficiency_min (FILE:LINE)" or "the default"
  std::string wheel_from;  // where J_w came from, or "not given: J_w = 0"
};
// nullopt, with the reason appended to `warnings`, when the values cannot be
// read for a gear (J' not above J_w, or a K^2/R or torque per volt not
// positive).
std::optional<GearReading> read_for_gear(const MotorModelAnalysis& a, const ParamSet& params,
                                         std::vector<std::string>* warnings);

// The reading in words (fit motor's text and the report's motor section).
std::string describe(const GearReading& g);

}  // namespace boram::workflow
