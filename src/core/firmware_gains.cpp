#include "core/firmware_gains.hpp"

#include <cmath>
#include <cstdint>

#include "core/constants.hpp"
#include "core/mpu6050.hpp"

namespace boram {

bb_gains firmware_gains(const BalanceDesign& d, const KalmanTuning& kalman,
                        const std::string& input_hash) {
  bb_gains g{};
  g.ts_us = static_cast<std::uint32_t>(std::lround(d.ts_s * 1e6));
  g.hash32 = 0;
  for (std::size_t i = 0; i < 8 && i < input_hash.size(); ++i) {
    const char c = input_hash[i];
    const unsigned digit = c >= 'a' ? static_cast<unsigned>(c - 'a' + 10)
                                    : static_cast<unsigned>(c >= '0' && c <= '9' ? c - '0' : 0);
    g.hash32 = (g.hash32 << 4) | digit;
  }
  for (int i = 0; i < 4; ++i) g.k[i] = static_cast<float>(d.K(i));
  g.nbar = static_cast<float>(d.Nbar);
  g.k_integral = static_cast<float>(d.K_integral);
  g.k_u = static_cast<float>(d.K_u);
  g.q_angle = static_cast<float>(kalman.q_angle_rad2_per_s);
  g.q_gyro = static_cast<float>(kalman.q_gyro_rad2_per_s3);
  g.r_angle = static_cast<float>(kalman.r_angle_rad2);
  return g;
}

bb_config firmware_config(double ts_s, int encoder_cpr, double wheel_radius_m, double supply_V,
                          const FirmwareImu& imu) {
  bb_config c{};
  c.dt_s = static_cast<float>(ts_s);
  c.rad_per_count = 2.0f * static_cast<float>(kPi) / static_cast<float>(encoder_cpr);
  c.wheel_radius_m = static_cast<float>(wheel_radius_m);
  c.supply_V = static_cast<float>(supply_V);
  c.arm_time_s = 0;
  if (imu.mpu6050) {
    // As firmware_balance.ino's setup() for -DBORAM_IMU_MPU6050.
    bk_imu_init_mpu6050(&c.imu, static_cast<float>(mpu6050_build_accel_lsb_per_g()),
                        static_cast<float>(mpu6050_build_gyro_lsb_per_deg_s()));
    c.imu_mpu6050 = 1;
    return c;
  }
  bk_imu_init(&c.imu, static_cast<float>(imu.accel_sensitivity_V_per_g),
              static_cast<float>(imu.accel_zero_V),
              static_cast<float>(imu.gyro_sensitivity_V_per_deg_s),
              static_cast<float>(imu.gyro_null_V));
  c.imu_mpu6050 = 0;
  return c;
}

bb_drive_inverse firmware_drive_inverse(const DriveInverse& inverse) {
  bb_drive_inverse d{};
  d.offset_duty[0] = static_cast<float>(inverse.forward.offset_duty);
  d.offset_duty[1] = static_cast<float>(inverse.backward.offset_duty);
  d.duty_per_volt[0] = static_cast<float>(inverse.forward.duty_per_volt);
  d.duty_per_volt[1] = static_cast<float>(inverse.backward.duty_per_volt);
  d.threshold_V = static_cast<float>(inverse.threshold_V);
  d.polarity = 1;
  return d;
}

}  // namespace boram
