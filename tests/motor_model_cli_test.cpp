// `boram fit motor` and `boram validate` end to end: an ideal motor's closed
// form (the paper's drive must be chosen and give back K and R), the bundled
// hardware model's runs (docs/drive-model.md; truth in
// datasets/boram-paper/README.md), the contract's JSON keys, the trace, and
// the refusals (exit 1, one error line).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "cli_runner.hpp"
#include "core/drive_model.hpp"
#include "core/torque_speed_synth.hpp"
#include "fixtures/synth_logs.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "plant_files.hpp"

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
  // The four structures, and each H-bridge again with a dead zone in its
  // brake (the runs brake a turning wheel), which the BIC leaves out.
  EXPECT_EQ(j["candidates"].size(), 6u);
  EXPECT_EQ(j["brake"], "short");
  EXPECT_EQ(j["candidates"][5]["brake"], "dead-zone");
  EXPECT_TRUE(j["identifiability"].contains("K_and_R_rest_on_structure"));
  EXPECT_LT(j["rmse_counts"].get<double>(), 0.5);
}

// Encoder runs alone cannot split K and R behind an H-bridge (the drive's
// scaling symmetry): the JSON gives no standard deviation for them (null),
// and an interval from the structure that holds the hardware's truth (K
// 0.9454 N m/A, R 229.2 ohm), where the statistical sigma of the equivalent
// motor (K 12 % high) was 0.006 %.
TEST(FitMotorCli, WithoutAMeasuredKTheJsonGivesAnIntervalNotASigma) {
  TempDir dir;
  auto r = run_boram({"fit", "motor", source_path(kData + "torque-speed-31370.csv"), "--params",
                      mechanics_file(dir), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["structure"], "h-bridge-slow-decay");
  EXPECT_TRUE(j["identifiability"]["K_and_R_undetermined"].get<bool>());
  for (const char* key : {"K_Nm_per_A_stddev", "R_ohm_stddev", "diode_drop_V_stddev"}) {
    EXPECT_TRUE(j[key].is_null()) << key;
  }
  const double K_lo = j["K_Nm_per_A_interval"][0].get<double>();
  const double K_hi = j["K_Nm_per_A_interval"][1].get<double>();
  const double R_lo = j["R_ohm_interval"][0].get<double>();
  const double R_hi = j["R_ohm_interval"][1].get<double>();
  EXPECT_LT(K_lo, 0.9454);
  EXPECT_GT(K_hi, 0.9454);
  EXPECT_LT(R_lo, 229.2);
  EXPECT_GT(R_hi, 229.2);
  EXPECT_DOUBLE_EQ(K_hi, j["K_Nm_per_A"].get<double>());  // the drop-free equivalent: an upper end
  // What the runs do fix keeps its sigma.
  EXPECT_GT(j["identifiability"]["torque_per_volt_Nm_per_V_stddev"].get<double>(), 0);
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
  EXPECT_FALSE(j["identifiability"]["K_and_R_undetermined"].get<bool>());
  EXPECT_GT(j["K_Nm_per_A_stddev"].get<double>(), 0);
  EXPECT_FALSE(j.contains("K_Nm_per_A_interval"));
  const ParamSet p = ParamSet::load({out});
  EXPECT_EQ(p.optional_string("drive_model.structure").value_or(""), "h-bridge-slow-decay");
  EXPECT_NEAR(p.number("motor.torque_constant_Nm_per_A"), j["K_Nm_per_A"].get<double>(), 1e-12);
  EXPECT_TRUE(p.has("drive_model.inductance_H_stddev"));
}

// Two motors that differ: the bundled hardware model with a weaker right
// motor on a worse channel (K -10 %, R +9 %, drop 1.3 V). `--wheel both` fits
// each wheel; each wheel's control-relevant combinations come back within the
// issue's 2 % of that wheel's own truth (the forward model at the true
// constants), the mismatch within 2 points of the true one, and the header's
// per-wheel laws are the closed form of docs/drive-model.md with their gains
// scaled by the torque-per-volt ratio (put back into their equation).
TEST(FitMotorCli, BothWheelsGetTheirOwnMotorDriveAndMismatch) {
  TempDir dir;
  const std::string plant = dir.file("two-motors.toml");
  write_text(plant, read_text(source_path(kData + "sim-hardware.toml")) +
                        "\n[simulation.right]\ntorque_constant_Nm_per_A = 0.851\n"
                        "resistance_ohm = 250.0\ndriver_drop_V = 1.3\n");
  const std::string log = dir.file("ts.csv");
  auto synth = run_boram({"synth", source_path("experiments/torque-speed-31370.toml"), "--plant",
                          plant, "-o", log, "--seed", "7"});
  ASSERT_EQ(synth.exit_code, 0) << synth.err;
  const std::string out = dir.file("identified.toml");
  auto r = run_boram({"fit", "motor", log, "--params", mechanics_file(dir), "--wheel", "both",
                      "--write-params", out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_TRUE(j.contains("wheels")) << r.out;
  struct Truth {
    double K, R, drop;
  };
  const Truth truth[2] = {{0.9454, 229.2, 1.0}, {0.851, 250.0, 1.3}};
  double torque_per_volt[2], damping[2];
  for (std::size_t w = 0; w < 2; ++w) {
    const MotorElectrical m{truth[w].K, truth[w].R};
    HBridge bridge;
    bridge.decay = DecayMode::kSlow;
    bridge.driver_drop_V = truth[w].drop;
    bridge.diode_drop_V = 0.7;
    bridge.inductance_H = 0.015;
    const double hi = m.K_Nm_per_A * hbridge_mean_current_A(m, bridge, 1.0, 31370, 9.0, 0);
    const double mid = m.K_Nm_per_A * hbridge_mean_current_A(m, bridge, 0.5, 31370, 9.0, 0);
    torque_per_volt[w] = (hi - mid) / 4.5;
    damping[w] = truth[w].K * truth[w].K / truth[w].R;
    const auto& wheel = j["wheels"][w == 0 ? "left" : "right"];
    EXPECT_NEAR(wheel["torque_per_volt_Nm_per_V"].get<double>(), torque_per_volt[w],
                0.02 * torque_per_volt[w])
        << w;
    EXPECT_NEAR(wheel["damping_Nm_s_per_rad"].get<double>(), damping[w], 0.02 * damping[w]) << w;
    EXPECT_GT(wheel["torque_per_volt_Nm_per_V_stddev"].get<double>(), 0) << w;
  }
  const double true_mismatch = torque_per_volt[1] / torque_per_volt[0] - 1;  // about -15 %
  EXPECT_LT(true_mismatch, -0.1);
  EXPECT_NEAR(j["wheels"]["mismatch"]["torque_per_volt"].get<double>(), true_mismatch, 0.02);
  EXPECT_NEAR(j["wheels"]["mismatch"]["damping"].get<double>(), damping[1] / damping[0] - 1, 0.02);

  // The written tables, and the header built from them.
  const std::string written = read_text(out);
  EXPECT_NE(written.find("\n[drive_model.left]\n"), std::string::npos) << written;
  EXPECT_NE(written.find("\n[drive_model.right]\n"), std::string::npos) << written;
  const ParamSet p = ParamSet::load({out});
  for (const char* side : {"left", "right"}) {
    for (const char* key : {"torque_constant_Nm_per_A", "resistance_ohm", "driver_drop_V",
                            "diode_drop_V", "torque_per_volt_Nm_per_V", "dead_band_duty_forward"}) {
      EXPECT_TRUE(p.has(fmt::format("drive_model.{}.{}", side, key))) << side << " " << key;
    }
  }
  auto g = run_boram(
      {"gains", source_path(kData + "robot.toml"), out, "-o", dir.file("boram_gains.h"), "--json"});
  ASSERT_EQ(g.exit_code, 0) << g.err;
  const auto gj = nlohmann::json::parse(g.out);
  const auto& inv = gj["drive_inverse"];
  EXPECT_TRUE(inv["per_wheel"].get<bool>());
  const double model =
      p.number("motor.torque_constant_Nm_per_A") / p.number("motor.resistance_ohm");
  for (const char* side : {"left", "right"}) {
    const std::string t = std::string("drive_model.") + side + ".";
    const double scale =
        model / (p.number(t + "torque_constant_Nm_per_A") / p.number(t + "resistance_ohm"));
    EXPECT_NEAR(inv[side]["gain_scale"].get<double>(), scale, 1e-12) << side;
    // Slow decay (drive_inverse.hpp): V_on = V - V_drop, V_off = V_diode + V_drop / 2,
    // V the supply the firmware assumes (by default sqrt(8.4 x 9) V).
    const double drop = p.number(t + "driver_drop_V"), diode = p.number(t + "diode_drop_V");
    const double v_on = std::sqrt(kDefaultSupplyMinFraction) * 9.0 - drop, v_off = diode + drop / 2;
    EXPECT_NEAR(inv[side]["forward"]["duty_per_volt"].get<double>(), scale / (v_on + v_off), 1e-9)
        << side;
    EXPECT_NEAR(inv[side]["forward"]["offset_duty"].get<double>(), v_off / (v_on + v_off), 1e-9)
        << side;
  }
  // The weaker right wheel gets the larger gain; the header carries both.
  EXPECT_GT(inv["right"]["forward"]["duty_per_volt"].get<double>(),
            1.1 * inv["left"]["forward"]["duty_per_volt"].get<double>());
  const std::string header = read_text(dir.file("boram_gains.h"));
  EXPECT_NE(header.find("Each wheel's own drive"), std::string::npos);
  EXPECT_NE(header.find(fmt::format("#define BORAM_DRIVE_RIGHT_FORWARD_DUTY_PER_V {:.9g}f",
                                    inv["right"]["forward"]["duty_per_volt"].get<double>())),
            std::string::npos)
      << header;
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
  // The residual against the floor of the encoder's quantisation: the true
  // model leaves what the encoder alone would (1.00 times it), where the
  // whiteness test has no power at 128 counts and flags the truth itself.
  const auto& floor = j["quantisation_floor"];
  EXPECT_NEAR(floor["rmse_over_floor"].get<double>(), 1.0, 0.05);
  EXPECT_TRUE(floor["at_the_floor"].get<bool>());
  EXPECT_FALSE(j["residual"]["white"].get<bool>());
  EXPECT_EQ(r.err.find("times what the encoder"), std::string::npos) << r.err;
  const std::string csv = read_text(trace);
  EXPECT_EQ(csv.rfind("log,t_s,duty,theta_measured_rad,theta_predicted_rad", 0), 0u);
  const Log validation = read_log(source_path(kData + "validation.csv"));
  EXPECT_EQ(static_cast<std::size_t>(std::count(csv.begin(), csv.end(), '\n')),
            validation.rows() + 1);

  // The paper's robot file: its K and R with v = duty x supply.
  auto paper = run_boram({"validate", source_path(kData + "validation.csv"), "--params",
                          source_path(kData + "robot.toml"), "--json"});
  ASSERT_EQ(paper.exit_code, 0) << paper.err;
  const auto pj = nlohmann::json::parse(paper.out);
  EXPECT_LT(pj["fit_percent"].get<double>(), 50.0);
  EXPECT_GT(pj["quantisation_floor"]["rmse_over_floor"].get<double>(), 10.0);
  EXPECT_FALSE(pj["quantisation_floor"]["at_the_floor"].get<bool>());
  EXPECT_NE(paper.err.find("times what the encoder's quantisation alone would leave"),
            std::string::npos)
      << paper.err;

  // A wrong structure that fits nearly as well by the fit %: the bundled
  // hardware's slow-decay model on a log of the same hardware with fast
  // decay (what the paper's enable-pin PWM does): 8 times the floor.
  const std::string fast = dir.file("fast.toml");
  write_text(fast, "format = \"boram-params/1\"\n[simulation]\npwm_decay = \"fast\"\n");
  const std::string log = dir.file("fast-validation.csv");
  auto s = run_boram({"synth", source_path("experiments/validation.toml"), "--plant",
                      source_path(kData + "sim-hardware.toml"), fast, "-o", log, "--seed", "3"});
  ASSERT_EQ(s.exit_code, 0) << s.err;
  auto wrong = run_boram(
      {"validate", log, "--params", source_path(kData + "sim-hardware.toml"), truth, "--json"});
  ASSERT_EQ(wrong.exit_code, 0) << wrong.err;
  const auto wj = nlohmann::json::parse(wrong.out);
  EXPECT_GT(wj["quantisation_floor"]["rmse_over_floor"].get<double>(), 3.0);
  EXPECT_FALSE(wj["quantisation_floor"]["at_the_floor"].get<bool>());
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

// The fast motor (tests/plant_files.hpp) on the L293D's fast decay at 3.92
// kHz: the ideal drive's solve stepped ln R to -1130 (R = 0), and the
// simulation's "the motor's resistance must be positive" ended the command.
// The step is a failed evaluation now, and K and R are bounded: the fit
// chooses the fast decay and gives the plant's K, R and L back.
TEST(FitMotorCli, AFastMotorOnTheFastDecayGetsItsOwnKRAndL) {
  TempDir dir;
  const std::string plant = testing::fast_motor_plant(dir, "fast");
  const std::string log = dir.file("fast-3921.csv");
  auto s = run_boram(
      {"synth", testing::torque_speed_experiment(dir, 3921), "--plant", plant, "-o", log});
  ASSERT_EQ(s.exit_code, 0) << s.err;
  auto r = run_boram({"fit", "motor", log, "--params", plant, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("resistance must be positive"), std::string::npos) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["structure"], "h-bridge-fast-decay");
  // Measured: K 0.001 %, R 0.11 %, L 0.02 %, the diodes 0.6 % off.
  EXPECT_NEAR(j["K_Nm_per_A"].get<double>(), 0.25, 0.0025);
  EXPECT_NEAR(j["R_ohm"].get<double>(), 5.0, 0.05);
  EXPECT_NEAR(j["inductance_H"].get<double>(), 0.0005, 0.00001);
  EXPECT_NEAR(j["diode_drop_V"].get<double>(), 0.7, 0.02);
  EXPECT_LT(j["rmse_counts"].get<double>(), 0.5);
}

}  // namespace motor_model_cli_test
}  // namespace boram
