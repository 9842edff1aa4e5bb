#include "workflow/imu_scale.hpp"

#include <fmt/format.h>

#include <optional>
#include <string>
#include <utility>

#include "core/error.hpp"

namespace boram::workflow {

// The sensor of the log's IMU columns from its metadata (docs/formats.md,
// "IMU"): `imu = mpu6050` with its scales, else (`imu` absent, as in the logs
// before it, or adxl203+adxrs300) the analog IMU's ADC counts.
ImuScale imu_scale(const Log& log) {
  ImuScale scale;
  const std::optional<std::string> imu = log.meta("imu");
  if (!imu || *imu == "adxl203+adxrs300") return scale;
  if (*imu != "mpu6050") {
    throw Error(fmt::format("{}: imu = {}: not a sensor boram knows (mpu6050, adxl203+adxrs300)",
                            log.path, *imu));
  }
  scale.mpu6050 = true;
  scale.accel_lsb_per_g = log.required_meta_number("imu_accel_lsb_per_g");
  scale.gyro_lsb_per_deg_s = log.required_meta_number("imu_gyro_lsb_per_deg_s");
  for (auto [key, v] : {std::pair{"imu_accel_lsb_per_g", scale.accel_lsb_per_g},
                        std::pair{"imu_gyro_lsb_per_deg_s", scale.gyro_lsb_per_deg_s}}) {
    if (!(v > 0)) throw Error(fmt::format("{}: {} = {}: must be positive", log.path, key, v));
  }
  return scale;
}

}  // namespace boram::workflow
