/* The attitude estimate of the balancing robot, written once in plain C99 and
 * compiled by the balancing firmware (avr-gcc) and by the host (`boram
 * kalman`, the tests), so that what the host replays is what the robot runs.
 * Float arithmetic only; no allocation, no I/O. docs/kalman.md has the
 * derivation, the tests and the measured cycle counts.
 *
 * - IMU counts to physical units: ADXL203 (1000 mV/g) and ADXRS300
 *   (5 mV/(deg/s)), both 2.5 V at zero, through the ATmega168's 10-bit ADC
 *   with a 5 V reference; the IMU's 2.5 V reference is read on A0 (docs/kalman.md
 *   section 2, the paper's Table 6).
 * - Body angle from the accelerometers, theta = atan2(ax, -ay) (eq. 21).
 * - The two-state (angle, gyro bias) Kalman filter of the paper's section 5.3.
 * - The encoder coupling of eq. 22: the encoders sit on the body, so the
 *   wheel's inertial rate is w = w_enc + theta_dot.
 */
#ifndef BORAM_KALMAN_H
#define BORAM_KALMAN_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---- IMU counts to physical units ------------------------------------- */

#define BK_ADC_COUNTS 1024.0f      /* 10-bit converter */
#define BK_ADC_REFERENCE_V 5.0f    /* AVCC reference */
#define BK_SENSOR_ZERO_V 2.5f      /* ADXL203 zero g, ADXRS300 null */
#define BK_ACCEL_V_PER_G 1.0f      /* ADXL203: 1000 mV/g */
#define BK_GYRO_V_PER_DEG_S 0.005f /* ADXRS300: 5 mV/(deg/s) */
#define BK_PI 3.14159265358979f

/* The count a 2.5 V input reads (512): the zero to use when the A0 reference
 * was not recorded (the logs of docs/formats.md hold A1-A3 only). */
#define BK_NOMINAL_ZERO_COUNTS (BK_SENSOR_ZERO_V / BK_ADC_REFERENCE_V * BK_ADC_COUNTS)
/* One ADC count in g (4.88 mg) and in rad/s (0.0170 rad/s = 0.977 deg/s). */
#define BK_ACCEL_G_PER_COUNT (BK_ADC_REFERENCE_V / BK_ADC_COUNTS / BK_ACCEL_V_PER_G)
#define BK_GYRO_RAD_S_PER_COUNT \
  (BK_ADC_REFERENCE_V / BK_ADC_COUNTS / BK_GYRO_V_PER_DEG_S * (BK_PI / 180.0f))

/* An accelerometer axis in g: (counts - zero_counts) * 4.88 mg. `zero_counts`
 * is the A0 reading of the IMU's 2.5 V reference (ratiometric), or
 * BK_NOMINAL_ZERO_COUNTS. */
float bk_accel_g(float counts, float zero_counts);
/* The gyro in rad/s, positive for a growing theta: (counts - zero) * 0.0170. */
float bk_gyro_rad_s(float counts, float zero_counts);

/* Another IMU's (or another reading of this one's) sensitivities and zeros,
 * from the gains header: counts to g and rad/s with the zeros taken against
 * the A0 reading of the IMU's 2.5 V reference, so that the conversion stays
 * ratiometric. bk_imu_init(&imu, 1.0, 2.5, 0.005, 2.5) gives the paper's, the
 * same numbers as bk_accel_g and bk_gyro_rad_s. */
struct bk_imu {
  float accel_g_per_count;
  float accel_zero_counts; /* accelerometer zero minus the 2.5 V reference, in counts */
  float gyro_rad_s_per_count;
  float gyro_zero_counts; /* gyro null minus the 2.5 V reference, in counts */
};
void bk_imu_init(struct bk_imu* imu, float accel_V_per_g, float accel_zero_V,
                 float gyro_V_per_deg_s, float gyro_null_V);
/* An MPU-6050 (docs/kalman.md, "The MPU-6050"): its int16 readings at
 * `accel_lsb_per_g` (16384 at +-2 g) and `gyro_lsb_per_deg_s` (65.5 at
 * +-500 deg/s), zero at 0, converted with reference_counts = 0. The board
 * mounts it with X and Y in the pitch plane and Z = X x Y along the axle, so
 * the pitch rate is -gyro_z: the gyro's scale is negative. */
void bk_imu_init_mpu6050(struct bk_imu* imu, float accel_lsb_per_g, float gyro_lsb_per_deg_s);
/* The MPU-6050's sensitivities by full-scale select (RM-MPU-6000A, ACCEL_CONFIG
 * AFS_SEL 0..3: 16384, 8192, 4096, 2048 LSB/g; GYRO_CONFIG FS_SEL 0..3: 131,
 * 65.5, 32.8, 16.4 LSB/(deg/s)); the select is taken modulo 4. The one table
 * the firmware, boram capture and the rig's sensor model use. */
double bk_mpu6050_accel_lsb_per_g(int afs_sel);
double bk_mpu6050_gyro_lsb_per_deg_s(int fs_sel);
float bk_imu_accel_g(const struct bk_imu* imu, float counts, float reference_counts);
float bk_imu_gyro_rad_s(const struct bk_imu* imu, float counts, float reference_counts);

/* Eq. 21: the body angle in rad from the two accelerometer axes (any common
 * unit). The IMU's x axis points along the inertial x, its y axis along the
 * inertial -y, so at rest ax = g sin(theta), ay = -g cos(theta). */
float bk_accel_angle_rad(float ax, float ay);

/* ---- The two-state Kalman filter (the paper's section 5.3) ------------ */

/* The paper's tuning (section 5.3). Q is the process noise as a spectral
 * density (the filter adds Q dt to P each step); R is the variance of the
 * accelerometer angle. */
#define BK_Q_ANGLE_DEFAULT 0.001f /* rad^2/s: angle random walk */
#define BK_Q_GYRO_DEFAULT 0.003f  /* (rad/s)^2/s: gyro-bias random walk */
#define BK_R_ANGLE_DEFAULT 0.3f   /* rad^2: accelerometer-angle variance */

/* State x = [angle, bias]; the gyro reads theta_dot + bias + noise and the
 * accelerometer angle reads angle + noise. Per sample of period dt:
 *   predict: angle += (gyro - bias) dt;  P = F P F' + Q dt,  F = [1 -dt; 0 1]
 *   correct: S = P00 + R;  K = [P00, P01] / S;  x += K (angle_m - angle);
 *            P = (I - K [1 0]) P
 * P is symmetric and kept as three numbers. The paper's code integrates
 * Pdot = F_c P + P F_c' + Q by one Euler step, which is the same except for
 * the term P11 dt^2 in P00 (0.03 % of P00 at the paper's tuning and 0.02 s); with it the
 * filter is the exact discrete Kalman filter of the model above, so its
 * steady state is the solution of that model's discrete Riccati equation
 * (tests/kalman_test.cpp checks it against scipy and boram's own DARE). */
struct bk_kalman {
  float angle_rad;  /* estimated body angle */
  float bias_rad_s; /* estimated gyro bias */
  float rate_rad_s; /* gyro minus the estimated bias, from the last predict */
  float p00, p01, p11;
  float q_angle, q_gyro, r_angle;
  float k0, k1; /* the gains of the last correct (angle, bias) */
};

/* Starts at `angle_rad` with zero bias and P = I (as the paper's code). */
void bk_kalman_init(struct bk_kalman* kf, float q_angle, float q_gyro, float r_angle,
                    float angle_rad);
/* The time update with a gyro reading in rad/s over dt seconds. */
void bk_kalman_predict(struct bk_kalman* kf, float gyro_rad_s, float dt_s);
/* The measurement update with an accelerometer angle in rad (eq. 21). */
void bk_kalman_correct(struct bk_kalman* kf, float angle_measured_rad);

/* ---- The encoder coupling (eq. 22) ------------------------------------- */

/* Eq. 22: the wheel's rate in the inertial frame from the encoder's rate
 * (wheel relative to the body) and the body's rate. */
static inline float bk_wheel_rate_rad_s(float w_enc_rad_s, float theta_dot_rad_s) {
  return w_enc_rad_s + theta_dot_rad_s;
}

/* One wheel's inertial angle and rate from its cumulative encoder counts,
 * sampled once per period. The angle is eq. 22 integrated, phi = phi_enc +
 * theta; the rate is eq. 22 with both terms over the same interval: the
 * encoder's backward difference (the mean of w_enc over the last period)
 * plus the mean of the body rate at the period's two ends, so that a body
 * swinging over fixed wheels gives w = 0 up to quantisation (the paper's
 * Figure 6 shows what a mismatch does). */
struct bk_wheel {
  int32_t prev_counts;
  float prev_theta_dot_rad_s;
  uint8_t primed; /* 0 until the first update */
};
void bk_wheel_init(struct bk_wheel* w);
/* `rad_per_count` = 2 pi / counts per wheel turn. On the first update the
 * rate is theta_dot alone (no encoder difference yet). */
void bk_wheel_update(struct bk_wheel* w, int32_t counts, float rad_per_count, float theta_rad,
                     float theta_dot_rad_s, float dt_s, float* angle_rad, float* rate_rad_s);

#ifdef __cplusplus
}
#endif

#endif /* BORAM_KALMAN_H */
