// Drop-weight identification against the paper's Table 2 and against ideal
// closed-form runs with known truth (core/drop_weight_synth.hpp).
#include "core/drop_weight.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <ostream>
#include <string>

#include "core/drop_weight_synth.hpp"
#include "core/error.hpp"

namespace boram {
namespace {

EncoderTrace trace_of(const DropWeightTruth& truth) {
  SyntheticEncoder enc = ideal_drop_weight_encoder(truth);
  return {enc.t_s, enc.counts, truth.encoder_cpr};
}

DropWeightSetup setup_of(const DropWeightTruth& truth) {
  return {truth.load_mass_kg, truth.pulley_radius_m, truth.gravity_m_s2};
}

// The paper's Table 2: a1 = 26.039, a2 = -3.496 rad/s^2 with a 0.059 kg weight
// on a 0.0293 m pulley give tau_g 0.0156 N m, tau_f 0.0019 N m, J 0.00053 kg m^2.
TEST(DropWeightFormulas, ReproduceThePapersTable2) {
  DropWeightTorques t = drop_weight_torques(26.039, -3.496, {0.059, 0.0293, 9.81});
  EXPECT_NEAR(t.tau_g_Nm, 0.0156, 0.00005);
  EXPECT_NEAR(t.friction_torque_Nm, 0.0019, 0.00005);
  EXPECT_NEAR(t.inertia_kgm2, 0.00053, 0.000005);
  // Put back into eqs. 23 and 25.
  EXPECT_NEAR(t.inertia_kgm2 * 26.039, t.tau_g_Nm - t.friction_torque_Nm, 1e-15);
  EXPECT_NEAR(t.inertia_kgm2 * -3.496, -t.friction_torque_Nm, 1e-15);
}

TEST(DropWeightFormulas, JacobianMatchesFiniteDifferences) {
  const DropWeightSetup s{0.059, 0.0293, 9.81};
  const double a1 = 26.039, a2 = -3.496, h = 1e-6;
  Eigen::Matrix<double, 3, 2> G = drop_weight_torques_jacobian(a1, a2, s);
  auto vec = [&](double x1, double x2) {
    DropWeightTorques t = drop_weight_torques(x1, x2, s);
    return Eigen::Vector3d(t.tau_g_Nm, t.inertia_kgm2, t.friction_torque_Nm);
  };
  Eigen::Vector3d d1 = (vec(a1 + h, a2) - vec(a1 - h, a2)) / (2 * h);
  Eigen::Vector3d d2 = (vec(a1, a2 + h) - vec(a1, a2 - h)) / (2 * h);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(G(i, 0), d1(i), 1e-8 * (1 + std::fabs(d1(i))));
    EXPECT_NEAR(G(i, 1), d2(i), 1e-8 * (1 + std::fabs(d2(i))));
  }
}

TEST(DropWeightModel, AnalyticGradientMatchesFiniteDifferences) {
  DropWeightParams p;
  p << 0.1, 0.5, 1.6, 26.0, -3.5;
  const double stop = 1.6 + 26.0 * 1.1 / 3.5;
  for (double t : {0.2, 0.9, 1.3, 2.0, 5.0, stop - 0.1, stop + 0.3, 20.0}) {
    DropWeightParams g;
    drop_weight_angle(t, p, &g);
    for (int k = 0; k < 5; ++k) {
      DropWeightParams hi = p, lo = p;
      hi(k) += 1e-7;
      lo(k) -= 1e-7;
      double fd = (drop_weight_angle(t, hi) - drop_weight_angle(t, lo)) / 2e-7;
      EXPECT_NEAR(g(k), fd, 1e-5 * (1 + std::fabs(fd))) << "t " << t << " k " << k;
    }
  }
}

TEST(DropWeightModel, MatchesTheClosedFormGenerator) {
  DropWeightTruth truth;
  DropWeightMotion m = ideal_drop_weight_motion(truth);
  DropWeightParams p;
  p << 0, truth.release_time_s, m.detach_time_s, m.accel_rad_s2, m.decel_rad_s2;
  for (double t = 0; t < m.duration_s; t += 0.01) {
    EXPECT_NEAR(drop_weight_angle(t, p), ideal_drop_weight_angle(m, truth.release_time_s, t), 1e-9);
  }
  // The generator's physics: eqs. 23-25 hold at its own accelerations.
  DropWeightTorques t = drop_weight_torques(m.accel_rad_s2, m.decel_rad_s2, setup_of(truth));
  EXPECT_NEAR(t.inertia_kgm2, truth.inertia_kgm2, 1e-15);
  EXPECT_NEAR(t.friction_torque_Nm, truth.friction_torque_Nm, 1e-15);
}

TEST(DropWeightModel, CellResidualIsTheQuantiserLikelihood) {
  const double q = 0.05, s = 0.02 * q;
  for (double e :
       {0.0, 0.3 * q, -0.49 * q, 0.5 * q, -0.51 * q, 0.55 * q, -0.6 * q, 0.9 * q, 2.0 * q}) {
    auto [r, dr] = drop_weight_cell_residual(e, q, s);
    // r^2 = -2 log L with L from the normal distribution function directly.
    auto Phi = [](double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); };
    const double L = Phi((q / 2 - e) / s) - Phi((-q / 2 - e) / s);
    if (L > 1e-300) {
      EXPECT_NEAR(r * r, -2 * std::log(L), 1e-6 * (1 + r * r)) << e / q;
    }
    const double h = 1e-4 * s;
    const double fd = (drop_weight_cell_residual(e + h, q, s).first -
                       drop_weight_cell_residual(e - h, q, s).first) /
                      (2 * h);
    EXPECT_NEAR(dr, fd, 1e-4 * (1 + std::fabs(fd))) << e / q;
  }
  // Deep inside the cell the reading is certain: no cost.
  EXPECT_LT(drop_weight_cell_residual(0.0, q, s).first, 1e-12);
}

struct Case {
  int cpr;
  double rate_hz;
  double mass_kg;
  int direction;
  double phase;
};

// gtest prints the case by this, not as a byte dump.
void PrintTo(const Case& c, std::ostream* os) {
  *os << c.cpr << " CPR, " << c.rate_hz << " Hz, " << c.mass_kg << " kg, direction " << c.direction
      << ", encoder phase " << c.phase;
}

class DropWeightSimulated : public ::testing::TestWithParam<Case> {};

TEST_P(DropWeightSimulated, RecoversJAndFrictionWithinOnePercent) {
  const Case c = GetParam();
  DropWeightTruth truth;
  truth.encoder_cpr = c.cpr;
  truth.sample_rate_hz = c.rate_hz;
  truth.load_mass_kg = c.mass_kg;
  truth.direction = c.direction;
  truth.encoder_phase = c.phase;
  truth.release_time_s = 0.5 + 0.37 / c.rate_hz;  // between two samples
  DropWeightFit fit = fit_drop_weight(trace_of(truth), setup_of(truth));
  DropWeightMotion m = ideal_drop_weight_motion(truth);
  EXPECT_TRUE(fit.converged);
  EXPECT_TRUE(fit.cell_likelihood);
  EXPECT_TRUE(fit.warnings.empty());
  EXPECT_EQ(fit.direction, c.direction);
  EXPECT_NEAR(fit.inertia_kgm2, truth.inertia_kgm2, 0.01 * truth.inertia_kgm2);
  EXPECT_NEAR(fit.friction_torque_Nm, truth.friction_torque_Nm, 0.01 * truth.friction_torque_Nm);
  EXPECT_NEAR(fit.detach_time_s, m.detach_time_s, 2 / c.rate_hz);
  EXPECT_NEAR(fit.release_time_s, truth.release_time_s, 2 / c.rate_hz);
  // The reported uncertainty covers the actual error.
  EXPECT_LT(std::fabs(fit.inertia_kgm2 - truth.inertia_kgm2), 5 * fit.inertia_kgm2_stddev + 1e-9);
  // Residuals are quantisation: about q / sqrt(12).
  EXPECT_LT(fit.rmse_rad, 0.5 * fit.quantum_rad);
  EXPECT_GT(fit.samples_rest, 0u);
  EXPECT_GT(fit.samples_stopped, 0u);
}

TEST(DropWeightSimulated, ImperfectEncoderEdgesStillWithinOnePercent) {
  DropWeightTruth truth;
  truth.encoder_cpr = 128;
  truth.edge_error_counts = {0.0, 0.2, -0.15, 0.1};
  DropWeightFit fit = fit_drop_weight(trace_of(truth), setup_of(truth));
  EXPECT_NEAR(fit.inertia_kgm2, truth.inertia_kgm2, 0.01 * truth.inertia_kgm2);
  EXPECT_NEAR(fit.friction_torque_Nm, truth.friction_torque_Nm, 0.01 * truth.friction_torque_Nm);
  // The misplaced edges show in the residuals: above q / sqrt(12).
  EXPECT_GT(fit.rmse_rad, 0.29 * fit.quantum_rad);
}

TEST(DropWeightSimulated, LeastSquaresStageAloneAlsoWithinOnePercent) {
  DropWeightTruth truth;
  truth.encoder_cpr = 64;
  truth.sample_rate_hz = 100;
  DropWeightOptions options;
  options.cell_likelihood = false;
  DropWeightFit fit = fit_drop_weight(trace_of(truth), setup_of(truth), options);
  EXPECT_FALSE(fit.cell_likelihood);
  EXPECT_NEAR(fit.inertia_kgm2, truth.inertia_kgm2, 0.01 * truth.inertia_kgm2);
  EXPECT_LT(std::fabs(fit.inertia_kgm2 - truth.inertia_kgm2), 4 * fit.inertia_kgm2_stddev);
}

INSTANTIATE_TEST_SUITE_P(
    CprRateMassDirection, DropWeightSimulated,
    ::testing::Values(Case{64, 100, 0.059, 1, 0.3}, Case{64, 1000, 0.059, -1, 0.9},
                      Case{128, 500, 0.059, 1, 0.0}, Case{128, 200, 0.1, -1, 0.5},
                      Case{512, 250, 0.03, 1, 0.7}, Case{512, 1000, 0.059, -1, 0.1},
                      Case{2048, 100, 0.2, 1, 0.4}, Case{2048, 500, 0.059, -1, 0.99}));

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(DropWeightRefusals, FitThatDidNotConverge) {
  DropWeightTruth truth;
  DropWeightOptions options;
  options.max_iterations = 1;
  const std::string m =
      message_of([&] { fit_drop_weight(trace_of(truth), setup_of(truth), options); });
  EXPECT_EQ(m.rfind("the fit did not converge (NO_CONVERGENCE after ", 0), 0u) << m;
}

TEST(DropWeightRefusals, NonPositiveFrictionOrInertia) {
  DropWeightFit fit;
  fit.inertia_kgm2 = 0.0005;
  fit.friction_torque_Nm = -1e-4;
  fit.decel_rad_s2 = 0.2;
  EXPECT_EQ(message_of([&] { check_drop_weight_physical(fit); }),
            "tau_f = -0.0001 N m is not positive (not physical): the wheel did not slow down "
            "after the detach (a2 = 0.2 rad/s^2)");
  fit.inertia_kgm2 = -0.0005;
  fit.tau_g_Nm = -0.01;
  fit.accel_rad_s2 = 26;
  EXPECT_EQ(message_of([&] { check_drop_weight_physical(fit); }),
            "J = -0.0005 kg m^2 is not positive (not physical): tau_g = -0.01 N m (an "
            "acceleration of 26 rad/s^2 at or above g / r_p: wrong mass or pulley radius?)");
}

TEST(DropWeightRefusals, WheelThatNeverMoved) {
  EncoderTrace still{{0, 0.1, 0.2, 0.3}, {5, 5, 6, 5}, 128};
  EXPECT_EQ(message_of([&] { detect_drop_weight_phases(still); }),
            "the wheel never moved: its count changed by at most 1 (need at least 8 counts)");
}

TEST(DropWeightRefusals, BadSetup) {
  EXPECT_EQ(message_of([&] {
              drop_weight_torques(26, -3.5, {0, 0.0293, 9.81});
            }),
            "load_mass_kg = 0 must be positive and finite");
}

}  // namespace
}  // namespace boram
