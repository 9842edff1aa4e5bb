// The balancing model (eqs. 18-20) and its LQR against independent truth:
// the equations themselves, the Riccati recursion, and an independent
// numpy/scipy solution (tests/reference/paper_gains.py).
#include "core/balance_model.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "paper_robot.hpp"

namespace boram {
namespace balance_model_test {

// The paper's robot in the paper's mechanics (the whole of J on the wheel),
// as tests/reference/paper_gains.py derives it from eqs. 18-19; the
// drive-on-body mechanics is tested against its own derivation in
// tests/balance_mechanics_test.cpp.
RobotParams paper_robot() {
  RobotParams p = testing::paper_robot();
  p.mechanics = BalanceMechanics::kPaper;
  return p;
}

nlohmann::json reference() {
  std::ifstream in(std::string(BORAM_SOURCE_DIR) + "/tests/reference/paper_gains.json");
  return nlohmann::json::parse(in);
}

double rel(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-300); }

TEST(BalanceModel, AccelerationsSatisfyEquations18And19) {
  // Put x_ddot, theta_ddot = A x + B v back into the paper's equations.
  const RobotParams p = paper_robot();
  const BalanceModel model = balance_model(p);
  const double M = p.body_mass_kg, I = p.body_inertia_kgm2, l = p.body_cg_distance_m;
  const double m = p.wheel_mass_kg, r = p.wheel_radius_m, K = p.torque_constant_Nm_per_A;
  const double R = p.resistance_ohm, J = p.motor_inertia_kgm2, g = p.gravity_m_s2;
  const Eigen::Vector4d states[] = {{0.1, 0.05, -0.3, 0.7}, {-1, -0.2, 2, -1.5}, {0, 0, 0, 0}};
  for (const Eigen::Vector4d& s : states) {
    for (double v : {-9.0, 0.0, 3.5}) {
      Eigen::Vector4d ds = model.A * s + model.B * v;
      EXPECT_DOUBLE_EQ(ds(0), s(2));
      EXPECT_DOUBLE_EQ(ds(1), s(3));
      const double xdd = ds(2), thdd = ds(3), xd = s(2), th = s(1), thd = s(3);
      double eq18 = R / K * (J / r + r * m + r * M / 2) * xdd + R * r * M * l / (2 * K) * thdd +
                    K / r * xd - K * thd - v;
      double eq19 = (I + r * M * l + M * l * l) * thdd +
                    2 * (J / r + r * m + (r * M + l * M) / 2) * xdd - M * g * l * th;
      EXPECT_NEAR(eq18, 0, 1e-12);
      EXPECT_NEAR(eq19, 0, 1e-12);
    }
  }
}

TEST(BalanceModel, PaperRobotEntriesMatchIndependentSolution) {
  const BalanceModel model = balance_model(paper_robot());
  const nlohmann::json ref = reference();
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      double want = ref["A"][i][j];
      if (want == 0) {
        EXPECT_EQ(model.A(i, j), 0) << i << "," << j;
      } else {
        EXPECT_LT(rel(model.A(i, j), want), 1e-12) << i << "," << j;
      }
    }
    double want_b = ref["B"][i];
    EXPECT_NEAR(model.B(i), want_b, 1e-12 * std::abs(want_b) + 1e-300);
  }
  // Signs a reader can check by eye: gravity tips the body over (A42 > 0),
  // back-emf damps the wheels (A33 < 0), a positive voltage drives forward
  // (B3 > 0) and kicks the body back (B4 < 0).
  EXPECT_GT(model.A(3, 1), 0);
  EXPECT_LT(model.A(2, 2), 0);
  EXPECT_GT(model.B(2), 0);
  EXPECT_LT(model.B(3), 0);
}

TEST(BalanceDesign, PaperRobotMatchesScipyTo1e9) {
  const BalanceDesign d = design_balance_controller(paper_robot(), 0.02, LqrWeights{});
  const nlohmann::json ref = reference();
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      EXPECT_NEAR(d.Ad(i, j), ref["Ad"][i][j].get<double>(), 1e-12) << i << "," << j;
      EXPECT_LT(rel(d.P(i, j), ref["P"][i][j]), 1e-9) << i << "," << j;
    }
    EXPECT_LT(rel(d.Bd(i), ref["Bd"][i]), 1e-9);
    EXPECT_LT(rel(d.K(i), ref["K"][i]), 1e-9);
  }
  EXPECT_LT(rel(d.Nbar, ref["Nbar"]), 1e-9);
  EXPECT_EQ(d.controllability.rank, 4);
  EXPECT_LT(d.dare_relative_residual, 1e-12);
  for (const auto& z : d.closed_loop_poles) EXPECT_LT(std::abs(z), 1.0);
}

TEST(BalanceDesign, DareAgreesWithRiccatiRecursion) {
  const BalanceDesign d = design_balance_controller(paper_robot(), 0.02, LqrWeights{});
  const Eigen::Matrix4d Q = Eigen::Vector4d(d.weights.q).asDiagonal();
  Eigen::Matrix4d P = Q;
  for (int k = 0; k < 100000; ++k) {
    double s = d.weights.r + d.Bd.dot(P * d.Bd);
    Eigen::RowVector4d bpa = d.Bd.transpose() * P * d.Ad;
    Eigen::Matrix4d next = Q + d.Ad.transpose() * P * d.Ad - bpa.transpose() * bpa / s;
    ASSERT_TRUE(next.allFinite()) << "step " << k;
    // Symmetrise: the recursion amplifies an antisymmetric rounding error
    // through the open-loop unstable A.
    next = 0.5 * (next + next.transpose()).eval();
    bool done = (next - P).norm() <= 1e-14 * next.norm();
    P = next;
    if (done) break;
  }
  EXPECT_LT((P - d.P).norm() / d.P.norm(), 1e-9);
}

TEST(BalanceDesign, RejectsBadWeightsAndParameters) {
  LqrWeights w;
  w.q(1) = -1;
  EXPECT_THROW(design_balance_controller(paper_robot(), 0.02, w), Error);
  w = LqrWeights{};
  w.r = 0;
  EXPECT_THROW(design_balance_controller(paper_robot(), 0.02, w), Error);
  w = LqrWeights{};
  w.q(0) = 0;  // the wheel-position integrator is then unweighted: no stabilising solution
  EXPECT_THROW(design_balance_controller(paper_robot(), 0.02, w), Error);
  RobotParams p = paper_robot();
  p.torque_constant_Nm_per_A = 0;
  EXPECT_THROW(balance_model(p), Error);
  EXPECT_THROW(design_balance_controller(paper_robot(), -0.02, LqrWeights{}), Error);
}

}  // namespace balance_model_test
}  // namespace boram
