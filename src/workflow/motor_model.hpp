// The analyses behind `boram fit motor` and `boram validate` (and the report):
// logs and parameter files in, the motor-and-drive fit or the validation out.
// Each default is held here once; the commands only parse, call and print.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "core/motor_model_fit.hpp"
#include "core/validation.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "onboard/boram_wiring.h"

namespace boram::workflow {

// The runs the motor fit and validation read: torque-speed and validation
// logs (duty 0 brakes the motor, as the logging firmware's rests do).
bool is_motor_log(const Log& log);

// One wheel of one log as a MotorRun: supply_V and pwm_hz from the metadata,
// else the parameter files (drive.supply_V, drive.pwm_hz), else boram::Error.
// A disagreement between the log's supply_V and the files' is a warning
// (appended to `warnings`) that names both; the log's value is used.
MotorRun motor_run(const Log& log, const std::string& wheel, const ParamSet* params,
                   std::vector<std::string>* warnings);

// A torque constant measured directly (`boram fit back-emf`), from the
// parameter files' motor.measured_torque_constant_Nm_per_A and its _stddev.
struct MeasuredK {
  double K_Nm_per_A = 0, stddev = 0;
  std::string where;
};
std::optional<MeasuredK> measured_K(const ParamSet& params);

// The robot's H-bridge chip, from the parameter files: drive.driver
// ("l293d", the default, or "tb6612") and drive.driver_on_resistance_ohm
// (a MOSFET bridge's upper + lower switch; 0.5 ohm, the TB6612FNG's typical,
// by default for it, 0 for the L293D). Throws boram::Error naming the key for
// another chip.
struct Driver {
  std::string chip = BORAM_L293D_NAME;
  double on_resistance_ohm = 0;
};
Driver driver_of(const ParamSet& params);

struct MotorModelRequest {
  std::optional<std::string> wheel;  // "left" | "right"; default: the one that turned most
  std::optional<double> measured_K_Nm_per_A;
  double measured_K_Nm_per_A_stddev = 0;
  // false: no K pin, neither the flag's nor the files' (the wheel of
  // analyse_both_wheels that the measured K is not of).
  bool pin_measured_K = true;
  std::vector<DriveStructure> structures = MotorModelOptions{}.structures;
};

struct MotorModelAnalysis {
  std::vector<MotorRun> runs;
  std::optional<MeasuredK> K_pin;  // what pinned K, when something did
  WheelMechanics mech;
  MotorModelFit fit;
  std::vector<std::string> warnings;
};

// J, tau_f (and b when the files have motor.viscous_friction_Nm_s_per_rad)
// from the parameter files; every log's chosen wheel; the fit. Throws
// boram::Error naming the file for unusable input.
MotorModelAnalysis analyse_motor_model(const std::vector<Log>& logs, const ParamSet& params,
                                       const MotorModelRequest& request);

// Both wheels (`boram fit motor --wheel both`, docs/drive-model.md "Two
// wheels"): the reference wheel is fitted over every requested drive
// structure, the other with the structure chosen for the reference (one
// L293D drives both). The reference is the wheel whose K the files' measured
// K is (provenance.back_emf.wheel), else the wheel that turned most in the
// first log. J and tau_f are the files' for both; a measured K pins the
// reference only.
struct WheelPairAnalysis {
  std::array<MotorModelAnalysis, 2> wheel;  // left, right
  std::size_t reference = 0;                // 0 left, 1 right
  // The mismatch, right relative to left: ratio - 1 of the torque per volt
  // and of the damping K^2/R, with standard deviations (the two fits'
  // relative ones in quadrature), and the dead bands' difference (right -
  // left; forward, backward) in duty.
  double torque_per_volt_mismatch = 0, torque_per_volt_mismatch_stddev = 0;
  double damping_mismatch = 0, damping_mismatch_stddev = 0;
  std::array<double, 2> dead_band_difference_duty{};
};
WheelPairAnalysis analyse_both_wheels(const std::vector<Log>& logs, const ParamSet& params,
                                      const MotorModelRequest& request);

// Whether the files hold both wheels' own K and R ([drive_model.left] and
// [drive_model.right], written by `boram fit motor --wheel both`).
bool has_per_wheel_drive(const ParamSet& params);

// The identified wheel the parameter files describe: the motor's K, R, J,
// tau_f, b, and the [drive_model] table (the paper's ideal drive without it).
// With `wheel` ("left" or "right") and both wheels' own tables
// ([drive_model.left], [drive_model.right]), that wheel's K, R and drops.
WheelModel wheel_model(const ParamSet& params, const std::string& wheel = "");

// The speed estimator's half window (docs/drive-model.md, "Validation"): the
// centred difference over +-50 ms, applied alike to the measured and the
// predicted angle. At 128 counts per turn one count over 100 ms is
// 0.49 rad/s, a few per cent of a step's speed.
inline constexpr double kValidationHalfWindow_s = 0.05;
// That window in rows of a log sampled every `period_s` (at least one).
int validation_half_window_rows(double period_s);

struct LogValidation {
  std::string path, wheel;
  MotorRun run;
  WheelTrace predicted;  // open loop from the first row
  std::vector<double> measured_speed_rad_s, predicted_speed_rad_s;
  SpeedComparison comparison;
  int half_window_rows = 0;
  // The residual the model itself would leave through this encoder
  // (core/validation.hpp), and the measured RMSE over it.
  QuantisationFloor floor;
  double rmse_over_floor = 0;
};

struct ValidationAnalysis {
  WheelModel model;
  std::string drive_description;
  std::vector<LogValidation> logs;
  SpeedComparison pooled;
  // Over every log: sqrt(sum n floor^2 / sum n), and the pooled RMSE over it.
  double pooled_floor_rmse_rad_s = 0;
  double pooled_rmse_over_floor = 0;
  // Whether the residual lies within kFloorTolerance of the floor: the model
  // explains the runs down to the encoder's quantisation.
  bool at_the_floor = false;
  std::vector<std::string> warnings;
};

// How far above the quantisation floor a right model's residual may lie:
// docs/drive-model.md, "Validation" (measured on right and wrong models).
inline constexpr double kFloorTolerance = 1.25;

// Simulates the model of `params` under each log's recorded duties, open loop
// from its first row, and compares the speeds.
ValidationAnalysis validate_model(const std::vector<Log>& logs, const ParamSet& params,
                                  const std::optional<std::string>& wheel);

}  // namespace boram::workflow
