// The firmware's attitude filter (src/onboard/boram_kalman.c) against
// independent truth: the steady state of scipy's Riccati solver
// (tests/reference/kalman_reference.py) and of boram's doubling DARE on the
// dual pair, a Monte Carlo run of the filter's own model (its error variance
// must be the P it claims), a known gyro bias, a known angle, the sensor data
// sheets, and the paper's Figure 6 experiment (wheels held, body swinging:
// the inertial wheel rate of eq. 22 must be zero).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "core/constants.hpp"
#include "core/error.hpp"
#include "core/imu_kalman.hpp"
#include "onboard/boram_kalman.h"

namespace boram {
namespace kalman_test {

nlohmann::json reference() {
  std::ifstream in(std::string(BORAM_SOURCE_DIR) + "/tests/reference/kalman_reference.json");
  EXPECT_TRUE(in) << "tests/reference/kalman_reference.json missing";
  return nlohmann::json::parse(in);
}

// Runs the C filter with arbitrary inputs until its gains stop changing.
bk_kalman run_to_steady_state(double q_angle, double q_gyro, double r_angle, double dt) {
  bk_kalman kf;
  bk_kalman_init(&kf, static_cast<float>(q_angle), static_cast<float>(q_gyro),
                 static_cast<float>(r_angle), 0.0f);
  for (int k = 0; k < 200000; ++k) {
    bk_kalman_predict(&kf, 0.01f, static_cast<float>(dt));
    bk_kalman_correct(&kf, 0.0f);
  }
  return kf;
}

TEST(KalmanFilter, SteadyGainMatchesScipyRiccati) {
  const nlohmann::json ref = reference();
  ASSERT_EQ(ref["cases"].size(), 3u);
  for (const auto& c : ref["cases"]) {
    const double qa = c["q_angle"], qg = c["q_gyro"], r = c["r_angle"], dt = c["dt_s"];
    SCOPED_TRACE(c.dump());
    bk_kalman kf = run_to_steady_state(qa, qg, r, dt);
    const double k0 = c["K"][0], k1 = c["K"][1];
    // Float arithmetic: a few parts in 1e4 of the gain.
    EXPECT_NEAR(kf.k0, k0, 2e-4 * std::abs(k0));
    EXPECT_NEAR(kf.k1, k1, 2e-4 * std::abs(k1));
    const auto& P = c["P_posterior"];
    EXPECT_NEAR(kf.p00, P[0][0].get<double>(), 5e-4 * P[0][0].get<double>());
    EXPECT_NEAR(kf.p01, P[0][1].get<double>(), 5e-4 * std::abs(P[0][1].get<double>()));
    EXPECT_NEAR(kf.p11, P[1][1].get<double>(), 5e-4 * P[1][1].get<double>());
  }
}

TEST(KalmanSteadyState, DualDareMatchesScipy) {
  const nlohmann::json ref = reference();
  for (const auto& c : ref["cases"]) {
    SCOPED_TRACE(c.dump());
    KalmanTuning t{c["q_angle"], c["q_gyro"], c["r_angle"]};
    KalmanSteadyState ss = kalman_steady_state(t, c["dt_s"]);
    for (int i = 0; i < 2; ++i) {
      EXPECT_NEAR(ss.K(i), c["K"][i].get<double>(), 1e-9 * std::abs(c["K"][i].get<double>()));
      for (int j = 0; j < 2; ++j) {
        const double p = c["P_prior"][i][j];
        EXPECT_NEAR(ss.P_prior(i, j), p, 1e-9 * std::abs(p));
      }
    }
    // The error modes decay.
    for (const auto& z : ss.error_poles) EXPECT_LT(std::abs(z), 1.0);
    EXPECT_LE(ss.time_constants_s[0], ss.time_constants_s[1]);
  }
}

TEST(KalmanSteadyState, RejectsBadTuning) {
  EXPECT_THROW(kalman_steady_state({0, 0.003, 0.3}, 0.02), Error);
  EXPECT_THROW(kalman_steady_state({0.001, -1, 0.3}, 0.02), Error);
  EXPECT_THROW(kalman_steady_state({0.001, 0.003, std::nan("")}, 0.02), Error);
  EXPECT_THROW(kalman_steady_state({0.001, 0.003, 0.3}, 0), Error);
}

// The filter's own model simulated: angle from a known rate signal, a
// random-walk bias, white gyro and accelerometer noise of the filter's Q and
// R. The filter is then optimal, so its actual error variances must be the
// P it carries (within the Monte Carlo spread).
TEST(KalmanFilter, ErrorVarianceMatchesItsCovarianceOnItsOwnModel) {
  const double dt = 0.01, qa = 2e-5, qg = 1e-6, r = 4e-4;
  std::mt19937 rng(20081008);
  std::normal_distribution<double> n01(0, 1);
  bk_kalman kf;
  bk_kalman_init(&kf, static_cast<float>(qa), static_cast<float>(qg), static_cast<float>(r), 0);
  double theta = 0, bias = 0.05;
  double se_angle = 0, se_bias = 0;
  int count = 0;
  const int steps = 400000;
  for (int k = 1; k <= steps; ++k) {
    const double t = (k - 1) * dt;
    const double u = 0.4 * std::cos(2 * kPi * 0.3 * t) + 0.2 * std::sin(2 * kPi * 1.7 * t);
    const double gyro = u + bias + std::sqrt(qa / dt) * n01(rng);
    theta += u * dt;
    bias += std::sqrt(qg * dt) * n01(rng);
    const double angle_m = theta + std::sqrt(r) * n01(rng);
    bk_kalman_predict(&kf, static_cast<float>(gyro), static_cast<float>(dt));
    bk_kalman_correct(&kf, static_cast<float>(angle_m));
    if (k > 20000) {
      se_angle += (kf.angle_rad - theta) * (kf.angle_rad - theta);
      se_bias += (kf.bias_rad_s - bias) * (kf.bias_rad_s - bias);
      ++count;
    }
  }
  const KalmanSteadyState ss = kalman_steady_state({qa, qg, r}, dt);
  EXPECT_NEAR(se_angle / count, ss.P_posterior(0, 0), 0.1 * ss.P_posterior(0, 0));
  EXPECT_NEAR(se_bias / count, ss.P_posterior(1, 1), 0.3 * ss.P_posterior(1, 1));
}

TEST(KalmanFilter, ConvergesToAKnownGyroBias) {
  // The paper's tuning at its 0.02 s period, a still body tilted 0.05 rad, a
  // gyro offset of 3 deg/s seen through the ADC (counts quantised).
  const double dt = 0.02, bias = 3.0 * kPi / 180, tilt = 0.05;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise_V(0, 0.004);
  auto adc = [](double volts) { return std::floor(volts / 5.0 * 1024); };
  bk_kalman kf;
  bk_kalman_init(&kf, BK_Q_ANGLE_DEFAULT, BK_Q_GYRO_DEFAULT, BK_R_ANGLE_DEFAULT, 0);
  const KalmanSteadyState ss = kalman_steady_state({}, dt);
  const int steps = static_cast<int>(8 * ss.time_constants_s[1] / dt);
  double sum_bias = 0;
  int count = 0;
  for (int k = 0; k < steps; ++k) {
    const float gyro = bk_gyro_rad_s(
        static_cast<float>(adc(2.5 + 0.005 * 180 / kPi * bias + noise_V(rng))), 512.0f);
    const float ax =
        bk_accel_g(static_cast<float>(adc(2.5 + std::sin(tilt) + noise_V(rng))), 512.0f);
    const float ay =
        bk_accel_g(static_cast<float>(adc(2.5 - std::cos(tilt) + noise_V(rng))), 512.0f);
    bk_kalman_predict(&kf, gyro, static_cast<float>(dt));
    bk_kalman_correct(&kf, bk_accel_angle_rad(ax, ay));
    if (k > steps / 2) {
      sum_bias += kf.bias_rad_s;
      ++count;
    }
  }
  // The mean of the estimate over the last half, against the true offset
  // plus the floor quantiser's mean half-count loss (noise dithers it).
  const double expected = bias - 0.5 * static_cast<double>(BK_GYRO_RAD_S_PER_COUNT);
  EXPECT_NEAR(sum_bias / count, expected, 0.15 * static_cast<double>(BK_GYRO_RAD_S_PER_COUNT));
  EXPECT_NEAR(kf.angle_rad, tilt, 0.02);
}

TEST(KalmanFilter, TracksAnAngleBetterThanEitherSensor) {
  // A body swinging 0.2 rad at 0.5 Hz for 120 s; gyro with white noise and a
  // bias, accelerometer angle with white noise and lateral-acceleration
  // error; the paper's tuning.
  const double dt = 0.02, bias = 0.03;
  std::mt19937 rng(11);
  std::normal_distribution<double> n01(0, 1);
  bk_kalman kf;
  bk_kalman_init(&kf, BK_Q_ANGLE_DEFAULT, BK_Q_GYRO_DEFAULT, BK_R_ANGLE_DEFAULT, 0);
  double gyro_angle = 0, se_kalman = 0, se_accel = 0;
  int count = 0;
  const double w = 2 * kPi * 0.5;
  for (int k = 1; k < 6000; ++k) {
    const double t = k * dt;
    const double theta = 0.2 * std::sin(w * t), theta_dot = 0.2 * w * std::cos(w * t);
    const double gyro = theta_dot + bias + 0.02 * n01(rng);
    const double accel = theta + 0.05 * n01(rng) + 0.03 * std::sin(3 * w * t);
    bk_kalman_predict(&kf, static_cast<float>(gyro), static_cast<float>(dt));
    bk_kalman_correct(&kf, static_cast<float>(accel));
    gyro_angle += gyro * dt;
    if (t > 30) {
      se_kalman += (kf.angle_rad - theta) * (kf.angle_rad - theta);
      se_accel += (accel - theta) * (accel - theta);
      ++count;
    }
  }
  const double rms_kalman = std::sqrt(se_kalman / count), rms_accel = std::sqrt(se_accel / count);
  EXPECT_LT(rms_kalman, 0.5 * rms_accel);
  EXPECT_LT(rms_kalman, 0.02);
  // The integrated gyro drifted by bias * t (3.6 rad after 120 s).
  EXPECT_GT(std::abs(gyro_angle), 3.0);
  EXPECT_NEAR(kf.bias_rad_s, bias, 0.01);
}

TEST(ImuConversion, DataSheetScales) {
  // ADXL203: 1000 mV/g around 2.5 V; a 5 V 10-bit ADC reads 204.8 counts/g.
  EXPECT_NEAR(bk_accel_g(512 + 204.8f, 512), 1.0, 1e-6);
  EXPECT_NEAR(bk_accel_g(512 - 102.4f, 512), -0.5, 1e-6);
  // ADXRS300: 5 mV/(deg/s): 100 deg/s is 0.5 V, 102.4 counts.
  EXPECT_NEAR(bk_gyro_rad_s(512 + 102.4f, 512), 100 * kPi / 180, 1e-5);
  EXPECT_NEAR(BK_NOMINAL_ZERO_COUNTS, 512.0, 0);
  // A ratiometric zero: the A0 reading of a reference that sits off 2.5 V.
  EXPECT_NEAR(bk_gyro_rad_s(520, 520), 0.0, 0);
}

// Another IMU's sensitivities and zeros, from its data sheet: the paper's
// numbers give back bk_accel_g and bk_gyro_rad_s exactly, and a sensor with
// another scale and another zero reads its own volts back in g and rad/s.
TEST(ImuConversion, AnotherImusSensitivitiesAndZerosComeFromItsDataSheet) {
  bk_imu paper{};
  bk_imu_init(&paper, 1.0f, 2.5f, 0.005f, 2.5f);
  for (float counts = 0; counts <= 1023; counts += 7.3f) {
    EXPECT_FLOAT_EQ(bk_imu_accel_g(&paper, counts, 509), bk_accel_g(counts, 509));
    EXPECT_FLOAT_EQ(bk_imu_gyro_rad_s(&paper, counts, 509), bk_gyro_rad_s(counts, 509));
  }
  // An ADXL335-like accelerometer (0.3 V/g at 1.5 V on this board's 5 V ADC)
  // and an ADXRS150-like gyro (12.5 mV/(deg/s) at 2.45 V).
  bk_imu other{};
  bk_imu_init(&other, 0.3f, 1.5f, 0.0125f, 2.45f);
  auto counts_of = [](double volts) { return static_cast<float>(volts / 5.0 * 1024); };
  const float reference = counts_of(2.5);
  EXPECT_NEAR(bk_imu_accel_g(&other, counts_of(1.5 + 0.3 * 0.7), reference), 0.7, 1e-5);
  EXPECT_NEAR(bk_imu_accel_g(&other, counts_of(1.5), reference), 0.0, 1e-5);
  EXPECT_NEAR(bk_imu_gyro_rad_s(&other, counts_of(2.45 - 0.0125 * 40), reference), -40 * kPi / 180,
              1e-5);
  // Still ratiometric: a reference 8 counts high moves every zero with it.
  EXPECT_NEAR(bk_imu_gyro_rad_s(&other, counts_of(2.45) + 8, reference + 8), 0.0, 1e-5);
}

TEST(ImuConversion, Eq21AngleFromTheSensorModel) {
  // At rest the IMU's axes read ax = g sin(theta), ay = -g cos(theta)
  // (x along the inertial x, y along the inertial -y).
  for (double theta : {-1.2, -0.3, 0.0, 0.07, 0.5, 1.4}) {
    const double ax_V = 2.5 + std::sin(theta), ay_V = 2.5 - std::cos(theta);
    const float ax = bk_accel_g(static_cast<float>(ax_V / 5.0 * 1024), 512);
    const float ay = bk_accel_g(static_cast<float>(ay_V / 5.0 * 1024), 512);
    EXPECT_NEAR(bk_accel_angle_rad(ax, ay), theta, 1e-5) << theta;
  }
  // Upside-down and lying flat are not confused with upright.
  EXPECT_NEAR(bk_accel_angle_rad(0.0f, 1.0f), kPi, 1e-6);
  EXPECT_NEAR(bk_accel_angle_rad(1.0f, 0.0f), kPi / 2, 1e-6);
}

// The paper's Figure 6: wheels held still on the ground, the body swinging.
// The encoder sees the wheel turn relative to the body, w_enc = -theta_dot;
// eq. 22 must give an inertial wheel rate of zero, and an angle of zero.
struct SwingResult {
  double rms_w_coupled = 0, rms_w_enc = 0, rms_w_unaligned = 0;
  double max_angle = 0;         // of the wheel's inertial angle from eq. 22 integrated
  double max_filter_error = 0;  // of the filter's body angle
};

SwingResult swing_over_fixed_wheels(int cpr, double amplitude, double freq_hz, double gyro_noise) {
  const double dt = 0.02, bias = 0.02;
  const float rad_per_count = static_cast<float>(2 * kPi / cpr);
  std::mt19937 rng(3);
  std::normal_distribution<double> n01(0, 1);
  bk_kalman kf;
  bk_kalman_init(&kf, BK_Q_ANGLE_DEFAULT, BK_Q_GYRO_DEFAULT, BK_R_ANGLE_DEFAULT, 0);
  bk_wheel wheel;
  bk_wheel_init(&wheel);
  SwingResult r;
  double ss_c = 0, ss_e = 0, ss_u = 0;
  int count = 0;
  std::int32_t prev_counts = 0;
  const double w = 2 * kPi * freq_hz;
  for (int k = 0; k < 3000; ++k) {
    const double t = k * dt;
    const double theta = amplitude * std::sin(w * t), theta_dot = amplitude * w * std::cos(w * t);
    // The wheel's inertial angle is 0: the encoder reads phi - theta = -theta.
    const auto counts = static_cast<std::int32_t>(std::floor(-theta / (2 * kPi) * cpr + 0.5));
    bk_kalman_predict(&kf, static_cast<float>(theta_dot + bias + gyro_noise * n01(rng)),
                      static_cast<float>(dt));
    bk_kalman_correct(&kf, static_cast<float>(theta + 0.01 * n01(rng)));
    float phi = 0, rate = 0;
    bk_wheel_update(&wheel, counts, rad_per_count, kf.angle_rad, kf.rate_rad_s,
                    static_cast<float>(dt), &phi, &rate);
    const double w_enc = (counts - prev_counts) * static_cast<double>(rad_per_count) / dt;
    prev_counts = counts;
    if (t > 20) {  // the bias has converged
      ss_c += static_cast<double>(rate) * rate;
      ss_e += w_enc * w_enc;
      const double unaligned = bk_wheel_rate_rad_s(static_cast<float>(w_enc), kf.rate_rad_s);
      ss_u += unaligned * unaligned;
      r.max_angle = std::max(r.max_angle, std::abs(static_cast<double>(phi)));
      r.max_filter_error =
          std::max(r.max_filter_error, std::abs(static_cast<double>(kf.angle_rad) - theta));
      ++count;
    }
  }
  r.rms_w_coupled = std::sqrt(ss_c / count);
  r.rms_w_enc = std::sqrt(ss_e / count);
  r.rms_w_unaligned = std::sqrt(ss_u / count);
  return r;
}

TEST(EncoderCoupling, Figure6WheelsFixedBodySwingingGivesZeroWheelRate) {
  // A fine encoder and a quiet gyro isolate the coupling's arithmetic: the
  // encoder rate alone is the swing's (RMS 0.2 * 2 pi / sqrt 2 = 0.89 rad/s).
  SwingResult fine = swing_over_fixed_wheels(1 << 16, 0.2, 1.0, 0.0);
  EXPECT_NEAR(fine.rms_w_enc, 0.2 * 2 * kPi / std::sqrt(2.0), 0.02);
  EXPECT_LT(fine.rms_w_coupled, 0.02 * fine.rms_w_enc);
  // Pairing the encoder's interval mean with the body rate at its end only
  // (half a period apart) leaves omega^2 A dt / 2 / sqrt 2 = 0.056 rad/s.
  EXPECT_GT(fine.rms_w_unaligned, 2 * fine.rms_w_coupled);
  // The wheel angle's error is the filter's angle error and half a count.
  EXPECT_LT(fine.max_angle, fine.max_filter_error + kPi / (1 << 16) + 1e-6);
}

TEST(EncoderCoupling, Figure6WithThePapersEncoderIsBoundedByQuantisation) {
  // 128 counts per turn at 0.02 s: one count is 2.45 rad/s of w_enc, and the
  // fast swing of the paper's second half. The coupled rate's error is the
  // quantisation (a uniform count error at both ends: step / sqrt 6) and the
  // gyro noise, not the swing.
  const int cpr = 128;
  const double step = 2 * kPi / cpr / 0.02;
  SwingResult r = swing_over_fixed_wheels(cpr, 0.3, 2.0, 0.02);
  EXPECT_GT(r.rms_w_enc, 2.0);  // 0.3 * 4 pi / sqrt 2 = 2.67 rad/s of swing
  EXPECT_LT(r.rms_w_coupled, 1.2 * std::hypot(step / std::sqrt(6.0), 0.02));
  EXPECT_LT(r.max_angle, r.max_filter_error + kPi / cpr + 1e-6);
}

}  // namespace kalman_test
}  // namespace boram
