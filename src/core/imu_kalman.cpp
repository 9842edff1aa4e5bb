#include "core/imu_kalman.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "core/control.hpp"
#include "core/error.hpp"
#include "onboard/boram_kalman.h"

namespace boram {
namespace {

void check_tuning(const KalmanTuning& t, double dt_s) {
  auto positive = [](double v, const char* name) {
    if (!(std::isfinite(v) && v > 0)) {
      throw Error(fmt::format("Kalman filter: {} = {} must be positive and finite", name, v));
    }
  };
  positive(t.q_angle_rad2_per_s, "q_angle");
  positive(t.q_gyro_rad2_per_s3, "q_gyro");
  positive(t.r_angle_rad2, "r_angle");
  positive(dt_s, "the sample period");
}

struct Moments {
  double mean = 0, variance = 0;
};

Moments moments(const std::vector<double>& v, std::size_t first, std::size_t count) {
  Moments m;
  if (count == 0) return m;
  double sum = 0;
  for (std::size_t i = first; i < first + count; ++i) sum += v[i];
  m.mean = sum / static_cast<double>(count);
  double ss = 0;
  for (std::size_t i = first; i < first + count; ++i) ss += (v[i] - m.mean) * (v[i] - m.mean);
  m.variance = count > 1 ? ss / static_cast<double>(count - 1) : 0;
  return m;
}

// The window of `window` samples with the least var(gyro) + var(ax) + var(ay)
// (raw counts: the three channels share one ADC), by running sums.
std::pair<std::size_t, double> stillest_window(const ImuSamples& s, std::size_t window,
                                               double zero) {
  const std::size_t n = s.t_s.size();
  std::vector<double> sum(n + 1, 0), sum2(n + 1, 0);
  const std::vector<double>* channels[] = {&s.gyro, &s.accel_x, &s.accel_y};
  std::vector<double> score(n - window + 1, 0);
  for (const std::vector<double>* c : channels) {
    for (std::size_t i = 0; i < n; ++i) {
      const double v = (*c)[i] - zero;
      sum[i + 1] = sum[i] + v;
      sum2[i + 1] = sum2[i] + v * v;
    }
    const double w = static_cast<double>(window);
    for (std::size_t i = 0; i + window <= n; ++i) {
      const double s1 = sum[i + window] - sum[i], s2 = sum2[i + window] - sum2[i];
      score[i] += std::max(0.0, (s2 - s1 * s1 / w) / (w - 1));
    }
  }
  auto best = std::min_element(score.begin(), score.end());
  return {static_cast<std::size_t>(best - score.begin()), *best};
}

double slowest_time_constant(const KalmanTuning& t, double dt_s) {
  return kalman_steady_state(t, dt_s).time_constants_s[1];
}

// The smallest q_gyro whose steady-state filter has its slowest error mode
// no slower than `target_s` (bisection in log q_gyro; the time constant falls
// as q_gyro grows).
double q_gyro_for_time_constant(KalmanTuning t, double dt_s, double target_s) {
  double lo = -14, hi = 4;  // log10 q_gyro
  t.q_gyro_rad2_per_s3 = std::pow(10.0, hi);
  if (slowest_time_constant(t, dt_s) > target_s) return t.q_gyro_rad2_per_s3;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    t.q_gyro_rad2_per_s3 = std::pow(10.0, mid);
    if (slowest_time_constant(t, dt_s) > target_s) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  return std::pow(10.0, hi);
}

}  // namespace

KalmanSteadyState kalman_steady_state(const KalmanTuning& t, double dt_s) {
  check_tuning(t, dt_s);
  // x_k+1 = F x_k + ..., F = [1 -dt; 0 1], process noise diag(q) dt, H = [1 0].
  Eigen::Matrix2d F;
  F << 1, -dt_s, 0, 1;
  Eigen::MatrixXd H(1, 2);
  H << 1, 0;
  Eigen::MatrixXd Qd = Eigen::Vector2d(t.q_angle_rad2_per_s, t.q_gyro_rad2_per_s3).asDiagonal();
  Qd *= dt_s;
  Eigen::MatrixXd R(1, 1);
  R << t.r_angle_rad2;
  // The filter's Riccati equation for the prior covariance is the control
  // DARE of the dual pair (F', H').
  DareSolution dare = solve_dare(F.transpose(), H.transpose(), Qd, R);
  KalmanSteadyState ss;
  ss.P_prior = dare.P;
  const double S = ss.P_prior(0, 0) + t.r_angle_rad2;
  ss.K = ss.P_prior.col(0) / S;
  ss.P_posterior = ss.P_prior - ss.K * ss.P_prior.row(0);
  Eigen::Matrix2d error = (Eigen::Matrix2d::Identity() - ss.K * H) * F;
  Eigen::EigenSolver<Eigen::Matrix2d> eig(error);
  for (int i = 0; i < 2; ++i) {
    ss.error_poles[static_cast<std::size_t>(i)] = eig.eigenvalues()(i);
    const double mag = std::abs(eig.eigenvalues()(i));
    ss.time_constants_s[static_cast<std::size_t>(i)] =
        mag > 0 ? -dt_s / std::log(mag) : 0;  // |z| < 1: the steady filter is stable
  }
  std::sort(ss.time_constants_s.begin(), ss.time_constants_s.end());
  return ss;
}

ImuAnalysis analyze_imu(const ImuSamples& s, const KalmanTuning& tuning,
                        const ImuAnalysisOptions& o) {
  const std::size_t n = s.t_s.size();
  if (s.accel_x.size() != n || s.accel_y.size() != n || s.gyro.size() != n) {
    throw Error("IMU record: the columns t_s, accel_x, accel_y and gyro differ in length");
  }
  if (n < 10) throw Error(fmt::format("IMU record: {} samples, at least 10 needed", n));
  std::vector<double> steps(n - 1);
  for (std::size_t i = 1; i < n; ++i) {
    steps[i - 1] = s.t_s[i] - s.t_s[i - 1];
    if (!(steps[i - 1] > 0)) {
      throw Error(fmt::format("IMU record: time does not increase at sample {}", i));
    }
  }
  ImuAnalysis a;
  a.samples = n;
  a.tuning = tuning;
  std::vector<double> sorted = steps;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2),
                   sorted.end());
  a.sample_period_s = sorted[sorted.size() / 2];
  a.duration_s = s.t_s.back() - s.t_s.front();
  for (double dt : steps) a.gaps += dt > 1.5 * a.sample_period_s ? 1 : 0;
  a.steady = kalman_steady_state(tuning, a.sample_period_s);

  // Replay, in float, through the firmware's code.
  bk_imu imu;
  if (o.sensor.mpu6050) {
    if (!(o.sensor.accel_lsb_per_g > 0 && o.sensor.gyro_lsb_per_deg_s > 0)) {
      throw Error("IMU record: the MPU-6050's scales must be positive");
    }
    bk_imu_init_mpu6050(&imu, static_cast<float>(o.sensor.accel_lsb_per_g),
                        static_cast<float>(o.sensor.gyro_lsb_per_deg_s));
  } else {
    bk_imu_init(&imu, BK_ACCEL_V_PER_G, BK_SENSOR_ZERO_V, BK_GYRO_V_PER_DEG_S, BK_SENSOR_ZERO_V);
  }
  const auto zero = o.sensor.mpu6050 ? 0.0f : static_cast<float>(o.zero_counts);
  const double accel_g_per_count = std::abs(static_cast<double>(imu.accel_g_per_count));
  const double gyro_rad_s_per_count = std::abs(static_cast<double>(imu.gyro_rad_s_per_count));
  ImuTrace& tr = a.trace;
  tr.t_s = s.t_s;
  for (auto* v : {&tr.accel_angle_rad, &tr.gyro_rate_rad_s, &tr.gyro_angle_rad,
                  &tr.kalman_angle_rad, &tr.kalman_bias_rad_s, &tr.kalman_rate_rad_s}) {
    v->resize(n);
  }
  bk_kalman kf;
  float gyro_angle = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float ax = bk_imu_accel_g(&imu, static_cast<float>(s.accel_x[i]), zero);
    const float ay = bk_imu_accel_g(&imu, static_cast<float>(s.accel_y[i]), zero);
    const float gyro = bk_imu_gyro_rad_s(&imu, static_cast<float>(s.gyro[i]), zero);
    const float angle_m = bk_accel_angle_rad(ax, ay);
    if (i == 0) {
      bk_kalman_init(&kf, static_cast<float>(tuning.q_angle_rad2_per_s),
                     static_cast<float>(tuning.q_gyro_rad2_per_s3),
                     static_cast<float>(tuning.r_angle_rad2), angle_m);
      kf.rate_rad_s = gyro;
      gyro_angle = angle_m;
    } else {
      const auto dt = static_cast<float>(steps[i - 1]);
      bk_kalman_predict(&kf, gyro, dt);
      bk_kalman_correct(&kf, angle_m);
      gyro_angle += gyro * dt;
    }
    tr.accel_angle_rad[i] = angle_m;
    tr.gyro_rate_rad_s[i] = gyro;
    tr.gyro_angle_rad[i] = gyro_angle;
    tr.kalman_angle_rad[i] = kf.angle_rad;
    tr.kalman_bias_rad_s[i] = kf.bias_rad_s;
    tr.kalman_rate_rad_s[i] = kf.rate_rad_s;
  }

  // The stillest stretch.
  StillStretch& st = a.still;
  std::size_t window = static_cast<std::size_t>(std::lround(o.still_window_s / a.sample_period_s));
  window = std::clamp<std::size_t>(window, 10, n);
  auto [first, score] = stillest_window(s, window, zero);
  st.first = first;
  st.count = window;
  st.t_start_s = s.t_s[first];
  st.t_end_s = s.t_s[first + window - 1];
  st.motion_score_counts2 = score;
  const Moments gyro = moments(tr.gyro_rate_rad_s, first, window);
  const Moments angle = moments(tr.accel_angle_rad, first, window);
  st.gyro_bias_rad_s = gyro.mean;
  st.gyro_noise_rad_s = std::sqrt(gyro.variance);
  st.gyro_bias_stddev_rad_s = st.gyro_noise_rad_s / std::sqrt(static_cast<double>(window));
  st.accel_angle_mean_rad = angle.mean;
  st.accel_angle_noise_rad = std::sqrt(angle.variance);
  st.accel_x_noise_g = std::sqrt(moments(s.accel_x, first, window).variance) * accel_g_per_count;
  st.accel_y_noise_g = std::sqrt(moments(s.accel_y, first, window).variance) * accel_g_per_count;
  const std::size_t half = window / 2;
  st.gyro_bias_change_rad_s = moments(tr.gyro_rate_rad_s, first + half, half).mean -
                              moments(tr.gyro_rate_rad_s, first, half).mean;
  st.gyro_bias_change_stddev_rad_s =
      st.gyro_noise_rad_s * std::sqrt(2.0 / static_cast<double>(half));

  // The suggestion (docs/kalman.md).
  KalmanSuggestion& sg = a.suggestion;
  const double dt = a.sample_period_s;
  sg.gyro_quantisation_rad_s = gyro_rad_s_per_count / std::sqrt(12.0);
  // Near upright the angle moves by one accel count in ax per count's g
  // (4.88 mrad for the analog IMU, 0.061 mrad for the MPU-6050 at +-2 g).
  sg.accel_quantisation_rad = accel_g_per_count / std::sqrt(12.0);
  sg.gyro_noise_floored = st.gyro_noise_rad_s < sg.gyro_quantisation_rad_s;
  sg.gyro_noise_used_rad_s = std::max(st.gyro_noise_rad_s, sg.gyro_quantisation_rad_s);
  sg.accel_noise_floored = st.accel_angle_noise_rad < sg.accel_quantisation_rad;
  sg.accel_noise_used_rad = std::max(st.accel_angle_noise_rad, sg.accel_quantisation_rad);
  // Q_angle: white gyro noise of variance sigma^2 per sample, integrated over
  // dt, adds sigma^2 dt^2 to the angle per step, i.e. a density sigma^2 dt.
  sg.tuning.q_angle_rad2_per_s = sg.gyro_noise_used_rad_s * sg.gyro_noise_used_rad_s * dt;
  // R_angle: the larger of the rest noise and the accelerometer's departure
  // from the de-biased gyro during the log's motion (lateral acceleration),
  // the latter after removing a straight line (what is left of the bias).
  sg.r_still_rad2 = sg.accel_noise_used_rad * sg.accel_noise_used_rad;
  {
    std::vector<double> d(n);
    double g = tr.accel_angle_rad[0];
    d[0] = 0;
    for (std::size_t i = 1; i < n; ++i) {
      g += (tr.gyro_rate_rad_s[i] - st.gyro_bias_rad_s) * steps[i - 1];
      d[i] = tr.accel_angle_rad[i] - g;
    }
    // Least-squares line through (t, d).
    const Moments t = moments(s.t_s, 0, n), m = moments(d, 0, n);
    double cov = 0;
    for (std::size_t i = 0; i < n; ++i) cov += (s.t_s[i] - t.mean) * (d[i] - m.mean);
    cov /= static_cast<double>(n - 1);
    const double slope = t.variance > 0 ? cov / t.variance : 0;
    double ss = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double r = d[i] - m.mean - slope * (s.t_s[i] - t.mean);
      ss += r * r;
    }
    sg.r_motion_rad2 = ss / static_cast<double>(n - 2);
  }
  sg.tuning.r_angle_rad2 = std::max(sg.r_still_rad2, sg.r_motion_rad2);
  // Q_gyro: a bias random walk of density q moves the mean of the second half
  // of the stretch from the first by a variance q T/2; take it when the
  // change stands out of the noise, and never less than what lets the filter
  // follow a bias change within bias_time_constant_s.
  sg.bias_drift_resolved =
      std::abs(st.gyro_bias_change_rad_s) > 2 * st.gyro_bias_change_stddev_rad_s;
  if (sg.bias_drift_resolved) {
    const double excess = st.gyro_bias_change_rad_s * st.gyro_bias_change_rad_s -
                          st.gyro_bias_change_stddev_rad_s * st.gyro_bias_change_stddev_rad_s;
    sg.q_gyro_from_drift = excess / (0.5 * (st.t_end_s - st.t_start_s));
  }
  sg.q_gyro_from_time_constant = q_gyro_for_time_constant(sg.tuning, dt, o.bias_time_constant_s);
  sg.tuning.q_gyro_rad2_per_s3 = std::max(sg.q_gyro_from_drift, sg.q_gyro_from_time_constant);
  a.suggested_steady = kalman_steady_state(sg.tuning, dt);

  ImuSummary& sum = a.summary;
  sum.final_kalman_angle_rad = tr.kalman_angle_rad.back();
  sum.final_accel_angle_rad = tr.accel_angle_rad.back();
  sum.final_gyro_angle_rad = tr.gyro_angle_rad.back();
  sum.final_bias_rad_s = tr.kalman_bias_rad_s.back();
  sum.gyro_drift_rad = sum.final_gyro_angle_rad - sum.final_kalman_angle_rad;
  double ss = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = tr.kalman_angle_rad[i] - tr.accel_angle_rad[i];
    ss += e * e;
    sum.max_abs_accel_angle_rad =
        std::max(sum.max_abs_accel_angle_rad, std::abs(tr.accel_angle_rad[i]));
  }
  sum.rms_kalman_minus_accel_rad = std::sqrt(ss / static_cast<double>(n));
  return a;
}

}  // namespace boram
