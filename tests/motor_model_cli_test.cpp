// `boram fit motor` and `boram validate` end to end: an ideal motor's closed
// form (the paper's drive must be chosen and give back K and R), the bundled
// hardware model's runs (docs/drive-model.md; truth in
// datasets/boram-paper/README.md), the contract's JSON keys, the trace, and
// the refusals (exit 1, one error line).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "cli_runner.hpp"
#include "core/torque_speed_synth.hpp"
#include "io/log.hpp"
#include "io/params.hpp"
#include "io/synth_logs.hpp"

namespace boram {
namespace motor_model_cli_test {

using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

const std::string kData = "datasets/boram-paper/";

void expect_one_error_line(const testing::RunResult& r, const std::string& part) {
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find(part), std::string::npos) << part << " in: " << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
}

// J, tau_f and the supply of the paper's robot, and a measured K.
std::string mechanics_file(const TempDir& dir, double measured_K = 0) {
  std::string text =
      "format = \"boram-params/1\"\n[motor]\ninertia_kgm2 = 0.00053\nfriction_torque_Nm = "
      "0.0019\n";
  if (measured_K > 0) {
    text += fmt::format(
        "measured_torque_constant_Nm_per_A = {}\nmeasured_torque_constant_Nm_per_A_stddev = "
        "{}\n",
        measured_K, 0.005 * measured_K);
  }
  text += "[drive]\nsupply_V = 9.0\npwm_hz = 31370\n";
  const std::string path = dir.file("mech.toml");
  write_text(path, text);
  return path;
}

TEST(FitMotorCli, AnIdealMotorGetsThePapersDriveAndItsOwnKAndR) {
  TempDir dir;
  IdealMotor m;
  m.torque_constant_Nm_per_A = 0.4199;
  m.resistance_ohm = 119.1;
  m.inertia_kgm2 = 0.00053;
  m.friction_torque_Nm = 0.0019;
  std::vector<SynthStep> steps;
  for (double d : {0.333, 0.556, 0.778, 1.0}) steps.push_back({d, 3.0, 4.0, m});
  SynthTrace t = synthesize_torque_speed(steps, 9.0, 0.002, 128, 1.0);
  const std::string log = dir.file("ideal.csv");
  write_log(log, synthetic_log(t, "torque-speed", 128, 0.002,
                               {{"supply_V", "9"}, {"pwm_hz", "31370"}}, "left"));
  auto r = run_boram({"fit", "motor", log, "--params", mechanics_file(dir), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["structure"], "ideal");
  EXPECT_NEAR(j["K_Nm_per_A"].get<double>(), 0.4199, 0.004);
  EXPECT_NEAR(j["R_ohm"].get<double>(), 119.1, 1.2);
  for (const char* key : {"K_Nm_per_A_stddev", "R_ohm_stddev", "rmse_counts", "bic"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["candidates"].size(), 4u);
  EXPECT_TRUE(j["identifiability"].contains("K_and_R_rest_on_structure"));
  EXPECT_LT(j["rmse_counts"].get<double>(), 0.5);
}

TEST(FitMotorCli, TheBundledRunWithAMeasuredKGivesTheHardwaresMotorAndDrive) {
  TempDir dir;
  const std::string out = dir.file("identified.toml");
  auto r = run_boram({"fit", "motor", source_path(kData + "torque-speed-31370.csv"), "--params",
                      mechanics_file(dir, 0.9454), "--write-params", out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  // The truth: K 0.9454 N m/A, R 229.2 ohm, a 1.0 V drop, 0.7 V diodes, slow decay.
  EXPECT_EQ(j["structure"], "h-bridge-slow-decay");
  EXPECT_NEAR(j["K_Nm_per_A"].get<double>(), 0.9454, 0.01 * 0.9454);
  EXPECT_NEAR(j["R_ohm"].get<double>(), 229.2, 0.03 * 229.2);
  EXPECT_NEAR(j["driver_drop_V"].get<double>(), 1.0, 0.1);
  EXPECT_NEAR(j["diode_drop_V"].get<double>(), 0.7, 0.1);
  EXPECT_FALSE(j["identifiability"]["K_and_R_rest_on_structure"].get<bool>());
  const ParamSet p = ParamSet::load({out});
  EXPECT_EQ(p.optional_string("drive_model.structure").value_or(""), "h-bridge-slow-decay");
  EXPECT_NEAR(p.number("motor.torque_constant_Nm_per_A"), j["K_Nm_per_A"].get<double>(), 1e-12);
  EXPECT_TRUE(p.has("drive_model.inductance_H_stddev"));
}

TEST(ValidateCli, TheTrueModelReachesTheQuantisationFloorAndThePapersDoesNot) {
  TempDir dir;
  const std::string truth = dir.file("truth-drive.toml");
  write_text(truth,
             "format = \"boram-params/1\"\n[drive_model]\nstructure = \"h-bridge-slow-decay\"\n"
             "driver_drop_V = 1.0\ndiode_drop_V = 0.7\ninductance_H = 0.015\n");
  const std::string trace = dir.file("trace.csv");
  auto r = run_boram({"validate", source_path(kData + "validation.csv"), "--params",
                      source_path(kData + "sim-hardware.toml"), truth, "-o", trace, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  // 96.2 %: what 128 counts per turn leave of the speed over +-50 ms.
  EXPECT_GT(j["fit_percent"].get<double>(), 95.0);
  for (const char* key : {"rmse_rad_s", "wheel", "residual", "logs"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  for (const char* key : {"autocorrelation_max", "bound_99", "white"}) {
    EXPECT_TRUE(j["residual"].contains(key)) << key;
  }
  ASSERT_EQ(j["logs"].size(), 1u);
  EXPECT_DOUBLE_EQ(j["logs"][0]["fit_percent"].get<double>(), j["fit_percent"].get<double>());
  const std::string csv = read_text(trace);
  EXPECT_EQ(csv.rfind("log,t_s,duty,theta_measured_rad,theta_predicted_rad", 0), 0u);
  const Log validation = read_log(source_path(kData + "validation.csv"));
  EXPECT_EQ(static_cast<std::size_t>(std::count(csv.begin(), csv.end(), '\n')),
            validation.rows() + 1);

  // The paper's robot file: its K and R with v = duty x supply.
  auto paper = run_boram({"validate", source_path(kData + "validation.csv"), "--params",
                          source_path(kData + "robot.toml"), "--json"});
  ASSERT_EQ(paper.exit_code, 0) << paper.err;
  EXPECT_LT(nlohmann::json::parse(paper.out)["fit_percent"].get<double>(), 50.0);
}

TEST(MotorModelCli, LogsItCannotUseAreRefusedWithOneLine) {
  TempDir dir;
  const std::string mech = mechanics_file(dir);
  const std::string drop = source_path(kData + "drop-weight.csv");
  expect_one_error_line(
      run_boram({"validate", drop, "--params", source_path(kData + "robot.toml"), mech}),
      "drop-weight.csv");
  expect_one_error_line(run_boram({"fit", "motor", drop, "--params", mech}), "drop-weight.csv");
  auto bad_k = run_boram({"fit", "motor", source_path(kData + "torque-speed-31370.csv"), "--params",
                          mech, "--measured-K-Nm-per-A", "0.9"});
  expect_one_error_line(bad_k, "--measured-K-stddev");
  // A drive structure the file does not know.
  const std::string odd = dir.file("odd.toml");
  write_text(odd, "format = \"boram-params/1\"\n[drive_model]\nstructure = \"mosfet\"\n");
  auto r = run_boram({"validate", source_path(kData + "validation.csv"), "--params",
                      source_path(kData + "robot.toml"), odd});
  expect_one_error_line(r, "drive_model.structure");
}

}  // namespace motor_model_cli_test
}  // namespace boram
