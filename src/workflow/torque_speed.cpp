#include "workflow/torque_speed.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstdlib>

#include "core/constants.hpp"
#include "core/error.hpp"
#include "workflow/wheel.hpp"

namespace boram::workflow {
namespace {

std::vector<double> angles(const Log& log, const std::string& wheel) {
  const auto& counts = wheel_counts(log, wheel);
  std::vector<double> out;
  out.reserve(counts.size());
  double q = kTwoPi / log.encoder_cpr;
  for (auto c : counts) out.push_back(static_cast<double>(c) * q);
  return out;
}

std::string source_of(const Log& log, const std::string& wheel) {
  return fmt::format("{} ({} wheel)", log.path, wheel);
}

}  // namespace

RunDefaults run_defaults(const ParamSet* params) {
  RunDefaults d;
  if (params != nullptr) {
    d.supply_V = params->optional_number("drive.supply_V");
    d.pwm_hz = params->optional_number("drive.pwm_hz");
  }
  return d;
}

TorqueSpeedRun torque_speed_run(const Log& log, const std::string& wheel,
                                const RunDefaults& defaults) {
  if (log.experiment != "torque-speed") {
    throw Error(
        fmt::format("{}: experiment = {}, not a torque-speed log", log.path, log.experiment));
  }
  if (!(log.encoder_cpr > 0)) {
    throw Error(fmt::format("{}: encoder_cpr must be positive, got {}", log.path, log.encoder_cpr));
  }
  TorqueSpeedRun r;
  r.source = source_of(log, wheel);
  r.t_s = log.t_s;
  r.angle_rad = angles(log, wheel);
  r.duty = wheel == "left" ? log.duty_left : log.duty_right;
  if (r.duty.empty()) {
    throw Error(
        fmt::format("{}: no duty_{} column: the steps are found from the duty", log.path, wheel));
  }
  r.encoder_resolution_rad = kTwoPi / log.encoder_cpr;
  if (auto v = log.meta_number("supply_V")) {
    r.supply_V = *v;
  } else if (defaults.supply_V) {
    r.supply_V = *defaults.supply_V;
  } else {
    throw Error(
        fmt::format("{}: missing metadata 'supply_V' (the voltage at full duty), and no "
                    "drive.supply_V in the parameter files",
                    log.path));
  }
  if (auto f = log.meta_number("pwm_hz")) {
    r.pwm_hz = *f;
  } else if (defaults.pwm_hz) {
    r.pwm_hz = *defaults.pwm_hz;
  }
  auto mass = log.meta_number("load_mass_kg");
  auto radius = log.meta_number("pulley_radius_m");
  if (mass.has_value() != radius.has_value()) {
    throw Error(
        fmt::format("{}: a hanging load needs both load_mass_kg and pulley_radius_m in the "
                    "metadata",
                    log.path));
  }
  if (mass && *mass > 0) {
    r.load_mass_kg = *mass;
    r.pulley_radius_m = *radius;
    if (auto s = log.meta_number("load_torque_sign")) {
      if (*s != 1 && *s != -1) {
        throw Error(fmt::format("{}: load_torque_sign must be 1 or -1, got {}", log.path, *s));
      }
      r.load_torque_sign = *s;
    }
  }
  return r;
}

namespace {

// "FLAG or " when the command has the flag, else nothing.
std::string flag_or(const std::string& flag) { return flag.empty() ? "" : flag + " or "; }

}  // namespace

Mechanics resolve_mechanics(const MechanicsRequest& request, const ParamSet* params,
                            bool required) {
  Mechanics m;
  if (params != nullptr) {
    m.gravity_m_s2 =
        params->optional_number("environment.gravity_m_s2").value_or(Mechanics{}.gravity_m_s2);
  }
  if (request.inertia_kgm2) {
    m.inertia_kgm2 = *request.inertia_kgm2;
    if (!(m.inertia_kgm2 > 0) || !std::isfinite(m.inertia_kgm2)) {
      throw Error(
          request.inertia_flag.empty()
              ? fmt::format("the inertia J = {} kg m^2 must be positive", m.inertia_kgm2)
              : fmt::format("{} {}: must be positive", request.inertia_flag, m.inertia_kgm2));
    }
  } else if (params != nullptr && params->has("motor.inertia_kgm2")) {
    m.inertia_kgm2 = params->number("motor.inertia_kgm2");
    if (!(m.inertia_kgm2 > 0) || !std::isfinite(m.inertia_kgm2)) {
      throw Error(fmt::format("{}: motor.inertia_kgm2 = {}: the inertia J must be positive",
                              params->where("motor.inertia_kgm2"), m.inertia_kgm2));
    }
    m.inertia_kgm2_stddev = params->optional_number("motor.inertia_kgm2_stddev").value_or(0);
  } else if (required) {
    throw Error(
        fmt::format("missing J: give {}a parameter file with "
                    "motor.inertia_kgm2 (e.g. from boram fit drop-weight){}",
                    flag_or(request.inertia_flag),
                    params != nullptr ? " (not in " + params->files() + ")" : ""));
  }
  if (request.friction_torque_Nm) {
    m.friction_torque_Nm = *request.friction_torque_Nm;
    if (!(m.friction_torque_Nm >= 0) || !std::isfinite(m.friction_torque_Nm)) {
      throw Error(request.friction_flag.empty()
                      ? fmt::format("the friction torque tau_f = {} N m must not be negative",
                                    m.friction_torque_Nm)
                      : fmt::format("{} {}: must not be negative", request.friction_flag,
                                    m.friction_torque_Nm));
    }
  } else if (params != nullptr && params->has("motor.friction_torque_Nm")) {
    m.friction_torque_Nm = params->number("motor.friction_torque_Nm");
    if (!(m.friction_torque_Nm >= 0) || !std::isfinite(m.friction_torque_Nm)) {
      throw Error(fmt::format(
          "{}: motor.friction_torque_Nm = {}: the friction torque tau_f must not be negative",
          params->where("motor.friction_torque_Nm"), m.friction_torque_Nm));
    }
    m.friction_torque_Nm_stddev =
        params->optional_number("motor.friction_torque_Nm_stddev").value_or(0);
  } else if (required) {
    throw Error(
        fmt::format("missing tau_f: give {}a parameter file with "
                    "motor.friction_torque_Nm (e.g. from boram fit drop-weight){}",
                    flag_or(request.friction_flag),
                    params != nullptr ? " (not in " + params->files() + ")" : ""));
  }
  return m;
}

TorqueSpeedAnalysis analyse_torque_speed(const std::vector<Log>& logs,
                                         const std::optional<std::string>& wheel,
                                         const ParamSet* params, const Mechanics& mech) {
  const RunDefaults defaults = run_defaults(params);
  TorqueSpeedAnalysis a;
  for (const Log& log : logs)
    a.runs.push_back(torque_speed_run(log, choose_wheel(log, wheel), defaults));
  for (const TorqueSpeedRun& run : a.runs) {
    TorqueSpeedFit fit = fit_torque_speed(run, mech);
    a.warnings.insert(a.warnings.end(), fit.warnings.begin(), fit.warnings.end());
    a.curves.insert(a.curves.end(), fit.curves.begin(), fit.curves.end());
    a.dead_band_steps.insert(a.dead_band_steps.end(), fit.dead_band_steps.begin(),
                             fit.dead_band_steps.end());
  }
  return a;
}

}  // namespace boram::workflow
