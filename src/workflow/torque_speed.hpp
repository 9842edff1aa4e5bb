// From logs (../CONTRACT.md section 3) to the plain arrays the motor fits
// take: one wheel's encoder angle, its duty and the set-up from the metadata.
#pragma once

#include <optional>
#include <string>

#include "core/torque_speed.hpp"
#include "io/log.hpp"
#include "io/params.hpp"

namespace boram {

// "left" or "right": `wheel` when given (boram::Error if it is neither, or
// that wheel's encoder column is missing), else the wheel that turned the
// most (total travel) among those the log has.
std::string choose_wheel(const Log& log, const std::optional<std::string>& wheel);

// What a torque-speed fit needs beyond the log: fallbacks from the parameter
// files for metadata the log lacks.
struct RunDefaults {
  std::optional<double> supply_V;  // drive.supply_V
  std::optional<double> pwm_hz;    // drive.pwm_hz
};
RunDefaults run_defaults(const ParamSet* params);

// The torque-speed run of one wheel. supply_V from the metadata (else the
// default, else boram::Error naming the log); pwm_hz likewise (0 when
// unknown); the hanging load from load_mass_kg and pulley_radius_m, and its
// direction from load_torque_sign (+1: the weight pulls the wheel in the
// positive encoder direction; default -1: positive duty lifts it).
// boram::Error when the log is not a torque-speed log or lacks the wheel's
// duty column.
TorqueSpeedRun torque_speed_run(const Log& log, const std::string& wheel,
                                const RunDefaults& defaults);

// The drop-weight run of one wheel; `mass_kg` and `pulley_radius_m` override
// the metadata (the flags --mass-kg, --pulley-radius-m).
DropWeightRun drop_weight_run(const Log& log, const std::string& wheel,
                              std::optional<double> mass_kg, std::optional<double> pulley_radius_m);

}  // namespace boram
