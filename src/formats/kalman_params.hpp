// The [kalman] table of a parameter file (docs/kalman.md): the attitude
// filter's tuning, written by `boram kalman --write-params`, read by
// `boram gains` (into the firmware header) and by `boram kalman --params`.
#pragma once

#include "core/imu_kalman.hpp"
#include "formats/params.hpp"

namespace boram {

// The tuning from kalman.q_angle_rad2_per_s, kalman.q_gyro_rad2_per_s3 and
// kalman.r_angle_rad2; each missing key keeps the paper's value (section
// 5.3). Values were checked positive when the file was read.
KalmanTuning kalman_tuning(const ParamSet& params);

// Whether any of those keys is present.
bool has_kalman_tuning(const ParamSet& params);

}  // namespace boram
