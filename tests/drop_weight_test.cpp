// Drop-weight identification against the paper's Table 2 and against ideal
// closed-form runs with known truth (core/drop_weight_synth.hpp).
#include "core/drop_weight.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <ostream>
#include <string>

#include "core/drop_weight_synth.hpp"
#include "core/error.hpp"
#include "core/plant.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "paper_robot.hpp"

namespace boram {
namespace drop_weight_test {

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
            "the wheel never moved: its count changed by at most 1 (need at least 8 counts); was "
            "the weight already down? (wind the string back onto the rim)");
}

TEST(DropWeightRefusals, BadSetup) {
  EXPECT_EQ(message_of([&] {
              drop_weight_torques(26, -3.5, {0, 0.0293, 9.81});
            }),
            "load_mass_kg = 0 must be positive and finite");
}

// The paper's robot (datasets/boram-paper/robot.toml) on the simulated bench.
RobotParams paper_motor() {
  RobotParams r;
  r.body_mass_kg = 0.462;
  r.body_inertia_kgm2 = 0.002;
  r.body_cg_distance_m = 0.06;
  r.wheel_mass_kg = 0.0295;
  r.wheel_radius_m = 0.041;
  r.torque_constant_Nm_per_A = 0.4199;
  r.resistance_ohm = 119.1;
  r.motor_inertia_kgm2 = 0.00053;
  r.friction_torque_Nm = 0.0019;
  r.supply_V = 9;
  r.pwm_hz = 31370;
  return r;
}

struct PlantRun {
  EncoderTrace trace;
  DropWeightSetup setup;
};

// A drop-weight run on the plant (core/plant.hpp): 0.059 kg on the 0.0293 m
// rim, right wheel, 500 Hz, 128 counts per turn.
PlantRun plant_run(const RobotParams& robot, double viscous_Nm_s_per_rad, const DriveInput& drive,
                   double drop_m = 0.5, double duration_s = 12) {
  SimulationParams sim;
  sim.drive.viscous_friction_Nm_s_per_rad = viscous_Nm_s_per_rad;
  sim.sensors.encoder_cpr = 128;
  sim.sensors.encoder_phase = 0.3;
  Apparatus a = testing::paper_drop_weight_rig();
  a.drop_m = drop_m;
  SyntheticEncoder enc = plant_drop_weight_encoder(robot, sim, a, drive, 1.0, duration_s, 500);
  return {{enc.t_s, enc.counts, 128}, {a.load_mass_kg, a.pulley_radius_m, robot.gravity_m_s2}};
}

void expect_no_braking_warning(const DropWeightFit& fit) {
  EXPECT_FALSE(fit.braking.detected);
  for (const std::string& w : fit.warnings) {
    EXPECT_EQ(w.find("braked"), std::string::npos) << w;
  }
}

TEST(DropWeightViscousModel, ZeroDecayIsThePiecewiseParabola) {
  DropWeightParams p;
  p << 0.1, 0.5, 1.6, 26.0, -3.5;
  for (double t = 0; t < 15; t += 0.013) {
    EXPECT_DOUBLE_EQ(drop_weight_viscous_angle(t, p, 0, 0.0293, 9.81), drop_weight_angle(t, p));
  }
}

// The viscous model's solution put back into its ODEs: w_dot = a1 - k1 w while
// the weight pulls, w_dot = a2 - k w after the detach, w = d theta / dt.
TEST(DropWeightViscousModel, SolvesItsDifferentialEquations) {
  DropWeightParams p;
  p << 0.0, 0.5, 1.6, 26.0, -3.5;
  const double k = 0.08, rp = 0.0293, g = 9.81;
  const double k1 = k * (g - rp * 26.0) / (g - rp * -3.5);
  const double h = 1e-5;
  auto angle = [&](double t) { return drop_weight_viscous_angle(t, p, k, rp, g); };
  auto rate = [&](double t) { return drop_weight_viscous_rate(t, p, k, rp, g); };
  for (double t : {0.7, 1.0, 1.5, 2.0, 4.0, 7.0}) {
    const double w = rate(t);
    EXPECT_NEAR((angle(t + h) - angle(t - h)) / (2 * h), w, 1e-6 * (1 + w)) << t;
    const double w_dot = (rate(t + h) - rate(t - h)) / (2 * h);
    const double expected = t < 1.6 ? 26.0 - k1 * w : -3.5 - k * w;
    EXPECT_NEAR(w_dot, expected, 1e-4) << t;
  }
  // The rate is continuous at the detach, and the wheel stops where w = 0.
  EXPECT_NEAR(rate(1.6 - 1e-9), rate(1.6 + 1e-9), 1e-6);
  EXPECT_EQ(rate(30.0), 0.0);
  EXPECT_NEAR(angle(30.0), angle(40.0), 1e-12);
}

TEST(DropWeightViscousModel, JacobianMatchesFiniteDifferences) {
  const DropWeightSetup s{0.059, 0.0293, 9.81};
  const double a1 = 26.0, a2 = -3.5, k = 0.05, h = 1e-7;
  const Eigen::Matrix<double, 4, 3> G = drop_weight_viscous_jacobian(a1, a2, k, s);
  auto vec = [&](double x1, double x2, double x3) {
    DropWeightTorques t = drop_weight_torques(x1, x2, s);
    return Eigen::Vector4d(t.tau_g_Nm, t.inertia_kgm2, t.friction_torque_Nm, x3 * t.inertia_kgm2);
  };
  const Eigen::Vector4d d1 = (vec(a1 + h, a2, k) - vec(a1 - h, a2, k)) / (2 * h);
  const Eigen::Vector4d d2 = (vec(a1, a2 + h, k) - vec(a1, a2 - h, k)) / (2 * h);
  const Eigen::Vector4d d3 = (vec(a1, a2, k + h) - vec(a1, a2, k - h)) / (2 * h);
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(G(i, 0), d1(i), 1e-7 * (1 + std::fabs(d1(i))));
    EXPECT_NEAR(G(i, 1), d2(i), 1e-7 * (1 + std::fabs(d2(i))));
    EXPECT_NEAR(G(i, 2), d3(i), 1e-7 * (1 + std::fabs(d3(i))));
  }
}

// (a) Coulomb friction only: the evidence keeps Coulomb, on the closed-form
// runs and on the plant.
TEST(DropWeightFrictionChoice, CoulombPlantKeepsCoulomb) {
  for (const Case& c : {Case{64, 100, 0.059, 1, 0.3}, Case{128, 500, 0.059, 1, 0.0},
                        Case{512, 1000, 0.059, -1, 0.1}, Case{2048, 500, 0.059, -1, 0.99}}) {
    DropWeightTruth truth;
    truth.encoder_cpr = c.cpr;
    truth.sample_rate_hz = c.rate_hz;
    truth.direction = c.direction;
    truth.encoder_phase = c.phase;
    DropWeightFit fit = fit_drop_weight(trace_of(truth), setup_of(truth));
    EXPECT_EQ(fit.friction, DropWeightFriction::kCoulomb) << c.cpr << " " << c.rate_hz;
    EXPECT_TRUE(fit.warnings.empty()) << fit.warnings.front();
    ASSERT_EQ(fit.structures.size(), 2u);
    EXPECT_LT(fit.structures[0].bic, fit.structures[1].bic);
    EXPECT_EQ(fit.viscous_friction_Nm_s_per_rad, 0.0);
    EXPECT_NEAR(fit.inertia_kgm2, truth.inertia_kgm2, 0.01 * truth.inertia_kgm2);
    EXPECT_NEAR(fit.friction_torque_Nm, truth.friction_torque_Nm, 0.01 * truth.friction_torque_Nm);
    expect_no_braking_warning(fit);
  }
  const RobotParams robot = paper_motor();
  PlantRun run = plant_run(robot, 0, DriveInput::disconnected());
  DropWeightFit fit = fit_drop_weight(run.trace, run.setup);
  std::printf("coulomb plant: J %.6g tau_f %.6g BIC %.2f / %.2f LR %.3g\n", fit.inertia_kgm2,
              fit.friction_torque_Nm, fit.structures[0].bic, fit.structures[1].bic,
              fit.likelihood_ratio);
  EXPECT_EQ(fit.friction, DropWeightFriction::kCoulomb);
  EXPECT_NEAR(fit.inertia_kgm2, robot.motor_inertia_kgm2, 0.01 * robot.motor_inertia_kgm2);
  EXPECT_NEAR(fit.friction_torque_Nm, robot.friction_torque_Nm, 0.01 * robot.friction_torque_Nm);
  expect_no_braking_warning(fit);
}

// (b) Viscous friction: Coulomb alone errs by several per cent on J; the
// evidence picks Coulomb + viscous, which recovers J, tau_f and b.
TEST(DropWeightFrictionChoice, ViscousPlantChoosesViscous) {
  const RobotParams robot = paper_motor();
  const double b = 2e-5;
  PlantRun run = plant_run(robot, b, DriveInput::disconnected());
  DropWeightOptions coulomb_only;
  coulomb_only.consider_viscous = false;
  DropWeightFit coulomb = fit_drop_weight(run.trace, run.setup, coulomb_only);
  const double coulomb_error = coulomb.inertia_kgm2 / robot.motor_inertia_kgm2 - 1;
  DropWeightFit fit = fit_drop_weight(run.trace, run.setup);
  std::printf(
      "viscous plant b %.3g: coulomb-only J %+.2f %% tau_f %+.2f %%; chosen %s J %+.3f %% "
      "tau_f %+.3f %% b %+.2f %% (+- %.2g), BIC %.1f / %.1f, LR %.1f\n",
      b, 100 * coulomb_error, 100 * (coulomb.friction_torque_Nm / robot.friction_torque_Nm - 1),
      drop_weight_friction_name(fit.friction),
      100 * (fit.inertia_kgm2 / robot.motor_inertia_kgm2 - 1),
      100 * (fit.friction_torque_Nm / robot.friction_torque_Nm - 1),
      100 * (fit.viscous_friction_Nm_s_per_rad / b - 1), fit.viscous_friction_Nm_s_per_rad_stddev,
      fit.structures[0].bic, fit.structures[1].bic, fit.likelihood_ratio);
  EXPECT_GT(std::fabs(coulomb_error), 0.03);  // the bias the structure choice removes
  EXPECT_EQ(fit.friction, DropWeightFriction::kCoulombViscous);
  EXPECT_LT(fit.viscous_p_value, 1e-6);
  EXPECT_NEAR(fit.inertia_kgm2, robot.motor_inertia_kgm2, 0.01 * robot.motor_inertia_kgm2);
  EXPECT_NEAR(fit.friction_torque_Nm, robot.friction_torque_Nm, 0.01 * robot.friction_torque_Nm);
  EXPECT_NEAR(fit.viscous_friction_Nm_s_per_rad, b, 0.1 * b);
  EXPECT_GT(fit.viscous_friction_Nm_s_per_rad_stddev, 0);
  EXPECT_LT(std::fabs(fit.viscous_friction_Nm_s_per_rad - b),
            5 * fit.viscous_friction_Nm_s_per_rad_stddev);
  expect_no_braking_warning(fit);
}

// (c) The motor left on an idle driver: its clamp diodes brake the wheel above
// (supply + 2 V_diode) / K. The fit still reports, with a warning that names
// the cause and the speed.
TEST(DropWeightBrakingDetection, ClampDiodesOnAConnectedMotorAreNamed) {
  const RobotParams robot = paper_motor();
  const double clamp_rate = (robot.supply_V + 2 * 0.7) / robot.torque_constant_Nm_per_A;
  PlantRun run = plant_run(robot, 0, DriveInput::coasting());
  DropWeightFit fit = fit_drop_weight(run.trace, run.setup);
  std::printf(
      "clamp plant: J %+.2f %% tau_f %+.2f %%, braked above %.3g rad/s (true %.3g), top "
      "%.3g rad/s, decel %.3g vs %.3g, chi2 %.1f -> %.1f over %zu windows\n",
      100 * (fit.inertia_kgm2 / robot.motor_inertia_kgm2 - 1),
      100 * (fit.friction_torque_Nm / robot.friction_torque_Nm - 1), fit.braking.hinge_rate_rad_s,
      clamp_rate, fit.braking.top_rate_rad_s, fit.braking.top_decel_rad_s2,
      fit.braking.line_decel_rad_s2, fit.braking.chi2_line, fit.braking.chi2_hinge,
      fit.braking.windows);
  ASSERT_TRUE(fit.braking.detected);
  EXPECT_NEAR(fit.braking.hinge_rate_rad_s, clamp_rate, 0.15 * clamp_rate);
  bool named = false;
  for (const std::string& w : fit.warnings) {
    named = named || (w.find("the wheel is braked above") != std::string::npos &&
                      w.find("clamp diodes") != std::string::npos &&
                      w.find("unplug the motor leads") != std::string::npos);
  }
  EXPECT_TRUE(named);
  // The same wheel with its leads unplugged: no warning.
  PlantRun unplugged = plant_run(robot, 0, DriveInput::disconnected());
  expect_no_braking_warning(fit_drop_weight(unplugged.trace, unplugged.setup));
}

// A motor with a large K reaches the clamp speed early in the pull: the
// braking then holds the wheel back while the weight still pulls, and the
// coast that follows is too short to show it (the bundled hardware model with
// K 1.2 N m/A, R 400 ohm, as boram_bench drive-drop-weight runs it). The
// pull's own hinge test names it (J is off by about 2x there); unplugged, the
// same wheel gives J and tau_f and no warning.
TEST(DropWeightBrakingDetection, ClampBrakingInThePullIsNamed) {
  const ParamSet p =
      ParamSet::load({std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/sim-hardware.toml"});
  RobotParams robot = robot_params(p);
  SimulationParams sim = simulation_params(p);
  robot.torque_constant_Nm_per_A = 1.2;
  robot.resistance_ohm = 400;
  sim.drive.slow_decay = false;
  sim.drive.inductance_H = 0.02;
  sim.sensors.sample_jitter_s = 0;
  sim.sensors.encoder_cpr = 128;
  Apparatus a = testing::paper_drop_weight_rig();
  const double clamp_rate =
      (robot.supply_V + 2 * sim.drive.diode_drop_V) / robot.torque_constant_Nm_per_A;
  auto fit_of = [&](const DriveInput& drive) {
    const SyntheticEncoder enc = plant_drop_weight_encoder(robot, sim, a, drive, 1.0, 12, 500);
    return fit_drop_weight({enc.t_s, enc.counts, 128}, {a.load_mass_kg, a.pulley_radius_m, 9.81});
  };
  const DropWeightFit fit = fit_of(DriveInput::coasting());
  std::printf(
      "pull-braked plant: J %+.1f %%, braked above %.3g rad/s (true %.3g), chi2 %.1f -> "
      "%.1f over %zu windows, in the pull: %d\n",
      100 * (fit.inertia_kgm2 / robot.motor_inertia_kgm2 - 1), fit.braking.hinge_rate_rad_s,
      clamp_rate, fit.braking.chi2_line, fit.braking.chi2_hinge, fit.braking.windows,
      fit.braking.in_pull);
  ASSERT_TRUE(fit.braking.detected);
  EXPECT_TRUE(fit.braking.in_pull);
  EXPECT_NEAR(fit.braking.hinge_rate_rad_s, clamp_rate, 0.15 * clamp_rate);
  bool named = false;
  for (const std::string& w : fit.warnings) {
    named = named || (w.find("pulled by the weight") != std::string::npos &&
                      w.find("unplug the motor leads") != std::string::npos);
  }
  EXPECT_TRUE(named);
  const DropWeightFit clean = fit_of(DriveInput::disconnected());
  expect_no_braking_warning(clean);
  EXPECT_NEAR(clean.inertia_kgm2, robot.motor_inertia_kgm2, 0.01 * robot.motor_inertia_kgm2);
  EXPECT_NEAR(clean.friction_torque_Nm, robot.friction_torque_Nm, 0.02 * robot.friction_torque_Nm);
}

// (d) The plan against the closed form of eqs. 23-24, computed here.
TEST(DropWeightPlan, MatchesTheClosedForm) {
  DropWeightPlanInput in;
  in.inertia_kgm2 = 0.00053;
  in.friction_torque_Nm = 0.0019;
  in.torque_constant_Nm_per_A = 0.4199;
  in.supply_V = 9;
  in.diode_drop_V = 0.7;
  in.drop_m = 0.5;
  in.setup = {0.059, 0.0293, 9.81};
  const DropWeightPlan plan = plan_drop_weight(in);
  const double m = 0.059, r = 0.0293, g = 9.81;
  const double a1 = (m * g * r - 0.0019) / (0.00053 + m * r * r);
  const double w = std::sqrt(2 * a1 * 0.5 / r);
  EXPECT_NEAR(plan.accel_rad_s2, a1, 1e-12 * a1);
  EXPECT_NEAR(plan.detach_rate_rad_s, w, 1e-12 * w);
  EXPECT_NEAR(plan.back_emf_V, 0.4199 * w, 1e-12);
  EXPECT_DOUBLE_EQ(plan.clamp_V, 10.4);
  EXPECT_NEAR(plan.clamp_rate_rad_s, 10.4 / 0.4199, 1e-12);
  EXPECT_TRUE(plan.leads_must_be_unplugged);  // 12.5 V > 10.4 V
  // The largest drop puts the detach rate exactly at the clamp rate.
  in.drop_m = plan.max_drop_m;
  EXPECT_NEAR(plan_drop_weight(in).back_emf_V, 10.4, 1e-9);
  EXPECT_FALSE(plan_drop_weight(in).leads_must_be_unplugged);
  // And the largest mass for the 0.5 m drop too.
  in.drop_m = 0.5;
  ASSERT_FALSE(plan.max_mass_unbounded);
  in.setup.load_mass_kg = plan.max_mass_kg;
  EXPECT_NEAR(plan_drop_weight(in).back_emf_V, 10.4, 1e-9);
  EXPECT_LT(plan.max_mass_kg, 0.059);
  // A weight that cannot overcome friction is refused.
  in.setup.load_mass_kg = 0.001;
  EXPECT_EQ(message_of([&] { plan_drop_weight(in); }).rfind("the weight's torque", 0), 0u);
}

}  // namespace drop_weight_test
}  // namespace boram
