/* See boram_kalman.h. Plain C99, float only: the same file runs on the
 * ATmega168 and on the host. */
#include "boram_kalman.h"

#include <math.h>

float bk_accel_g(float counts, float zero_counts) {
  return (counts - zero_counts) * BK_ACCEL_G_PER_COUNT;
}

float bk_gyro_rad_s(float counts, float zero_counts) {
  return (counts - zero_counts) * BK_GYRO_RAD_S_PER_COUNT;
}

void bk_imu_init(struct bk_imu* imu, float accel_V_per_g, float accel_zero_V,
                 float gyro_V_per_deg_s, float gyro_null_V) {
  const float counts_per_V = BK_ADC_COUNTS / BK_ADC_REFERENCE_V;
  imu->accel_g_per_count = 1.0f / (counts_per_V * accel_V_per_g);
  imu->accel_zero_counts = (accel_zero_V - BK_SENSOR_ZERO_V) * counts_per_V;
  imu->gyro_rad_s_per_count = (BK_PI / 180.0f) / (counts_per_V * gyro_V_per_deg_s);
  imu->gyro_zero_counts = (gyro_null_V - BK_SENSOR_ZERO_V) * counts_per_V;
}

void bk_imu_init_mpu6050(struct bk_imu* imu, float accel_lsb_per_g, float gyro_lsb_per_deg_s) {
  imu->accel_g_per_count = 1.0f / accel_lsb_per_g;
  imu->accel_zero_counts = 0.0f;
  imu->gyro_rad_s_per_count = -(BK_PI / 180.0f) / gyro_lsb_per_deg_s; /* theta_dot = -gyro_z */
  imu->gyro_zero_counts = 0.0f;
}

double bk_mpu6050_accel_lsb_per_g(int afs_sel) { return 16384.0 / (double)(1 << (afs_sel & 3)); }

double bk_mpu6050_gyro_lsb_per_deg_s(int fs_sel) {
  switch (fs_sel & 3) { /* no table: on the AVR it would take RAM */
    case 0:
      return 131.0;
    case 1:
      return 65.5;
    case 2:
      return 32.8;
    default:
      return 16.4;
  }
}

float bk_imu_accel_g(const struct bk_imu* imu, float counts, float reference_counts) {
  return (counts - reference_counts - imu->accel_zero_counts) * imu->accel_g_per_count;
}

float bk_imu_gyro_rad_s(const struct bk_imu* imu, float counts, float reference_counts) {
  return (counts - reference_counts - imu->gyro_zero_counts) * imu->gyro_rad_s_per_count;
}

/* Eq. 21. */
float bk_accel_angle_rad(float ax, float ay) { return atan2f(ax, -ay); }

void bk_kalman_init(struct bk_kalman* kf, float q_angle, float q_gyro, float r_angle,
                    float angle_rad) {
  kf->angle_rad = angle_rad;
  kf->bias_rad_s = 0.0f;
  kf->rate_rad_s = 0.0f;
  kf->p00 = 1.0f;
  kf->p01 = 0.0f;
  kf->p11 = 1.0f;
  kf->q_angle = q_angle;
  kf->q_gyro = q_gyro;
  kf->r_angle = r_angle;
  kf->k0 = 0.0f;
  kf->k1 = 0.0f;
}

void bk_kalman_predict(struct bk_kalman* kf, float gyro_rad_s, float dt_s) {
  /* x = F x + [dt; 0] gyro, F = [1 -dt; 0 1]. */
  kf->rate_rad_s = gyro_rad_s - kf->bias_rad_s;
  kf->angle_rad += kf->rate_rad_s * dt_s;
  /* P = F P F' + diag(q_angle, q_gyro) dt. */
  const float dt_p11 = dt_s * kf->p11;
  kf->p00 += dt_s * (kf->q_angle - 2.0f * kf->p01 + dt_p11);
  kf->p01 -= dt_p11;
  kf->p11 += dt_s * kf->q_gyro;
}

void bk_kalman_correct(struct bk_kalman* kf, float angle_measured_rad) {
  /* H = [1 0]: S = P00 + R, K = P H' / S. */
  const float s = kf->p00 + kf->r_angle;
  const float k0 = kf->p00 / s;
  const float k1 = kf->p01 / s;
  const float err = angle_measured_rad - kf->angle_rad;
  kf->angle_rad += k0 * err;
  kf->bias_rad_s += k1 * err;
  /* P = (I - K H) P, with H P = [P00, P01]. */
  const float p00 = kf->p00, p01 = kf->p01;
  kf->p00 = p00 - k0 * p00;
  kf->p01 = p01 - k0 * p01;
  kf->p11 -= k1 * p01;
  kf->k0 = k0;
  kf->k1 = k1;
}

void bk_wheel_init(struct bk_wheel* w) {
  w->prev_counts = 0;
  w->prev_theta_dot_rad_s = 0.0f;
  w->primed = 0;
}

void bk_wheel_update(struct bk_wheel* w, int32_t counts, float rad_per_count, float theta_rad,
                     float theta_dot_rad_s, float dt_s, float* angle_rad, float* rate_rad_s) {
  /* Eq. 22 integrated: the wheel turns by what the encoder sees plus what
   * the body turned. */
  *angle_rad = (float)counts * rad_per_count + theta_rad;
  if (!w->primed) {
    *rate_rad_s = theta_dot_rad_s;
    w->primed = 1;
  } else {
    const float w_enc = (float)(counts - w->prev_counts) * rad_per_count / dt_s;
    *rate_rad_s = bk_wheel_rate_rad_s(w_enc, 0.5f * (theta_dot_rad_s + w->prev_theta_dot_rad_s));
  }
  w->prev_counts = counts;
  w->prev_theta_dot_rad_s = theta_dot_rad_s;
}
