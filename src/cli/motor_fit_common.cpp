#include "cli/motor_fit_common.hpp"

#include <fmt/format.h>

#include <cmath>

#include "cli/command.hpp"
#include "cli/paths.hpp"
#include "cli/ranges.hpp"
#include "core/error.hpp"
#include "formats/log.hpp"
#include "formats/setup_metadata.hpp"

namespace boram::cli {

void bind_motor_fit_flags(CLI::App& sub, MotorFitOptions& o, bool for_joint) {
  reads_files(
      sub.add_option(
             "--params", o.params,
             "Parameter files (TOML), later ones override earlier ones: J "
             "(motor.inertia_kgm2), tau_f (motor.friction_torque_Nm), and the supply voltage "
             "and PWM frequency (drive.*) for logs whose metadata lacks them")
          ->expected(1, -1));
  o.inertia_flag =
      sub.add_option(
             "--inertia-kgm2", o.inertia_kgm2,
             for_joint
                 ? "Starting J in kg m^2 (default: from the drop-weight log, eqs. 23-25)"
                 : "J, the actuator's inertia in kg m^2 (default: motor.inertia_kgm2 of --params)")
          ->check(plausible("motor.inertia_kgm2"));
  o.friction_flag =
      sub.add_option(
             "--friction-Nm", o.friction_Nm,
             for_joint
                 ? "Starting tau_f in N m (default: from the drop-weight log, eqs. 23-25)"
                 : "tau_f, the constant friction torque in N m (default: motor.friction_torque_Nm "
                   "of --params)")
          ->check(plausible("motor.friction_torque_Nm"));
  sub.add_option("--wheel", o.wheel,
                 "Wheel whose encoder and duty to fit: left or right (default: the one that "
                 "turned the most)")
      ->check(CLI::IsMember({"left", "right"}));
  sub.add_flag("--json", o.json, "Print one JSON object on stdout");
}

std::optional<ParamSet> load_params(const MotorFitOptions& o) {
  if (o.params.empty()) return std::nullopt;
  ParamSet p = ParamSet::load(o.params);
  print_warnings(p.warnings());
  return p;
}

workflow::MechanicsRequest mechanics_request(const MotorFitOptions& o) {
  workflow::MechanicsRequest r;
  if (o.inertia_flag != nullptr) r.inertia_flag = "--inertia-kgm2";
  if (o.friction_flag != nullptr) r.friction_flag = "--friction-Nm";
  if (o.inertia_flag != nullptr && o.inertia_flag->count() > 0) r.inertia_kgm2 = o.inertia_kgm2;
  if (o.friction_flag != nullptr && o.friction_flag->count() > 0) {
    r.friction_torque_Nm = o.friction_Nm;
  }
  return r;
}

std::optional<std::string> wheel_request(const MotorFitOptions& o) {
  if (o.wheel.empty()) return std::nullopt;
  return o.wheel;
}

std::vector<Log> read_logs(const std::vector<std::string>& paths, const ParamSet* params) {
  std::vector<Log> logs = read_input_logs(paths);
  // The log's supply_V and encoder_cpr record the run: a parameter file
  // that says otherwise warns, naming both (stderr; --json stays clean).
  for (const Log& log : logs) print_warnings(log_setup_disagreements(log, params, true));
  return logs;
}

nlohmann::json hz_json(double hz) {
  if (std::abs(hz) < 1e15 && hz == std::round(hz)) return static_cast<long long>(hz);
  return hz;
}

nlohmann::json curve_json(const TorqueSpeedCurve& c) {
  nlohmann::json j;
  j["log"] = c.source;
  if (c.pwm_hz > 0) {
    j["pwm_hz"] = hz_json(c.pwm_hz);
  } else {
    j["pwm_hz"] = nullptr;
  }
  j["duty"] = c.duty;
  j["voltage_V"] = c.voltage_V;
  j["slope_Nm_s_per_rad"] = c.slope_Nm_s_per_rad;
  j["slope_Nm_s_per_rad_stddev"] = c.slope_Nm_s_per_rad_stddev;
  j["intercept_Nm"] = c.intercept_Nm;
  j["intercept_Nm_stddev"] = c.intercept_Nm_stddev;
  j["K_Nm_per_A"] = c.K_Nm_per_A;
  j["K_Nm_per_A_stddev"] = c.K_Nm_per_A_stddev;
  j["R_ohm"] = c.R_ohm;
  j["R_ohm_stddev"] = c.R_ohm_stddev;
  j["time_constant_s"] = c.time_constant_s;
  j["time_constant_s_stddev"] = c.time_constant_s_stddev;
  j["final_speed_rad_s"] = c.final_speed_rad_s;
  j["final_speed_rad_s_stddev"] = c.final_speed_rad_s_stddev;
  j["rmse_rad"] = c.rmse_rad;
  j["start_s"] = c.start_s;
  j["duration_s"] = c.duration_s;
  j["start_offset_s"] = c.start_offset_s;
  j["samples"] = c.samples;
  return j;
}

nlohmann::json dead_band_json(const DeadBandStep& b) {
  nlohmann::json j;
  j["log"] = b.source;
  if (b.pwm_hz > 0) {
    j["pwm_hz"] = hz_json(b.pwm_hz);
  } else {
    j["pwm_hz"] = nullptr;
  }
  j["duty"] = b.duty;
  j["voltage_V"] = b.voltage_V;
  j["start_s"] = b.start_s;
  j["duration_s"] = b.duration_s;
  j["moved_counts"] = b.moved_counts;
  return j;
}

void print_dead_band_steps(const std::vector<DeadBandStep>& steps, const Mechanics& mech) {
  for (const DeadBandStep& b : steps) {
    fmt::print(
        "{}: inside the dead band ({:.0f} encoder counts in {:.3f} s): the drive's torque at "
        "rest is at most tau_f = {:.4g} N m there; kept as evidence, not a curve\n",
        b.name, b.moved_counts, b.duration_s, mech.friction_torque_Nm);
  }
}

void print_curve_table(const std::vector<TorqueSpeedCurve>& curves,
                       std::optional<std::size_t> reference) {
  fmt::print("{:>8} {:>7} {:>7} {:>20} {:>18} {:>17} {:>16} {:>8} {:>9}  {}\n", "PWM [Hz]", "duty",
             "v [V]", "slope [N m s/rad]", "intercept [N m]", "K [N m/A]", "R [ohm]", "T [s]",
             "rms [rad]", "log");
  for (std::size_t i = 0; i < curves.size(); ++i) {
    const TorqueSpeedCurve& c = curves[i];
    fmt::print(
        "{:>8} {:>7.3f} {:>7.3f} {:>11.4e}+-{:<7.1e} {:>9.4e}+-{:<7.1e} {:>8.4f}+-{:<7.1e} "
        "{:>7.2f}+-{:<6.2g} {:>8.4f} {:>9.2e}  {}{}\n",
        c.pwm_hz > 0 ? fmt::format("{:g}", c.pwm_hz) : "?", c.duty, c.voltage_V,
        c.slope_Nm_s_per_rad, c.slope_Nm_s_per_rad_stddev, c.intercept_Nm, c.intercept_Nm_stddev,
        c.K_Nm_per_A, c.K_Nm_per_A_stddev, c.R_ohm, c.R_ohm_stddev, c.time_constant_s, c.rmse_rad,
        c.source, reference && *reference == i ? "  <- reference" : "");
  }
}

}  // namespace boram::cli
