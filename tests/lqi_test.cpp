// Integral action on the wheel position (LQI) and the design for the
// firmware's actuation delay (core/balance_model.hpp, core/control.hpp): each
// solution put back into its equations, closed forms, and the nonlinear loop
// (core/closed_loop.hpp) with the firmware's anti-windup.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "cli_runner.hpp"
#include "core/balance_model.hpp"
#include "core/closed_loop.hpp"
#include "core/control.hpp"
#include "core/error.hpp"
#include "formats/params.hpp"
#include "onboard/boram_balance.h"

namespace boram {
namespace lqi_test {

using testing::read_text;
using testing::run_boram;
using testing::RunResult;
using testing::source_path;
using testing::TempDir;

RobotParams paper() {
  return robot_params(ParamSet::load({source_path("datasets/boram-paper/robot.toml")}));
}

LqrWeights lqi(double q_integral = kDefaultIntegralWeight) {
  LqrWeights w;
  w.q_integral = q_integral;
  return w;
}

double riccati_residual(const BalanceDesign& d) {
  const Eigen::MatrixXd& A = d.A_loop;
  const Eigen::MatrixXd& B = d.B_loop;
  const Eigen::MatrixXd& P = d.P_loop;
  const Eigen::Index n = A.rows();
  Eigen::MatrixXd Q = Eigen::MatrixXd::Zero(n, n);
  Q.topLeftCorner(4, 4) = d.weights.q.asDiagonal();
  if (d.integral) Q(4, 4) = d.weights.q_integral;
  const double S = d.weights.r + (B.transpose() * P * B)(0, 0);
  const Eigen::MatrixXd BPA = B.transpose() * P * A;
  const Eigen::MatrixXd res = A.transpose() * P * A - P - BPA.transpose() * BPA / S + Q;
  return res.norm() / P.norm();
}

TEST(Lqi, TheAugmentedDesignSolvesItsRiccatiEquation) {
  const BalanceDesign d = design_balance_controller(paper(), 0.02, lqi());
  ASSERT_TRUE(d.integral);
  ASSERT_EQ(d.A_loop.rows(), 5);
  // The integrator row: xi[k+1] = xi[k] + Ts x[k]; the input does not reach it.
  EXPECT_EQ(d.A_loop(4, 0), 0.02);
  EXPECT_EQ(d.A_loop(4, 4), 1.0);
  EXPECT_EQ(d.B_loop(4, 0), 0.0);
  EXPECT_LT(riccati_residual(d), 1e-10);
  // K = (R + B'PB)^-1 B'PA, and the plant's part is the 4-vector K.
  const double S = d.weights.r + (d.B_loop.transpose() * d.P_loop * d.B_loop)(0, 0);
  const Eigen::RowVectorXd K = d.B_loop.transpose() * d.P_loop * d.A_loop / S;
  EXPECT_LT((K - d.K_loop).norm(), 1e-9 * K.norm());
  EXPECT_EQ(d.K_loop.head(4), d.K);
  EXPECT_EQ(d.K_loop(4), d.K_integral);
  EXPECT_NE(d.K_integral, 0.0);
  EXPECT_EQ(d.closed_loop_poles.size(), 5u);
  for (const auto& z : d.closed_loop_poles) EXPECT_LT(std::abs(z), 1.0);
  EXPECT_EQ(d.Nbar, 0.0);  // the reference enters through the integrator alone
  // The margins are those of the augmented loop: L(z) = K_aug (zI - A_aug)^-1 B_aug.
  const LoopMargins m = loop_margins(d.A_loop, d.B_loop, d.K_loop, 0.02);
  EXPECT_EQ(m.phase_margin_deg, d.margins.phase_margin_deg);
  EXPECT_GT(d.margins.gain_margin_upper, 1.0);
  EXPECT_LT(d.margins.gain_margin_lower, 1.0);
  // Without the option the design is the plain one, unchanged.
  const BalanceDesign plain = design_balance_controller(paper(), 0.02, LqrWeights{});
  EXPECT_FALSE(plain.integral);
  EXPECT_EQ(plain.K_integral, 0.0);
  EXPECT_EQ(plain.A_loop.rows(), 4);
  EXPECT_EQ(plain.K_loop, Eigen::RowVectorXd(plain.K));
}

// A static plant y = u under pure integral control: xi[k+1] = xi[k] + Ts u[k]
// is the scalar DARE with a = 1, b = Ts, whose stabilising root is
// p = (q + sqrt(q^2 + 4 q r / b^2)) / 2 and gain k = b p / (r + b^2 p).
TEST(Lqi, ScalarIntegralControlClosedForm) {
  const double ts = 0.02, q = 7, r = 0.5, b = ts;
  Eigen::MatrixXd A(1, 1), B(1, 1), Q(1, 1), R(1, 1);
  A << 1;
  B << b;
  Q << q;
  R << r;
  const double p = (q + std::sqrt(q * q + 4 * q * r / (b * b))) / 2;
  const DareSolution s = solve_dare(A, B, Q, R);
  EXPECT_NEAR(s.P(0, 0), p, 1e-10 * p);
  const double k = b * p / (r + b * b * p);
  EXPECT_NEAR(dlqr_gain(A, B, R, s.P)(0, 0), k, 1e-10 * k);
  EXPECT_LT(std::abs(1 - b * k), 1.0);  // the closed-loop pole
}

// The linear augmented loop under a constant input disturbance w (v + w on
// the motors): the integrator drives x to the reference, the plain LQR keeps
// the offset -K_theta... of its equilibrium.
TEST(Lqi, TheLinearLoopHasNoSteadyStateErrorUnderAConstantDisturbance) {
  const BalanceDesign d = design_balance_controller(paper(), 0.02, lqi());
  const BalanceDesign plain = design_balance_controller(paper(), 0.02, LqrWeights{});
  const double w = 0.5, x_ref = 0.2;
  Eigen::VectorXd z = Eigen::VectorXd::Zero(5);
  Eigen::Vector4d x = Eigen::Vector4d::Zero();
  for (int k = 0; k < 20000; ++k) {
    const double u = -(d.K_loop * z)(0) + d.Nbar * x_ref;
    Eigen::VectorXd next = d.A_loop * z + d.B_loop * (u + w);
    next(4) -= 0.02 * x_ref;
    z = next;
    const double up = -(plain.K * x)(0) + plain.Nbar * x_ref;
    x = plain.Ad * x + plain.Bd * (up + w);
  }
  EXPECT_NEAR(z(0), x_ref, 1e-9);
  EXPECT_NEAR(z(2), 0, 1e-9);
  // Plain: at rest u + w = 0, so K_x (x - x_ref) = w.
  EXPECT_NEAR(x(0) - x_ref, w / plain.K(0), 1e-6);
  EXPECT_GT(std::abs(x(0) - x_ref), 0.05);
}

Scenario cg_shift_only() {
  Scenario s;
  s.impulse_rad_s = 0;
  s.duration_s = 30;
  return s;
}

// The paper's loop keeps about 1 m after the section 10 centre-of-gravity shift
// (closed_loop_test's MovedCentreOfGravityCostsTheLqrsPositionOffset); the
// integrator removes it, in the nonlinear plant, through the firmware's
// anti-windup.
TEST(Lqi, IntegralActionRemovesTheStandingOffsetOfTheCgShift) {
  RobotParams p = paper();
  p.friction_torque_Nm = 0;
  SimulationParams sim;
  sim.sensors.encoder_cpr = 100000000;
  const Scenario s = cg_shift_only();
  const BalanceDesign plain_design = design_balance_controller(p, 0.02, LqrWeights{});
  const ClosedLoopResult plain = simulate_closed_loop(plain_design, p, sim, s);
  const ClosedLoopResult with =
      simulate_closed_loop(design_balance_controller(p, 0.02, lqi()), p, sim, s);
  ASSERT_TRUE(plain.stayed_up);
  ASSERT_TRUE(with.stayed_up);
  // At rest with the body leant back under its shifted CG (theta = -delta)
  // and no friction, v = 0: K_x x + K_theta theta = 0, x = K_theta delta / K_x.
  EXPECT_NEAR(plain.final_x_error_m, plain_design.K(1) * s.theta_step_rad / plain_design.K(0),
              0.01);
  EXPECT_GT(plain.final_x_error_m, 0.5);
  EXPECT_LT(std::abs(with.final_x_error_m), 0.01);
  EXPECT_NEAR(with.trace.back().theta_rad, -s.theta_step_rad, 1e-3);
  // And with the paper's friction and encoder, through the whole scenario.
  const ClosedLoopResult paper_run = simulate_closed_loop(
      design_balance_controller(paper(), 0.02, lqi()), paper(), SimulationParams{}, Scenario{});
  ASSERT_TRUE(paper_run.stayed_up);
  EXPECT_LT(std::abs(paper_run.final_x_error_m), 0.05);
}

// Anti-windup in the shared control step (bb_controller_step, the firmware's
// and the host loop's): xi += dt (x - x_ref) after an unsaturated command,
// and holds while the command is saturated; it restarts at 0 when balancing
// (re)starts.
TEST(Lqi, TheFirmwaresIntegratorHoldsWhileTheCommandIsSaturated) {
  const BalanceDesign d = design_balance_controller(paper(), 0.02, lqi());
  bb_gains g{};
  g.ts_us = 20000;
  for (int i = 0; i < 4; ++i) g.k[i] = static_cast<float>(d.K(i));
  g.nbar = static_cast<float>(d.Nbar);
  g.k_integral = static_cast<float>(d.K_integral);
  g.q_angle = 0.001f;
  g.q_gyro = 0.0003f;
  g.r_angle = 0.3f;
  bb_config cfg{};
  cfg.dt_s = 0.02f;
  cfg.rad_per_count = 1e-4f;
  cfg.wheel_radius_m = 0.041f;
  cfg.supply_V = 9;
  cfg.arm_time_s = 0;
  // The IMU upright and still: the reference at 512, the accelerometer's
  // x at zero g and y at -1 g (bk_accel_angle_rad: atan2(ax, -ay)), the gyro
  // at its zero.
  const std::uint16_t adc[4] = {512, 512, 512 - 205, 512};
  bb_controller c;
  bb_controller_init(&c, &g);
  const float x_ref = 0.01f;
  bb_controller_step(&c, &g, &cfg, adc, 0, 0, x_ref);
  ASSERT_EQ(c.mode, BB_MODE_BALANCING);
  ASSERT_LT(std::abs(c.v), 9.0f);
  EXPECT_FLOAT_EQ(c.xi, 0.02f * (c.state[0] - x_ref));
  float xi = c.xi;
  bb_controller_step(&c, &g, &cfg, adc, 100, 100, x_ref);  // 0.4 mm: not saturated
  ASSERT_LT(std::abs(c.v), 9.0f);
  EXPECT_FLOAT_EQ(c.xi, xi + 0.02f * (c.state[0] - x_ref));
  xi = c.xi;
  bb_controller_step(&c, &g, &cfg, adc, 1000000, 1000000, x_ref);  // 4 m: saturated
  ASSERT_EQ(std::abs(c.v), 9.0f);
  EXPECT_EQ(c.xi, xi);
  // Beyond the tilt limit, then picked up and reset: xi starts from 0.
  bb_controller_init(&c, &g);
  c.xi = 5;
  bb_controller_step(&c, &g, &cfg, adc, 0, 0, 0);
  EXPECT_FLOAT_EQ(c.xi, 0.02f * c.state[0]);
}

TEST(Lqi, RefusesANegativeOrNonFiniteWeight) {
  EXPECT_THROW(design_balance_controller(paper(), 0.02, lqi(-1)), Error);
  EXPECT_THROW(design_balance_controller(paper(), 0.02, lqi(NAN)), Error);
}

// ---- The actuation delay --------------------------------------------------

TEST(Latency, TheTwoDelayedInputMatricesSumToTheHold) {
  const BalanceModel m = balance_model(paper());
  const DiscreteSystem zoh = zero_order_hold(m.A, m.B, 0.02);
  for (double tau : {0.0, 1e-6, 0.0014, 0.01, 0.0199}) {
    const DelayedDiscreteSystem h = zero_order_hold_delayed(m.A, m.B, 0.02, tau);
    EXPECT_LT((h.Gamma0 + h.Gamma1 - zoh.Bd).norm(), 1e-12 * zoh.Bd.norm()) << tau;
    EXPECT_LT((h.Ad - zoh.Ad).norm(), 1e-15);
  }
  const DelayedDiscreteSystem zero = zero_order_hold_delayed(m.A, m.B, 0.02, 0);
  EXPECT_EQ(zero.Gamma0, zoh.Bd);
  EXPECT_EQ(zero.Gamma1.norm(), 0.0);
  EXPECT_THROW(zero_order_hold_delayed(m.A, m.B, 0.02, 0.02), Error);
  EXPECT_THROW(zero_order_hold_delayed(m.A, m.B, 0.02, -1e-3), Error);
}

// Scalar x' = a x + b u: Gamma0 = b (e^(a (T - tau)) - 1) / a,
// Gamma1 = e^(a (T - tau)) b (e^(a tau) - 1) / a.
TEST(Latency, ScalarClosedForm) {
  const double a = -3, b = 2, T = 0.1, tau = 0.03;
  Eigen::MatrixXd A(1, 1), B(1, 1);
  A << a;
  B << b;
  const DelayedDiscreteSystem h = zero_order_hold_delayed(A, B, T, tau);
  EXPECT_NEAR(h.Ad(0, 0), std::exp(a * T), 1e-14);
  EXPECT_NEAR(h.Gamma0(0, 0), b * (std::exp(a * (T - tau)) - 1) / a, 1e-14);
  EXPECT_NEAR(h.Gamma1(0, 0), std::exp(a * (T - tau)) * b * (std::exp(a * tau) - 1) / a, 1e-14);
}

TEST(Latency, TheDelayedDesignSolvesItsEquationAndReducesToThePlainOne) {
  LqrWeights w;
  w.latency_s = kFirmwareSampleToActuation_s;
  const BalanceDesign d = design_balance_controller(paper(), 0.02, w);
  ASSERT_EQ(d.A_loop.rows(), 5);
  EXPECT_EQ(d.B_loop(4, 0), 1.0);  // u[k] is the next u[k-1]
  EXPECT_EQ(Eigen::Vector4d(d.B_loop.topRows(4)), d.Gamma0);
  EXPECT_EQ(Eigen::Vector4d(d.A_loop.block(0, 4, 4, 1)), d.Gamma1);
  EXPECT_LT(riccati_residual(d), 1e-10);
  for (const auto& z : d.closed_loop_poles) EXPECT_LT(std::abs(z), 1.0);
  EXPECT_NE(d.K_u, 0.0);
  EXPECT_NEAR(d.Nbar, d.K(0), 1e-9 * std::abs(d.K(0)));
  // A vanishing delay: the plain gains, and nothing on the previous command.
  const BalanceDesign plain = design_balance_controller(paper(), 0.02, LqrWeights{});
  w.latency_s = 1e-9;
  const BalanceDesign tiny = design_balance_controller(paper(), 0.02, w);
  EXPECT_LT((tiny.K - plain.K).norm(), 1e-6 * plain.K.norm());
  EXPECT_LT(std::abs(tiny.K_u), 1e-6);
  // Both options at once: [x, xi, u[k-1]].
  w.latency_s = kFirmwareSampleToActuation_s;
  w.q_integral = kDefaultIntegralWeight;
  const BalanceDesign both = design_balance_controller(paper(), 0.02, w);
  ASSERT_EQ(both.A_loop.rows(), 6);
  EXPECT_LT(riccati_residual(both), 1e-10);
  for (const auto& z : both.closed_loop_poles) EXPECT_LT(std::abs(z), 1.0);
  EXPECT_EQ(both.K_loop(4), both.K_integral);
  EXPECT_EQ(both.K_loop(5), both.K_u);
}

// The host loop with the delay in it (the plant gets each command tau after
// its sample): the design for the delay stays up through section 10, and its
// delay margin is on top of the delay it was designed for.
TEST(Latency, TheDelayedDesignStaysUpWithTheDelayInTheHostLoop) {
  LqrWeights w;
  w.latency_s = 0.008;
  const BalanceDesign d = design_balance_controller(paper(), 0.02, w);
  ClosedLoopOptions o;
  o.actuation_delay_s = 0.008;
  const ClosedLoopResult r = simulate_closed_loop(d, paper(), SimulationParams{}, Scenario{}, o);
  EXPECT_TRUE(r.stayed_up);
  EXPECT_GT(d.margins.delay_margin_s, 0.0);
  // A delay past the period queues the commands (tests/perturbations_test.cpp);
  // one of a second or more is refused.
  o.actuation_delay_s = 1.0;
  EXPECT_THROW(simulate_closed_loop(d, paper(), SimulationParams{}, Scenario{}, o), Error);
}

// `boram gains --lqi --latency-s`: the JSON keeps K the 4-vector and adds
// the new gains with their units; the header carries them; --check tells a
// header of one design from the other's inputs.
TEST(GainsCliLqi, JsonKeysHeaderMacrosAndCheck) {
  TempDir dir;
  const std::string robot = source_path("datasets/boram-paper/robot.toml");
  const std::string filter = source_path("datasets/boram-paper/filter.toml");
  RunResult r = run_boram({"gains", robot, filter, "--lqi", "--latency-s", "0.0014", "--json", "-o",
                           dir.file("lqi.h")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["K"].size(), 4u);
  EXPECT_TRUE(j["lqi"].get<bool>());
  EXPECT_EQ(j["q_integral"].get<double>(), kDefaultIntegralWeight);
  EXPECT_LT(j["K_integral_V_per_m_s"].get<double>(), 0);
  EXPECT_EQ(j["latency_s"].get<double>(), 0.0014);
  EXPECT_GT(j["K_u_prev_V_per_V"].get<double>(), 0);
  EXPECT_EQ(j["Nbar"].get<double>(), 0);
  EXPECT_EQ(j["closed_loop_poles"].size(), 6u);
  const std::string h = read_text(dir.file("lqi.h"));
  for (const char* macro :
       {"#define BORAM_GAINS_HEADER_VERSION 5\n", "#define BORAM_K_X_INTEGRAL -",
        "#define BORAM_K_U_PREV 0.0", "#define BORAM_DESIGN_LATENCY_S 0.0014f"}) {
    EXPECT_NE(h.find(macro), std::string::npos) << macro << "\n" << h;
  }
  RunResult same = run_boram(
      {"gains", robot, filter, "--lqi", "--latency-s", "0.0014", "--check", dir.file("lqi.h")});
  EXPECT_EQ(same.exit_code, 0) << same.err;
  RunResult plain = run_boram({"gains", robot, filter, "--check", dir.file("lqi.h")});
  EXPECT_EQ(plain.exit_code, 1) << plain.err;
  EXPECT_NE(plain.err.find("stale gains header"), std::string::npos) << plain.err;
  // The committed header is the plain design's: no integrator, no delay.
  RunResult committed =
      run_boram({"gains", robot, filter, "--check", source_path("firmware_balance/boram_gains.h")});
  EXPECT_EQ(committed.exit_code, 0) << committed.err;
  EXPECT_NE(read_text(source_path("firmware_balance/boram_gains.h"))
                .find("#define BORAM_K_X_INTEGRAL 0.0f"),
            std::string::npos);
  // --q-integral without --lqi, and a latency of a whole period, are refused.
  EXPECT_EQ(run_boram({"gains", robot, filter, "--q-integral", "5"}).exit_code, 2);
  RunResult whole = run_boram({"gains", robot, filter, "--latency-s", "0.02"});
  EXPECT_EQ(whole.exit_code, 1) << whole.err;
  EXPECT_EQ(whole.err.rfind("error: ", 0), 0u) << whole.err;
}

}  // namespace lqi_test
}  // namespace boram
