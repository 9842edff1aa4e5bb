// `boram gains` end to end: JSON keys and values, the golden header, --check,
// and every kind of bad input (exit 1 or 2, one error line, no file touched).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli_runner.hpp"
#include "formats/header_text.hpp"

namespace boram {
namespace gains_cli_test {

using testing::read_text;
using testing::run_boram;
using testing::run_program;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

const std::string kPaperRobot = "datasets/boram-paper/robot.toml";
// The committed header is made from the paper's robot and the filter tuning.
const std::string kFilter = "datasets/boram-paper/filter.toml";
const std::string kGolden = "firmware_balance/boram_gains.h";

// One line on stderr, starting "error: " and containing `part`.
void expect_one_error_line(const testing::RunResult& r, const std::string& part) {
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find(part), std::string::npos) << part << " in: " << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
}

TEST(GainsCli, JsonHasTheContractKeysAndMatchesTheIndependentSolution) {
  // The reference solves the paper's eqs. 18-19: its mechanics, --model paper.
  auto r = run_boram({"gains", source_path(kPaperRobot), "--model", "paper", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);  // exactly one object
  std::ifstream ref_in(source_path("tests/reference/paper_gains.json"));
  nlohmann::json ref = nlohmann::json::parse(ref_in);
  for (const char* key :
       {"ts_s", "A", "B", "Ad", "Bd", "controllability_rank", "K", "Nbar", "closed_loop_poles"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["ts_s"], 0.02);
  EXPECT_EQ(j["controllability_rank"], 4);
  auto rel = [](double a, double b) { return std::abs(a - b) / std::abs(b); };
  for (int i = 0; i < 4; ++i) {
    EXPECT_LT(rel(j["K"][i], ref["K"][i]), 1e-6) << i;
    EXPECT_LT(rel(j["Bd"][i], ref["Bd"][i]), 1e-6) << i;
    for (int k = 0; k < 4; ++k) {
      double want = ref["Ad"][i][k];
      if (want != 0) {
        EXPECT_LT(rel(j["Ad"][i][k], want), 1e-6) << i << k;
      }
    }
  }
  EXPECT_LT(rel(j["Nbar"], ref["Nbar"]), 1e-6);
  // The margins of the loop broken at the plant input, against root finding
  // on the closed loop's poles and on |L| = 1 in tests/reference/paper_gains.py.
  ASSERT_TRUE(j.contains("margins"));
  for (const char* key :
       {"gain_margin_upper", "gain_margin_lower", "phase_margin_deg", "delay_margin_s"}) {
    ASSERT_TRUE(j["margins"][key].is_number()) << key;
    EXPECT_LT(rel(j["margins"][key], ref["margins"][key]), 1e-6) << key;
  }
  ASSERT_EQ(j["closed_loop_poles"].size(), 4u);
  for (const auto& pole : j["closed_loop_poles"]) {
    EXPECT_LT(std::hypot(pole["re"].get<double>(), pole["im"].get<double>()), 1.0);
  }
}

// The drive-on-body model (docs/theory.md) turns the drive's inertia with the
// body: the JSON says how J was split and where J_w came from, the header's
// hash follows the model, a file's simulation.mechanics sets the default,
// and a wheel inertia above J is one error line naming the file, line and
// key. The paper's mechanics stays the default, with the header unchanged.
TEST(GainsCli, TheDriveOnBodyModelTurnsTheDriveWithTheBody) {
  auto physical =
      run_boram({"gains", source_path(kPaperRobot), "--model", "drive-on-body", "--json"});
  auto paper = run_boram({"gains", source_path(kPaperRobot), "--json"});
  ASSERT_EQ(physical.exit_code, 0) << physical.err;
  ASSERT_EQ(paper.exit_code, 0) << paper.err;
  const nlohmann::json j = nlohmann::json::parse(physical.out);
  const nlohmann::json p = nlohmann::json::parse(paper.out);
  EXPECT_EQ(j["mechanics"]["model"], "drive-on-body");
  EXPECT_EQ(p["mechanics"]["model"], "paper");
  const double jw = 0.5 * 0.0295 * 0.041 * 0.041;  // a disc of the wheel's mass and radius
  EXPECT_NEAR(j["mechanics"]["wheel_inertia_kgm2"].get<double>(), jw, 1e-15);
  EXPECT_NEAR(j["mechanics"]["drive_inertia_kgm2"].get<double>(), 0.00053 - jw, 1e-15);
  EXPECT_EQ(p["mechanics"]["drive_inertia_kgm2"].get<double>(), 0);
  // tests/balance_mechanics_test.cpp's hand-worked figures.
  EXPECT_NEAR(j["A"][3][1].get<double>(), 58.3, 0.1);
  EXPECT_NEAR(p["A"][3][1].get<double>(), 90.77, 0.01);
  EXPECT_NE(j["input_hash"], p["input_hash"]);
  // Designed in the paper's mechanics, the same gains' margins on the
  // drive-on-body one are reported, and warned of when they are thin.
  ASSERT_TRUE(p.contains("margins_drive_on_body"));
  EXPECT_FALSE(j.contains("margins_drive_on_body"));
  const double thin = p["margins_drive_on_body"]["phase_margin_deg"].get<double>();
  EXPECT_LT(thin, p["margins"]["phase_margin_deg"].get<double>());
  auto text = run_boram({"gains", source_path(kPaperRobot)});
  EXPECT_EQ(text.out.find("THIN, below 30 deg") != std::string::npos, thin < 30) << text.out;
  TempDir dir;
  write_text(dir.file("mech.toml"),
             "format = \"boram-params/1\"\n[simulation]\nmechanics = \"drive-on-body\"\n");
  auto from_file = run_boram({"gains", source_path(kPaperRobot), dir.file("mech.toml"), "--json"});
  ASSERT_EQ(from_file.exit_code, 0) << from_file.err;
  EXPECT_EQ(nlohmann::json::parse(from_file.out)["A"], j["A"]);
  write_text(dir.file("odd.toml"),
             "format = \"boram-params/1\"\n[simulation]\nmechanics = \"lagrange\"\n");
  auto odd = run_boram({"gains", source_path(kPaperRobot), dir.file("odd.toml")});
  EXPECT_EQ(odd.exit_code, 1);
  expect_one_error_line(odd, dir.file("odd.toml") + ":3: simulation.mechanics");
  write_text(dir.file("wheel.toml"), "format = \"boram-params/1\"\n[wheel]\ninertia_kgm2 = 1e-4\n");
  auto given = run_boram({"gains", source_path(kPaperRobot), dir.file("wheel.toml"), "--model",
                          "drive-on-body", "--json"});
  ASSERT_EQ(given.exit_code, 0) << given.err;
  const nlohmann::json g = nlohmann::json::parse(given.out);
  EXPECT_EQ(g["mechanics"]["wheel_inertia_from"], "wheel.inertia_kgm2");
  EXPECT_NEAR(g["mechanics"]["drive_inertia_kgm2"].get<double>(), 0.00043, 1e-15);
  write_text(dir.file("big.toml"), "format = \"boram-params/1\"\n[wheel]\ninertia_kgm2 = 0.001\n");
  auto big =
      run_boram({"gains", source_path(kPaperRobot), dir.file("big.toml"), "-o", dir.file("big.h")});
  EXPECT_EQ(big.exit_code, 1);
  expect_one_error_line(big, dir.file("big.toml") + ":3: wheel.inertia_kgm2");
  EXPECT_FALSE(std::filesystem::exists(dir.file("big.h")));
}

// The IMU's sensitivities and zeros and each motor's polarity go into the
// header from [sensors]; without them, the paper's, said on stderr (naming
// every key) and in the header, never in silence. A polarity other than 1 or
// -1 is one error line, and no header.
TEST(GainsCli, TheImuConstantsAndMotorPolaritiesAreTheFilesOrSaid) {
  TempDir dir;
  std::string robot = read_text(source_path(kPaperRobot));
  const std::size_t at = robot.find("accel_sensitivity_V_per_g");
  ASSERT_NE(at, std::string::npos);
  robot.erase(at, robot.find("[environment]") - at);
  write_text(dir.file("bare.toml"), robot);
  auto r = run_boram({"gains", dir.file("bare.toml"), "-o", dir.file("g.h"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* key :
       {"sensors.accel_sensitivity_V_per_g, sensors.accel_zero_V, "
        "sensors.gyro_sensitivity_V_per_deg_s, sensors.gyro_null_V not given: the header gets "
        "the paper's IMU",
        "sensors.motor_left_polarity and sensors.motor_right_polarity not given"}) {
    EXPECT_NE(r.err.find(key), std::string::npos) << key << "\n" << r.err;
  }
  std::string header = read_text(dir.file("g.h"));
  EXPECT_NE(header.find("#define BORAM_GYRO_V_PER_DEG_S 0.005f"), std::string::npos) << header;
  EXPECT_NE(header.find("#define BORAM_MOTOR_LEFT_POLARITY 1 "), std::string::npos) << header;
  EXPECT_NE(header.find("(the paper's, not in the parameter files: sensors.accel_sensitivity"),
            std::string::npos);
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sensors"]["defaulted"].size(), 6u);
  // The bundled robot file gives them all: no warning, no defaulted key.
  auto paper = run_boram({"gains", source_path(kPaperRobot), "--json"});
  ASSERT_EQ(paper.exit_code, 0) << paper.err;
  EXPECT_EQ(paper.err.find("not given"), std::string::npos) << paper.err;
  EXPECT_TRUE(nlohmann::json::parse(paper.out)["sensors"]["defaulted"].empty());
  // Another IMU and a reversed motor: the header and its hash follow.
  write_text(dir.file("other.toml"),
             "format = \"boram-params/1\"\n[sensors]\ngyro_sensitivity_V_per_deg_s = 0.0125\n"
             "gyro_null_V = 2.45\naccel_sensitivity_V_per_g = 0.3\naccel_zero_V = 1.5\n"
             "motor_left_polarity = -1\n");
  auto o = run_boram(
      {"gains", source_path(kPaperRobot), dir.file("other.toml"), "-o", dir.file("o.h"), "--json"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  header = read_text(dir.file("o.h"));
  for (const char* line :
       {"#define BORAM_GYRO_V_PER_DEG_S 0.0125f", "#define BORAM_GYRO_NULL_V 2.45f",
        "#define BORAM_ACCEL_V_PER_G 0.3f", "#define BORAM_ACCEL_ZERO_V 1.5f",
        "#define BORAM_MOTOR_LEFT_POLARITY -1 ", "#define BORAM_MOTOR_RIGHT_POLARITY 1\n"}) {
    EXPECT_NE(header.find(line), std::string::npos) << line << "\n" << header;
  }
  EXPECT_NE(nlohmann::json::parse(o.out)["input_hash"],
            nlohmann::json::parse(paper.out)["input_hash"]);
  for (const char* bad : {"0", "2", "-0.5"}) {
    write_text(dir.file("bad.toml"),
               std::string("format = \"boram-params/1\"\n[sensors]\nmotor_right_polarity = ") +
                   bad + "\n");
    auto b =
        run_boram({"gains", source_path(kPaperRobot), dir.file("bad.toml"), "-o", dir.file("b.h")});
    EXPECT_EQ(b.exit_code, 1) << bad;
    EXPECT_NE(b.err.find("sensors.motor_right_polarity"), std::string::npos) << b.err;
    EXPECT_EQ(b.err.find('\n'), b.err.size() - 1) << b.err;
    EXPECT_FALSE(std::filesystem::exists(dir.file("b.h")));
  }
}

// The encoder's counts per revolution go into the header from
// sensors.encoder_cpr; without it, the paper's 128, said on stderr and in the
// header, never in silence. A CPR that is not a whole number is refused (by
// the reader, as every key's range).
TEST(GainsCli, TheEncodersCountsPerRevolutionAreTheFilesOrSaid) {
  TempDir dir;
  std::string robot = read_text(source_path(kPaperRobot));
  const std::size_t at = robot.find("[sensors]");
  ASSERT_NE(at, std::string::npos);
  robot.erase(at, robot.find("[environment]") - at);
  write_text(dir.file("no-sensors.toml"), robot);
  auto r = run_boram({"gains", dir.file("no-sensors.toml"), "-o", dir.file("g.h"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: " + dir.file("no-sensors.toml") +
                       ": sensors.encoder_cpr is not given: the header gets the paper's 128"),
            std::string::npos)
      << r.err;
  const std::string header = read_text(dir.file("g.h"));
  EXPECT_NE(header.find("#define BORAM_ENCODER_CPR 128L"), std::string::npos);
  EXPECT_NE(header.find("(the paper's: sensors.encoder_cpr is not in the parameter files)"),
            std::string::npos);
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sensors"]["encoder_cpr"], 128);
  EXPECT_EQ(j["sensors"]["encoder_cpr_from_files"], false);
  // From the files: the header and its input hash follow it.
  write_text(dir.file("enc.toml"), "format = \"boram-params/1\"\n[sensors]\nencoder_cpr = 360\n");
  auto e = run_boram({"gains", source_path(kPaperRobot), dir.file("enc.toml"), "--json"});
  ASSERT_EQ(e.exit_code, 0) << e.err;
  EXPECT_EQ(e.err.find("encoder_cpr"), std::string::npos) << e.err;
  nlohmann::json je = nlohmann::json::parse(e.out);
  EXPECT_EQ(je["sensors"]["encoder_cpr"], 360);
  EXPECT_EQ(je["sensors"]["encoder_cpr_from_files"], true);
  EXPECT_NE(je["input_hash"], j["input_hash"]);
  write_text(dir.file("half.toml"),
             "format = \"boram-params/1\"\n[sensors]\nencoder_cpr = 127.5\n");
  auto h =
      run_boram({"gains", source_path(kPaperRobot), dir.file("half.toml"), "-o", dir.file("h.h")});
  EXPECT_EQ(h.exit_code, 1);
  expect_one_error_line(
      h, dir.file("half.toml") + ":3: key 'sensors.encoder_cpr' = 127.5: must be a whole number");
  EXPECT_FALSE(std::filesystem::exists(dir.file("h.h")));
}

TEST(GainsCli, CommittedHeaderIsRegeneratedByteForByte) {
  TempDir dir;
  auto r = run_boram(
      {"gains", source_path(kPaperRobot), source_path(kFilter), "-o", dir.file("gains.h")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(read_text(dir.file("gains.h")), read_text(source_path(kGolden)))
      << "regenerate with: build/boram gains " << kPaperRobot << " " << kFilter << " -o "
      << kGolden;
  // Twice gives the same bytes (no time stamp).
  auto again = run_boram(
      {"gains", source_path(kPaperRobot), source_path(kFilter), "-o", dir.file("again.h")});
  EXPECT_EQ(read_text(dir.file("again.h")), read_text(dir.file("gains.h")));
}

TEST(GainsCli, HeaderCompilesAsC) {
  auto r = run_program("/usr/bin/cc",
                       {"-fsyntax-only", "-Wall", "-Werror", "-x", "c", source_path(kGolden)});
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

TEST(GainsCli, CheckAcceptsCurrentAndRefusesStaleHeaders) {
  auto ok = run_boram(
      {"gains", source_path(kPaperRobot), source_path(kFilter), "--check", source_path(kGolden)});
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  TempDir dir;
  write_text(dir.file("heavier.toml"), "format = \"boram-params/1\"\n[body]\nmass_kg = 0.5\n");
  auto stale = run_boram({"gains", source_path(kPaperRobot), source_path(kFilter),
                          dir.file("heavier.toml"), "--check", source_path(kGolden)});
  EXPECT_EQ(stale.exit_code, 1);
  expect_one_error_line(stale, "stale gains header: it was made from other inputs");
  auto other_q = run_boram({"gains", source_path(kPaperRobot), source_path(kFilter), "--q",
                            "10,100,1,1", "--check", source_path(kGolden)});
  EXPECT_EQ(other_q.exit_code, 1);
  std::string edited = read_text(source_path(kGolden));
  edited.replace(edited.find("BORAM_K_X "), 10, "BORAM_K_X  ");
  write_text(dir.file("edited.h"), edited);
  auto hand = run_boram(
      {"gains", source_path(kPaperRobot), source_path(kFilter), "--check", dir.file("edited.h")});
  EXPECT_EQ(hand.exit_code, 1);
  expect_one_error_line(hand, "edited by hand");
  // The same contents under other names: current (the header is made from
  // what the files hold, not what they are called).
  write_text(dir.file("my robot.toml"), read_text(source_path(kPaperRobot)));
  write_text(dir.file("imu.toml"), read_text(source_path(kFilter)));
  auto renamed = run_boram(
      {"gains", dir.file("my robot.toml"), dir.file("imu.toml"), "--check", source_path(kGolden)});
  EXPECT_EQ(renamed.exit_code, 0) << renamed.err;
  // ... but an edit on the files' line is still an edit elsewhere: only that
  // line is left out.
  std::string moved = read_text(source_path(kGolden));
  moved.replace(moved.find("Parameter files: robot.toml"), 27, "Parameter files: x.toml");
  moved.replace(moved.find("BORAM_K_X "), 10, "BORAM_K_X  ");
  write_text(dir.file("moved.h"), moved);
  auto both = run_boram(
      {"gains", source_path(kPaperRobot), source_path(kFilter), "--check", dir.file("moved.h")});
  EXPECT_EQ(both.exit_code, 1);
}

// [drive_model] (as `boram fit motor --write-params` writes it): the header
// and the JSON carry its inverse, per wheel and direction, in closed form:
// slow decay, V_on = 9 - 1 = 8 V, V_off = 0.7 + 1/2 = 1.2 V, so offset
// 1.2 / 9.2 and gain 1 / 9.2 per volt (the inverse at drive.supply_min_V =
// 9, the full supply). Without the table: the ideal drive's.
TEST(GainsCli, DriveModelGivesItsInverseInTheHeaderAndJson) {
  TempDir dir;
  write_text(dir.file("drive.toml"),
             "format = \"boram-params/1\"\n[drive]\nsupply_min_V = 9.0\n[drive_model]\n"
             "structure = \"h-bridge-slow-decay\"\n"
             "driver_drop_V = 1.0\ndiode_drop_V = 0.7\ninductance_H = 0.015\n");
  auto r = run_boram({"gains", source_path(kPaperRobot), dir.file("drive.toml"), "--json", "-o",
                      dir.file("gains.h")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json inv = nlohmann::json::parse(r.out)["drive_inverse"];
  EXPECT_EQ(inv["structure"], "h-bridge-slow-decay");
  EXPECT_EQ(inv["from_drive_model"], true);
  for (const char* wheel : {"left", "right"}) {
    for (const char* dir_name : {"forward", "backward"}) {
      EXPECT_NEAR(inv[wheel][dir_name]["offset_duty"].get<double>(), 1.2 / 9.2, 1e-12);
      EXPECT_NEAR(inv[wheel][dir_name]["duty_per_volt"].get<double>(), 1 / 9.2, 1e-12);
    }
  }
  EXPECT_NEAR(inv["threshold_V"].get<double>(), 0.5 / 255 * 9.2, 1e-12);
  const std::string header = read_text(dir.file("gains.h"));
  EXPECT_NE(header.find("#define BORAM_DRIVE_RIGHT_BACKWARD_OFFSET_DUTY 0.130434783f"),
            std::string::npos)
      << header;
  EXPECT_NE(header.find("#define BORAM_DRIVE_LEFT_FORWARD_DUTY_PER_V 0.108695652f"),
            std::string::npos);
  EXPECT_NE(header.find("structure = h-bridge-slow-decay"), std::string::npos);
  auto cc = run_program("/usr/bin/cc",
                        {"-fsyntax-only", "-Wall", "-Werror", "-x", "c", dir.file("gains.h")});
  EXPECT_EQ(cc.exit_code, 0) << cc.err;
  // The committed header (no [drive_model]) is stale for these files.
  auto stale = run_boram({"gains", source_path(kPaperRobot), source_path(kFilter),
                          dir.file("drive.toml"), "--check", source_path(kGolden)});
  EXPECT_EQ(stale.exit_code, 1);
  expect_one_error_line(stale, "it was made from other inputs");
  // Without the table: the ideal drive (offset 0, gain 1 / the supply the
  // firmware assumes, by default sqrt(8.4 x 9) V).
  auto ideal = run_boram({"gains", source_path(kPaperRobot), "--json"});
  const nlohmann::json id = nlohmann::json::parse(ideal.out)["drive_inverse"];
  EXPECT_EQ(id["from_drive_model"], false);
  EXPECT_EQ(id["left"]["forward"]["offset_duty"].get<double>(), 0.0);
  EXPECT_NEAR(id["left"]["forward"]["duty_per_volt"].get<double>(), 1 / std::sqrt(8.4 * 9), 1e-12);
  // A drop at or above the supply delivers nothing: one error line naming the file.
  write_text(dir.file("dead.toml"),
             "format = \"boram-params/1\"\n[drive_model]\nstructure = \"h-bridge-slow-decay\"\n"
             "driver_drop_V = 9.5\ndiode_drop_V = 0.7\ninductance_H = 0.015\n");
  auto dead = run_boram({"gains", source_path(kPaperRobot), dir.file("dead.toml")});
  EXPECT_EQ(dead.exit_code, 1);
  expect_one_error_line(dead, "dead.toml");
}

// The firmware measures no supply: its saturation and drive inverse take
// the geometric middle of the battery's range, sqrt(drive.supply_min_V x
// drive.supply_V) (by default sqrt(8.4 x 9) = 8.695 V), so the voltage the
// motors get is within sqrt(9 / 8.4) of the one asked for at any charge.
TEST(GainsCli, TheFirmwareAssumesTheMiddleOfTheSuppliesRange) {
  TempDir dir;
  auto by_default = run_boram({"gains", source_path(kPaperRobot), "-o", dir.file("a.h"), "--json"});
  ASSERT_EQ(by_default.exit_code, 0) << by_default.err;
  const std::string a = read_text(dir.file("a.h"));
  const double middle = std::sqrt(8.4 * 9.0);
  EXPECT_NE(a.find("#define BORAM_SUPPLY_V " + float_literal(middle) + "\n"), std::string::npos)
      << a;
  EXPECT_NEAR(
      nlohmann::json::parse(by_default.out)["drive_inverse"]["left"]["forward"]["duty_per_volt"]
          .get<double>(),
      1 / middle, 1e-9);
  EXPECT_NE(a.find("supply = 9 V"), std::string::npos);
  write_text(dir.file("low.toml"), "format = \"boram-params/1\"\n[drive]\nsupply_min_V = 7.5\n");
  auto low = run_boram(
      {"gains", source_path(kPaperRobot), dir.file("low.toml"), "-o", dir.file("b.h"), "--json"});
  ASSERT_EQ(low.exit_code, 0) << low.err;
  EXPECT_NEAR(nlohmann::json::parse(low.out)["drive_inverse"]["left"]["forward"]["duty_per_volt"]
                  .get<double>(),
              1 / std::sqrt(7.5 * 9.0), 1e-9);
  // The header made for one range is stale for another.
  auto stale = run_boram(
      {"gains", source_path(kPaperRobot), dir.file("low.toml"), "--check", dir.file("a.h")});
  EXPECT_EQ(stale.exit_code, 1);
  // Above the supply itself: one error line naming the key's line.
  write_text(dir.file("high.toml"), "format = \"boram-params/1\"\n[drive]\nsupply_min_V = 9.5\n");
  auto high = run_boram({"gains", source_path(kPaperRobot), dir.file("high.toml")});
  EXPECT_EQ(high.exit_code, 1);
  expect_one_error_line(high, dir.file("high.toml") + ":3: drive.supply_min_V = 9.5 V is above");
}

// A drop per direction (driver_drop_asymmetry_V, forward minus backward):
// each direction's law from its own drop, in closed form. Forward drops
// 1 + 0.2 = 1.2 V: V_on 7.8, V_off 0.7 + 0.6 = 1.3, offset 1.3 / 9.1, gain
// 1 / 9.1; backward drops 0.8 V: V_on 8.2, V_off 1.1, offset 1.1 / 9.3, gain
// 1 / 9.3. `simulate` runs the same files as its plant, each direction with
// its drop.
TEST(GainsCli, EachDirectionGetsTheLawOfItsOwnDrop) {
  TempDir dir;
  write_text(dir.file("drive.toml"),
             "format = \"boram-params/1\"\n[drive]\nsupply_min_V = 9.0\n[drive_model]\n"
             "structure = \"h-bridge-slow-decay\"\n"
             "driver_drop_V = 1.0\ndiode_drop_V = 0.7\ninductance_H = 0.015\n"
             "driver_drop_asymmetry_V = 0.4\n");
  auto r = run_boram({"gains", source_path(kPaperRobot), dir.file("drive.toml"), "--json", "-o",
                      dir.file("gains.h")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json inv = nlohmann::json::parse(r.out)["drive_inverse"];
  EXPECT_DOUBLE_EQ(inv["driver_drop_asymmetry_V"].get<double>(), 0.4);
  for (const char* wheel : {"left", "right"}) {
    EXPECT_NEAR(inv[wheel]["forward"]["offset_duty"].get<double>(), 1.3 / 9.1, 1e-12);
    EXPECT_NEAR(inv[wheel]["forward"]["duty_per_volt"].get<double>(), 1 / 9.1, 1e-12);
    EXPECT_NEAR(inv[wheel]["backward"]["offset_duty"].get<double>(), 1.1 / 9.3, 1e-12);
    EXPECT_NEAR(inv[wheel]["backward"]["duty_per_volt"].get<double>(), 1 / 9.3, 1e-12);
  }
  const std::string header = read_text(dir.file("gains.h"));
  EXPECT_NE(header.find("(forward - backward 0.4 V)"), std::string::npos) << header;
  // With the integrator: the plain LQR falls at the scenario's CG shift
  // (docs/balancing.md), which is not what this test is about.
  auto sim =
      run_boram({"simulate", source_path(kPaperRobot), dir.file("drive.toml"), "--lqi", "--json"});
  EXPECT_NE(sim.exit_code, 2) << sim.err;
  EXPECT_EQ(sim.err.find("error:"), std::string::npos) << sim.err;
}

TEST(GainsCli, LaterParameterFilesOverrideEarlierOnes) {
  TempDir dir;
  write_text(dir.file("r.toml"), "format = \"boram-params/1\"\n[motor]\nresistance_ohm = 200\n");
  auto base = run_boram({"gains", source_path(kPaperRobot), "--json"});
  auto over = run_boram({"gains", source_path(kPaperRobot), dir.file("r.toml"), "--json"});
  ASSERT_EQ(over.exit_code, 0) << over.err;
  EXPECT_NE(nlohmann::json::parse(base.out)["K"], nlohmann::json::parse(over.out)["K"]);
}

TEST(GainsCli, BadParameterFilesExitOneNamingFileLineAndKey) {
  TempDir dir;
  std::string robot = read_text(source_path(kPaperRobot));
  struct Case {
    std::string from, to, message;
  } cases[] = {
      {"mass_kg = 0.462", "mass_kg = -0.462", "robot.toml:7: key 'body.mass_kg' = -0.462"},
      {"resistance_ohm = 119.1", "resistance_ohm = \"high\"",
       "key 'motor.resistance_ohm' = \"high\": must be a number"},
      {"inertia_kgm2 = 0.00053", "", "missing required key 'motor.inertia_kgm2'"},
      {"boram-params/1", "boram-params/9", "unknown format"},
      {"[wheel]", "[wheel", "not a valid TOML file"},
  };
  for (const Case& c : cases) {
    std::string text = robot;
    text.replace(text.find(c.from), c.from.size(), c.to);
    write_text(dir.file("robot.toml"), text);
    write_text(dir.file("out.h"), "previous contents\n");
    auto r = run_boram({"gains", dir.file("robot.toml"), "-o", dir.file("out.h"), "--force"});
    EXPECT_EQ(r.exit_code, 1) << c.to;
    expect_one_error_line(r, c.message);
    EXPECT_EQ(read_text(dir.file("out.h")), "previous contents\n") << c.to;
  }
  auto missing = run_boram({"gains", dir.file("nonexistent.toml")});
  EXPECT_EQ(missing.exit_code, 1);
  expect_one_error_line(missing, "nonexistent.toml: cannot open parameter file");
}

// A typo'd key (issue 30, item 4): refused, exit 1, one error line naming
// the file, line, key and the key meant, and no header written with the
// value the typo left unset (the mass_kgg in a layered file); with
// --allow-unknown-keys a warning, and the command runs.
TEST(GainsCli, UnknownKeysAreRefusedUnlessAllowed) {
  TempDir dir;
  std::string robot = read_text(source_path(kPaperRobot));
  robot.replace(robot.find("radius_m = 0.041"), 16, "radius_m = 0.041\nradius_cm = 4.1");
  write_text(dir.file("robot.toml"), robot);
  write_text(dir.file("heavier.toml"), "format = \"boram-params/1\"\n[body]\nmass_kgg = 0.6\n");
  auto refused = run_boram(
      {"gains", source_path(kPaperRobot), dir.file("heavier.toml"), "-o", dir.file("g.h")});
  EXPECT_EQ(refused.exit_code, 1) << refused.err;
  EXPECT_EQ(refused.out, "");
  EXPECT_EQ(refused.err, "error: " + dir.file("heavier.toml") +
                             ":3: unknown key 'body.mass_kgg' (did you mean 'body.mass_kg'?); a "
                             "misspelt key would leave its value unset (give --allow-unknown-keys "
                             "to ignore unknown keys)\n");
  EXPECT_FALSE(std::filesystem::exists(dir.file("g.h")));
  auto r = run_boram({"gains", dir.file("robot.toml"), "--json", "--allow-unknown-keys"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.err.find("warning: "), std::string::npos);
  EXPECT_NE(r.err.find("wheel.radius_cm"), std::string::npos);
  EXPECT_NO_THROW(nlohmann::json::parse(r.out));
}

TEST(GainsCli, BadWeightsExitOneAndUsageErrorsExitTwo) {
  TempDir dir;
  write_text(dir.file("out.h"), "previous\n");
  const std::string robot = source_path(kPaperRobot);
  struct Case {
    std::vector<std::string> args;
    int code;
    std::string message;
  } cases[] = {
      // Out of their plausible ranges (core/plausible.hpp): usage errors.
      {{"--r", "0"}, 2, "--r: 0 is out of range: must be above 0 and at most 1e+12 1/V^2"},
      {{"--r", "-1"}, 2, "--r: -1 is out of range"},
      {{"--q", "100,-1,1,1"}, 2, "--q: -1 is out of range: must be between 0 and 1e+12"},
      {{"--ts", "0"}, 2, "--ts: 0 is out of range: must be between 0.0001 s and 1 s"},
      {{"--q", "0,100,1,1"}, 1, "no stabilising solution"},
      {{"--q", "1,2,3"}, 2, "--q"},
      {{"--ts", "fast"}, 2, "--ts"},
      {{"--frobnicate"}, 2, "--frobnicate"},
  };
  for (const Case& c : cases) {
    // --force: out.h is not a header, and the failure must leave it anyway.
    std::vector<std::string> args = {"gains", robot, "-o", dir.file("out.h"), "--force"};
    args.insert(args.end(), c.args.begin(), c.args.end());
    auto r = run_boram(args);
    EXPECT_EQ(r.exit_code, c.code) << c.args[0] << " " << r.err;
    EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
    EXPECT_EQ(read_text(dir.file("out.h")), "previous\n");
  }
  auto none = run_boram({"gains"});
  EXPECT_EQ(none.exit_code, 2);
  auto no_command = run_boram({});
  EXPECT_EQ(no_command.exit_code, 2);
}

TEST(GainsCli, HelpNamesUnitsAndDefaults) {
  auto r = run_boram({"gains", "--help"});
  EXPECT_EQ(r.exit_code, 0);
  for (const char* part : {"--ts", "seconds", "0.02", "--q", "100,100,1,1", "--r", "1/V^2",
                           "--json", "--check", "--output"}) {
    EXPECT_NE(r.out.find(part), std::string::npos) << part;
  }
}

}  // namespace gains_cli_test
}  // namespace boram
