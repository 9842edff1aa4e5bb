// The linear-system tools against closed forms and independent algorithms.
#include "core/control.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.hpp"

namespace boram {
namespace control_test {

// The Riccati recursion P <- Q + A'PA - A'PB (R + B'PB)^-1 B'PA iterated to
// convergence: a different algorithm from the doubling in solve_dare.
Eigen::MatrixXd riccati_recursion(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                                  const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R) {
  Eigen::MatrixXd P = Q;
  for (int k = 0; k < 200000; ++k) {
    Eigen::MatrixXd S = R + B.transpose() * P * B;
    Eigen::MatrixXd next =
        Q + A.transpose() * P * A - A.transpose() * P * B * S.inverse() * B.transpose() * P * A;
    if ((next - P).norm() <= 1e-15 * next.norm()) return next;
    P = next;
  }
  return P;
}

TEST(ZeroOrderHold, ScalarClosedForm) {
  // x' = a x + b u: Ad = e^(a T), Bd = (e^(a T) - 1) b / a.
  Eigen::MatrixXd A(1, 1), B(1, 1);
  A << -3.0;
  B << 2.0;
  DiscreteSystem d = zero_order_hold(A, B, 0.1);
  EXPECT_NEAR(d.Ad(0, 0), std::exp(-0.3), 1e-15);
  EXPECT_NEAR(d.Bd(0, 0), (std::exp(-0.3) - 1) * 2.0 / -3.0, 1e-15);
}

TEST(ZeroOrderHold, DoubleIntegratorClosedForm) {
  Eigen::MatrixXd A(2, 2), B(2, 1);
  A << 0, 1, 0, 0;
  B << 0, 1;
  const double T = 0.02;
  DiscreteSystem d = zero_order_hold(A, B, T);
  EXPECT_NEAR(d.Ad(0, 1), T, 1e-15);
  EXPECT_NEAR(d.Ad(0, 0), 1, 1e-15);
  EXPECT_NEAR(d.Bd(0, 0), T * T / 2, 1e-15);
  EXPECT_NEAR(d.Bd(1, 0), T, 1e-15);
}

TEST(ZeroOrderHold, RejectsBadPeriod) {
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(1, 1), B = A;
  EXPECT_THROW(zero_order_hold(A, B, 0.0), Error);
  EXPECT_THROW(zero_order_hold(A, B, -1.0), Error);
  EXPECT_THROW(zero_order_hold(A, B, std::nan("")), Error);
}

TEST(Controllability, RankAndUncontrollableMode) {
  Eigen::MatrixXd A(2, 2), B(2, 1);
  A << 1, 1, 0, 1;
  B << 0, 1;
  EXPECT_EQ(controllability(A, B).rank, 2);
  B << 1, 0;  // the second state is never reached
  Controllability c = controllability(A, B);
  EXPECT_EQ(c.rank, 1);
  EXPECT_TRUE(std::isinf(c.condition_number));
}

TEST(Dare, ScalarClosedForm) {
  // p = a^2 p - a^2 b^2 p^2 / (r + b^2 p) + q  =>  b^2 p^2 + (r - a^2 r - q b^2) p - q r = 0.
  const double a = 1.2, b = 0.5, q = 2.0, r = 3.0;
  Eigen::MatrixXd A(1, 1), B(1, 1), Q(1, 1), R(1, 1);
  A << a;
  B << b;
  Q << q;
  R << r;
  const double bb = b * b, lin = r - a * a * r - q * bb;
  const double p = (-lin + std::sqrt(lin * lin + 4 * bb * q * r)) / (2 * bb);
  DareSolution s = solve_dare(A, B, Q, R);
  EXPECT_NEAR(s.P(0, 0), p, 1e-12 * p);
  EXPECT_NEAR(dlqr_gain(A, B, R, s.P)(0, 0), a * b * p / (r + bb * p), 1e-12);
}

TEST(Dare, SolutionSatisfiesItsEquationAndMatchesRecursion) {
  Eigen::MatrixXd A(3, 3), B(3, 2), Q(3, 3), R(2, 2);
  A << 1.1, 0.2, 0.0, -0.1, 0.9, 0.3, 0.05, 0.0, 1.02;
  B << 1, 0, 0.2, 0.5, 0, 1;
  Q << 2, 0.5, 0, 0.5, 1, 0, 0, 0, 0.3;
  R << 1, 0.1, 0.1, 2;
  DareSolution s = solve_dare(A, B, Q, R);
  const Eigen::MatrixXd& P = s.P;
  Eigen::MatrixXd S = R + B.transpose() * P * B;
  Eigen::MatrixXd residual =
      A.transpose() * P * A - P - A.transpose() * P * B * S.inverse() * B.transpose() * P * A + Q;
  EXPECT_LT(residual.norm() / P.norm(), 1e-12);
  EXPECT_LT((P - riccati_recursion(A, B, Q, R)).norm() / P.norm(), 1e-10);
  for (auto z : eigenvalues(A - B * dlqr_gain(A, B, R, P))) EXPECT_LT(std::abs(z), 1.0);
}

TEST(Dare, RejectsBadWeightsAndUnstabilisableSystems) {
  Eigen::MatrixXd A(2, 2), B(2, 1), Q = Eigen::MatrixXd::Identity(2, 2), R(1, 1);
  A << 1.5, 0, 0, 0.5;
  B << 1, 0;
  R << 1;
  EXPECT_NO_THROW(solve_dare(A, B, Q, R));  // the uncontrolled mode is stable
  B << 0, 1;                                // the unstable mode is out of reach
  EXPECT_THROW(solve_dare(A, B, Q, R), Error);
  B << 1, 0;
  Eigen::MatrixXd bad_q = Q;
  bad_q(1, 1) = -1;
  EXPECT_THROW(solve_dare(A, B, bad_q, R), Error);
  Eigen::MatrixXd bad_r(1, 1);
  bad_r << 0;
  EXPECT_THROW(solve_dare(A, B, Q, bad_r), Error);
}

TEST(Dare, UnweightedMarginalModeHasNoStabilisingSolution) {
  // An integrator that Q does not see: the LQR leaves it on the unit circle.
  Eigen::MatrixXd A(1, 1), B(1, 1), Q(1, 1), R(1, 1);
  A << 1;
  B << 1;
  Q << 0;
  R << 1;
  EXPECT_THROW(solve_dare(A, B, Q, R), Error);
}

TEST(ReferenceGain, MakesTheOutputFollowTheReference) {
  Eigen::MatrixXd A(2, 2), B(2, 1), K(1, 2);
  A << 1, 0.1, 0, 0.9;
  B << 0.005, 0.1;
  K << 2, 1;
  Eigen::RowVectorXd C(2);
  C << 1, 0;
  double nbar = reference_gain(A, B, K, C);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(2);
  for (int k = 0; k < 5000; ++k) x = A * x + B * ((-K * x)(0) + nbar * 0.2);
  EXPECT_NEAR(x(0), 0.2, 1e-9);
}

TEST(Poles, DiscreteToContinuous) {
  const double ts = 0.02, sigma = -3, w = 4;
  std::complex<double> z = std::exp(std::complex<double>(sigma, w) * ts);
  PoleInfo p = describe_discrete_pole(z, ts);
  EXPECT_NEAR(p.natural_freq_rad_s, 5, 1e-9);
  EXPECT_NEAR(p.damping_ratio, 0.6, 1e-9);
  EXPECT_NEAR(p.time_constant_s, 1.0 / 3, 1e-9);
}

}  // namespace control_test
}  // namespace boram
