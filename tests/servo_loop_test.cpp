// The servo loop the logging firmware runs (src/onboard/boram_servo.c),
// against values worked by hand (a proportional loop) and against the
// difference equation computed on its own in double (a lead-lag, a
// third-order controller): the rounding to duty steps, the clip at 255 with
// the history kept unclipped, what is not a number, the checks of a BP_SERVO.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "onboard/boram_servo.h"

namespace servo_loop_test {

bp_servo controller(std::uint8_t order, std::int16_t step_counts, std::vector<float> b,
                    std::vector<float> a) {
  bp_servo c{};
  c.order = order;
  c.step_counts = step_counts;
  for (std::size_t j = 0; j < b.size(); ++j) c.b[j] = b[j];
  for (std::size_t j = 0; j < a.size(); ++j) c.a[j] = a[j];
  return c;
}

// The duty of one output: rounded half away from zero, clipped to +-255.
int duty_of(double u) {
  if (u >= 255) return 255;
  if (u <= -255) return -255;
  return static_cast<int>(std::lround(u));
}

// u_k = sum_j b_j e_{k-j} - sum_{j>=1} a_j u_{k-j} over whole sequences
// (zero before k = 0), in double, the outputs unclipped (or, with
// `clip_history`, as applied: the anti-windup the loop does not have).
std::vector<double> reference(const bp_servo& c, const std::vector<int>& enc,
                              bool clip_history = false) {
  std::vector<double> e, u;
  for (std::size_t k = 0; k < enc.size(); ++k) {
    e.push_back(static_cast<double>(c.step_counts) - enc[k]);
    double v = 0;
    for (std::size_t j = 0; j <= c.order && j <= k; ++j) v += double{c.b[j]} * e[k - j];
    for (std::size_t j = 1; j <= c.order && j <= k; ++j) v -= double{c.a[j - 1]} * u[k - j];
    u.push_back(clip_history ? duty_of(v) : v);
  }
  return u;
}

std::vector<int> run(const bp_servo& c, const std::vector<int>& enc) {
  bs_loop s;
  bs_loop_reset(&s);
  std::vector<int> d;
  for (int counts : enc) d.push_back(bs_loop_step(&s, &c, static_cast<std::int16_t>(counts)));
  return d;
}

// An encoder path: towards the step and past it, then back, with a pause.
std::vector<int> path(int n) {
  std::vector<int> enc;
  for (int k = 0; k < n; ++k) {
    const double t = k / static_cast<double>(n);
    enc.push_back(static_cast<int>(std::lround(140 * std::sin(3.0 * t) * std::exp(-t))));
  }
  return enc;
}

// Compares the loop with the reference: equal where the double value is
// clear of a rounding boundary (x.5) by more than float's error, within one
// step where it is not. Returns the outputs that were that close.
int expect_matches(const std::vector<int>& got, const std::vector<double>& want) {
  EXPECT_EQ(got.size(), want.size());
  int close = 0;
  for (std::size_t k = 0; k < got.size() && k < want.size(); ++k) {
    const double frac = std::fabs(want[k] - std::trunc(want[k]));
    if (std::fabs(want[k]) < 255 && std::fabs(frac - 0.5) < 1e-3) {
      ++close;
      EXPECT_LE(std::abs(got[k] - duty_of(want[k])), 1) << "sample " << k;
    } else {
      EXPECT_EQ(got[k], duty_of(want[k])) << "sample " << k << ", u " << want[k];
    }
  }
  return close;
}

// Order 0: u = b0 (step - counts), worked by hand.
TEST(ServoLoop, ProportionalLoopByHand) {
  const bp_servo c = controller(0, 100, {2.5f}, {});
  //                                 e: 100  90   63   1  0  -1   -150  -49  150
  EXPECT_EQ(run(c, {0, 10, 37, 99, 100, 101, 250, 149, -50}),
            (std::vector<int>{250, 225, 158, 3, 0, -3, -255, -123, 255}));
  // A negative step: the sign of the error follows it.
  const bp_servo down = controller(0, -20, {-1.25f}, {});
  EXPECT_EQ(run(down, {0, -20, -24, 200}), (std::vector<int>{25, 0, -5, 255}));
}

// C(z) = K (z - z0) / (z - p0): u_k = K e_k - K z0 e_{k-1} + p0 u_{k-1}. The
// error is large enough at first that the loop saturates, and then the
// history must be the unclipped u (no anti-windup): the test checks that the
// clipped history would have given other duties.
TEST(ServoLoop, LeadLagMatchesItsDifferenceEquationWithTheHistoryUnclipped) {
  const float k = 6.5f, z0 = 0.84f, p0 = 0.607f;
  const bp_servo c = controller(1, 128, {k, -k * z0}, {-p0});
  const std::vector<int> enc = path(300);
  const std::vector<int> got = run(c, enc);
  const std::vector<double> want = reference(c, enc);
  EXPECT_LE(expect_matches(got, want), 3);
  int saturated = 0, windup_differs = 0;
  const std::vector<double> clipped = reference(c, enc, true);
  for (std::size_t i = 0; i < got.size(); ++i) {
    if (std::abs(got[i]) == 255) ++saturated;
    if (duty_of(clipped[i]) != duty_of(want[i])) ++windup_differs;
  }
  EXPECT_GT(saturated, 10);
  EXPECT_GT(windup_differs, 5);
}

// The paper's sisotool design has two poles; a third-order controller uses
// every coefficient the loop holds.
TEST(ServoLoop, ThirdOrderMatchesItsDifferenceEquation) {
  const bp_servo c = controller(3, -64, {4.1f, -3.3f, -1.9f, 1.7f}, {-0.9f, 0.05f, 0.12f});
  std::vector<int> enc = path(400);
  for (int& v : enc) v = -v / 2;
  const std::vector<int> got = run(c, enc);
  EXPECT_LE(expect_matches(got, reference(c, enc)), 3);
  // The history starts from rest again after a reset.
  EXPECT_EQ(run(c, enc), got);
}

// An order past BP_SERVO_MAX_ORDER runs as BP_SERVO_MAX_ORDER (the firmware
// refuses it before: bs_servo_valid); the entries past order are not used.
TEST(ServoLoop, OrderAndEntriesPastItAreHonoured) {
  // Small dyadic coefficients: float and double are both exact here.
  bp_servo c = controller(1, 50, {3, -2, 1000, 1000}, {-0.5f, 1000, 1000});
  const std::vector<int> enc = {0, 5, 12, 20, 31, 40, 44};
  std::vector<int> want;
  for (double u : reference(c, enc)) want.push_back(duty_of(u));
  EXPECT_EQ(run(c, enc), want);
  bp_servo big = controller(BP_SERVO_MAX_ORDER, 50, {3, -2, 0.5f, 0.25f}, {-0.5f, 0.1f, 0.2f});
  bp_servo over = big;
  over.order = BP_SERVO_MAX_ORDER + 1;
  EXPECT_EQ(run(over, enc), run(big, enc));
}

// What is not a number gives 0 (the motor braked, not driven); an infinite
// output clips like any other.
TEST(ServoLoop, NotANumberGivesZeroAndInfinityClips) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  EXPECT_EQ(run(controller(0, 10, {nan}, {}), {0, 3}), (std::vector<int>{0, 0}));
  // inf * 0 is NaN: 0 when the error is zero.
  EXPECT_EQ(run(controller(0, 10, {inf}, {}), {0, 10, 20}), (std::vector<int>{255, 0, -255}));
  // An unstable controller grows to infinity and stays clipped.
  const std::vector<int> d = run(controller(1, 1, {1, 0}, {-3}), std::vector<int>(200, 0));
  EXPECT_EQ(d.back(), 255);
}

TEST(ServoLoop, ValidityOfAServoMessage) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  const bp_servo p = controller(0, 1, {2}, {});
  EXPECT_TRUE(bs_servo_valid(&p));
  bp_servo c = controller(3, 1, {1, 2, 3, 4}, {0.1f, 0.2f, 0.3f});
  EXPECT_TRUE(bs_servo_valid(&c));
  c.order = BP_SERVO_MAX_ORDER + 1;
  EXPECT_FALSE(bs_servo_valid(&c));
  c.order = 3;
  c.b[3] = nan;
  EXPECT_FALSE(bs_servo_valid(&c));
  c.b[3] = 4;
  c.a[2] = -inf;
  EXPECT_FALSE(bs_servo_valid(&c));
  // Past the order, nothing is used or checked.
  c.order = 2;
  EXPECT_TRUE(bs_servo_valid(&c));
  c.order = 0;
  c.b[1] = inf;
  c.a[0] = nan;
  EXPECT_TRUE(bs_servo_valid(&c));
  c.b[0] = inf;
  EXPECT_FALSE(bs_servo_valid(&c));
}

}  // namespace servo_loop_test
