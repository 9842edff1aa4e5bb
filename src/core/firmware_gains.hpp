// What the balancing firmware (firmware_balance/, src/onboard/boram_balance.h)
// is given by `boram gains`, as the plain C structs of its control step: the
// gains record (the header's numbers, also what `gains --upload` sends) and
// its fixed set-up. The host's closed loop runs the firmware's own step on
// them (core/closed_loop.hpp, ClosedLoopOptions::firmware).
#pragma once

#include <string>

#include "core/balance_model.hpp"
#include "core/drive_inverse.hpp"
#include "core/imu_kalman.hpp"
#include "onboard/boram_balance.h"

namespace boram {

// The record the firmware stores: the same numbers as the gains header
// (formats/gains_header.hpp), whose input hash's first 8 hex digits it carries.
bb_gains firmware_gains(const BalanceDesign& design, const KalmanTuning& kalman,
                        const std::string& input_hash);

// The analog IMU's constants (the header's BORAM_ACCEL_* and BORAM_GYRO_*),
// or a build with an MPU-6050 (-DBORAM_IMU_MPU6050), which sets its own
// scales (src/onboard/boram_mpu6050_setup.h) and ignores them.
struct FirmwareImu {
  double accel_sensitivity_V_per_g = 1.0, accel_zero_V = 2.5;
  double gyro_sensitivity_V_per_deg_s = 0.005, gyro_null_V = 2.5;
  bool mpu6050 = false;
};

// The firmware's set-up as its sketch makes it from the header (the scenario
// build's: balancing from the first step, arm_time_s = 0).
bb_config firmware_config(double ts_s, int encoder_cpr, double wheel_radius_m, double supply_V,
                          const FirmwareImu& imu);

// One motor's law in the firmware's floats (bb_drive_duty), as wired
// (polarity 1).
bb_drive_inverse firmware_drive_inverse(const DriveInverse& inverse);

}  // namespace boram
