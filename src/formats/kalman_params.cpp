#include "formats/kalman_params.hpp"

namespace boram {

KalmanTuning kalman_tuning(const ParamSet& p) {
  KalmanTuning t;
  t.q_angle_rad2_per_s =
      p.optional_number("kalman.q_angle_rad2_per_s").value_or(t.q_angle_rad2_per_s);
  t.q_gyro_rad2_per_s3 =
      p.optional_number("kalman.q_gyro_rad2_per_s3").value_or(t.q_gyro_rad2_per_s3);
  t.r_angle_rad2 = p.optional_number("kalman.r_angle_rad2").value_or(t.r_angle_rad2);
  return t;
}

bool has_kalman_tuning(const ParamSet& p) {
  return p.has("kalman.q_angle_rad2_per_s") || p.has("kalman.q_gyro_rad2_per_s3") ||
         p.has("kalman.r_angle_rad2");
}

}  // namespace boram
