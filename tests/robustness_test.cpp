// Robustness sampling (workflow/closed_loop.hpp, `boram simulate
// --robustness`): the draws against their distributions, each sampled run
// against the same plant simulated directly, and the command's report.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_runner.hpp"
#include "core/balance_model.hpp"
#include "core/error.hpp"
#include "workflow/closed_loop.hpp"

namespace boram {
namespace robustness_test {

using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

const std::string kRobot = "datasets/boram-paper/robot.toml";

// The paper's robot (Tables 2 and 3) with a loose tolerance on its centre
// of gravity: 0.06 m +- 0.02 m.
ParamSet paper_robot_with_cg_tolerance() {
  return ParamSet::parse(
      "format = \"boram-params/1\"\n"
      "[body]\nmass_kg = 0.462\ninertia_kgm2 = 0.002\ncg_distance_m = 0.06\n"
      "cg_distance_m_stddev = 0.02\n"
      "[wheel]\nmass_kg = 0.0295\nradius_m = 0.041\n"
      "[motor]\ntorque_constant_Nm_per_A = 0.4199\nresistance_ohm = 119.1\n"
      "inertia_kgm2 = 0.00053\nfriction_torque_Nm = 0.0019\n"
      "[drive]\nsupply_V = 9.0\npwm_hz = 31370\n[environment]\ngravity_m_s2 = 9.81\n",
      "robot.toml");
}

// A tilt knock of `rad` at 1 s in a 4 s run, nothing else: as the paper's
// idealised jump of the angle (the outcome splits over the centre of
// gravity's tolerance at 0.3 rad, which these tests need).
Scenario tilt_knock(double rad) {
  Scenario knock;
  knock.duration_s = 4;
  knock.x_step_m = 0;
  knock.impulse_rad_s = 0;
  knock.theta_step_rad = rad;
  knock.theta_step_kind = ThetaStepKind::kTilt;
  knock.theta_step_time_s = 1;
  knock.theta_step_duration_s = 0;
  return knock;
}

// The draws have the files' means, standard deviations and the K-R
// correlation (4000 draws: the sample mean within 4 standard errors, the
// standard deviation within 5 %, the correlation within 0.03), every draw is
// positive even where the spread reaches below zero, and the same seed gives
// the same draws.
TEST(Robustness, DrawsHaveTheFilesMeansSpreadsAndCorrelation) {
  const std::vector<workflow::UncertainValue> values = {
      {"motor.torque_constant_Nm_per_A", 0.95, 0.05},
      {"motor.resistance_ohm", 230, 10},
      {"body.cg_distance_m", 0.06, 0.05}};
  const std::size_t n = 4000;
  const auto draws = workflow::draw_values(values, 0.9, n, 7);
  ASSERT_EQ(draws.size(), n);
  double mean[2] = {0, 0};
  for (const auto& d : draws) {
    mean[0] += d[0] / n;
    mean[1] += d[1] / n;
    EXPECT_GT(d[2], 0);
  }
  double var[2] = {0, 0}, cov = 0;
  for (const auto& d : draws) {
    var[0] += (d[0] - mean[0]) * (d[0] - mean[0]) / (n - 1);
    var[1] += (d[1] - mean[1]) * (d[1] - mean[1]) / (n - 1);
    cov += (d[0] - mean[0]) * (d[1] - mean[1]) / (n - 1);
  }
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(mean[i], values[i].nominal, 4 * values[i].stddev / std::sqrt(n)) << i;
    EXPECT_NEAR(std::sqrt(var[i]) / values[i].stddev, 1, 0.05) << i;
  }
  EXPECT_NEAR(cov / std::sqrt(var[0] * var[1]), 0.9, 0.03);
  EXPECT_EQ(workflow::draw_values(values, 0.9, 5, 7)[4], draws[4]);
  EXPECT_NE(workflow::draw_values(values, 0.9, 5, 8)[4], draws[4]);
}

// The paper's robot with a loose tolerance on its centre of gravity (0.06 m
// +- 0.02 m) through a 0.3 rad knock, near the limit the 9 V supply
// leaves: some plants stay up and some fall, and
// each sample's outcome is that of its plant simulated on its own (the
// solution put back), on two threads as on one.
TEST(Robustness, EachSampleIsItsPlantSimulatedAlone) {
  const ParamSet params = paper_robot_with_cg_tolerance();
  const workflow::ClosedLoopSetup setup = workflow::closed_loop_setup(params, params);
  const BalanceDesign design = design_balance_controller(setup.design_robot, 0.02, LqrWeights{});
  const Scenario knock = tilt_knock(0.3);
  const workflow::RobustnessResult r =
      workflow::sample_robustness(design, setup, params, knock, 24, 3, 2);
  ASSERT_EQ(r.values.size(), 1u);
  EXPECT_EQ(r.values[0].key, "body.cg_distance_m");
  EXPECT_GT(r.stayed_up, 0u);
  EXPECT_LT(r.stayed_up, 24u);
  for (const std::size_t k : {r.worst, std::size_t{0}, std::size_t{5}}) {
    RobotParams robot = setup.plant_robot;
    SimulationParams sim = setup.sim;
    workflow::apply_values(r.values, r.samples[k].values, robot, sim);
    EXPECT_EQ(robot.body_cg_distance_m, r.samples[k].values[0]);
    const ClosedLoopResult alone = simulate_closed_loop(design, robot, sim, knock, setup.options);
    EXPECT_EQ(alone.stayed_up, r.samples[k].stayed_up) << k;
    EXPECT_EQ(alone.max_abs_theta_rad, r.samples[k].max_abs_theta_rad) << k;
  }
  EXPECT_FALSE(r.samples[r.worst].stayed_up);
  const workflow::RobustnessResult one =
      workflow::sample_robustness(design, setup, params, knock, 24, 3, 1);
  EXPECT_EQ(one.stayed_up, r.stayed_up);
  EXPECT_EQ(one.worst, r.worst);
}

// Against a closed form: with the centre of gravity the only uncertain value,
// and the loop's outcome monotonic in it (checked on a grid), the plants
// that stay up are those below one threshold c*, found here by bisection on
// single runs. The fraction of 400 draws that stays up is then the normal
// distribution's mass below c* (truncated at zero, as the draws are),
// within 4 binomial standard errors.
TEST(Robustness, FractionUpIsTheNormalMassBelowTheThreshold) {
  const ParamSet params = paper_robot_with_cg_tolerance();
  const workflow::ClosedLoopSetup setup = workflow::closed_loop_setup(params, params);
  const BalanceDesign design = design_balance_controller(setup.design_robot, 0.02, LqrWeights{});
  const Scenario knock = tilt_knock(0.3);
  auto up = [&](double cg_m) {
    RobotParams robot = setup.plant_robot;
    robot.body_cg_distance_m = cg_m;
    return simulate_closed_loop(design, robot, setup.sim, knock, setup.options).stayed_up;
  };
  double lo = 0.01, hi = 0.12;
  ASSERT_TRUE(up(lo));
  ASSERT_FALSE(up(hi));
  bool seen_fall = false;
  for (double cg = lo; cg <= hi; cg += 0.005) {
    const bool u = up(cg);
    EXPECT_FALSE(u && seen_fall) << "up again at " << cg;
    seen_fall = seen_fall || !u;
  }
  while (hi - lo > 1e-5) {
    const double mid = 0.5 * (lo + hi);
    (up(mid) ? lo : hi) = mid;
  }
  const double c = 0.5 * (lo + hi);
  auto Phi = [](double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); };
  const double below_zero = Phi(-0.06 / 0.02);
  const double p = (Phi((c - 0.06) / 0.02) - below_zero) / (1 - below_zero);
  const std::size_t n = 400;
  const workflow::RobustnessResult r =
      workflow::sample_robustness(design, setup, params, knock, n, 11, 2);
  const double fraction = static_cast<double>(r.stayed_up) / n;
  EXPECT_NEAR(fraction, p, 4 * std::sqrt(p * (1 - p) / n)) << "c* = " << c;
  for (const workflow::RobustnessSample& s : r.samples) {
    if (std::abs(s.values[0] - c) > 1e-4) {
      EXPECT_EQ(s.stayed_up, s.values[0] < c) << s.values[0];
    }
  }
}

// `simulate --robustness N`: the JSON keys, the count of plants that stayed
// up; without any _stddev in the files, one error line (exit 1); a count
// out of range is a usage error.
TEST(RobustnessCli, SimulateReportsTheFractionThatStaysUpAndTheWorst) {
  TempDir dir;
  write_text(dir.file("tolerance.toml"),
             "format = \"boram-params/1\"\n[motor]\ntorque_constant_Nm_per_A_stddev = 0.02\n"
             "resistance_ohm_stddev = 6\n");
  write_text(dir.file("knock.toml"),
             "format = \"boram-scenario/1\"\nduration_s = 4\nx_step_m = 0\nimpulse_rad_s = 0\n"
             "theta_step_rad = 0.05\ntheta_step_kind = \"tilt\"\ntheta_step_time_s = 1.0\n");
  auto r = run_boram({"simulate", source_path(kRobot), dir.file("tolerance.toml"), "--scenario",
                      dir.file("knock.toml"), "--robustness", "8", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out)["robustness"];
  EXPECT_EQ(j["samples"], 8);
  EXPECT_EQ(j["stayed_up"], 8);
  EXPECT_DOUBLE_EQ(j["stayed_up_fraction"].get<double>(), 1.0);
  ASSERT_EQ(j["values"].size(), 2u);
  EXPECT_EQ(j["values"][0]["key"], "motor.torque_constant_Nm_per_A");
  EXPECT_EQ(j["values"][1]["stddev"], 6);
  EXPECT_TRUE(j["worst"]["stayed_up"].get<bool>());
  EXPECT_TRUE(j["worst"]["fall_time_s"].is_null());
  EXPECT_GT(j["worst"]["values"]["motor.resistance_ohm"].get<double>(), 0);

  auto none = run_boram(
      {"simulate", source_path(kRobot), "--scenario", dir.file("knock.toml"), "--robustness", "8"});
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_EQ(none.err.rfind("error: ", 0), 0u) << none.err;
  EXPECT_NE(none.err.find("no value has a standard deviation"), std::string::npos) << none.err;
  EXPECT_EQ(none.err.find('\n'), none.err.size() - 1) << none.err;
  auto bad = run_boram({"simulate", source_path(kRobot), "--robustness", "2.5"});
  EXPECT_EQ(bad.exit_code, 2) << bad.err;
}

// `gains --robustness N --scenario F`: the same sampling on the files the
// gains are designed from. Plants that fall are a warning (the header is
// still written, exit 0); files without any _stddev are one error line
// (exit 1) before the header is written.
TEST(RobustnessCli, GainsWarnsWhenSampledPlantsFallAndWritesNothingWithoutAnySpread) {
  TempDir dir;
  write_text(dir.file("tolerance.toml"),
             "format = \"boram-params/1\"\n[body]\ncg_distance_m_stddev = 0.02\n");
  write_text(dir.file("knock.toml"),
             "format = \"boram-scenario/1\"\nduration_s = 4\nx_step_m = 0\nimpulse_rad_s = 0\n"
             "theta_step_rad = 0.3\ntheta_step_kind = \"tilt\"\ntheta_step_time_s = 1.0\n"
             "theta_step_duration_s = 0\n");
  auto r =
      run_boram({"gains", source_path(kRobot), dir.file("tolerance.toml"), "--robustness", "40",
                 "--scenario", dir.file("knock.toml"), "-o", dir.file("gains.h"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out)["robustness"];
  EXPECT_EQ(j["samples"], 40);
  const int up = j["stayed_up"].get<int>();
  EXPECT_GT(up, 0);
  EXPECT_LT(up, 40);
  EXPECT_FALSE(j["worst"]["stayed_up"].get<bool>());
  EXPECT_NE(r.err.find(fmt::format("warning: {}, {}: {} of 40 plants", source_path(kRobot),
                                   dir.file("tolerance.toml"), 40 - up)),
            std::string::npos)
      << r.err;
  EXPECT_NE(read_text(dir.file("gains.h")).find("#define"), std::string::npos);

  auto none =
      run_boram({"gains", source_path(kRobot), "--robustness", "8", "-o", dir.file("none.h")});
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_EQ(none.err.rfind("error: ", 0), 0u) << none.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("none.h")));
  auto stray = run_boram({"gains", source_path(kRobot), "--scenario", dir.file("knock.toml")});
  EXPECT_EQ(stray.exit_code, 2) << stray.err;
}

// `report --robustness N`: a robustness section, its count in the verdict,
// and the report's own simulation on the plant and drive `simulate` sets up
// (the same fall time as `boram simulate` on the same files).
TEST(RobustnessCli, ReportShowsTheSampledPlantsAndSimulatesTheDriveAsSimulateDoes) {
  TempDir dir;
  write_text(dir.file("tolerance.toml"),
             "format = \"boram-params/1\"\n[motor]\ntorque_constant_Nm_per_A_stddev = 0.02\n"
             "resistance_ohm_stddev = 6\n[drive_model]\nstructure = \"h-bridge-slow-decay\"\n"
             "driver_drop_V = 1.0\ndiode_drop_V = 0.7\ninductance_H = 0.015\n");
  auto r = run_boram({"report", source_path(kRobot), dir.file("tolerance.toml"), "--robustness",
                      "6", "-o", dir.file("out"), "--json"});
  auto sim = run_boram({"simulate", source_path(kRobot), dir.file("tolerance.toml"), "--json"});
  const nlohmann::json s = nlohmann::json::parse(sim.out);
  ASSERT_EQ(s["plant_drive"], "averaged h-bridge-slow-decay");
  const std::string verdict =
      s["stayed_up"].get<bool>()
          ? fmt::format("stays up through the paper's scenario (max |θ| {:.3g} rad",
                        s["max_abs_theta_rad"].get<double>())
          : fmt::format("FALLS at t = {:.3f} s", s["fall_time_s"].get<double>());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  const auto& sections = j["sections"];
  EXPECT_NE(std::find(sections.begin(), sections.end(), "robustness"), sections.end()) << j;
  const std::string html = read_text(dir.file("out/report.html"));
  EXPECT_NE(html.find("Robustness (boram simulate --robustness)"), std::string::npos);
  EXPECT_NE(html.find("error bars stay up."), std::string::npos);
  EXPECT_NE(html.find(verdict), std::string::npos) << verdict;
  EXPECT_NE(html.find("The plant's drive: averaged h-bridge-slow-decay"), std::string::npos);
  EXPECT_NE(html.find("motor.resistance_ohm"), std::string::npos);
}

}  // namespace robustness_test
}  // namespace boram
