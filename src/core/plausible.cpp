#include "core/plausible.hpp"

#include <fmt/format.h>

#include <cmath>

namespace boram {
namespace {

constexpr bool kExclusive = true;
constexpr bool kWhole = true;

// The paper's robot (0.462 kg body, 41 mm wheels, a 9 V Lego drive) sits well
// inside every range; so does a person-carrying two-wheeler (100 kg, 0.25 m
// wheels, 48 V hub motors). Keep docs/formats.md's table in step.
constexpr PlausibleRange kRanges[] = {
    // The robot (parameter files, docs/formats.md).
    {"body.mass_kg", "a body mass", "kg", 0, 200, kExclusive},
    {"body.inertia_kgm2", "a body inertia", "kg m^2", 0, 100, kExclusive},
    {"body.cg_distance_m", "a centre-of-gravity distance", "m", 0, 3, kExclusive},
    {"wheel.mass_kg", "a wheel mass", "kg", 0, 50, kExclusive},
    {"wheel.radius_m", "a wheel radius", "m", 0, 1, kExclusive},
    {"motor.torque_constant_Nm_per_A", "a torque constant", "N m/A", 0, 50, kExclusive},
    {"motor.measured_torque_constant_Nm_per_A", "a torque constant", "N m/A", 0, 50, kExclusive},
    {"motor.resistance_ohm", "a motor resistance", "ohm", 0, 10000, kExclusive},
    {"motor.inertia_kgm2", "an actuator inertia", "kg m^2", 0, 10, kExclusive},
    {"motor.friction_torque_Nm", "a friction torque", "N m", 0, 5},
    {"motor.viscous_friction_Nm_s_per_rad", "a viscous friction", "N m s/rad", 0, 10},
    {"drive.supply_V", "a supply voltage", "V", 0, 100, kExclusive},
    {"drive.pwm_hz", "a PWM frequency", "Hz", 1, 1e6, false, kWhole},
    {"sensors.encoder_cpr", "an encoder resolution", "counts/rev", 1, 1e6, false, kWhole},
    {"simulation.encoder_cpr", "an encoder resolution", "counts/rev", 1, 1e6, false, kWhole},
    // The IMU on the board's 5 V ADC (data-sheet values for the header).
    {"sensors.accel_sensitivity_V_per_g", "an accelerometer sensitivity", "V/g", 0.01, 10},
    {"sensors.accel_zero_V", "an accelerometer zero", "V", 0, 5, kExclusive},
    {"sensors.gyro_sensitivity_V_per_deg_s", "a gyro sensitivity", "V/(deg/s)", 1e-4, 1},
    {"sensors.gyro_null_V", "a gyro null", "V", 0, 5, kExclusive},
    {"sensors.motor_left_polarity", "a motor polarity", "", -1, 1, false, kWhole},
    {"sensors.motor_right_polarity", "a motor polarity", "", -1, 1, false, kWhole},
    {"environment.gravity_m_s2", "a gravity", "m/s^2", 0, 30, kExclusive},
    {"kalman.q_angle_rad2_per_s", "a process noise density", "rad^2/s", 0, 1e3, kExclusive},
    {"kalman.q_gyro_rad2_per_s3", "a process noise density", "rad^2/s^3", 0, 1e3, kExclusive},
    {"kalman.r_angle_rad2", "a measurement variance", "rad^2", 0, 1e3, kExclusive},
    // A drop-weight or loaded torque-speed run (log metadata, --mass-kg,
    // --pulley-radius-m).
    {"load.mass_kg", "a hanging weight's mass", "kg", 0, 50, kExclusive},
    {"load.pulley_radius_m", "a pulley radius", "m", 0, 1, kExclusive},
    {"load.drop_m", "a drop height", "m", 0, 10, kExclusive},
    {"drive.diode_drop_V", "a diode drop", "V", 0, 5},
    // The IMU (10-bit ADC counts).
    {"imu.zero_counts", "an ADC zero", "counts", 0, 1023},
    // Controller design and simulation.
    {"lqr.ts_s", "a controller sample period", "s", 1e-4, 1},
    {"lqr.q", "a state weight", "", 0, 1e12},
    {"lqr.r", "an input weight", "1/V^2", 0, 1e12, kExclusive},
    {"lqr.q_integral", "an integral weight", "1/(m^2 s^2)", 0, 1e12, kExclusive},
    {"lqr.latency_s", "an actuation delay", "s", 0, 1},
    {"simulate.gain_scale", "a gain scale", "", 0, 100},
    {"robustness.samples", "a number of samples", "samples", 0, 100000, false, kWhole},
    // Experiments and captures.
    {"experiment.duration_s", "an experiment duration", "s", 0, 3600, kExclusive},
    {"capture.baud", "a baud rate", "baud", 300, 4e6, false, kWhole},
    {"capture.handshake_timeout_s", "a handshake timeout", "s", 0, 600, kExclusive},
};

// A bound as a person would write it: 0.0001, 200, 4000000, 1e+12.
std::string bound(double v) {
  const double a = std::abs(v);
  if (a == 0 || (a >= 1e-4 && a < 1e7)) return fmt::format("{}", v);
  return fmt::format("{:g}", v);
}

std::string with_unit(double v, std::string_view unit) {
  return unit.empty() ? bound(v) : fmt::format("{} {}", bound(v), unit);
}

}  // namespace

const PlausibleRange* plausible_range(std::string_view quantity) {
  for (const PlausibleRange& r : kRanges) {
    if (r.quantity == quantity) return &r;
  }
  return nullptr;
}

std::optional<std::string> implausible(const PlausibleRange& r, double value) {
  const bool below = r.min_exclusive ? !(value > r.min) : !(value >= r.min);
  if (!std::isfinite(value) || below || value > r.max) {
    if (r.min_exclusive && r.min == 0) {
      return fmt::format("must be above 0 and at most {} ({})", with_unit(r.max, r.unit), r.what);
    }
    return fmt::format("must be between {} and {} ({})", with_unit(r.min, r.unit),
                       with_unit(r.max, r.unit), r.what);
  }
  if (r.integer && value != std::floor(value)) {
    return fmt::format("must be a whole number ({}, in {})", r.what, r.unit);
  }
  return std::nullopt;
}

std::optional<std::string> implausible(std::string_view quantity, double value) {
  const PlausibleRange* r = plausible_range(quantity);
  if (r == nullptr) return std::nullopt;
  return implausible(*r, value);
}

}  // namespace boram
