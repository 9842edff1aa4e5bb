// The swing fit (core/swing.hpp, workflow/swing.hpp) against simulated
// swings of a body with known inertia and centre of gravity: the plant's
// kSwing apparatus sampled as the logging firmware samples it (boram synth),
// with the bundled hardware model's sensors (128 counts, gyro noise and bias).
#include "core/swing.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <toml++/toml.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "cli_runner.hpp"
#include "core/error.hpp"
#include "core/plant.hpp"
#include "core/synth.hpp"
#include "formats/experiment.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "formats/synth_output.hpp"
#include "workflow/swing.hpp"

namespace boram {
namespace swing_test {

using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;

struct Hardware {
  ParamSet params = ParamSet::load({source_path("datasets/boram-paper/sim-hardware.toml")});
  RobotParams robot = robot_params(params);
  SimulationParams sim = simulation_params(params);
};

// A swing as experiments/EXPERIMENT.toml describes it (held 0.6 rad out for
// 1 s, then 14 s free).
Log swing_log(const Hardware& hw, const std::string& experiment, std::uint64_t seed,
              const SimulationParams* sim = nullptr, double deflection_rad = 0) {
  Experiment e = read_experiment(source_path("experiments/" + experiment + ".toml"));
  if (deflection_rad > 0) e.spec.deflection_rad = deflection_rad;
  const SimulationParams& s = sim ? *sim : hw.sim;
  const SynthRun run = synthesize(hw.robot, s, e.spec, seed);
  Log log = synth_log(run, e.spec, hw.robot, s, {experiment, "sim-hardware.toml"});
  log.path = experiment + ".csv";
  return log;
}

TEST(SwingPlant, TheHangingBodySwingsWithThePendulumsExactPeriod) {
  // No friction: the period of a pendulum from amplitude A is
  // T = 4 sqrt(I / S) K(sin(A / 2)), K the complete elliptic integral of the
  // first kind (by the arithmetic-geometric mean).
  Hardware hw;
  RobotParams p = hw.robot;
  p.friction_torque_Nm = 0;
  SimulationParams sim;
  Apparatus a;
  a.kind = ApparatusKind::kSwing;
  Plant plant(p, sim, a);
  const double A = 1.0;
  PlantState s;
  s.theta_rad = kPi + A;
  plant.set_state(s);
  plant.step(0.5, DriveInput::coasting());
  EXPECT_EQ(plant.state().theta_rad, kPi + A) << "held still until let go";
  plant.release_weight();
  const double e0 = plant.mechanical_energy_J();
  double prev = plant.state().theta_rad - kPi, t_prev = plant.state().t_s;
  std::vector<double> crossings;
  while (plant.state().t_s < 6) {
    plant.step(1e-4, DriveInput::coasting());
    const double v = plant.state().theta_rad - kPi;
    if ((prev > 0) != (v > 0)) {
      crossings.push_back(t_prev + (plant.state().t_s - t_prev) * prev / (prev - v));
    }
    prev = v;
    t_prev = plant.state().t_s;
  }
  EXPECT_NEAR(plant.mechanical_energy_J(), e0, 1e-9 * std::abs(e0) + 1e-12);
  ASSERT_GE(crossings.size(), 6u);
  const double period =
      2 * (crossings.back() - crossings.front()) / static_cast<double>(crossings.size() - 1);
  double an = 1, gn = std::cos(A / 2);
  for (int i = 0; i < 30; ++i) {
    const double a1 = (an + gn) / 2;
    gn = std::sqrt(an * gn);
    an = a1;
  }
  const double S = p.body_mass_kg * p.gravity_m_s2 * p.body_cg_distance_m;
  const double exact = 4 * std::sqrt(swing_inertia_kgm2(p) / S) * (kPi / (2 * an));
  EXPECT_NEAR(period, exact, 1e-5 * exact);
  // The encoders count -(theta - theta_0) cpr / 2 pi.
  const SensorReading r = plant.sense();
  EXPECT_EQ(r.encoder_counts[0], r.encoder_counts[1]);
}

TEST(SwingFit, TwoRunsGiveTheBodysInertiaAndCentreOfGravity) {
  Hardware hw;
  const double I = hw.robot.body_inertia_kgm2, l = hw.robot.body_cg_distance_m;
  for (std::uint64_t seed : {11, 12}) {
    const workflow::SwingAnalysis a = workflow::analyse_swing(
        {swing_log(hw, "swing", seed), swing_log(hw, "swing-added", seed + 100)}, hw.params);
    const SwingFit& f = a.fit;
    EXPECT_TRUE(f.cg_identified);
    EXPECT_TRUE(f.converged);
    // The goals: I within 3 %, l within 2 %, from two runs at 128 CPR;
    // and within four of its own standard deviations.
    EXPECT_NEAR(f.inertia_kgm2, I, 0.03 * I) << "seed " << seed;
    EXPECT_NEAR(f.cg_distance_m, l, 0.02 * l) << "seed " << seed;
    EXPECT_GT(f.inertia_kgm2_stddev, 0);
    EXPECT_GT(f.cg_distance_m_stddev, 0);
    EXPECT_NEAR(f.inertia_kgm2, I, 4 * f.inertia_kgm2_stddev);
    EXPECT_NEAR(f.cg_distance_m, l, 4 * f.cg_distance_m_stddev);
    EXPECT_NEAR(f.axle_inertia_kgm2, I + hw.robot.body_mass_kg * l * l, 0.02 * I);
    // The two drives' Coulomb friction, 2 tau_f.
    EXPECT_NEAR(f.friction_torque_Nm, 2 * hw.robot.friction_torque_Nm,
                0.1 * hw.robot.friction_torque_Nm);
    EXPECT_FALSE(f.viscous) << "the plant has no viscous friction";
    ASSERT_EQ(f.runs.size(), 2u);
    for (const SwingRunFit& r : f.runs) {
      // Fitted from the first row the encoders moved 2 counts, 0.08 s after
      // the release at 1 s.
      EXPECT_GT(r.start_s, 1.0);
      EXPECT_LT(r.start_s, 1.1);
      EXPECT_NEAR(r.deflection_rad, 0.6, 0.01);
      EXPECT_LT(r.enc_rms_rad, 0.5 * 2 * kPi / 128) << "about quantisation alone";
    }
    EXPECT_NEAR(f.gyro_scale, 1, 0.01);
  }
}

TEST(SwingFit, OneRunWithAKnownCentreOfGravityGivesTheInertia) {
  Hardware hw;
  const workflow::SwingAnalysis a =
      workflow::analyse_swing({swing_log(hw, "swing", 21)}, hw.params);
  EXPECT_FALSE(a.fit.cg_identified);
  EXPECT_EQ(a.fit.cg_distance_m, hw.robot.body_cg_distance_m);
  EXPECT_EQ(a.fit.cg_distance_m_stddev, 0);
  const double I = hw.robot.body_inertia_kgm2;
  EXPECT_NEAR(a.fit.inertia_kgm2, I, 0.01 * I);
  EXPECT_NEAR(a.fit.inertia_kgm2, I, 4 * a.fit.inertia_kgm2_stddev);
}

TEST(SwingFit, TheLargeAngleModelBeatsTheStopwatch) {
  // The small-angle period of a 0.6 rad swing is 2 % short: the stopwatch
  // method overstates I about the axle by twice that.
  Hardware hw;
  const workflow::SwingAnalysis a = workflow::analyse_swing(
      {swing_log(hw, "swing", 31), swing_log(hw, "swing-added", 131)}, hw.params);
  const double I = hw.robot.body_inertia_kgm2;
  EXPECT_GT(std::abs(a.period.inertia_kgm2 - I), 5 * std::abs(a.fit.inertia_kgm2 - I));
}

TEST(SwingFit, ViscousFrictionIsKeptWhenTheSwingShowsIt) {
  Hardware hw;
  SimulationParams sim = hw.sim;
  sim.drive.viscous_friction_Nm_s_per_rad = 2e-4;  // each drive
  const workflow::SwingAnalysis a = workflow::analyse_swing(
      {swing_log(hw, "swing", 41, &sim), swing_log(hw, "swing-added", 141, &sim)}, hw.params);
  EXPECT_TRUE(a.fit.viscous);
  EXPECT_NEAR(a.fit.viscous_friction_Nm_s_per_rad, 4e-4, 0.15 * 4e-4);
  EXPECT_NEAR(a.fit.inertia_kgm2, hw.robot.body_inertia_kgm2, 0.03 * hw.robot.body_inertia_kgm2);
}

TEST(SwingFit, AGyroAtItsRailIsLeftOutAndSaid) {
  // From 1.2 rad the body passes the bottom at 8.6 rad/s: the ADXRS300's
  // output reaches the converter's 5 V rail.
  Hardware hw;
  const workflow::SwingAnalysis a = workflow::analyse_swing(
      {swing_log(hw, "swing", 61, nullptr, 1.2), swing_log(hw, "swing-added", 161, nullptr, 1.2)},
      hw.params);
  ASSERT_FALSE(a.warnings.empty());
  EXPECT_NE(a.warnings.front().find("rail"), std::string::npos) << a.warnings.front();
  const double I = hw.robot.body_inertia_kgm2, l = hw.robot.body_cg_distance_m;
  EXPECT_NEAR(a.fit.inertia_kgm2, I, 4 * a.fit.inertia_kgm2_stddev);
  EXPECT_NEAR(a.fit.cg_distance_m, l, 4 * a.fit.cg_distance_m_stddev);
}

void expect_refused(const std::vector<Log>& logs, const ParamSet& params, const std::string& what) {
  try {
    workflow::analyse_swing(logs, params);
    ADD_FAILURE() << "expected a refusal naming '" << what << "'";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
  }
}

TEST(SwingFit, AWheelThatTurnsInItsClampIsRefused) {
  Hardware hw;
  Log log = swing_log(hw, "swing", 51);
  // The left wheel slips 20 counts over the swing.
  for (std::size_t i = 0; i < log.rows(); ++i) {
    log.enc_left[i] +=
        static_cast<std::int64_t>(20.0 * static_cast<double>(i) / static_cast<double>(log.rows()));
  }
  expect_refused({log}, hw.params, "turned in its clamp");
}

TEST(SwingFit, ABodyThatNeverSwungIsRefused) {
  Hardware hw;
  Log log = swing_log(hw, "swing", 52);
  for (auto& c : log.enc_left) c = 0;
  for (auto& c : log.enc_right) c = 0;
  expect_refused({log}, hw.params, "never swung");
}

TEST(SwingFit, OneSetUpWithoutTheCentreOfGravityIsRefused) {
  Hardware hw;
  ParamSet params = ParamSet::parse(
      "format = \"boram-params/1\"\n[body]\nmass_kg = 0.462\n[wheel]\nmass_kg = 0.0295\n"
      "radius_m = 0.041\n[motor]\ninertia_kgm2 = 0.00053\n",
      "no-l.toml");
  expect_refused({swing_log(hw, "swing", 53)}, params, "cg_distance_m");
}

TEST(SwingFit, AnInertiaBelowTheDrivesIsRefusedWithItsCause) {
  // A J ten times too large leaves less than nothing for the body.
  Hardware hw;
  ParamSet params = hw.params;
  params.merge(ParamSet::parse("format = \"boram-params/1\"\n[motor]\ninertia_kgm2 = 0.0053\n",
                               "big-j.toml"));
  expect_refused({swing_log(hw, "swing", 54), swing_log(hw, "swing-added", 154)}, params,
                 "drop-weight J is too large");
}

TEST(SwingFit, ALogOfAnotherExperimentIsRefused) {
  Hardware hw;
  Log log = swing_log(hw, "swing", 55);
  log.experiment = "imu";
  expect_refused({log}, hw.params, "not swing");
}

// The bundled pair (datasets/boram-paper/swing*.csv, made on sim-hardware.toml)
// through the command, against their truth files.
TEST(FitSwingCli, TheBundledPairGivesItsTruthAndWritesTheBody) {
  TempDir dir;
  const std::string data = source_path("datasets/boram-paper/");
  const std::string identified = dir.file("identified.toml");
  auto r = run_boram({"fit", "swing", data + "swing.csv", data + "swing-added.csv", "--params",
                      data + "robot.toml", "--json", "--write-params", identified});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  const toml::table truth = toml::parse_file(data + "swing.truth.toml");
  const double I = truth["swing"]["inertia_kgm2"].value<double>().value();
  const double l = truth["swing"]["cg_distance_m"].value<double>().value();
  const double axle = truth["swing"]["axle_inertia_kgm2"].value<double>().value();
  // The contract's keys (section 7.4).
  for (const char* key : {"inertia_kgm2", "inertia_kgm2_stddev", "cg_distance_m",
                          "cg_distance_m_stddev", "axle_inertia_kgm2"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_NEAR(j["inertia_kgm2"].get<double>(), I, 4 * j["inertia_kgm2_stddev"].get<double>());
  EXPECT_NEAR(j["cg_distance_m"].get<double>(), l, 4 * j["cg_distance_m_stddev"].get<double>());
  EXPECT_NEAR(j["axle_inertia_kgm2"].get<double>(), axle, 0.001 * axle);
  EXPECT_NE(r.err.find("wrote " + identified), std::string::npos);
  const toml::table written = toml::parse_file(identified);
  EXPECT_EQ(written["body"]["inertia_kgm2"].value<double>(), j["inertia_kgm2"].get<double>());
  EXPECT_EQ(written["body"]["cg_distance_m"].value<double>(), j["cg_distance_m"].get<double>());
  EXPECT_TRUE(written["body"]["inertia_kgm2_stddev"].is_floating_point());
  EXPECT_TRUE(written["provenance"]["swing"]["command"].is_string());
  // And the gains take them.
  r = run_boram({"gains", data + "robot.toml", identified, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
}

TEST(FitSwingCli, AGivenCentreOfGravityKeepsItsOwnDeviation) {
  // Two set-ups write l with its deviation; a later single set-up given the
  // hand-written l (no deviation) writes that l, and a deviation of 0.
  TempDir dir;
  const std::string data = source_path("datasets/boram-paper/");
  const std::string identified = dir.file("identified.toml");
  auto r = run_boram({"fit", "swing", data + "swing.csv", data + "swing-added.csv", "--params",
                      data + "robot.toml", "--write-params", identified});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_GT(toml::parse_file(identified)["body"]["cg_distance_m_stddev"].value_or(0.0), 0);
  r = run_boram({"fit", "swing", data + "swing.csv", "--params", data + "robot.toml",
                 "--write-params", identified});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const toml::table t = toml::parse_file(identified);
  EXPECT_EQ(t["body"]["cg_distance_m"].value<double>(), 0.06);
  EXPECT_EQ(t["body"]["cg_distance_m_stddev"].value<double>(), 0.0);
}

TEST(FitSwingCli, ALogWithoutItsAddedMassIsOneErrorLine) {
  TempDir dir;
  const std::string data = source_path("datasets/boram-paper/");
  std::string text = read_text(data + "swing.csv");
  const auto at = text.find("# added_mass_kg = 0\n");
  ASSERT_NE(at, std::string::npos);
  text.erase(at, std::string("# added_mass_kg = 0\n").size());
  const std::string log = dir.file("no-mass.csv");
  std::ofstream(log) << text;
  const auto r = run_boram({"fit", "swing", log, "--params", data + "robot.toml"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("no-mass.csv"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("added_mass_kg"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
}

// The report's swing section holds what `boram fit swing` gives.
TEST(FitSwingCli, TheReportShowsTheSwingFit) {
  TempDir dir;
  const std::string data = source_path("datasets/boram-paper/");
  auto r = run_boram({"fit", "swing", data + "swing.csv", data + "swing-added.csv", "--params",
                      data + "robot.toml", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  r = run_boram({"report", data + "robot.toml", data + "swing.csv", data + "swing-added.csv", "-o",
                 dir.file("report")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string page = read_text(dir.file("report/report.html"));
  EXPECT_NE(page.find("id=\"swing\""), std::string::npos);
  for (const char* key : {"inertia_kgm2", "cg_distance_m"}) {
    const std::string value = fmt::format("{:.6g} ± {:.2g}", j[key].get<double>(),
                                          j[std::string(key) + "_stddev"].get<double>());
    EXPECT_NE(page.find(value), std::string::npos) << value;
  }
  EXPECT_EQ(page.find("no swing log"), std::string::npos);
}

}  // namespace swing_test
}  // namespace boram
