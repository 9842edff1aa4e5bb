#include "workflow/swing.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "core/plant.hpp"
#include "onboard/boram_kalman.h"
#include "workflow/imu_scale.hpp"

namespace boram::workflow {
namespace {
// Gyro counts this close to 0 or 1023 are taken as clipped.
constexpr double kGyroRailCounts = 2;
}  // namespace

SwingRun swing_run(const Log& log) {
  if (log.experiment != "swing") {
    throw Error(
        fmt::format("{}: experiment = '{}', not swing (docs/swing.md)", log.path, log.experiment));
  }
  SwingRun r;
  r.name = log.path;
  r.t_s = log.t_s;
  const double q = 2 * kPi / log.encoder_cpr;
  r.encoder_quantum_rad = q;
  // Clamped wheels: each encoder counts -(theta - theta_0) cpr / 2 pi.
  for (std::int64_t c : log.enc_left) r.enc_left_rad.push_back(-static_cast<double>(c) * q);
  for (std::int64_t c : log.enc_right) r.enc_right_rad.push_back(-static_cast<double>(c) * q);
  const ImuScale imu = imu_scale(log);
  if (!log.gyro.empty() && imu.mpu6050) {
    // An MPU-6050's GYRO_ZOUT (docs/formats.md, "IMU"): theta_dot = -gyro_z.
    const double rad_s_per_lsb = kPi / 180 / imu.gyro_lsb_per_deg_s;
    for (double c : log.gyro) r.gyro_rad_s.push_back(-c * rad_s_per_lsb);
    r.gyro_quantum_rad_s = rad_s_per_lsb;
  } else if (!log.gyro.empty()) {
    for (double c : log.gyro) {
      // At the converter's rails the rate is clipped: not a measurement.
      r.gyro_rad_s.push_back(
          c <= kGyroRailCounts || c >= BK_ADC_COUNTS - 1 - kGyroRailCounts
              ? std::nan("")
              : bk_gyro_rad_s(static_cast<float>(c), static_cast<float>(BK_NOMINAL_ZERO_COUNTS)));
    }
    r.gyro_quantum_rad_s = static_cast<double>(BK_GYRO_RAD_S_PER_COUNT);
  }
  r.added_mass_kg = log.required_meta_number("added_mass_kg");
  r.added_mass_distance_m = log.required_meta_number("added_mass_distance_m");
  for (const char* key : {"added_mass_kg", "added_mass_distance_m"}) {
    if (log.required_meta_number(key) < 0) {
      throw Error(fmt::format("{}: metadata '{}' must not be negative", log.path, key));
    }
  }
  if ((r.added_mass_kg > 0) != (r.added_mass_distance_m > 0)) {
    throw Error(fmt::format(
        "{}: added_mass_kg = {} with added_mass_distance_m = {}: both positive, or both 0 for "
        "the plain body",
        log.path, r.added_mass_kg, r.added_mass_distance_m));
  }
  return r;
}

SwingBody swing_body(const ParamSet& params) {
  RobotParams p;
  p.body_mass_kg = params.number("body.mass_kg");
  p.motor_inertia_kgm2 = params.number("motor.inertia_kgm2");
  p.wheel_mass_kg = params.number("wheel.mass_kg");
  p.wheel_radius_m = params.number("wheel.radius_m");
  p.wheel_inertia_kgm2 = params.optional_number("wheel.inertia_kgm2").value_or(-1);
  SwingBody b;
  b.body_mass_kg = p.body_mass_kg;
  b.drive_inertia_kgm2 = swing_drive_inertia_kgm2(p);
  // Both drives' 2 (J - J_w), J_w the wheel's own (m r^2 / 2 unless the file
  // gives wheel.inertia_kgm2).
  if (b.drive_inertia_kgm2 > 0) {
    b.drive_inertia_kgm2_stddev =
        2 * params.optional_number("motor.inertia_kgm2_stddev").value_or(0);
  }
  b.gravity_m_s2 = gravity_m_s2(params);
  b.cg_distance_m = params.optional_number("body.cg_distance_m");
  return b;
}

SwingAnalysis analyse_swing(const std::vector<Log>& logs, const ParamSet& params) {
  std::vector<SwingRun> runs;
  for (const Log& log : logs) runs.push_back(swing_run(log));
  const SwingBody body = swing_body(params);
  SwingAnalysis a;
  a.fit = fit_swing(runs, body);
  a.period = swing_period_estimate(runs, body);
  a.warnings = a.fit.warnings;
  for (const SwingRun& r : runs) {
    const auto clipped = std::count_if(r.gyro_rad_s.begin(), r.gyro_rad_s.end(),
                                       [](double v) { return std::isnan(v); });
    if (clipped > 0) {
      a.warnings.push_back(fmt::format(
          "{}: the gyro sat at its converter's rail on {} samples (a rate beyond its range); "
          "the fit leaves them out. A smaller deflection keeps the peak rate, sqrt(2 M g l "
          "(1 - cos A) / I_axle), within the gyro's range (docs/swing.md)",
          r.name, clipped));
    }
  }
  return a;
}

}  // namespace boram::workflow
