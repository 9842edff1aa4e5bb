// core/fitted_curves against derivatives taken numerically from the models'
// angles (core/drop_weight.hpp's piecewise model, the spin-up's closed form).
#include "core/fitted_curves.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "core/constants.hpp"

namespace boram {
namespace fitted_curves_test {

TEST(FittedCurves, DropWeightRateIsTheDerivativeOfTheAngleModel) {
  DropWeightParams p;
  p << 0.3, 1.0, 2.2, 26.0, -3.5;  // c, t0, td, a1, a2 (stops at td + 26*1.2/3.5)
  const double h = 1e-6;
  for (double t = 0; t < 14; t += 0.0137) {
    double numeric = (drop_weight_angle(t + h, p) - drop_weight_angle(t - h, p)) / (2 * h);
    EXPECT_NEAR(drop_weight_rate(t, p), numeric, 1e-5) << t;
  }
}

TEST(FittedCurves, SpinUpSpeedIsTheDerivativeOfTheClosedFormAngle) {
  TorqueSpeedCurve c;
  c.start_s = 4;
  c.start_offset_s = 0.01;
  c.time_constant_s = 0.18;
  c.final_speed_rad_s = 12.5;
  // theta(tau) = w_inf (tau - T (1 - e^(-tau/T))), core/torque_speed.hpp.
  auto theta = [&](double t) {
    double tau = t - c.start_s - c.start_offset_s;
    if (tau < 0) return 0.0;
    return c.final_speed_rad_s *
           (tau - c.time_constant_s * (1 - std::exp(-tau / c.time_constant_s)));
  };
  const double h = 1e-6;
  for (double t = 3.5; t < 6; t += 0.0311) {
    EXPECT_NEAR(spin_up_speed(c, t), (theta(t + h) - theta(t - h)) / (2 * h), 1e-5) << t;
  }
  c.intercept_Nm = 0.0106;
  c.slope_Nm_s_per_rad = -0.00148;
  EXPECT_DOUBLE_EQ(torque_speed_line(c, 0), 0.0106);
  EXPECT_NEAR(torque_speed_line(c, 0.0106 / 0.00148), 0, 1e-15);
}

TEST(FittedCurves, DifferenceRateIsExactForQuadraticsAndAveragesQuantisation) {
  std::vector<double> t, a, q;
  for (int i = 0; i < 1000; ++i) {
    t.push_back(0.002 * i);
    a.push_back(1 + 3 * t.back() + 4 * t.back() * t.back());
    q.push_back(std::floor(a.back() / 0.05) * 0.05);
  }
  auto rate = difference_rate(t, a, 0.02);
  for (std::size_t i = 0; i < t.size(); ++i) {
    double exact = 3 + 8 * t[i];
    // Central (exact) away from the ends; one-sided within half a window of them.
    double tol = (i < 5 || i + 5 >= t.size()) ? 8 * 0.02 : 1e-9;
    EXPECT_NEAR(rate[i], exact, tol) << i;
  }
  // Quantised angle: over a window w the rate is within q / w of the truth.
  auto wide = difference_rate(t, q, 0.1);
  for (std::size_t i = 25; i + 25 < t.size(); ++i) {
    EXPECT_NEAR(wide[i], 3 + 8 * t[i], 0.05 / 0.1 + 1e-9) << i;
  }
}

// A slow wheel on 128 counts (1.5 rad/s, 1.5 counts per 50 ms window): the
// difference over a window jumps by a count per window (half the speed); the
// rate timed over 3 counts stays within a sample period over the 0.098 s those
// take (2 %).
TEST(FittedCurves, CountTimedRateHasNoCountBands) {
  const double count = 2 * kPi / 128;
  std::vector<double> t, slow;
  for (int i = 0; i < 1500; ++i) {
    t.push_back(0.002 * i);
    slow.push_back(std::floor(1.5 * t.back() / count) * count);
  }
  auto diff = difference_rate(t, slow, 0.05);
  double worst_diff = 0;
  for (std::size_t i = 13; i + 13 < t.size(); ++i) {
    worst_diff = std::max(worst_diff, std::abs(diff[i] - 1.5));
  }
  EXPECT_GT(worst_diff, 0.5);
  TimedRates timed = count_timed_rate(t, slow, count, 3);
  ASSERT_GT(timed.t_s.size(), 30u);
  for (std::size_t k = 0; k < timed.t_s.size(); ++k) {
    EXPECT_NEAR(timed.rate_rad_s[k], 1.5, 1.5 * 0.002 / (3 * count / 1.5) * 1.01) << k;
    if (k > 0) {
      EXPECT_GT(timed.t_s[k], timed.t_s[k - 1]);
    }
  }
  // Backwards, several counts a row: the sign follows the motion.
  std::vector<double> fast;
  for (double x : t) fast.push_back(-std::floor(40 * x / count) * count);
  TimedRates back = count_timed_rate(t, fast, count, 10);
  ASSERT_FALSE(back.t_s.empty());
  for (double r : back.rate_rad_s) EXPECT_NEAR(r, -40, 40 * 0.08) << r;
  EXPECT_TRUE(count_timed_rate(t, std::vector<double>(t.size(), 0.0), count, 3).t_s.empty());
}

}  // namespace fitted_curves_test
}  // namespace boram
