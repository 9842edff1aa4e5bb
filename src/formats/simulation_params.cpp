#include "formats/simulation_params.hpp"

#include <fmt/format.h>

#include <cmath>

#include "core/error.hpp"
#include "onboard/boram_wiring.h"

namespace boram {

SimulationParams simulation_params(const ParamSet& p) {
  SimulationParams s;
  auto number = [&p](const char* key, double& out) {
    if (auto v = p.optional_number(key)) out = *v;
  };
  auto bad = [&p](const char* key, const std::string& value, const char* why) {
    return Error(fmt::format("{}: key '{}' = {}: {}", p.where(key), key, value, why));
  };
  number("simulation.step_s", s.step_s);
  if (s.step_s > 0.01) {
    throw bad("simulation.step_s", fmt::format("{}", s.step_s), "must be at most 0.01 s");
  }
  if (auto v = p.optional_bool("simulation.pwm_switching")) s.drive.switching = *v;
  if (auto v = p.optional_string("simulation.pwm_decay")) {
    if (*v != "fast" && *v != "slow") {
      throw bad("simulation.pwm_decay", "\"" + *v + "\"", "must be \"fast\" or \"slow\"");
    }
    s.drive.slow_decay = *v == "slow";
  }
  if (auto v = p.optional_string("simulation.driver")) {
    // The wirings' names (src/onboard/boram_wiring.h): the driver each drives.
    if (*v != BORAM_L293D_NAME && *v != BORAM_TB6612_NAME) {
      throw bad("simulation.driver", "\"" + *v + "\"",
                "must be \"" BORAM_L293D_NAME "\" or \"" BORAM_TB6612_NAME "\"");
    }
    s.drive.chip = *v == BORAM_TB6612_NAME ? BridgeChip::kTb6612 : BridgeChip::kL293d;
  }
  if (auto v = p.optional_string("simulation.brake")) {
    if (*v != "short" && *v != "sink-diode") {
      throw bad("simulation.brake", "\"" + *v + "\"", "must be \"short\" or \"sink-diode\"");
    }
    s.drive.sink_diode_brake = *v == "sink-diode";
  }
  if (s.drive.chip == BridgeChip::kTb6612) {
    // Its PWM-low is a short brake: slow decay is what the chip does.
    if (p.optional_string("simulation.pwm_decay").value_or("slow") != "slow") {
      throw bad("simulation.pwm_decay", "\"fast\"",
                "the TB6612FNG (simulation.driver) decays slowly, through its short brake");
    }
    s.drive.slow_decay = true;
    s.drive.on_resistance_ohm = 0.5;  // data sheet: upper + lower, typical
  }
  number("simulation.driver_on_resistance_ohm", s.drive.on_resistance_ohm);
  number("simulation.inductance_H", s.drive.inductance_H);
  number("simulation.driver_drop_V", s.drive.driver_drop_V);
  number("simulation.diode_drop_V", s.drive.diode_drop_V);
  number("simulation.driver_drop_asymmetry_V", s.drive.drop_asymmetry_V);
  // One wheel's own motor and driver channel (core/plant.hpp WheelDifference).
  for (std::size_t i = 0; i < 2; ++i) {
    const std::string w = i == 0 ? "simulation.left." : "simulation.right.";
    WheelDifference& d = s.wheel[i];
    d.torque_constant_Nm_per_A = p.optional_number(w + "torque_constant_Nm_per_A");
    d.resistance_ohm = p.optional_number(w + "resistance_ohm");
    d.driver_drop_V = p.optional_number(w + "driver_drop_V");
    d.diode_drop_V = p.optional_number(w + "diode_drop_V");
    d.drop_asymmetry_V = p.optional_number(w + "driver_drop_asymmetry_V");
  }
  // Each direction's drop, driver_drop_V +- driver_drop_asymmetry_V / 2.
  if (s.drive.driver_drop_V - std::abs(s.drive.drop_asymmetry_V) / 2 < 0) {
    const std::string why = fmt::format(
        "leaves one direction's drop below zero (driver_drop_V = {} V; each "
        "direction drops driver_drop_V +- driver_drop_asymmetry_V / 2)",
        s.drive.driver_drop_V);
    throw bad("simulation.driver_drop_asymmetry_V", fmt::format("{}", s.drive.drop_asymmetry_V),
              why.c_str());
  }
  number("simulation.battery_resistance_ohm", s.drive.battery_resistance_ohm);
  number("simulation.driver_drop_ohm", s.drive.driver_drop_ohm);
  number("simulation.viscous_friction_Nm_s_per_rad", s.drive.viscous_friction_Nm_s_per_rad);
  number("simulation.breakaway_friction_ratio", s.drive.breakaway_friction_ratio);
  if (s.drive.breakaway_friction_ratio < 1) {
    throw bad("simulation.breakaway_friction_ratio",
              fmt::format("{}", s.drive.breakaway_friction_ratio),
              "must be at least 1 (the friction to start over the friction to keep turning; 1: "
              "none)");
  }
  number("simulation.stribeck_speed_rad_s", s.drive.stribeck_speed_rad_s);
  number("simulation.gear_efficiency", s.gear_efficiency);
  if (s.gear_efficiency > 1) {
    throw bad("simulation.gear_efficiency", fmt::format("{}", s.gear_efficiency),
              "must be in (0, 1] (1: a lossless gear train)");
  }
  number("simulation.voltage_limit_V", s.drive.voltage_limit_V);
  number("simulation.friction_smoothing_rad_s", s.drive.friction_smoothing_rad_s);
  // The simulated encoder: simulation.encoder_cpr, else the robot's own
  // sensors.encoder_cpr (what `boram capture --params` records), else 128.
  for (const char* key : {"simulation.encoder_cpr", "sensors.encoder_cpr"}) {
    auto v = p.optional_number(key);
    if (!v) continue;
    if (*v != std::floor(*v) || *v > 1e7) {
      throw bad(key, fmt::format("{}", *v), "must be a whole number");
    }
    s.sensors.encoder_cpr = static_cast<int>(*v);
    break;
  }
  number("simulation.encoder_phase", s.sensors.encoder_phase);
  if (s.sensors.encoder_phase >= 1) {
    throw bad("simulation.encoder_phase", fmt::format("{}", s.sensors.encoder_phase),
              "must be in [0, 1) (a fraction of a count)");
  }
  number("simulation.adc_reference_V", s.sensors.adc_reference_V);
  number("simulation.accel_sensitivity_V_per_g", s.sensors.accel_sensitivity_V_per_g);
  number("simulation.accel_zero_V", s.sensors.accel_zero_V);
  number("simulation.accel_noise_V", s.sensors.accel_noise_V);
  if (auto v = p.optional_number("simulation.gyro_sensitivity_V_per_deg_s")) {
    s.sensors.gyro_sensitivity_V_per_rad_s = *v * 180 / kPi;
  }
  number("simulation.gyro_null_V", s.sensors.gyro_null_V);
  number("simulation.gyro_noise_V", s.sensors.gyro_noise_V);
  number("simulation.gyro_bias_rad_s", s.sensors.gyro_bias_rad_s);
  number("simulation.gyro_bias_drift_rad_s_per_sqrt_s", s.sensors.gyro_bias_drift_rad_s_per_sqrt_s);
  number("simulation.imu_height_m", s.sensors.imu_height_m);
  number("simulation.imu_tilt_rad", s.sensors.imu_tilt_rad);
  number("simulation.accel_bandwidth_hz", s.sensors.accel_bandwidth_hz);
  number("simulation.sample_jitter_s", s.sensors.sample_jitter_s);
  number("simulation.emf_bias_V", s.sensors.emf_bias_V);
  number("simulation.emf_filter_tau_s", s.sensors.emf_filter_tau_s);
  number("simulation.emf_noise_V", s.sensors.emf_noise_V);
  // The gear trains' free play (core/plant.hpp; the plant refuses 0.2 rad and
  // more too, but here the error can name the file and line).
  number("simulation.backlash_rad", s.backlash_rad);
  if (s.backlash_rad >= 0.2) {
    throw bad("simulation.backlash_rad", fmt::format("{}", s.backlash_rad),
              "must be below 0.2 rad (a gear train's free play: Lego's is 1-2 degrees)");
  }
  number("simulation.backlash_damping_ratio", s.backlash_damping_ratio);
  for (std::size_t m = 0; m < 2; ++m) {
    const char* key = m == 0 ? "simulation.motor_left_polarity" : "simulation.motor_right_polarity";
    if (auto v = p.optional_number(key)) {
      if (*v != 1 && *v != -1) throw bad(key, fmt::format("{}", *v), "must be 1 or -1");
      s.motor_polarity[m] = static_cast<int>(*v);
    }
  }
  return s;
}

}  // namespace boram
