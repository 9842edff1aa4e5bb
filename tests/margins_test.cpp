// Stability margins of the discrete loop broken at the plant input
// (src/core/margins.hpp), against closed forms for a first-order plant, the
// closed loop's own poles and delayed loops, and the paper's robot.
#include "core/margins.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <limits>

#include "cli_runner.hpp"
#include "core/balance_model.hpp"
#include "core/constants.hpp"
#include "core/error.hpp"
#include "formats/params.hpp"

namespace boram {
namespace margins_test {

double radius(const Eigen::MatrixXd& M) { return M.eigenvalues().cwiseAbs().maxCoeff(); }

// The loop with the input delayed by `d` whole samples: the plant's state
// augmented with the d inputs still on their way (u[k-d] reaches the plant).
double delayed_radius(const Eigen::MatrixXd& Ad, const Eigen::VectorXd& Bd,
                      const Eigen::RowVectorXd& K, int d) {
  const Eigen::Index n = Ad.rows();
  if (d == 0) return radius(Ad - Bd * K);
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n + d, n + d);
  M.topLeftCorner(n, n) = Ad;
  M.block(0, n + d - 1, n, 1) = Bd;  // the oldest input acts on the plant
  // The newest input, -K x[k], enters the chain; the rest move one along.
  M.block(n, 0, 1, n) = -K;
  for (int i = 1; i < d; ++i) M(n + i, n + i - 1) = 1;
  return radius(M);
}

// x[k+1] = a x + b u, u = -g x: L(z) = g b / (z - a). Unstable for a > 1.
struct FirstOrder {
  double a, b, g, ts;
  Eigen::MatrixXd Ad() const { return Eigen::MatrixXd::Constant(1, 1, a); }
  Eigen::VectorXd Bd() const { return Eigen::VectorXd::Constant(1, b); }
  Eigen::RowVectorXd K() const { return Eigen::RowVectorXd::Constant(1, g); }
};

TEST(LoopMargins, FirstOrderUnstablePlantMatchesItsClosedForms) {
  const FirstOrder p{1.2, 0.5, 1.0, 0.01};  // closed-loop pole 0.7
  const LoopMargins m = loop_margins(p.Ad(), p.Bd(), p.K(), p.ts);
  // The closed-loop pole a - k g b is inside the unit circle for
  // k in ((a - 1) / (g b), (a + 1) / (g b)).
  EXPECT_NEAR(m.gain_margin_lower, (p.a - 1) / (p.g * p.b), 1e-9);
  EXPECT_NEAR(m.gain_margin_upper, (p.a + 1) / (p.g * p.b), 1e-9);
  EXPECT_NEAR(m.gain_margin_lower_at_rad_s, 0, 1e-12);          // z = 1
  EXPECT_NEAR(m.gain_margin_upper_at_rad_s, kPi / p.ts, 1e-6);  // z = -1
  // |e^(j theta) - a| = g b at the gain crossover:
  // cos theta = (1 + a^2 - (g b)^2) / (2 a).
  const double theta = std::acos((1 + p.a * p.a - p.g * p.b * p.g * p.b) / (2 * p.a));
  ASSERT_EQ(m.gain_crossovers_rad_s.size(), 1u);
  EXPECT_NEAR(m.gain_crossovers_rad_s[0] * p.ts, theta, 1e-9);
  // arg L = -arg(e^(j theta) - a), so the phase margin is 180 deg - that.
  const double pm_deg =
      180.0 - std::arg(std::polar(1.0, theta) - std::complex<double>(p.a, 0)) * 180.0 / kPi;
  EXPECT_NEAR(m.phase_margin_deg, pm_deg, 1e-7);
  EXPECT_NEAR(m.delay_margin_s, pm_deg * kPi / 180.0 / (theta / p.ts), 1e-9);
}

TEST(LoopMargins, FirstOrderStablePlantHasNoLowerMargin) {
  const FirstOrder p{0.5, 1.0, 0.4, 0.05};  // |L| < 1 everywhere: no gain crossover
  const LoopMargins m = loop_margins(p.Ad(), p.Bd(), p.K(), p.ts);
  EXPECT_EQ(m.gain_margin_lower, 0);
  EXPECT_NEAR(m.gain_margin_upper, (p.a + 1) / (p.g * p.b), 1e-9);
  EXPECT_TRUE(m.gain_crossovers_rad_s.empty());
  EXPECT_TRUE(std::isinf(m.phase_margin_deg));
  EXPECT_TRUE(std::isinf(m.delay_margin_s));
}

TEST(LoopMargins, RefusesAnUnstableLoopAndSizesThatDoNotMatch) {
  const FirstOrder p{1.2, 0.5, 0.1, 0.01};  // pole 1.15
  EXPECT_THROW(loop_margins(p.Ad(), p.Bd(), p.K(), p.ts), Error);
  EXPECT_THROW(loop_margins(Eigen::MatrixXd::Identity(2, 2) * 0.5, p.Bd(), p.K(), p.ts), Error);
  const FirstOrder q{0.5, 1.0, 0.4, 0.05};
  EXPECT_THROW(loop_margins(q.Ad(), q.Bd(), q.K(), 0), Error);
}

class PapersRobot : public ::testing::Test {
 protected:
  void SetUp() override {
    // The paper's mechanics (eqs. 18-19), as the independent computation below.
    const ParamSet set = ParamSet::load({testing::source_path("datasets/boram-paper/robot.toml")});
    RobotParams p = robot_params(set);
    p.mechanics = BalanceMechanics::kPaper;
    d_ = design_balance_controller(p, 0.02, LqrWeights{});
    Ad_ = d_.Ad;
    Bd_ = d_.Bd;
    K_ = d_.K;
  }
  BalanceDesign d_;
  Eigen::MatrixXd Ad_;
  Eigen::VectorXd Bd_;
  Eigen::RowVectorXd K_;
};

// Put back into their equations: at each gain margin the closed loop with
// the scaled gain has a pole on the unit circle, inside the interval it is
// stable, outside it is not.
TEST_F(PapersRobot, GainMarginsPutAPoleOnTheUnitCircle) {
  const LoopMargins m = loop_margins(Ad_, Bd_, K_, 0.02);
  ASSERT_GT(m.gain_margin_lower, 0);  // the robot falls without feedback
  ASSERT_LT(m.gain_margin_lower, 1);
  ASSERT_GT(m.gain_margin_upper, 1);
  ASSERT_TRUE(std::isfinite(m.gain_margin_upper));
  for (double k : {m.gain_margin_lower, m.gain_margin_upper}) {
    EXPECT_NEAR(radius(Ad_ - k * Bd_ * K_), 1.0, 1e-7) << k;
  }
  EXPECT_LT(radius(Ad_ - m.gain_margin_lower * 1.001 * Bd_ * K_), 1.0);
  EXPECT_GT(radius(Ad_ - m.gain_margin_lower * 0.999 * Bd_ * K_), 1.0);
  EXPECT_LT(radius(Ad_ - m.gain_margin_upper * 0.999 * Bd_ * K_), 1.0);
  EXPECT_GT(radius(Ad_ - m.gain_margin_upper * 1.001 * Bd_ * K_), 1.0);
  // No other factor in between reaches the unit circle.
  for (double k = m.gain_margin_lower * 1.01; k < m.gain_margin_upper * 0.99; k *= 1.01) {
    EXPECT_LT(radius(Ad_ - k * Bd_ * K_), 1.0) << k;
  }
}

// The phase margin is where |L| = 1; the loop rotated by exactly that phase
// passes through -1.
TEST_F(PapersRobot, PhaseMarginIsAtUnitLoopGain) {
  const LoopMargins m = loop_margins(Ad_, Bd_, K_, 0.02);
  ASSERT_FALSE(m.gain_crossovers_rad_s.empty());
  const std::complex<double> l = loop_response(Ad_, Bd_, K_, 0.02, m.phase_margin_at_rad_s);
  EXPECT_NEAR(std::abs(l), 1.0, 1e-9);
  const std::complex<double> rotated = l * std::polar(1.0, -m.phase_margin_deg * kPi / 180.0);
  EXPECT_NEAR(rotated.real(), -1.0, 1e-9);
  EXPECT_NEAR(rotated.imag(), 0.0, 1e-9);
}

// A delay of whole samples is exactly z^-d on the sampled loop: the loop
// stays stable with every whole-sample delay below the delay margin and
// loses stability with the first one above it.
TEST_F(PapersRobot, DelayMarginSeparatesStableAndUnstableDelayedLoops) {
  const double ts = 0.02;
  const LoopMargins m = loop_margins(Ad_, Bd_, K_, ts);
  const int below = static_cast<int>(std::floor(m.delay_margin_s / ts));
  ASSERT_GE(below, 1);
  for (int d = 0; d <= below; ++d) EXPECT_LT(delayed_radius(Ad_, Bd_, K_, d), 1.0) << d;
  EXPECT_GT(delayed_radius(Ad_, Bd_, K_, below + 1), 1.0);
  // The same at a finer period, where the delay is resolved in 5 ms steps.
  const BalanceDesign fine = design_balance_controller(
      robot_params(ParamSet::load({testing::source_path("datasets/boram-paper/robot.toml")})),
      0.005, LqrWeights{});
  const LoopMargins mf = loop_margins(fine.Ad, fine.Bd, fine.K, 0.005);
  const int fine_below = static_cast<int>(std::floor(mf.delay_margin_s / 0.005));
  EXPECT_LT(delayed_radius(fine.Ad, fine.Bd, fine.K, fine_below), 1.0);
  EXPECT_GT(delayed_radius(fine.Ad, fine.Bd, fine.K, fine_below + 1), 1.0);
}

// An independent computation for the paper's robot in the paper's mechanics at
// its default design (Q = diag(100, 100, 1, 1), R = 1, Ts = 20 ms), quoted to
// the digits given:
// lower gain margin 0.52, upper 5.96, phase margin 50 deg, delay margin 60 ms.
TEST_F(PapersRobot, MatchesTheIndependentComputation) {
  const LoopMargins m = loop_margins(Ad_, Bd_, K_, 0.02);
  EXPECT_NEAR(m.gain_margin_lower, 0.52, 0.005);
  EXPECT_NEAR(m.gain_margin_upper, 5.96, 0.005);
  EXPECT_NEAR(m.phase_margin_deg, 50, 0.5);
  EXPECT_NEAR(m.delay_margin_s, 0.060, 0.0005);
}

TEST_F(PapersRobot, FrequencyResponseIsTheLoopAtEachFrequency) {
  const auto r = loop_frequency_response(Ad_, Bd_, K_, 0.02, 0.1, 200);
  ASSERT_EQ(r.size(), 200u);
  EXPECT_NEAR(r.front().omega_rad_s, 0.1, 1e-12);
  EXPECT_NEAR(r.back().omega_rad_s, kPi / 0.02, 1e-9);
  for (std::size_t i = 1; i < r.size(); ++i) {
    const std::complex<double> l = loop_response(Ad_, Bd_, K_, 0.02, r[i].omega_rad_s);
    EXPECT_NEAR(r[i].magnitude, std::abs(l), 1e-12 * std::abs(l));
    // Unwrapped: the same angle up to whole turns, and no jump of a half turn.
    const double turns = (r[i].phase_deg - std::arg(l) * 180 / kPi) / 360.0;
    EXPECT_NEAR(turns, std::round(turns), 1e-9);
    EXPECT_LT(std::abs(r[i].phase_deg - r[i - 1].phase_deg), 180.0);
  }
}

}  // namespace margins_test
}  // namespace boram
