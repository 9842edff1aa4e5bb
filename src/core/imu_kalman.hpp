// Replaying an IMU record through the firmware's attitude filter
// (src/onboard/boram_kalman.h, the paper's section 5.3), finding its stillest
// stretch, and from it the gyro bias, the noise of both sensors and a
// suggested tuning. docs/kalman.md explains the reasoning.
#pragma once

#include <Eigen/Dense>
#include <array>
#include <complex>
#include <cstddef>
#include <vector>

namespace boram {

// The filter's tuning. Q as spectral densities (the filter adds Q dt per
// step), R as the variance of the accelerometer angle. Defaults: the paper's.
struct KalmanTuning {
  double q_angle_rad2_per_s = 0.001;
  double q_gyro_rad2_per_s3 = 0.003;
  double r_angle_rad2 = 0.3;
};

// Below this R_angle the balancing loop's filter trusts the accelerometer,
// which takes the wheels' acceleration for tilt: the simulated robot falls
// with 0.01 rad^2 and holds with the paper's 0.3 (docs/kalman.md, "A still
// log's R_angle"; tests/balance_test.cpp).
constexpr double kBalancingMinRAngle_rad2 = 0.05;

// The steady state of the filter at period dt: the solution of its discrete
// Riccati equation (the dual of the control DARE, solved by solve_dare).
struct KalmanSteadyState {
  Eigen::Matrix2d P_prior;      // after predict
  Eigen::Matrix2d P_posterior;  // after correct
  Eigen::Vector2d K;            // gains on the angle and on the bias, per rad of error
  std::array<std::complex<double>, 2> error_poles;  // eigenvalues of (I - K H) F
  std::array<double, 2> time_constants_s;           // -dt / ln|z|, fastest first
};

// Throws boram::Error for a non-positive or non-finite value.
KalmanSteadyState kalman_steady_state(const KalmanTuning& tuning, double dt_s);

// Raw readings, one entry per sample (the log columns accel_x, accel_y,
// gyro of docs/formats.md): 10-bit ADC counts of the analog IMU, or an
// MPU-6050's int16 readings (ImuScale).
struct ImuSamples {
  std::vector<double> t_s, accel_x, accel_y, gyro;
};

// Which sensor the readings are from (the log's `imu` metadata,
// docs/formats.md): the analog IMU (ADXL203, ADXRS300 through the 10-bit
// ADC, zero at zero_counts), or an MPU-6050 at these scales (zero at 0; the
// gyro column is GYRO_ZOUT, the pitch rate's negative).
struct ImuScale {
  bool mpu6050 = false;
  double accel_lsb_per_g = 16384;
  double gyro_lsb_per_deg_s = 65.5;
};

struct ImuAnalysisOptions {
  double zero_counts = 512;  // the 2.5 V zero of all three channels (A0 not logged)
  ImuScale sensor;           // the analog IMU unless told
  double still_window_s = 2.0;
  // Q_gyro is at least the value that lets the filter follow a change of
  // bias with this (slowest) time constant.
  double bias_time_constant_s = 10.0;
};

// Per sample, in SI units.
struct ImuTrace {
  std::vector<double> t_s;
  std::vector<double> accel_angle_rad;  // eq. 21
  std::vector<double> gyro_rate_rad_s;  // raw gyro, bias included
  std::vector<double>
      gyro_angle_rad;  // the raw gyro integrated (Euler), from the first accel angle
  std::vector<double> kalman_angle_rad;  // the filter
  std::vector<double> kalman_bias_rad_s;
  std::vector<double> kalman_rate_rad_s;  // gyro minus the estimated bias
};

struct StillStretch {
  std::size_t first = 0, count = 0;  // samples [first, first + count)
  double t_start_s = 0, t_end_s = 0;
  double motion_score_counts2 = 0;    // var(gyro) + var(ax) + var(ay), in counts^2
  double gyro_bias_rad_s = 0;         // mean gyro (the body is taken as still)
  double gyro_bias_stddev_rad_s = 0;  // standard error of that mean
  double gyro_noise_rad_s = 0;        // standard deviation per sample
  double accel_angle_mean_rad = 0;    // the rest tilt
  double accel_angle_noise_rad = 0;   // standard deviation per sample
  double accel_x_noise_g = 0, accel_y_noise_g = 0;
  double gyro_bias_change_rad_s = 0;         // mean of the second half minus the first
  double gyro_bias_change_stddev_rad_s = 0;  // its standard error from the noise alone
};

// What the suggestion is made of (docs/kalman.md, "Suggesting Q and R").
struct KalmanSuggestion {
  KalmanTuning tuning;
  double gyro_noise_used_rad_s = 0;    // max(measured, quantisation floor)
  double gyro_quantisation_rad_s = 0;  // one count / sqrt(12)
  double accel_noise_used_rad = 0;
  double accel_quantisation_rad = 0;
  double r_still_rad2 = 0;   // accel-angle variance at rest
  double r_motion_rad2 = 0;  // variance of accel angle minus the de-biased gyro angle, whole log
  bool gyro_noise_floored = false, accel_noise_floored = false;
  bool bias_drift_resolved = false;      // the stretch's halves differ by more than 2 sigma
  double q_gyro_from_drift = 0;          // from that difference (0 when not resolved)
  double q_gyro_from_time_constant = 0;  // the floor from bias_time_constant_s
};

struct ImuSummary {
  double final_kalman_angle_rad = 0, final_accel_angle_rad = 0, final_gyro_angle_rad = 0;
  double final_bias_rad_s = 0;
  double gyro_drift_rad = 0;  // integrated gyro minus the filter at the end
  double rms_kalman_minus_accel_rad = 0;
  double max_abs_accel_angle_rad = 0;
};

struct ImuAnalysis {
  std::size_t samples = 0;
  double sample_period_s = 0;  // the median time step
  double duration_s = 0;
  std::size_t gaps = 0;  // steps longer than 1.5 periods (lost frames)
  KalmanTuning tuning;   // the one replayed
  KalmanSteadyState steady;
  ImuTrace trace;
  StillStretch still;
  KalmanSuggestion suggestion;
  KalmanSteadyState suggested_steady;
  ImuSummary summary;
};

// Replays `samples` through the firmware's filter with `tuning`: at each
// sample after the first, predict with that sample's gyro over the time step,
// then correct with its accelerometer angle, as the firmware does. Throws
// boram::Error (naming the problem) for fewer than 10 samples, a time that
// does not increase, channels of different lengths, or a bad tuning.
ImuAnalysis analyze_imu(const ImuSamples& samples, const KalmanTuning& tuning,
                        const ImuAnalysisOptions& options);

}  // namespace boram
