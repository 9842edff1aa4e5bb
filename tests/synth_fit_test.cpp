// The fits of the drop-weight and torque-speed issues recover the simulated
// robot's true parameters from `boram synth` logs (ideal motor: no
// [simulation] table), and the bundled datasets are what their README says.
#include <gtest/gtest.h>
#include <toml++/toml.h>

#include <cmath>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "cli_runner.hpp"

namespace boram {
namespace synth_fit_test {

using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;

const std::string kPaperRobot = "datasets/boram-paper/robot.toml";

// Within `sigmas` standard deviations and within `relative` of the truth: a
// fit that is both unbiased and precise.
void expect_recovers(const nlohmann::json& j, const std::string& key, double truth, double relative,
                     double sigmas = 4) {
  const double value = j.at(key).get<double>(), sd = j.at(key + "_stddev").get<double>();
  EXPECT_GT(sd, 0) << key;
  EXPECT_NEAR(value, truth, sigmas * sd) << key << " +- " << sd;
  EXPECT_NEAR(value, truth, relative * truth) << key;
}

nlohmann::json synth_and_fit(const TempDir& dir, const std::string& experiment,
                             const std::vector<std::string>& fit, std::uint64_t seed) {
  const std::string log = dir.file(experiment + ".csv");
  auto r = run_boram({"synth", source_path("experiments/" + experiment + ".toml"), "--plant",
                      source_path(kPaperRobot), "-o", log, "--seed", std::to_string(seed)});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  std::vector<std::string> args = fit;
  args.insert(args.begin() + 2, log);
  args.push_back("--json");
  r = run_boram(args);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return nlohmann::json::parse(r.out);
}

TEST(SynthFit, DropWeightRecoversJAndFriction) {
  TempDir dir;
  for (std::uint64_t seed : {1, 2}) {
    const auto j = synth_and_fit(dir, "drop-weight", {"fit", "drop-weight"}, seed);
    expect_recovers(j, "J_kgm2", 0.00053, 0.005);
    expect_recovers(j, "tau_f_Nm", 0.0019, 0.005);
    const std::string truth = read_text(dir.file("drop-weight.truth.toml"));
    const auto at = truth.find("detach_time_s = ");
    ASSERT_NE(at, std::string::npos);
    const double detach = std::stod(truth.substr(at + 16));
    EXPECT_NEAR(j["detach_time_s"].get<double>(), detach,
                4 * j["detach_time_s_stddev"].get<double>());
  }
}

TEST(SynthFit, TorqueSpeedRecoversKAndRAtBothFrequencies) {
  TempDir dir;
  for (const char* experiment : {"torque-speed-31370", "torque-speed-3921"}) {
    const auto j = synth_and_fit(dir, experiment,
                                 {"fit", "torque-speed", "--params", source_path(kPaperRobot)}, 1);
    expect_recovers(j, "K_Nm_per_A", 0.4199, 0.005);
    expect_recovers(j, "R_ohm", 119.1, 0.005);
    ASSERT_EQ(j["curves"].size(), 4u) << experiment;
    for (const auto& c : j["curves"]) {
      expect_recovers(c, "K_Nm_per_A", 0.4199, 0.005);
      expect_recovers(c, "R_ohm", 119.1, 0.005);
    }
  }
}

// The bundled logs are exactly what the README's commands make.
TEST(Datasets, BundledLogsAreReproducedByTheirCommands) {
  TempDir dir;
  const std::vector<std::pair<std::string, std::string>> runs = {
      {"drop-weight", "1"},
      {"torque-speed-3921", "2"},
      {"torque-speed-31370", "3"},
      {"imu", "4"},
      {"validation", "5"},
      {"drop-weight-emf", "6"},
      {"torque-speed-31370-backward", "7"},
      {"swing", "8"},
      {"swing-added", "9"},
      {"servo-sisotool", "10"},
      {"servo-p2", "11"}};
  // Run from the dataset folder, as the README does, so that the recorded
  // relative paths match.
  for (const auto& [name, seed] : runs) {
    const std::string cmd = "cd " + source_path("datasets/boram-paper") + " && " + BORAM_EXE +
                            " synth ../../experiments/" + name + ".toml --plant sim-hardware.toml" +
                            " -o " + dir.file(name + ".csv") + " --seed " + seed + " 2>/dev/null";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    EXPECT_EQ(read_text(dir.file(name + ".csv")),
              read_text(source_path("datasets/boram-paper/" + name + ".csv")))
        << name;
    EXPECT_EQ(read_text(dir.file(name + ".truth.toml")),
              read_text(source_path("datasets/boram-paper/" + name + ".truth.toml")))
        << name;
    // The truth file is TOML a reader can load.
    EXPECT_NO_THROW(toml::parse_file(dir.file(name + ".truth.toml"))) << name;
  }
}

// The switching model makes the paper's point: the slopes spread more at
// 3.92 kHz, so the spread rule picks 31.37 kHz (the paper's Table 3). The
// recommendation itself goes by the validated fit (what predicts best,
// tests/compare_pwm_validation_cli_test.cpp), which on these logs is 3921 Hz.
TEST(Datasets, ComparePwmRecommendsThePapersFrequency) {
  auto r = run_boram({"compare-pwm", source_path("datasets/boram-paper/torque-speed-3921.csv"),
                      source_path("datasets/boram-paper/torque-speed-31370.csv"), "--params",
                      source_path("datasets/boram-paper/sim-hardware.toml"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["smallest_spread_pwm_hz"].get<double>(), 31370);
  // Either 31.37 kHz's model predicts its held-out steps best, or the two
  // are within the 2-point tie and the paper's rule decides: 31.37 kHz.
  EXPECT_TRUE(j["recommended_by"] == "validated_fit" ||
              j["recommended_by"] == "validated_fit_tie_slope_spread")
      << j["recommended_by"];
  EXPECT_EQ(j["recommended_pwm_hz"].get<double>(), 31370);
  double low = 0, high = 0;
  for (const auto& f : j["frequencies"]) {
    (f["pwm_hz"].get<double>() == 3921 ? low : high) = f["slope_spread"].get<double>();
  }
  EXPECT_GT(low, 2 * high);
  // The drop-weight log gives back the true J and tau_f (the motor unplugged).
  r = run_boram(
      {"fit", "drop-weight", source_path("datasets/boram-paper/drop-weight.csv"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto d = nlohmann::json::parse(r.out);
  expect_recovers(d, "J_kgm2", 0.00053, 0.005);
  expect_recovers(d, "tau_f_Nm", 0.0019, 0.005);
}

}  // namespace synth_fit_test
}  // namespace boram
