// The torque-speed analysis as `boram fit torque-speed`, `boram compare-pwm`,
// `boram fit joint` and `boram report` run it: logs to the plain runs the
// core fits take (one wheel's angle and duty, the set-up from the metadata),
// J and tau_f from flags or parameter files, and every step of every log
// fitted (core/torque_speed.hpp).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/torque_speed.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"

namespace boram::workflow {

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

// J and tau_f as the user gave them.
struct MechanicsRequest {
  std::optional<double> inertia_kgm2;
  std::optional<double> friction_torque_Nm;
  // The command's flags for them (the command sets these; empty when it has
  // none): the messages name them.
  std::string inertia_flag, friction_flag;
};

// J and tau_f: the request overrides the parameter files (motor.inertia_kgm2,
// motor.friction_torque_Nm, with their _stddev); g from
// environment.gravity_m_s2. boram::Error naming the flag (the request's
// name for it) or the key whose value is not physical, or what is missing
// when `required` (and the flag that would give it, if the command has one).
Mechanics resolve_mechanics(const MechanicsRequest& request, const ParamSet* params, bool required);

// Every log's run (its wheel by choose_wheel, workflow/wheel.hpp; `wheel`
// forces one) and every step of every run fitted with `mech`.
struct TorqueSpeedAnalysis {
  std::vector<TorqueSpeedRun> runs;           // one per log, in order
  std::vector<TorqueSpeedCurve> curves;       // every step the wheel turned in, in order
  std::vector<DeadBandStep> dead_band_steps;  // every step it did not (inside the dead band)
  std::vector<std::string> warnings;          // the fits' warnings, each naming its step
};
TorqueSpeedAnalysis analyse_torque_speed(const std::vector<Log>& logs,
                                         const std::optional<std::string>& wheel,
                                         const ParamSet* params, const Mechanics& mech);

}  // namespace boram::workflow
