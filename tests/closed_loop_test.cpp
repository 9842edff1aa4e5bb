// The balancing closed loop (src/core/closed_loop.hpp) and `boram simulate`:
// the paper's robot stays up; the loop agrees with the linear discrete loop at
// small signals; detuned or mismatched robots do what the linear theory and
// the nonlinear plant say, reported honestly.
#include "core/closed_loop.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "allow_unknown_keys.hpp"
#include "cli_runner.hpp"
#include "core/error.hpp"
#include "formats/params.hpp"
#include "formats/scenario.hpp"
#include "formats/trace_csv.hpp"

namespace boram {
namespace closed_loop_test {

using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

const std::string kPaperRobot = "datasets/boram-paper/robot.toml";

RobotParams paper() { return robot_params(ParamSet::load({source_path(kPaperRobot)})); }

BalanceDesign paper_design() { return design_balance_controller(paper(), 0.02, LqrWeights{}); }

double max_pole_magnitude(const Eigen::Matrix4d& M) {
  double m = 0;
  for (const auto& z : eigenvalues(M)) m = std::max(m, std::abs(z));
  return m;
}

TEST(ClosedLoop, PaperRobotStaysUpThroughSection10) {
  const ClosedLoopResult r =
      simulate_closed_loop(paper_design(), paper(), SimulationParams{}, Scenario{});
  EXPECT_TRUE(r.stayed_up);
  EXPECT_LT(r.max_abs_theta_rad, 0.2);
  EXPECT_GT(r.max_abs_theta_rad, 0.1);  // the 0.1 rad CG step is in it
  EXPECT_LT(r.saturation_fraction, 0.05);
  EXPECT_EQ(r.duration_s, 10);
  EXPECT_EQ(r.trace.size(), 5000u);  // one row per 2 ms
}

// Frictionless, a fine encoder, a small step: the nonlinear loop is the linear
// discrete loop x+ = Ad x + Bd u with the same estimator (x_dot by
// differences of x, eq. 22) and u = -K xhat + Nbar x_ref.
TEST(ClosedLoop, AgreesWithTheLinearDiscreteLoopAtSmallSignals) {
  RobotParams p = paper();
  p.friction_torque_Nm = 0;
  const BalanceDesign d = paper_design();
  SimulationParams sim;
  sim.sensors.encoder_cpr = 100000000;
  Scenario s;
  s.x_step_m = 0.01;
  s.x_step_time_s = 0.1;
  s.impulse_rad_s = 0;
  s.theta_step_rad = 0;
  s.duration_s = 10;
  ClosedLoopOptions o;
  o.trace_period_s = 0.02;  // one row per sample
  const ClosedLoopResult r = simulate_closed_loop(d, p, sim, s, o);
  ASSERT_TRUE(r.stayed_up);
  Eigen::Vector4d x = Eigen::Vector4d::Zero();
  double x_prev = 0;
  double worst = 0;
  for (std::size_t k = 0; k < r.trace.size(); ++k) {
    const double t = 0.02 * static_cast<double>(k);
    const double ref = t >= s.x_step_time_s - 1e-12 ? s.x_step_m : 0;
    const Eigen::Vector4d xhat(x(0), x(1), k == 0 ? 0 : (x(0) - x_prev) / 0.02, x(3));
    x_prev = x(0);
    const double u = -(d.K * xhat)(0) + d.Nbar * ref;
    x = d.Ad * x + d.Bd * u;
    worst =
        std::max({worst, std::abs(r.trace[k].x_m - x(0)), std::abs(r.trace[k].theta_rad - x(1))});
  }
  EXPECT_LT(worst, 2e-5);  // 0.2 % of the step
  EXPECT_NEAR(r.trace.back().x_m, 0.01, 2e-5);
}

// A moved centre of gravity (delta) makes the upright equilibrium theta =
// -delta; with no integral action v = 0 there needs -K_x e + K_theta delta = 0,
// so the wheels stand off by e = K_theta delta / K_x (Nbar = K_x here).
TEST(ClosedLoop, MovedCentreOfGravityCostsTheLqrsPositionOffset) {
  RobotParams p = paper();
  p.friction_torque_Nm = 0;
  const BalanceDesign d = paper_design();
  SimulationParams sim;
  sim.sensors.encoder_cpr = 100000000;
  Scenario s;
  s.impulse_rad_s = 0;
  s.duration_s = 30;
  const ClosedLoopResult r = simulate_closed_loop(d, p, sim, s);
  ASSERT_TRUE(r.stayed_up);
  EXPECT_NEAR(d.Nbar, d.K(0), 1e-9 * std::abs(d.K(0)));
  const double offset = d.K(1) * s.theta_step_rad / d.K(0);
  EXPECT_NEAR(r.final_x_error_m, offset, 0.01 * std::abs(offset));
  EXPECT_NEAR(r.trace.back().theta_rad, -s.theta_step_rad, 1e-3);
}

// Halving K: the linear loop Ad - Bd K/2 already has a pole outside the unit
// circle (a growing oscillation), and the nonlinear robot falls.
TEST(ClosedLoop, HalvedGainsFall) {
  const BalanceDesign d = paper_design();
  EXPECT_GT(max_pole_magnitude(d.Ad - 0.5 * d.Bd * d.K), 1.0);
  EXPECT_LT(max_pole_magnitude(d.Ad - d.Bd * d.K), 1.0);
  ClosedLoopOptions o;
  o.gain_scale = 0.5;
  const ClosedLoopResult r = simulate_closed_loop(d, paper(), SimulationParams{}, Scenario{}, o);
  EXPECT_FALSE(r.stayed_up);
  EXPECT_GT(r.fall_time_s, 1.0);  // after the x step
  EXPECT_TRUE(std::isnan(r.final_x_error_m));
}

// A trace written and read back (formats/trace_csv.hpp) gives the run's own rows
// to the file's precision, and its summary is the run's: the halved-gains
// run falls, and the trace says when (the first row at pi/2, within one
// trace period of the simulation's fall time) and how far it leaned before.
TEST(ClosedLoop, ATraceReadBackSaysWhatTheRunDid) {
  ClosedLoopOptions o;
  o.gain_scale = 0.5;
  const ClosedLoopResult r =
      simulate_closed_loop(paper_design(), paper(), SimulationParams{}, Scenario{}, o);
  ASSERT_FALSE(r.stayed_up);
  TempDir dir;
  for (bool with_reference : {false, true}) {
    write_text(dir.file("t.csv"), closed_loop_trace_csv(r.trace, with_reference));
    const std::vector<TraceRow> back = read_closed_loop_trace(dir.file("t.csv"));
    ASSERT_EQ(back.size(), r.trace.size());
    for (std::size_t i = 0; i < back.size(); i += 97) {
      EXPECT_NEAR(back[i].t_s, r.trace[i].t_s, 1e-6);
      EXPECT_NEAR(back[i].theta_rad, r.trace[i].theta_rad,
                  1e-8 * (1 + std::abs(back[i].theta_rad)));
      EXPECT_NEAR(back[i].v_left_V, r.trace[i].v_left_V, 1e-5 * (1 + std::abs(back[i].v_left_V)));
      EXPECT_EQ(std::isnan(back[i].x_ref_m), !with_reference);
    }
    const TraceSummary sum = summarise_trace(back);
    EXPECT_FALSE(sum.stayed_up);
    EXPECT_NEAR(sum.fall_time_s, r.fall_time_s, 0.0021);
    EXPECT_LT(sum.max_abs_theta_rad, kPi / 2);
    EXPECT_GT(sum.max_abs_theta_rad, 1.0);  // it leaned far before it lay down
  }
  write_text(dir.file("other.csv"), "t,x\n0,0\n");
  EXPECT_THROW(read_closed_loop_trace(dir.file("other.csv")), Error);
}

// A pendulum twice as tall (l x 2, I x 4) under the gains designed for the
// paper's robot: the linear loop is still stable but barely damped (|z| =
// 0.9987 at 0.76 Hz); the nonlinear robot survives the x step and the pushes
// but falls after the 0.1 rad CG step, when its motors saturate.
TEST(ClosedLoop, TwiceAsTallWithoutRedesign) {
  RobotParams tall = paper();
  tall.body_cg_distance_m *= 2;
  tall.body_inertia_kgm2 *= 4;
  const BalanceDesign d = paper_design();
  const BalanceModel m = balance_model(tall);
  const DiscreteSystem ds = zero_order_hold(m.A, m.B, 0.02);
  const double pole = max_pole_magnitude(ds.Ad - ds.Bd * d.K);
  EXPECT_LT(pole, 1.0);
  EXPECT_GT(pole, 0.995);
  const ClosedLoopResult r = simulate_closed_loop(d, tall, SimulationParams{}, Scenario{});
  EXPECT_FALSE(r.stayed_up);
  EXPECT_GT(r.fall_time_s, Scenario{}.theta_step_time_s);
  EXPECT_GT(r.saturation_fraction, 0.0);
  Scenario no_cg;
  no_cg.theta_step_rad = 0;
  EXPECT_TRUE(simulate_closed_loop(d, tall, SimulationParams{}, no_cg).stayed_up);
}

TEST(ClosedLoop, RejectsBadScenarios) {
  Scenario s;
  s.duration_s = 0;
  EXPECT_THROW(simulate_closed_loop(paper_design(), paper(), SimulationParams{}, s), Error);
  s = Scenario{};
  s.impulse_width_s = 3;  // wider than the period
  EXPECT_THROW(simulate_closed_loop(paper_design(), paper(), SimulationParams{}, s), Error);
}

TEST(Scenario, FileOverridesDefaultsAndNamesBadKeys) {
  const std::string typo =
      "format = \"boram-scenario/1\"\nduration_s = 4\ninitial_theta_rad = 0.05\n"
      "theta_step_kind = \"tilt\"\ntypo = 1\n";
  try {
    parse_scenario(typo, "s.toml");
    ADD_FAILURE() << "an unknown key was not refused";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("s.toml:5: unknown key 'typo'", 0), 0u) << e.what();
  }
  testing::AllowUnknownKeys allowed;
  const ScenarioFile f = parse_scenario(
      "format = \"boram-scenario/1\"\nduration_s = 4\ninitial_theta_rad = 0.05\n"
      "theta_step_kind = \"tilt\"\ntypo = 1\n",
      "s.toml");
  EXPECT_EQ(f.scenario.duration_s, 4);
  EXPECT_EQ(f.scenario.initial_theta_rad, 0.05);
  EXPECT_EQ(f.scenario.theta_step_kind, ThetaStepKind::kTilt);
  EXPECT_EQ(f.scenario.x_step_m, 0.2);  // default kept
  ASSERT_EQ(f.warnings.size(), 1u);
  EXPECT_EQ(f.warnings[0], "s.toml:5: unknown key 'typo' ignored");
  try {
    parse_scenario("format = \"boram-scenario/1\"\n\nduration_s = -1\n", "s.toml");
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "s.toml:3: key 'duration_s' = -1: must be positive");
  }
  EXPECT_THROW(parse_scenario("duration_s = 1\n", "s.toml"), Error);  // no format
  EXPECT_THROW(parse_scenario("format = \"boram-scenario/1\"\ntheta_step_kind = \"x\"\n", "s"),
               Error);
}

TEST(Scenario, AKnockTakesItsDurationAndNamesABadOne) {
  const ScenarioFile f = parse_scenario(
      "format = \"boram-scenario/1\"\ntheta_step_kind = \"tilt\"\ntheta_step_duration_s = 0.02\n",
      "s.toml");
  EXPECT_EQ(f.scenario.theta_step_duration_s, 0.02);
  EXPECT_TRUE(f.warnings.empty());
  EXPECT_EQ(Scenario{}.theta_step_duration_s, kKnockDuration_s);
  try {
    parse_scenario("format = \"boram-scenario/1\"\ntheta_step_duration_s = 2\n", "s.toml");
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "s.toml:2: key 'theta_step_duration_s' = 2: must be at most 1 s");
  }
  EXPECT_THROW(parse_scenario("format = \"boram-scenario/1\"\ntheta_step_duration_s = -0.1\n", "s"),
               Error);
}

// The knock's body-rate pulse turns the body through exactly theta_step_rad
// (its integral), inside [time, time + duration) and nowhere else; with no
// duration there is no pulse (the angle jumps instead).
TEST(Scenario, AKnocksPulseIntegratesToItsAngle) {
  Scenario s;
  s.impulse_rad_s = 0;
  s.theta_step_kind = ThetaStepKind::kTilt;
  s.theta_step_rad = -0.3;
  s.theta_step_time_s = 2;
  s.theta_step_duration_s = 0.04;
  const double h = 1e-5;
  double turned = 0;
  for (double t = 0; t < 4; t += h) {
    const double rate = scenario_disturbance(s, t + 0.5 * h).body_rate_rad_s;
    turned += rate * h;
    if (t + h < 2 || t > 2.04) {
      EXPECT_EQ(rate, 0) << t;
    }
  }
  EXPECT_NEAR(turned, -0.3, 1e-9 + 0.3 * h / 0.04);
  EXPECT_FALSE(knock_is_a_jump(s));
  s.theta_step_duration_s = 0;
  EXPECT_TRUE(knock_is_a_jump(s));
  EXPECT_EQ(scenario_disturbance(s, 2.0).body_rate_rad_s, 0);
}

// On the plant, a knock of duration T moves theta by about its angle over T
// (the loop and gravity add a little), and a jump moves it at once.
TEST(ClosedLoop, AKnockTurnsTheBodyOverItsDurationAndAJumpAtOnce) {
  Scenario s;
  s.impulse_rad_s = 0;
  s.x_step_m = 0;
  s.duration_s = 2.5;
  s.theta_step_kind = ThetaStepKind::kTilt;
  s.theta_step_rad = 0.1;
  s.theta_step_time_s = 1.0;
  auto theta_at = [](const ClosedLoopResult& r, double t) {
    for (const TraceRow& row : r.trace) {
      if (row.t_s >= t - 1e-9) return row.theta_rad;
    }
    return std::nan("");
  };
  const ClosedLoopResult knock = simulate_closed_loop(paper_design(), paper(), {}, s);
  ASSERT_TRUE(knock.stayed_up);
  EXPECT_NEAR(theta_at(knock, 1.002) - theta_at(knock, 1.0), 0.1 * 0.002 / 0.05, 0.002);
  // The loop pushes back while the knock lasts.
  const double turned = theta_at(knock, 1.05) - theta_at(knock, 1.0);
  EXPECT_GT(turned, 0.05);
  EXPECT_LT(turned, 0.1);
  s.theta_step_duration_s = 0;
  const ClosedLoopResult jump = simulate_closed_loop(paper_design(), paper(), {}, s);
  ASSERT_TRUE(jump.stayed_up);
  EXPECT_NEAR(theta_at(jump, 1.002) - theta_at(jump, 1.0), 0.1, 0.002);
}

TEST(SimulateCli, StaysUpJsonAndTrace) {
  TempDir dir;
  auto r = run_boram({"simulate", source_path(kPaperRobot), "--json", "-o", dir.file("t.csv")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* key : {"stayed_up", "max_abs_theta_rad", "settling_time_s", "final_x_error_m",
                          "saturation_fraction", "duration_s"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_TRUE(j["stayed_up"].get<bool>());
  EXPECT_EQ(j["duration_s"].get<double>(), 10);
  const std::string trace = read_text(dir.file("t.csv"));
  EXPECT_EQ(trace.rfind("t_s,x_m,theta_rad,x_dot_m_s,theta_dot_rad_s,v_left_V,v_right_V", 0), 0u);
  EXPECT_EQ(std::count(trace.begin(), trace.end(), '\n'), 5001);
}

TEST(SimulateCli, FallingExitsOneWithTheReport) {
  auto r = run_boram({"simulate", source_path(kPaperRobot), "--gain-scale", "0.5", "--json"});
  EXPECT_EQ(r.exit_code, 1);
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j["stayed_up"].get<bool>());
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("fell at t = "), std::string::npos) << r.err;
}

TEST(SimulateCli, TallerPlantWithoutRedesignAndBadScenario) {
  TempDir dir;
  write_text(dir.file("tall.toml"),
             "format = \"boram-params/1\"\n[body]\ncg_distance_m = 0.12\ninertia_kgm2 = 0.008\n");
  write_text(dir.file("calm.toml"), "format = \"boram-scenario/1\"\ntheta_step_rad = 0\n");
  auto r = run_boram({"simulate", source_path(kPaperRobot), "--plant", dir.file("tall.toml"),
                      "--scenario", dir.file("calm.toml"), "--json"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  write_text(dir.file("bad.toml"), "format = \"boram-scenario/1\"\nimpulse_period_s = 0\n");
  r = run_boram({"simulate", source_path(kPaperRobot), "--scenario", dir.file("bad.toml")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.toml:2: key 'impulse_period_s' = 0: must be positive"),
            std::string::npos)
      << r.err;
}

// simulate --envelope: each bound agrees with `simulate --scenario` on the
// scenario file that holds the same disturbance alone (1 s after standing
// still, no reference step, 8 s): the largest survived stays up, the smallest
// fallen falls, and they are within 2 %.
TEST(SimulateCli, EnvelopeAgreesWithTheScenarioRunsOfEachDisturbance) {
  TempDir dir;
  auto r = run_boram({"simulate", source_path(kPaperRobot), "--envelope", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json e = nlohmann::json::parse(r.out)["envelope"];
  for (const char* key : {"max_tilt_rad", "max_cg_shift_rad", "max_push_rad_s"}) {
    ASSERT_TRUE(e[key].is_number()) << key;
    EXPECT_GT(e[key].get<double>(), 0) << key;
  }
  struct Kind {
    const char* bound;
    std::string (*file)(double);
  };
  const Kind kinds[] = {
      {"tilt_rad",
       [](double a) {
         return fmt::format(
             "format = \"boram-scenario/1\"\ntheta_step_rad = {:.17g}\ntheta_step_kind = "
             "\"tilt\"\ntheta_step_time_s = 1.0\nx_step_m = 0\nimpulse_rad_s = 0\nduration_s = 8\n",
             a);
       }},
      {"cg_shift_rad",
       [](double a) {
         return fmt::format(
             "format = \"boram-scenario/1\"\ntheta_step_rad = {:.17g}\ntheta_step_kind = "
             "\"cg\"\ntheta_step_time_s = 1.0\nx_step_m = 0\nimpulse_rad_s = 0\nduration_s = 8\n",
             a);
       }},
      {"push_rad_s",
       [](double a) {
         return fmt::format(
             "format = \"boram-scenario/1\"\ntheta_step_rad = 0\nx_step_m = 0\nimpulse_rad_s = "
             "{:.17g}\nimpulse_start_s = 1.0\nimpulse_width_s = 0.2\nimpulse_period_s = "
             "8\nduration_s = 8\n",
             a);
       }},
  };
  for (const Kind& k : kinds) {
    const double up = e[k.bound]["largest_survived"];
    const double down = e[k.bound]["smallest_fallen"];
    EXPECT_FALSE(e[k.bound]["capped"].get<bool>()) << k.bound;
    EXPECT_LE(down, 1.02 * up) << k.bound;
    write_text(dir.file("up.toml"), k.file(up));
    write_text(dir.file("down.toml"), k.file(down));
    EXPECT_EQ(run_boram({"simulate", source_path(kPaperRobot), "--scenario", dir.file("up.toml")})
                  .exit_code,
              0)
        << k.bound << " " << up;
    EXPECT_EQ(run_boram({"simulate", source_path(kPaperRobot), "--scenario", dir.file("down.toml")})
                  .exit_code,
              1)
        << k.bound << " " << down;
  }
  EXPECT_EQ(e["max_tilt_rad"], e["tilt_rad"]["largest_survived"]);
  // Gains scaled by 0.75 survive a smaller shift of the centre of gravity.
  auto half = run_boram(
      {"simulate", source_path(kPaperRobot), "--envelope", "--json", "--gain-scale", "0.75"});
  const nlohmann::json h = nlohmann::json::parse(half.out)["envelope"];
  EXPECT_LT(h["max_cg_shift_rad"].get<double>(), e["max_cg_shift_rad"].get<double>());
}

}  // namespace closed_loop_test
}  // namespace boram
