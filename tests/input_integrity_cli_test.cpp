// Inputs that are not what they seem (issue 30, items 2, 3 and 5): a log
// whose capture did not end as `done`, a file cut mid-row, logs of
// different drives or robots given together. Every command names them;
// none fits them as if they were whole, or one.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_runner.hpp"
#include "formats/log.hpp"

namespace boram {
namespace input_integrity_cli_test {

using testing::read_text;
using testing::run_boram;
using testing::RunResult;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

const std::string kRobot = source_path("datasets/boram-paper/robot.toml");
const std::string kTorqueSpeed = source_path("datasets/boram-paper/torque-speed-31370.csv");

// The bundled log's rows up to `until_s`, with the metadata a capture writes
// (the duties it ran, how it ended).
Log cut_log(const std::string& path, double until_s, const std::string& end,
            const std::string& duties) {
  const Log whole = read_log(path);
  Log log = whole;
  log.t_s.clear();
  log.enc_left.clear();
  log.enc_right.clear();
  log.duty_left.clear();
  log.duty_right.clear();
  log.seq.clear();
  log.accel_x.clear();
  log.accel_y.clear();
  log.gyro.clear();
  log.emf_adc.clear();
  for (std::size_t i = 0; i < whole.rows() && whole.t_s[i] <= until_s + 1e-9; ++i) {
    log.t_s.push_back(whole.t_s[i]);
    auto copy = [i](const auto& from, auto& to) {
      if (!from.empty()) to.push_back(from[i]);
    };
    copy(whole.enc_left, log.enc_left);
    copy(whole.enc_right, log.enc_right);
    copy(whole.duty_left, log.duty_left);
    copy(whole.duty_right, log.duty_right);
    copy(whole.seq, log.seq);
    copy(whole.accel_x, log.accel_x);
    copy(whole.accel_y, log.accel_y);
    copy(whole.gyro, log.gyro);
    copy(whole.emf_adc, log.emf_adc);
  }
  if (!duties.empty()) log.set_meta("duties", duties);
  log.set_meta("end", end);
  return log;
}

std::size_t count(const std::string& text, const std::string& part) {
  std::size_t n = 0;
  for (std::size_t at = text.find(part); at != std::string::npos; at = text.find(part, at + 1)) {
    ++n;
  }
  return n;
}

// Item 2: the log, cut by a lost port at 5.8 s of its 28 s, one step
// of four done (3 s steps, 4 s rests: step 2 would start at 7 s). Every fit
// that reads it says how it ended and what is missing, once; a log that
// ended `done`, or has no `end` (a synthetic one), gets no such line.
TEST(InputIntegrityCli, ALogThatDidNotEndAsDoneIsNamedWithWhatIsMissing) {
  TempDir dir;
  const std::string cut = dir.file("ts-cut.csv");
  write_log(cut, cut_log(kTorqueSpeed, 5.8, "port-lost", "0.333,0.556,0.778,1"));
  const std::string expected =
      "warning: " + cut +
      ":15: the run did not end as 'done' but as 'port-lost' (the port went away): its rows stop "
      "at t_s = 5.8 s of the 28 s asked for (22.2 s missing); steps 2 to 4 of 4 (duties 0.556, "
      "0.778, 1) are missing";
  const std::vector<std::vector<std::string>> commands = {
      {"fit", "torque-speed", cut, "--params", kRobot},  {"fit", "motor", cut, "--params", kRobot},
      {"fit", "joint", cut, "--params", kRobot},         {"validate", cut, "--params", kRobot},
      {"report", kRobot, cut, "-o", dir.file("r.html")},
  };
  for (const auto& args : commands) {
    const RunResult r = run_boram(args);
    EXPECT_EQ(count(r.err, expected), 1u) << args[0] << " " << args[1] << ": " << r.err;
  }
  // Cut inside a step: the step is named as cut short.
  const std::string mid = dir.file("ts-mid.csv");
  write_log(mid, cut_log(kTorqueSpeed, 8.5, "silent", "0.333,0.556,0.778,1"));
  RunResult r = run_boram({"fit", "torque-speed", mid, "--params", kRobot});
  EXPECT_NE(r.err.find("as 'silent' (the firmware fell silent): its rows stop at t_s = 8.5 s of "
                       "the 28 s asked for (19.5 s missing); steps 2 to 4 of 4 (duties 0.556, "
                       "0.778, 1) are missing (step 2 cut short)"),
            std::string::npos)
      << r.err;
  // A drop-weight run killed mid-capture: `end` still says running.
  const std::string drop = dir.file("drop.csv");
  write_log(drop, cut_log(source_path("datasets/boram-paper/drop-weight.csv"), 9.0, "running", ""));
  r = run_boram({"fit", "drop-weight", drop, "--json"});
  EXPECT_NE(r.err.find("but as 'running' (the capture was killed mid-run): its rows stop at t_s = "
                       "9 s of the 12 s asked for (3 s missing)"),
            std::string::npos)
      << r.err;
  // Whole runs: no such warning.
  const std::string done = dir.file("ts-done.csv");
  write_log(done, cut_log(kTorqueSpeed, 100, "done", "0.333,0.556,0.778,1"));
  for (const std::string& path : {done, kTorqueSpeed}) {
    r = run_boram({"fit", "torque-speed", path, "--params", kRobot});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(r.err.find("did not end as 'done'"), std::string::npos) << r.err;
  }
}

// Item 5: logs of two drives (3921 and 31370 Hz PWM) are not one drive:
// `fit motor` refuses the mix naming both values (each file's line 6), and
// `report` fits each frequency as its own drive. Logs of two robots (one at
// 12 V) are refused by every fit and by report, naming both values, instead
// of failing inside the fit.
TEST(InputIntegrityCli, MixedDrivesAndRobotsAreNamedNotFittedAsOne) {
  TempDir dir;
  const std::string slow = source_path("datasets/boram-paper/torque-speed-3921.csv");
  RunResult r = run_boram({"fit", "motor", kTorqueSpeed, slow, "--params", kRobot});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(r.err, "error: " + slow + ":6: pwm_hz = 3921 Hz, but " + kTorqueSpeed +
                       ":6: pwm_hz = 31370 Hz: each PWM frequency is its own drive (its dead band "
                       "and losses differ): fit one frequency at a time (boram compare-pwm "
                       "compares them)\n");
  // Another robot: the bundled log, but run at 12 V.
  std::string text = read_text(kTorqueSpeed);
  text.replace(text.find("# supply_V = 9\n"), 15, "# supply_V = 12\n");
  const std::string other = dir.file("other-robot.csv");
  write_text(other, text);
  const std::string refusal = "error: " + other + ":5: supply_V = 12 V, but " + kTorqueSpeed +
                              ":5: supply_V = 9 V: logs of different robots or set-ups cannot be "
                              "fitted together: give each robot's logs on their own\n";
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"fit", "motor", kTorqueSpeed, other, "--params", kRobot},
        std::vector<std::string>{"fit", "torque-speed", kTorqueSpeed, other, "--params", kRobot},
        std::vector<std::string>{"fit", "joint", kTorqueSpeed, other, "--params", kRobot},
        std::vector<std::string>{"compare-pwm", kTorqueSpeed, other, "--params", kRobot},
        std::vector<std::string>{"report", kRobot, kTorqueSpeed, other, "-o", dir.file("r")}}) {
    r = run_boram(args);
    EXPECT_EQ(r.exit_code, 1) << args[0] << " " << args[1] << ": " << r.err;
    EXPECT_EQ(r.err, refusal) << args[0] << " " << args[1];
  }
  EXPECT_FALSE(std::filesystem::exists(dir.file("r")));
}

// report, given both frequencies: one motor section per frequency, each the
// fit of its own logs alone (its K equal to `fit motor` on that log by
// itself). Two motor fits: release suite only (scripts/test.sh).
TEST(InputIntegrityCli, TheReportFitsEachPwmFrequencyAsItsOwnDrive) {
  TempDir dir;
  const std::string slow = source_path("datasets/boram-paper/torque-speed-3921.csv");
  const RunResult r =
      run_boram({"report", kRobot, kTorqueSpeed, slow, "-o", dir.file("both"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string sections = nlohmann::json::parse(r.out)["sections"].dump();
  EXPECT_NE(sections.find("\"motor-model-31370hz\""), std::string::npos) << sections;
  EXPECT_NE(sections.find("\"motor-model-3921hz\""), std::string::npos) << sections;
  const std::string html = read_text(dir.file("both/report.html"));
  EXPECT_NE(html.find("Motor and drive (boram fit motor) at 3921 Hz PWM"), std::string::npos);
  EXPECT_NE(html.find("Motor and drive (boram fit motor) at 31370 Hz PWM"), std::string::npos);
}

// Item 8: every log given to `report` gets its section, or a line saying
// why not. The back-emf drop-weight log gets its back-emf K (the plant's K,
// 0.9454 N m/A in its truth file, within 2 %) beside its J and tau_f; the
// IMU log, which no section uses, is named with the command that does.
TEST(InputIntegrityCli, EveryReportInputHasItsSectionOrALineSayingWhyNot) {
  TempDir dir;
  const std::string emf = source_path("datasets/boram-paper/drop-weight-emf.csv");
  const std::string imu = source_path("datasets/boram-paper/imu.csv");
  RunResult r = run_boram({"report", kRobot, emf, imu, "-o", dir.file("out"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  const std::string sections = j["sections"].dump();
  EXPECT_NE(sections.find("\"drop-weight-"), std::string::npos) << sections;
  EXPECT_NE(sections.find("\"back-emf-"), std::string::npos) << sections;
  const std::string missing = j["missing"].dump();
  EXPECT_NE(missing.find("imu.csv (imu log): the report has no attitude-filter section: `boram "
                         "kalman " +
                         imu + "` estimates"),
            std::string::npos)
      << missing;
  const std::string html = read_text(dir.file("out/report.html"));
  const std::size_t at = html.find("K (torque constant, = Ke)");
  ASSERT_NE(at, std::string::npos);
  const std::size_t cell = html.find("<td", at + 1);
  const double K = std::stod(html.substr(html.find('>', cell) + 1));
  EXPECT_NEAR(K, 0.9454, 0.02 * 0.9454);
  // In text mode the line is on stderr.
  r = run_boram({"report", kRobot, imu, "-o", dir.file("out2")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("not in the report: imu.csv (imu log): "), std::string::npos) << r.err;
}

}  // namespace input_integrity_cli_test
}  // namespace boram
