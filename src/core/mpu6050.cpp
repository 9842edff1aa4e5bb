#include "core/mpu6050.hpp"

#include <algorithm>
#include <cmath>

#include "onboard/boram_kalman.h"
#include "onboard/boram_mpu6050_setup.h"

namespace boram {

MpuMotion mpu6050_motion(const SensorReading& r) {
  MpuMotion m;
  m.accel_g = {r.accel_x_g, r.accel_y_g, 0};
  m.gyro_rad_s = {0, 0, -r.body_rate_rad_s};
  return m;
}

MpuNoise mpu6050_noise(const SensorModel& sensors, const SensorReading& r) {
  MpuNoise noise;
  noise.accel_noise_g = sensors.accel_noise_V / sensors.accel_sensitivity_V_per_g;
  noise.gyro_noise_rad_s = sensors.gyro_noise_V / sensors.gyro_sensitivity_V_per_rad_s;
  noise.gyro_bias_rad_s = {0, 0, -r.gyro_bias_rad_s};
  return noise;
}

std::array<std::int16_t, 6> mpu6050_sample(const MpuMotion& m, const MpuNoise& noise,
                                           double accel_lsb_per_g, double gyro_lsb_per_rad_s,
                                           std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  auto lsb = [](double value) {
    return static_cast<std::int16_t>(std::clamp(std::round(value), -32768.0, 32767.0));
  };
  std::array<std::int16_t, 6> out{};
  for (std::size_t i = 0; i < 3; ++i) {
    const double a = m.accel_g[i] + (noise.accel_noise_g > 0 ? noise.accel_noise_g * n(rng) : 0);
    out[i] = lsb(a * accel_lsb_per_g);
    const double w = m.gyro_rad_s[i] + noise.gyro_bias_rad_s[i] +
                     (noise.gyro_noise_rad_s > 0 ? noise.gyro_noise_rad_s * n(rng) : 0);
    out[3 + i] = lsb(w * gyro_lsb_per_rad_s);
  }
  return out;
}

double mpu6050_build_accel_lsb_per_g() { return bk_mpu6050_accel_lsb_per_g(BM_ACCEL_AFS_SEL); }
double mpu6050_build_gyro_lsb_per_deg_s() { return bk_mpu6050_gyro_lsb_per_deg_s(BM_GYRO_FS_SEL); }

}  // namespace boram
