#include "io/motor_runs.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstdlib>

#include "core/error.hpp"

namespace boram {
namespace {

constexpr double kTwoPi = 6.283185307179586;

double travel(const std::vector<std::int64_t>& counts) {
  double sum = 0;
  for (std::size_t i = 1; i < counts.size(); ++i) {
    sum += static_cast<double>(std::llabs(counts[i] - counts[i - 1]));
  }
  return sum;
}

std::vector<double> angles(const Log& log, const std::string& wheel) {
  const auto& counts = wheel == "left" ? log.enc_left : log.enc_right;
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

std::string choose_wheel(const Log& log, const std::optional<std::string>& wheel) {
  if (wheel) {
    if (*wheel != "left" && *wheel != "right") {
      throw Error(fmt::format("--wheel {}: expected left or right", *wheel));
    }
    if ((*wheel == "left" ? log.enc_left : log.enc_right).empty()) {
      throw Error(fmt::format("{}: no enc_{} column for --wheel {}", log.path, *wheel, *wheel));
    }
    return *wheel;
  }
  if (log.enc_right.empty()) return "left";
  if (log.enc_left.empty()) return "right";
  return travel(log.enc_right) > travel(log.enc_left) ? "right" : "left";
}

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

DropWeightRun drop_weight_run(const Log& log, const std::string& wheel,
                              std::optional<double> mass_kg,
                              std::optional<double> pulley_radius_m) {
  if (log.experiment != "drop-weight") {
    throw Error(
        fmt::format("{}: experiment = {}, not a drop-weight log", log.path, log.experiment));
  }
  DropWeightRun r;
  r.source = source_of(log, wheel);
  r.t_s = log.t_s;
  r.counts = wheel == "left" ? log.enc_left : log.enc_right;
  r.encoder_cpr = log.encoder_cpr;
  auto mass = mass_kg ? mass_kg : log.meta_number("load_mass_kg");
  auto radius = pulley_radius_m ? pulley_radius_m : log.meta_number("pulley_radius_m");
  if (!mass) {
    throw Error(fmt::format("{}: missing metadata 'load_mass_kg' (or --mass-kg)", log.path));
  }
  if (!radius) {
    throw Error(
        fmt::format("{}: missing metadata 'pulley_radius_m' (or --pulley-radius-m)", log.path));
  }
  if (!(*mass > 0) || !(*radius > 0)) {
    throw Error(fmt::format("{}: the weight ({} kg) and the pulley radius ({} m) must be positive",
                            log.path, *mass, *radius));
  }
  r.load_mass_kg = *mass;
  r.pulley_radius_m = *radius;
  return r;
}

}  // namespace boram
