// The MPU-6050's readings of the simulated robot, shared by boram-simrig's
// register model (simrig/mpu6050_model) and the host's run of the balancing
// firmware's step (core/closed_loop): the same motion, noise and rounding in
// both. Pure computation.
//
// The sensor is mounted as docs/firmware.md says: its X along the analog
// IMU's x (the log's accel_x), Y along its y (accel_y), Z = X x Y along the
// axle, so that the body's pitch rate theta_dot is -gyro_z. Its noise is the
// analog path's (simulation.accel_noise_V, gyro_noise_V) turned into g and
// rad/s, and its gyro bias the plant's. The DLPF's filtering is not modelled,
// only the readings' rate (docs/simulation.md).
#pragma once

#include <array>
#include <cstdint>
#include <random>

#include "core/plant.hpp"

namespace boram {

// What the sensor feels, in its own axes.
struct MpuMotion {
  std::array<double, 3> accel_g{};     // specific force, in g
  std::array<double, 3> gyro_rad_s{};  // angular rate, bias excluded
  double temperature_C = 25;
};

struct MpuNoise {
  double accel_noise_g = 0;                 // standard deviation per sample and axis
  double gyro_noise_rad_s = 0;              // standard deviation per sample and axis
  std::array<double, 3> gyro_bias_rad_s{};  // added to every gyro reading
};

// The motion and the noise of the sensor on the body, from the plant's
// reading and its sensor model.
MpuMotion mpu6050_motion(const SensorReading& r);
MpuNoise mpu6050_noise(const SensorModel& sensors, const SensorReading& r);

// One sample in LSB, in register order: accel x, y, z, then gyro x, y, z.
// Each value is rounded and saturates at the int16 range, as the sensor's
// do; the noise is drawn from rng, accel then gyro for each axis in turn.
std::array<std::int16_t, 6> mpu6050_sample(const MpuMotion& m, const MpuNoise& noise,
                                           double accel_lsb_per_g, double gyro_lsb_per_rad_s,
                                           std::mt19937_64& rng);

// The full scales the firmware builds set (src/onboard/boram_mpu6050_setup.h).
double mpu6050_build_accel_lsb_per_g();
double mpu6050_build_gyro_lsb_per_deg_s();

}  // namespace boram
