// What `boram fit torque-speed`, `boram fit joint` and `boram compare-pwm`
// share: J and tau_f from flags or parameter files, logs to runs, and the
// curves as JSON and as a table.
#pragma once

#include <CLI/CLI.hpp>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/torque_speed.hpp"
#include "io/params.hpp"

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

// J and tau_f: the flags override the parameter files; boram::Error naming
// what is missing when `required`.
Mechanics resolve_mechanics(const MotorFitOptions& o, const ParamSet* params, bool required);

// Each torque-speed log's run (the chosen wheel).
std::vector<TorqueSpeedRun> torque_speed_runs(const MotorFitOptions& o, const ParamSet* params);

// A frequency as JSON: an integer when it is one (31370, not 31370.0).
nlohmann::json hz_json(double hz);
nlohmann::json curve_json(const TorqueSpeedCurve& c);
void print_curve_table(const std::vector<TorqueSpeedCurve>& curves,
                       std::optional<std::size_t> reference);

}  // namespace boram::cli
