// The sensor of a log's IMU columns, from its metadata (docs/formats.md,
// "IMU"): used by `boram kalman` and `boram fit swing`.
#pragma once

#include "core/imu_kalman.hpp"
#include "formats/log.hpp"

namespace boram::workflow {

// `imu = mpu6050` with its scales (imu_accel_lsb_per_g,
// imu_gyro_lsb_per_deg_s, both positive), else (`imu` absent, as in the logs
// before it, or adxl203+adxrs300) the analog IMU's ADC counts. Throws
// boram::Error naming the log and the key for an unknown sensor or a missing
// or bad scale.
ImuScale imu_scale(const Log& log);

}  // namespace boram::workflow
