// What `boram fit torque-speed`, `boram fit joint` and `boram compare-pwm`
// share: their flags, bound to the workflow's requests (workflow/torque_speed.hpp),
// and the curves as JSON and as a table.
#pragma once

#include <CLI/CLI.hpp>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/torque_speed.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "workflow/torque_speed.hpp"

namespace boram::cli {

struct MotorFitOptions {
  std::vector<std::string> logs;
  std::vector<std::string> params;
  double inertia_kgm2 = 0;
  double friction_Nm = 0;
  CLI::Option* inertia_flag = nullptr;
  CLI::Option* friction_flag = nullptr;
  std::string wheel;  // empty: the wheel that turned the most
  bool json = false;
  std::string write_params;
  std::string plot;  // --plot FILE (bound by the commands that draw a figure)
};

// Binds PARAMS, --params, --inertia-kgm2, --friction-Nm, --wheel, --json.
void bind_motor_fit_flags(CLI::App& sub, MotorFitOptions& o, bool for_joint);

// The parameter files, loaded (warnings printed), or nullopt when none.
std::optional<ParamSet> load_params(const MotorFitOptions& o);

// --inertia-kgm2 and --friction-Nm as the workflow's request (unset when
// not given).
workflow::MechanicsRequest mechanics_request(const MotorFitOptions& o);

// --wheel (nullopt when not given: the workflow chooses).
std::optional<std::string> wheel_request(const MotorFitOptions& o);

// The logs, read.
// Reads each log, and warns (stderr) where its supply_V or encoder_cpr
// disagrees with the parameter files.
std::vector<Log> read_logs(const std::vector<std::string>& paths, const ParamSet* params);

// A frequency as JSON: an integer when it is one (31370, not 31370.0).
nlohmann::json hz_json(double hz);
nlohmann::json curve_json(const TorqueSpeedCurve& c);
// A step inside the dead band: {"log", "pwm_hz", "duty", "voltage_V",
// "start_s", "duration_s", "moved_counts"}.
nlohmann::json dead_band_json(const DeadBandStep& b);
// One line per step inside the dead band (nothing when there is none).
void print_dead_band_steps(const std::vector<DeadBandStep>& steps, const Mechanics& mech);
void print_curve_table(const std::vector<TorqueSpeedCurve>& curves,
                       std::optional<std::size_t> reference);

}  // namespace boram::cli
