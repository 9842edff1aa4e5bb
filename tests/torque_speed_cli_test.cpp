// `boram fit torque-speed`, `boram fit joint` and `boram compare-pwm` end to
// end on logs of simulated motors with known K, R, J and tau_f: the contract's
// JSON keys, the values, --write-params, and every refusal (exit 1, one error
// line, no file written).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli_runner.hpp"
#include "core/torque_speed_synth.hpp"
#include "fixtures/synth_logs.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "plant_files.hpp"

namespace boram {
namespace torque_speed_cli_test {

using testing::fast_motor_plant;
using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;
using testing::torque_speed_experiment;
using testing::write_text;

const std::string kPaperRobot = "datasets/boram-paper/robot.toml";

IdealMotor paper_motor() {
  IdealMotor m;
  m.torque_constant_Nm_per_A = 0.4199;
  m.resistance_ohm = 119.1;
  m.inertia_kgm2 = 0.00053;
  m.friction_torque_Nm = 0.0019;
  return m;
}

// A torque-speed log of `m` at `duties` (3 s steps, 4 s rests), written to `path`;
// 128 counts/rev by default, the encoder of robot.toml (sensors.encoder_cpr).
void write_ts_log(const std::string& path, const std::vector<SynthStep>& steps, double pwm_hz,
                  int cpr = 128, double supply_V = 9.0, const std::string& wheel = "left",
                  std::vector<std::pair<std::string, std::string>> extra = {}) {
  SynthTrace t = synthesize_torque_speed(steps, supply_V, 0.002, cpr, 1.0);
  extra.emplace_back("supply_V", fmt::format("{}", supply_V));
  extra.emplace_back("pwm_hz", fmt::format("{}", pwm_hz));
  write_log(path, synthetic_log(t, "torque-speed", cpr, 0.002, extra, wheel));
}

std::vector<SynthStep> steps_of(const std::vector<double>& duties, const IdealMotor& m,
                                double step_s = 3.0, double rest_s = 4.0) {
  std::vector<SynthStep> out;
  for (double d : duties) out.push_back({d, step_s, rest_s, m});
  return out;
}

void expect_one_error_line(const testing::RunResult& r, const std::string& part) {
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find(part), std::string::npos) << part << " in: " << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
}

TEST(FitTorqueSpeedCli, JsonHasTheContractKeysAndTheTruth) {
  TempDir dir;
  IdealMotor m = paper_motor();
  write_ts_log(dir.file("ts.csv"), steps_of({0.333, 0.556, 0.778, 1.0}, m), 31370);
  auto r = run_boram(
      {"fit", "torque-speed", dir.file("ts.csv"), "--params", source_path(kPaperRobot), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  for (const char* key : {"K_Nm_per_A", "R_ohm", "reference_duty", "curves"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  ASSERT_EQ(j["curves"].size(), 4u);
  double min_abs_slope = 1e9, ref_K = 0;
  for (const auto& c : j["curves"]) {
    for (const char* key :
         {"pwm_hz", "duty", "voltage_V", "slope_Nm_s_per_rad", "intercept_Nm", "K_Nm_per_A",
          "R_ohm", "K_Nm_per_A_stddev", "R_ohm_stddev", "slope_Nm_s_per_rad_stddev",
          "intercept_Nm_stddev", "rmse_rad", "time_constant_s"}) {
      EXPECT_TRUE(c.contains(key)) << key;
    }
    EXPECT_EQ(c["pwm_hz"], 31370);
    EXPECT_NEAR(c["voltage_V"].get<double>(), c["duty"].get<double>() * 9.0, 1e-9);
    EXPECT_NEAR(c["K_Nm_per_A"].get<double>(), 0.4199, 0.004199);
    EXPECT_NEAR(c["R_ohm"].get<double>(), 119.1, 1.191);
    double slope = c["slope_Nm_s_per_rad"];
    if (std::abs(slope) < min_abs_slope) {
      min_abs_slope = std::abs(slope);
      ref_K = c["K_Nm_per_A"];
    }
  }
  EXPECT_EQ(j["K_Nm_per_A"].get<double>(), ref_K);  // the smallest |slope|'s
  auto d = run_boram({"fit", "torque-speed", dir.file("ts.csv"), "--inertia-kgm2", "0.00053",
                      "--friction-Nm", "0.0019", "--reference-duty", "1.0", "--json"});
  ASSERT_EQ(d.exit_code, 0) << d.err;
  EXPECT_DOUBLE_EQ(nlohmann::json::parse(d.out)["reference_duty"].get<double>(), 1.0);
  // The readable table.
  auto h =
      run_boram({"fit", "torque-speed", dir.file("ts.csv"), "--params", source_path(kPaperRobot)});
  ASSERT_EQ(h.exit_code, 0) << h.err;
  EXPECT_NE(h.out.find("<- reference"), std::string::npos) << h.out;
}

TEST(FitTorqueSpeedCli, PicksTheWheelThatTurnedAndALoadFromTheMetadata) {
  TempDir dir;
  IdealMotor m = paper_motor();
  m.load_mass_kg = 0.02;
  m.pulley_radius_m = 0.0293;
  write_ts_log(dir.file("loaded.csv"), steps_of({0.778, 1.0}, m), 31370, 512, 9.0, "right",
               {{"load_mass_kg", "0.02"}, {"pulley_radius_m", "0.0293"}});
  auto r = run_boram({"fit", "torque-speed", dir.file("loaded.csv"), "--inertia-kgm2", "0.00053",
                      "--friction-Nm", "0.0019", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  for (const auto& c : j["curves"]) {
    EXPECT_NEAR(c["K_Nm_per_A"].get<double>(), 0.4199, 0.004199);
    EXPECT_NEAR(c["R_ohm"].get<double>(), 119.1, 1.191);
    EXPECT_NE(c["log"].get<std::string>().find("right wheel"), std::string::npos);
  }
  auto left = run_boram({"fit", "torque-speed", dir.file("loaded.csv"), "--inertia-kgm2", "0.00053",
                         "--friction-Nm", "0.0019", "--wheel", "left"});
  expect_one_error_line(left, "no enc_left column");
}

// The bundled run of the simulated L293D: its four curves give K from 1.06
// to 1.37 N m/A, and the command says that eq. 26 does not hold there and
// why, rather than print the reference curve's K without comment.
TEST(FitTorqueSpeedCli, TheBundledDrivesCurvesAreNamedAsDisagreeing) {
  auto r =
      run_boram({"fit", "torque-speed", source_path("datasets/boram-paper/torque-speed-31370.csv"),
                 "--params", source_path(kPaperRobot), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("the 4 curves disagree far beyond their uncertainties (K 1.057 to 1.372"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("L293D"), std::string::npos) << r.err;
}

TEST(FitTorqueSpeedCli, WriteParamsUpdatesOnlyItsKeys) {
  TempDir dir;
  IdealMotor m = paper_motor();
  write_ts_log(dir.file("ts.csv"), steps_of({0.333, 1.0}, m), 31370);
  const std::string out = dir.file("identified.toml");
  write_text(out,
             "format = \"boram-params/1\"\n[motor]\ninertia_kgm2 = 0.00053\n"
             "friction_torque_Nm = 0.0019\nresistance_ohm = 1.0\n[provenance.drop_weight]\n"
             "log = \"drop.csv\"\n");
  auto r = run_boram({"fit", "torque-speed", dir.file("ts.csv"), "--params", out, "--write-params",
                      out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ParamSet p = ParamSet::load({out});
  EXPECT_TRUE(p.warnings().empty());
  EXPECT_DOUBLE_EQ(p.number("motor.inertia_kgm2"), 0.00053);  // kept
  EXPECT_DOUBLE_EQ(p.number("motor.friction_torque_Nm"), 0.0019);
  EXPECT_EQ(p.optional_string("provenance.drop_weight.log").value_or(""), "drop.csv");
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_DOUBLE_EQ(p.number("motor.torque_constant_Nm_per_A"), j["K_Nm_per_A"].get<double>());
  EXPECT_DOUBLE_EQ(p.number("motor.resistance_ohm"), j["R_ohm"].get<double>());  // replaced
  EXPECT_GT(p.number("motor.resistance_ohm_stddev"), 0);
  // The provenance records the command line as it was typed.
  EXPECT_EQ(p.optional_string("provenance.torque_speed.command").value_or(""),
            "boram fit torque-speed " + dir.file("ts.csv") + " --params " + out +
                " --write-params " + out + " --json");
  // A count is written as an integer; the log's encoder resolution goes
  // with the values, for the firmware's header (sensors.encoder_cpr).
  EXPECT_NE(read_text(out).find("\ncurves = 2\n"), std::string::npos) << read_text(out);
  EXPECT_NE(read_text(out).find("[sensors]\nencoder_cpr = 128\n"), std::string::npos)
      << read_text(out);
  // Layered after the paper's robot file, it makes a complete model.
  auto g = run_boram({"gains", source_path(kPaperRobot), out, "--json"});
  EXPECT_EQ(g.exit_code, 0) << g.err;
}

// Every refusal: exit 1, one line naming the file and the problem, no output
// file written and an existing one untouched.
TEST(FitTorqueSpeedCli, RefusalsWriteNothing) {
  TempDir dir;
  IdealMotor m = paper_motor();
  struct Bad {
    std::string name;
    std::vector<SynthStep> steps;
    std::string message;
  };
  std::vector<Bad> bad = {
      {"nostep.csv", steps_of({0.0}, m), "no step found"},
      {"norest.csv", steps_of({0.5, 0.8}, m, 3.0, 0.0), "does not start from rest"},
      {"short.csv", steps_of({0.5}, m, 0.01), "too short a step"},
      {"spinup.csv", steps_of({0.5}, m, 0.25), "for a fitted time constant of"},
      {"stuck.csv", steps_of({0.05}, m), "the motor never moves"},
  };
  const std::string out = dir.file("k.toml");
  for (const Bad& b : bad) {
    SCOPED_TRACE(b.name);
    write_ts_log(dir.file(b.name), b.steps, 31370);
    auto r = run_boram({"fit", "torque-speed", dir.file(b.name), "--params",
                        source_path(kPaperRobot), "--write-params", out, "--json"});
    expect_one_error_line(r, dir.file(b.name));
    expect_one_error_line(r, b.message);
    EXPECT_FALSE(std::filesystem::exists(out));
  }
  // The encoder counts backwards: non-physical K.
  write_ts_log(dir.file("good.csv"), steps_of({0.5}, m), 31370);
  Log reversed = read_log(dir.file("good.csv"));
  for (auto& c : reversed.enc_left) c = -c;
  write_log(dir.file("reversed.csv"), reversed);
  write_text(out, "format = \"boram-params/1\"\n[provenance.other]\nlog = \"x.csv\"\n");
  auto r = run_boram({"fit", "torque-speed", dir.file("reversed.csv"), "--params",
                      source_path(kPaperRobot), "--write-params", out});
  expect_one_error_line(r, "non-physical result");
  EXPECT_EQ(read_text(out),
            "format = \"boram-params/1\"\n[provenance.other]\nlog = \"x.csv\"\n");  // untouched
  // Missing J, missing tau_f.
  auto j = run_boram({"fit", "torque-speed", dir.file("good.csv"), "--friction-Nm", "0.0019",
                      "--write-params", out});
  expect_one_error_line(j, "missing J");
  auto f = run_boram({"fit", "torque-speed", dir.file("good.csv"), "--inertia-kgm2", "0.00053",
                      "--write-params", out});
  expect_one_error_line(f, "missing tau_f");
  EXPECT_EQ(read_text(out), "format = \"boram-params/1\"\n[provenance.other]\nlog = \"x.csv\"\n");
  // Not a torque-speed log; a wrong --reference-duty; a usage error (exit 2).
  Log drop = read_log(dir.file("good.csv"));
  drop.experiment = "drop-weight";
  drop.set_meta("experiment", "drop-weight");
  write_log(dir.file("drop.csv"), drop);
  expect_one_error_line(run_boram({"fit", "torque-speed", dir.file("drop.csv"), "--params",
                                   source_path(kPaperRobot)}),
                        "not a torque-speed log");
  expect_one_error_line(run_boram({"fit", "torque-speed", dir.file("good.csv"), "--params",
                                   source_path(kPaperRobot), "--reference-duty", "0.9"}),
                        "no curve at that duty");
  EXPECT_EQ(run_boram({"fit", "torque-speed", dir.file("good.csv"), "--wheel", "middle"}).exit_code,
            2);
  EXPECT_EQ(run_boram({"fit", "torque-speed"}).exit_code, 2);
}

// A motor whose damping K^2/R grows with duty at 3.92 kHz (the paper's
// Figure 10: the lower frequency spreads the slopes) and barely at 31.37 kHz.
TEST(ComparePwmCli, RecommendsTheFrequencyWhoseSlopesAgree) {
  TempDir dir;
  std::vector<double> duties = {0.333, 0.556, 0.778, 1.0};
  auto varying = [&](double growth) {
    std::vector<SynthStep> steps;
    for (double d : duties) {
      IdealMotor m = paper_motor();
      m.resistance_ohm = 119.1 / (1 + growth * (d - 0.333));  // damping K^2/R grows with duty
      steps.push_back({d, 3.0, 4.0, m});
    }
    return steps;
  };
  write_ts_log(dir.file("low.csv"), varying(0.8), 3921);
  write_ts_log(dir.file("high.csv"), varying(0.05), 31370);
  auto r = run_boram({"compare-pwm", dir.file("low.csv"), dir.file("high.csv"), "--params",
                      source_path(kPaperRobot), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["recommended_pwm_hz"], 31370);
  ASSERT_EQ(j["frequencies"].size(), 2u);
  for (const auto& f : j["frequencies"]) {
    ASSERT_EQ(f["curves"].size(), 4u);
    // The spread from the reported slopes (population standard deviation / |mean|).
    double mean = 0, var = 0;
    for (const auto& c : f["curves"]) mean += c["slope_Nm_s_per_rad"].get<double>() / 4;
    for (const auto& c : f["curves"])
      var += std::pow(c["slope_Nm_s_per_rad"].get<double>() - mean, 2) / 4;
    EXPECT_NEAR(f["slope_spread"].get<double>(), std::sqrt(var) / std::abs(mean), 1e-12);
    // The true spread of K^2/R over the duties.
    double growth = f["pwm_hz"] == 3921 ? 0.8 : 0.05;
    double tm = 0, tv = 0;
    for (double d : duties) tm += (1 + growth * (d - 0.333)) / 4;
    for (double d : duties) tv += std::pow(1 + growth * (d - 0.333) - tm, 2) / 4;
    EXPECT_NEAR(f["slope_spread"].get<double>(), std::sqrt(tv) / tm, 0.01);
  }
  // The reference of the recommended frequency: its smallest |slope| (duty 0.333, R = 119.1).
  EXPECT_NEAR(j["reference_duty"].get<double>(), 0.333, 1e-9);
  EXPECT_NEAR(j["K_Nm_per_A"].get<double>(), 0.4199, 0.004199);
  EXPECT_NEAR(j["R_ohm"].get<double>(), 119.1, 1.191);
  auto h = run_boram({"compare-pwm", dir.file("low.csv"), dir.file("high.csv"), "--params",
                      source_path(kPaperRobot)});
  ASSERT_EQ(h.exit_code, 0) << h.err;
  EXPECT_NE(h.out.find("<- recommended"), std::string::npos) << h.out;
  // One curve per frequency cannot show a spread.
  write_ts_log(dir.file("one.csv"), steps_of({0.5}, paper_motor()), 3921);
  expect_one_error_line(
      run_boram({"compare-pwm", dir.file("one.csv"), "--params", source_path(kPaperRobot)}),
      "at least two curves");
}

TEST(FitJointCli, RecoversAllFourWithTheirCovariance) {
  TempDir dir;
  IdealMotor m = paper_motor();
  IdealMotor w = m;
  w.load_mass_kg = 0.059;
  w.pulley_radius_m = 0.0293;
  SynthTrace drop = synthesize_drop_weight(w, 0.5, 1.0, 6.0, 0.002, 256);
  write_log(dir.file("drop.csv"),
            synthetic_log(drop, "drop-weight", 256, 0.002,
                          {{"load_mass_kg", "0.059"}, {"pulley_radius_m", "0.0293"}}));
  // One robot, one encoder (logs of two are refused, issue 30 item 5).
  write_ts_log(dir.file("ts.csv"), steps_of({0.333, 0.556, 0.778, 1.0}, m), 31370, 256);
  const std::string out = dir.file("identified.toml");
  auto r = run_boram(
      {"fit", "joint", dir.file("drop.csv"), dir.file("ts.csv"), "--json", "--write-params", out});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  const std::pair<const char*, double> truth[] = {
      {"J_kgm2", 0.00053}, {"tau_f_Nm", 0.0019}, {"K_Nm_per_A", 0.4199}, {"R_ohm", 119.1}};
  for (const auto& [key, value] : truth) {
    EXPECT_NEAR(j[key].get<double>(), value, 0.01 * value) << key;
    EXPECT_GT(j[std::string(key) + "_stddev"].get<double>(), 0) << key;
  }
  ASSERT_EQ(j["covariance"].size(), 4u);
  EXPECT_EQ(j["curves"].size(), 4u);
  ParamSet p = ParamSet::load({out});
  EXPECT_DOUBLE_EQ(p.number("motor.inertia_kgm2"), j["J_kgm2"].get<double>());
  EXPECT_DOUBLE_EQ(p.number("motor.resistance_ohm"), j["R_ohm"].get<double>());
  // Unloaded torque-speed logs alone leave the scale of J, tau_f and R open.
  expect_one_error_line(
      run_boram({"fit", "joint", dir.file("ts.csv"), "--write-params", dir.file("no.toml")}),
      "common factor");
  EXPECT_FALSE(std::filesystem::exists(dir.file("no.toml")));
}

}  // namespace torque_speed_cli_test
}  // namespace boram

namespace boram {
namespace torque_speed_cli_test {

// The simulated robot of the plant module (boram synth, an independent
// integration of the motor and wheel) runs the paper's experiment files; the
// fits give its K, R, J and tau_f back.
TEST(TorqueSpeedOnThePlant, FitsGiveThePlantsValuesBack) {
  TempDir dir;
  const std::string robot = source_path(kPaperRobot);
  auto s1 = run_boram({"synth", source_path("experiments/torque-speed-31370.toml"), "--plant",
                       robot, "-o", dir.file("ts.csv")});
  ASSERT_EQ(s1.exit_code, 0) << s1.err;
  auto s2 = run_boram({"synth", source_path("experiments/drop-weight.toml"), "--plant", robot, "-o",
                       dir.file("drop.csv")});
  ASSERT_EQ(s2.exit_code, 0) << s2.err;
  auto r = run_boram({"fit", "torque-speed", dir.file("ts.csv"), "--params", robot, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["curves"].size(), 4u);
  for (const auto& c : j["curves"]) {
    EXPECT_NEAR(c["K_Nm_per_A"].get<double>(), 0.4199, 0.004199);
    EXPECT_NEAR(c["R_ohm"].get<double>(), 119.1, 1.191);
  }
  auto joint = run_boram({"fit", "joint", dir.file("drop.csv"), dir.file("ts.csv"), "--json"});
  ASSERT_EQ(joint.exit_code, 0) << joint.err;
  nlohmann::json k = nlohmann::json::parse(joint.out);
  EXPECT_NEAR(k["J_kgm2"].get<double>(), 0.00053, 0.0000053);
  EXPECT_NEAR(k["tau_f_Nm"].get<double>(), 0.0019, 0.000019);
  EXPECT_NEAR(k["K_Nm_per_A"].get<double>(), 0.4199, 0.004199);
  EXPECT_NEAR(k["R_ohm"].get<double>(), 119.1, 1.191);
  // A drop-weight log where nothing moves: refused, naming the log.
  Log still = read_log(dir.file("drop.csv"));
  for (auto& c : still.enc_right) c = 0;
  for (auto& c : still.enc_left) c = 0;
  write_log(dir.file("still.csv"), still);
  expect_one_error_line(run_boram({"fit", "joint", dir.file("still.csv"), dir.file("ts.csv")}),
                        "still.csv");
}

}  // namespace torque_speed_cli_test
}  // namespace boram

namespace boram {
namespace torque_speed_cli_test {

// The fast motor's spin-up on an L293D is not eq. 26's exponential (a fast
// rise, then a slow creep to the final speed); started from rest at the
// log's first row it was refused as "does not start from rest" (the
// initial-speed check read the rise's bend as a speed; the free-start fit
// moved the start 0.03 to 0.6 s back). From rest it is fitted, and the 100 %
// step gives the plant's K and R; a wheel really turning is still refused.
TEST(TorqueSpeedOnThePlant, AFastMotorStartedFromRestIsFittedAndATurningOneRefused) {
  TempDir dir;
  for (const std::string decay : {"slow", "fast"}) {
    const std::string plant = fast_motor_plant(dir, decay);
    std::vector<std::string> logs;
    for (int hz : {3921, 31370}) {
      SCOPED_TRACE(decay + " decay, " + std::to_string(hz) + " Hz");
      const std::string log = dir.file(fmt::format("{}-{}.csv", decay, hz));
      auto s = run_boram({"synth", torque_speed_experiment(dir, hz), "--plant", plant, "-o", log});
      ASSERT_EQ(s.exit_code, 0) << s.err;
      logs.push_back(log);
      auto r = run_boram(
          {"fit", "torque-speed", log, "--params", plant, "--reference-duty", "1.0", "--json"});
      ASSERT_EQ(r.exit_code, 0) << r.err;
      nlohmann::json j = nlohmann::json::parse(r.out);
      ASSERT_EQ(j["curves"].size(), 4u);
      // Measured: K within 0.01 %, R within 0.3 %, T within 0.3 %.
      EXPECT_NEAR(j["K_Nm_per_A"].get<double>(), 0.25, 0.0025);
      EXPECT_NEAR(j["R_ohm"].get<double>(), 5.0, 0.05);
      EXPECT_NEAR(j["curves"][3]["time_constant_s"].get<double>(), 0.08, 0.0008);
    }
    if (decay == "slow") {
      auto c = run_boram({"compare-pwm", logs[0], logs[1], "--params", plant, "--json"});
      ASSERT_EQ(c.exit_code, 0) << c.err;
      const nlohmann::json cj = nlohmann::json::parse(c.out);  // outlives the loop
      for (const auto& f : cj["frequencies"]) {
        EXPECT_EQ(f["curves"].size(), 4u);
      }
    }
  }
  // Still refused: the capture begun 50 ms into the first step (the wheel
  // at 45 % of its speed), or 2 s into it (at full speed); a step whose
  // wheel still turned in the 0.05 s before it (the duty column says the
  // 0.556 step began 0.05 s after the 0.333 step ended).
  const Log whole = read_log(dir.file("slow-3921.csv"));
  for (std::size_t row : {25, 1000}) {
    SCOPED_TRACE(row);
    Log late = whole;
    auto crop = [row](auto& v) {
      if (!v.empty()) v.erase(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(row));
    };
    crop(late.t_s);
    crop(late.seq);
    crop(late.enc_left);
    crop(late.enc_right);
    crop(late.duty_left);
    crop(late.duty_right);
    crop(late.accel_x);
    crop(late.accel_y);
    crop(late.gyro);
    for (double& t : late.t_s) t -= whole.t_s[row];
    write_log(dir.file("late.csv"), late);
    auto r = run_boram(
        {"fit", "torque-speed", dir.file("late.csv"), "--params", fast_motor_plant(dir, "slow")});
    EXPECT_EQ(r.exit_code, 1) << r.out;
    EXPECT_TRUE(r.err.find("does not start from rest") != std::string::npos ||
                r.err.find("the spin-up cannot be resolved") != std::string::npos)
        << r.err;
  }
  Log early = whole;
  for (std::size_t i = 1525; i < 3500; ++i) early.duty_left[i] = early.duty_right[i] = 0.556;
  write_log(dir.file("early.csv"), early);
  auto r = run_boram(
      {"fit", "torque-speed", dir.file("early.csv"), "--params", fast_motor_plant(dir, "slow")});
  expect_one_error_line(r, "step 2 at t = 3.050 s (duty 0.556): does not start from rest");
}

}  // namespace torque_speed_cli_test
}  // namespace boram

namespace boram {
namespace torque_speed_cli_test {

// The duty-0.333 step of a high-resistance motor on the fast decay at 31.37
// kHz never moves. compare-pwm refused the whole run ("the motor never
// moves"), where fit motor takes the step as dead-band evidence; now the
// step is reported inside the dead band, the other steps are the curves, and
// the workflow carries on. The 100 % steps (never switched) give the plant's
// motor behind its 1 V drop, K 9/8 and R (9/8)^2 (sim-hardware.toml).
TEST(ComparePwmCli, AStepInsideTheDeadBandIsEvidenceNotARefusal) {
  TempDir dir;
  const std::string plant = testing::high_resistance_fast_decay_plant(dir);
  std::vector<std::string> logs;
  for (int hz : {3921, 31370}) {
    logs.push_back(dir.file(fmt::format("ts-{}.csv", hz)));
    auto s =
        run_boram({"synth", torque_speed_experiment(dir, hz), "--plant", plant, "-o", logs.back()});
    ASSERT_EQ(s.exit_code, 0) << s.err;
  }
  const double K_eq = 0.9454 * 9 / 8, R_eq = 229.2 * 81 / 64;
  auto r = run_boram({"compare-pwm", logs[0], logs[1], "--params", plant, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["frequencies"].size(), 2u);
  for (const auto& f : j["frequencies"]) {
    const bool high = f["pwm_hz"] == 31370;
    SCOPED_TRACE(f["pwm_hz"].get<int>());
    ASSERT_EQ(f["curves"].size(), high ? 3u : 4u);
    ASSERT_EQ(f["dead_band_steps"].size(), high ? 1u : 0u);
    if (high) {
      const auto& b = f["dead_band_steps"][0];
      EXPECT_NEAR(b["duty"].get<double>(), 0.333, 1e-9);
      EXPECT_EQ(b["start_s"].get<double>(), 0.0);
      EXPECT_LT(std::abs(b["moved_counts"].get<double>()), 3);
      EXPECT_EQ(b["log"].get<std::string>(), logs[1] + " (left wheel)");
    }
    const auto& full = f["curves"][f["curves"].size() - 1];
    EXPECT_NEAR(full["duty"].get<double>(), 1.0, 1e-9);
    EXPECT_NEAR(full["K_Nm_per_A"].get<double>(), K_eq, 0.01 * K_eq);
    EXPECT_NEAR(full["R_ohm"].get<double>(), R_eq, 0.01 * R_eq);
    // Each frequency's motor-and-drive model is cross-validated (at 31.37
    // kHz the first fold has the dead-band step and the 0.556 one), the
    // fast decay chosen.
    ASSERT_TRUE(f["validated_fit_percent"].is_number()) << f["validation"].dump();
    for (const auto& fold : f["validation"]["folds"]) {
      EXPECT_EQ(fold["structure"], "h-bridge-fast-decay");
    }
  }
  // fit motor on the same 31.37 kHz log: the equivalent motor (measured: K
  // 0.07 %, R 0.8 % off) and a dead band beyond the 0.333 step (0.394).
  auto m = run_boram({"fit", "motor", logs[1], "--params", plant, "--json"});
  ASSERT_EQ(m.exit_code, 0) << m.err;
  const nlohmann::json mj = nlohmann::json::parse(m.out);
  EXPECT_EQ(mj["structure"], "h-bridge-fast-decay");
  EXPECT_NEAR(mj["K_Nm_per_A"].get<double>(), K_eq, 0.01 * K_eq);
  EXPECT_NEAR(mj["R_ohm"].get<double>(), R_eq, 0.02 * R_eq);
  EXPECT_GT(mj["dead_band_duty"]["forward"].get<double>(), 0.333);
  // fit torque-speed keeps it as evidence too, in JSON and in its table.
  auto t = run_boram({"fit", "torque-speed", logs[1], "--params", plant});
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("(duty 0.333): inside the dead band (0 encoder counts in 3.000 s)"),
            std::string::npos)
      << t.out;
  // A run whose every step is inside the dead band is refused, naming why.
  Log still = read_log(logs[1]);
  for (auto* duty : {&still.duty_left, &still.duty_right}) {
    for (double& d : *duty) d = std::min(d, 0.333);
  }
  for (auto* counts : {&still.enc_left, &still.enc_right}) {
    for (auto& c : *counts) c = counts->front();
  }
  write_log(dir.file("still.csv"), still);
  expect_one_error_line(run_boram({"compare-pwm", dir.file("still.csv"), "--params", plant}),
                        "the motor never moves: none of its 4 steps turns the wheel 3 encoder "
                        "counts (at the largest duty, 0.333, 0 counts in 3.000 s)");
}

}  // namespace torque_speed_cli_test
}  // namespace boram
