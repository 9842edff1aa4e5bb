// The set-up a log records that the firmware cannot tell (supply_V,
// encoder_cpr): `boram capture` takes it from its flags, the experiment file
// or the parameter files, warns when they disagree, refuses to guess, and
// checks every flag before it opens the port; the fits warn when a log's
// values disagree with the parameter files (formats/setup_metadata.hpp).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>

#include "cli_runner.hpp"
#include "core/error.hpp"
#include "formats/experiment.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "formats/setup_metadata.hpp"

namespace boram::testing {
namespace capture_setup_test {

constexpr const char* kExperiment =
    "format = \"boram-experiment/1\"\nexperiment = \"imu\"\n"
    "sample_rate_hz = 500\nduration_s = 1\n";

std::size_t count_lines(const std::string& s) {
  return static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n'));
}

// The first line of stderr that starts with `prefix`, or "".
std::string line_starting(const std::string& err, const std::string& prefix) {
  std::size_t at = err.rfind(prefix, 0) == 0 ? 0 : err.find("\n" + prefix);
  if (at == std::string::npos) return "";
  if (at != 0) ++at;
  return err.substr(at, err.find('\n', at) - at);
}

TEST(CaptureSetup, TheFirstSourceWinsAndEveryDisagreementWarnsNamingBoth) {
  std::vector<std::string> warnings;
  auto v = choose_setup_value(
      "supply_V", "V",
      {std::nullopt, SetupValue{12, "run.toml:5"}, SetupValue{9, "robot.toml:22 (drive.supply_V)"}},
      warnings);
  ASSERT_TRUE(v.has_value());
  EXPECT_EQ(v->value, 12);
  EXPECT_EQ(v->source, "run.toml:5");
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0],
            "supply_V: run.toml:5 gives 12 V, but robot.toml:22 (drive.supply_V) gives 9 V; the "
            "log records 12 V (from run.toml:5)");
  warnings.clear();
  // Agreeing sources are quiet; no source at all gives nothing.
  EXPECT_EQ(
      choose_setup_value("encoder_cpr", "", {SetupValue{128, "a"}, SetupValue{128, "b"}}, warnings)
          ->source,
      "a");
  EXPECT_FALSE(choose_setup_value("encoder_cpr", "", {std::nullopt, std::nullopt}, warnings));
  EXPECT_TRUE(warnings.empty());
}

TEST(CaptureSetup, ExperimentAndParameterFilesStateTheSetupWithTheirLines) {
  Experiment x =
      parse_experiment(std::string(kExperiment) + "supply_V = 12\nencoder_cpr = 256\n", "run.toml");
  EXPECT_EQ(x.supply_V, 12.0);
  EXPECT_EQ(x.supply_V_where, "run.toml:5");
  EXPECT_EQ(x.encoder_cpr, 256);
  EXPECT_EQ(x.encoder_cpr_where, "run.toml:6");
  EXPECT_TRUE(x.warnings.empty());
  auto message = [](const std::function<void()>& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(
      message([] { parse_experiment(std::string(kExperiment) + "encoder_cpr = 12.5\n", "r"); }),
      "r:5: key 'encoder_cpr' = 12.5: must be a whole number (an encoder resolution, in "
      "counts/rev)");
  EXPECT_EQ(message([] { parse_experiment(std::string(kExperiment) + "supply_V = 0\n", "r"); }),
            "r:5: key 'supply_V' = 0: must be positive");
  ParamSet p = ParamSet::parse("format = \"boram-params/1\"\n[sensors]\nencoder_cpr = 64\n", "p");
  EXPECT_TRUE(p.warnings().empty());
  EXPECT_EQ(params_encoder_cpr(p)->value, 64);
  EXPECT_EQ(params_encoder_cpr(p)->source, "p:3 (sensors.encoder_cpr)");
  // A fractional count is refused when the file is read (core/plausible.hpp).
  EXPECT_EQ(message([] {
              ParamSet::parse("format = \"boram-params/1\"\n[sensors]\nencoder_cpr = 6.5\n", "p");
            }),
            "p:3: key 'sensors.encoder_cpr' = 6.5: must be a whole number (an encoder "
            "resolution, in counts/rev)");
}

// Nothing gives a value: one error line naming what to give, exit 2 (a usage
// error: the command line lacks a value), before the port is touched (the
// port does not exist, and the message is not about it).
TEST(CaptureSetup, RefusesToGuessTheSupplyOrTheEncoder) {
  TempDir dir;
  const std::string exp = dir.file("imu.toml");
  write_text(exp, kExperiment);
  const std::string port = dir.file("no-such-port");
  const std::string log = dir.file("out.csv");
  RunResult no_supply = run_boram(
      {"capture", "--port", port, "--experiment", exp, "-o", log, "--encoder-cpr", "128"});
  EXPECT_EQ(no_supply.exit_code, 2);
  EXPECT_EQ(count_lines(no_supply.err), 1u) << no_supply.err;
  EXPECT_EQ(
      no_supply.err.rfind("error: no motor supply voltage for the log: give --supply-v V, "
                          "supply_V in " +
                              exp + ", or a parameter file with drive.supply_V (--params FILE)",
                          0),
      0u)
      << no_supply.err;
  const std::string robot = source_path("datasets/boram-paper/robot.toml");
  const std::string no_cpr_params = dir.file("supply-only.toml");
  write_text(no_cpr_params, "format = \"boram-params/1\"\n[drive]\nsupply_V = 7.2\n");
  RunResult no_cpr = run_boram(
      {"capture", "--port", port, "--experiment", exp, "-o", log, "--params", no_cpr_params});
  EXPECT_EQ(no_cpr.exit_code, 2);
  EXPECT_EQ(count_lines(no_cpr.err), 1u) << no_cpr.err;
  EXPECT_NE(no_cpr.err.find("error: no encoder counts per wheel revolution for the log: give "
                            "--encoder-cpr N, encoder_cpr in " +
                            exp +
                            ", or a parameter file with sensors.encoder_cpr (--params "
                            "FILE) (not in " +
                            no_cpr_params + ")"),
            std::string::npos)
      << no_cpr.err;
  // With the robot's file, both come from it and the capture goes as far as
  // the port (exit 1, naming it).
  RunResult from_params =
      run_boram({"capture", "--port", port, "--experiment", exp, "-o", log, "--params", robot});
  EXPECT_EQ(from_params.exit_code, 1);
  EXPECT_EQ(from_params.err.rfind("error: " + port, 0), 0u) << from_params.err;
  EXPECT_FALSE(std::filesystem::exists(log));
}

TEST(CaptureSetup, EveryFlagIsCheckedBeforeThePortIsOpened) {
  TempDir dir;
  const std::string exp = dir.file("imu.toml");
  write_text(exp, kExperiment);
  const std::string port = dir.file("no-such-port");
  const std::vector<std::string> base = {
      "capture",           "--port",     port, "--experiment",  exp,  "-o",
      dir.file("out.csv"), "--supply-v", "9",  "--encoder-cpr", "128"};
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"--baud", "0"},          {"--handshake-timeout", "-1"}, {"--handshake-timeout", "0"},
      {"--duration", "0"},      {"--duration", "-2"},          {"--supply-v", "0"},
      {"--supply-v", "-9"},     {"--supply-v", "nan"},         {"--encoder-cpr", "0"},
      {"--encoder-cpr", "-128"}};
  for (const auto& [flag, value] : bad) {
    std::vector<std::string> args = base;
    args.push_back(flag);
    args.push_back(value);
    RunResult r = run_boram(args);
    EXPECT_EQ(r.exit_code, 2) << flag << " " << value << ": " << r.err;
    EXPECT_EQ(count_lines(r.err), 1u) << r.err;
    EXPECT_EQ(r.err.rfind("error: " + flag, 0), 0u) << flag << " " << value << ": " << r.err;
    EXPECT_EQ(r.err.find(port), std::string::npos) << r.err;
  }
}

// Flag, experiment file and parameter file disagree: each disagreement warns
// with both values and where each came from; the flag wins, then the
// experiment file.
TEST(CaptureSetup, DisagreeingSourcesWarnAndTheFlagWins) {
  TempDir dir;
  const std::string exp = dir.file("imu.toml");
  write_text(exp, std::string(kExperiment) + "supply_V = 7.2\nencoder_cpr = 256\n");
  const std::string robot = source_path("datasets/boram-paper/robot.toml");
  const std::string port = dir.file("no-such-port");
  RunResult r = run_boram({"capture", "--port", port, "--experiment", exp, "-o",
                           dir.file("out.csv"), "--params", robot, "--supply-v", "12"});
  EXPECT_EQ(r.exit_code, 1) << r.err;  // the port
  EXPECT_EQ(line_starting(r.err, "warning: supply_V: --supply-v gives 12 V, but " + exp),
            "warning: supply_V: --supply-v gives 12 V, but " + exp +
                ":5 gives 7.2 V; the log records 12 V (from --supply-v)")
      << r.err;
  EXPECT_NE(r.err.find("warning: supply_V: --supply-v gives 12 V, but " + robot +
                       ":22 (drive.supply_V) gives 9 V; the log records 12 V (from --supply-v)"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("warning: encoder_cpr: " + exp + ":6 gives 256 counts/rev, but " + robot +
                       ":26 (sensors.encoder_cpr) gives 128 counts/rev; the log records 256 "
                       "counts/rev (from " +
                       exp + ":6)"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("error: " + port), std::string::npos) << r.err;
}

// A log whose supply_V or encoder_cpr differs from the parameter files: the
// fit uses the log's (it records the run) and says so on stderr, naming both;
// the JSON on stdout stays clean.
TEST(CaptureSetup, TheFitsWarnWhenALogDisagreesWithTheParameterFiles) {
  TempDir dir;
  const std::string log = source_path("datasets/boram-paper/torque-speed-31370.csv");
  const std::string robot = source_path("datasets/boram-paper/robot.toml");
  const std::string other = dir.file("12v.toml");
  write_text(other,
             "format = \"boram-params/1\"\n[drive]\nsupply_V = 12.0\n[sensors]\n"
             "encoder_cpr = 512\n");
  RunResult agree = run_boram({"fit", "torque-speed", log, "--params", robot, "--json"});
  ASSERT_EQ(agree.exit_code, 0) << agree.err;
  EXPECT_EQ(agree.err.find("disagrees"), std::string::npos) << agree.err;
  RunResult r = run_boram({"fit", "torque-speed", log, "--params", robot, other, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: " + log +
                       ": the log's supply_V = 9 V disagrees with drive.supply_V = 12 V (" + other +
                       ":3); using the log's 9 V, which records the run"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("warning: " + log +
                       ": the log's encoder_cpr = 128 disagrees with sensors.encoder_cpr = 512 (" +
                       other + ":5); using the log's 128, which records the run"),
            std::string::npos)
      << r.err;
  // The log's 9 V is what the fit used: the same curves as with agreeing files.
  auto j = nlohmann::json::parse(r.out);
  auto ja = nlohmann::json::parse(agree.out);
  ASSERT_EQ(j["curves"].size(), ja["curves"].size());
  for (std::size_t i = 0; i < j["curves"].size(); ++i) {
    EXPECT_NEAR(j["curves"][i]["voltage_V"].get<double>(),
                9.0 * j["curves"][i]["duty"].get<double>(), 1e-9);
    EXPECT_EQ(j["curves"][i]["K_Nm_per_A"], ja["curves"][i]["K_Nm_per_A"]);
  }
}

}  // namespace capture_setup_test
}  // namespace boram::testing
