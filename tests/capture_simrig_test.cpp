// End to end: boram-simrig runs the built firmware ELF against a plant of
// known J, tau_f, K and R (the paper's values, datasets/boram-paper/robot.toml);
// boram capture records a drop-weight and a torque-speed experiment over the
// pseudo-terminal; the fits must give the plant's values back (drop-weight
// within 1 %, torque-speed within 2 %), with no frame lost or corrupt. And `boram gains --upload`
// against the balancing firmware on `boram-simrig --apparatus balance`.
#if defined(BORAM_HAVE_SIMAVR) && defined(BORAM_FIRMWARE_LOGGER_ELF) && defined(BORAM_SIMRIG_EXE)

#include <fcntl.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <toml++/toml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>
#include <thread>
#include <utility>

#include "background_program.hpp"
#include "cli_runner.hpp"
#include "io/log.hpp"

namespace boram::testing {
namespace capture_simrig_test {

const std::string kRobot = std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/robot.toml";

std::string write(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
  return path;
}

void expect_clean_log(const std::string& path, std::size_t min_rows) {
  Log log = read_log(path);
  EXPECT_GE(log.rows(), min_rows);
  EXPECT_EQ(log.meta("frames_lost").value_or("?"), "0");
  EXPECT_EQ(log.meta("frames_corrupt").value_or("?"), "0");
  EXPECT_EQ(log.meta("frames_skipped").value_or("?"), "0");
  EXPECT_EQ(log.meta("end").value_or("?"), "done");
  for (std::size_t i = 1; i < log.rows(); ++i) {
    ASSERT_EQ(log.seq[i], log.seq[i - 1] + 1) << "row " << i;
  }
}

// One drop-weight run of the paper's robot through the logging firmware,
// boram capture and boram fit drop-weight: the fit's JSON.
nlohmann::json drop_weight_through_the_rig(const std::string& drop_m, const std::string& leads,
                                           const std::string& duration_s) {
  TempDir dir;
  const std::string pty = dir.file("robot.pty");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot, "--pty", pty,
              "--apparatus", "drop-weight", "--load-mass-kg", "0.059", "--pulley-radius-m",
              "0.0293", "--drop-m", drop_m, "--release-after-s", "0.5", "--motor-leads", leads,
              "--fast"});
  EXPECT_EQ(rig.first_line(10), "ready " + pty);
  const std::string exp = write(dir.file("drop.toml"),
                                "format = \"boram-experiment/1\"\n"
                                "experiment = \"drop-weight\"\n"
                                "sample_rate_hz = 500\nduration_s = " +
                                    duration_s +
                                    "\n"
                                    "load_mass_kg = 0.059\npulley_radius_m = 0.0293\n");
  const std::string log = dir.file("drop.csv");
  RunResult cap =
      run_boram({"capture", "--port", pty, "--experiment", exp, "-o", log, "--params", kRobot});
  EXPECT_EQ(cap.exit_code, 0) << cap.err;
  expect_clean_log(log, 2500);
  RunResult fit = run_boram({"fit", "drop-weight", log, "--json"});
  EXPECT_EQ(fit.exit_code, 0) << fit.err;
  EXPECT_EQ(rig.stop(), 0);
  struct stat st {};
  EXPECT_NE(lstat(pty.c_str(), &st), 0) << "the pty link outlived boram-simrig";
  if (fit.exit_code != 0) return nlohmann::json::object();
  return nlohmann::json::parse(fit.out);
}

// The logger keeps the L293D disabled (outputs off) during a drop-weight
// run: a 0.3 m drop (K w_max = 9.7 V, below the clamp at 9 + 2 x 0.7 V)
// with the motor leads still on the driver is not braked at all, and J and
// tau_f come back within 1 % of the plant's.
TEST(CaptureSimrig, DropWeightBelowTheClampIsNotBraked) {
  nlohmann::json j = drop_weight_through_the_rig("0.3", "connected", "8");
  ASSERT_TRUE(j.contains("J_kgm2")) << j.dump();
  EXPECT_NEAR(j["J_kgm2"].get<double>(), 0.00053, 0.01 * 0.00053) << j.dump();
  EXPECT_NEAR(j["tau_f_Nm"].get<double>(), 0.0019, 0.01 * 0.0019) << j.dump();
}

// A 0.5 m drop (the bundled experiment; K w_max = 12.5 V) passes the clamp:
// with the leads on the driver the clamp diodes brake the fast wheel and J
// comes out several percent low (docs/drop-weight.md); with the leads
// unplugged, as the docs ask, J and tau_f are within 1 %.
TEST(CaptureSimrig, DropWeightAboveTheClampNeedsTheLeadsUnplugged) {
  nlohmann::json braked = drop_weight_through_the_rig("0.5", "connected", "11");
  ASSERT_TRUE(braked.contains("J_kgm2")) << braked.dump();
  EXPECT_LT(braked["J_kgm2"].get<double>(), 0.97 * 0.00053) << braked.dump();
  nlohmann::json j = drop_weight_through_the_rig("0.5", "unplugged", "11");
  ASSERT_TRUE(j.contains("J_kgm2")) << j.dump();
  EXPECT_NEAR(j["J_kgm2"].get<double>(), 0.00053, 0.01 * 0.00053) << j.dump();
  EXPECT_NEAR(j["tau_f_Nm"].get<double>(), 0.0019, 0.01 * 0.0019) << j.dump();
}

// The rig and `boram capture` read one experiment file (--experiment): a
// 0.08 kg weight on the left wheel, let go at 0.5 s, falling 0.3 m, none of
// it given as a flag. Had the rig kept its defaults (0.059 kg, the right
// wheel) the fit, which takes the mass from the log, would be off by a
// third and on the other wheel.
TEST(CaptureSimrig, TheRigTakesItsDropWeightSetUpFromTheExperimentFile) {
  TempDir dir;
  const std::string pty = dir.file("robot.pty");
  const std::string exp = write(dir.file("drop.toml"),
                                "format = \"boram-experiment/1\"\nexperiment = \"drop-weight\"\n"
                                "sample_rate_hz = 500\nduration_s = 11\nload_mass_kg = 0.08\n"
                                "pulley_radius_m = 0.0293\ndrop_m = 0.3\nrelease_s = 0.5\n"
                                "wheel = \"left\"\n");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot, "--pty", pty,
              "--apparatus", "drop-weight", "--experiment", exp, "--motor-leads", "unplugged",
              "--fast"});
  EXPECT_EQ(rig.first_line(10), "ready " + pty);
  const std::string log = dir.file("drop.csv");
  RunResult cap =
      run_boram({"capture", "--port", pty, "--experiment", exp, "-o", log, "--params", kRobot});
  ASSERT_EQ(cap.exit_code, 0) << cap.err;
  RunResult fit = run_boram({"fit", "drop-weight", log, "--json"});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  EXPECT_EQ(cap.err.find("neither wheel turned"), std::string::npos) << cap.err;
  // A second capture on the same rig: the weight is already down and the
  // wheel stopped (at about 8.8 s of the 11 s run), nothing turns, and both
  // capture and the fit say what to do.
  const std::string again = dir.file("again.csv");
  RunResult cap2 =
      run_boram({"capture", "--port", pty, "--experiment", exp, "-o", again, "--params", kRobot});
  EXPECT_EQ(cap2.exit_code, 0) << cap2.err;
  EXPECT_NE(cap2.err.find("neither wheel turned in this drop-weight run"), std::string::npos)
      << cap2.err;
  EXPECT_NE(cap2.err.find("Wind the string back onto the rim"), std::string::npos) << cap2.err;
  RunResult fit2 = run_boram({"fit", "drop-weight", again});
  EXPECT_EQ(fit2.exit_code, 1);
  EXPECT_NE(fit2.err.find("was the weight already down? (wind the string"), std::string::npos)
      << fit2.err;
  EXPECT_EQ(rig.stop(), 0);
  const nlohmann::json j = nlohmann::json::parse(fit.out);
  EXPECT_EQ(j["wheel"], "left");
  EXPECT_EQ(j["load_mass_kg"], 0.08);
  EXPECT_NEAR(j["J_kgm2"].get<double>(), 0.00053, 0.01 * 0.00053) << j.dump();
  EXPECT_NEAR(j["tau_f_Nm"].get<double>(), 0.0019, 0.01 * 0.0019) << j.dump();
  // Only with the drop-weight apparatus; a file of another experiment is
  // named.
  RunResult usage =
      run_program(BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot,
                                     "--pty", dir.file("b.pty"), "--experiment", exp});
  EXPECT_EQ(usage.exit_code, 2) << usage.err;
  EXPECT_NE(usage.err.find("error: --experiment"), std::string::npos) << usage.err;
  const std::string ts = std::string(BORAM_SOURCE_DIR) + "/experiments/torque-speed-31370.toml";
  RunResult other = run_program(
      BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot, "--pty",
                         dir.file("c.pty"), "--apparatus", "drop-weight", "--experiment", ts});
  EXPECT_EQ(other.exit_code, 1) << other.err;
  EXPECT_NE(other.err.find("not drop-weight"), std::string::npos) << other.err;
}

// The back-emf run (docs/drop-weight.md, "Measuring K from the back-emf"):
// the right wheel's motor on the 910k / 91k divider into A5, the logger told
// (BP_OPT_EMF_A5) to sample A5 in place of the gyro, `boram capture` writing
// the emf_adc column and the divider's metadata, and `boram fit back-emf`
// giving the plant's K (robot.toml: 0.4199 N m/A) within 1.5 %.
TEST(CaptureSimrig, BackEmfDropWeightGivesThePlantsK) {
  TempDir dir;
  const std::string pty = dir.file("robot.pty");
  const double gain = 91.0 / 1001.0;
  Simrig rig({"--firmware",
              BORAM_FIRMWARE_LOGGER_ELF,
              "--plant",
              kRobot,
              "--pty",
              pty,
              "--apparatus",
              "drop-weight",
              "--load-mass-kg",
              "0.059",
              "--pulley-radius-m",
              "0.0293",
              "--drop-m",
              "0.5",
              "--release-after-s",
              "0.5",
              "--wheel",
              "right",
              "--emf-divider-gain",
              fmt::format("{}", gain),
              "--fast"});
  EXPECT_EQ(rig.first_line(10), "ready " + pty);
  const std::string exp = write(dir.file("drop-emf.toml"),
                                fmt::format("format = \"boram-experiment/1\"\n"
                                            "experiment = \"drop-weight\"\n"
                                            "sample_rate_hz = 500\nduration_s = 9\n"
                                            "load_mass_kg = 0.059\npulley_radius_m = 0.0293\n"
                                            "wheel = \"right\"\nemf_divider_gain = {}\n",
                                            gain));
  const std::string log_path = dir.file("drop-emf.csv");
  RunResult cap = run_boram(
      {"capture", "--port", pty, "--experiment", exp, "-o", log_path, "--params", kRobot});
  EXPECT_EQ(cap.exit_code, 0) << cap.err;
  expect_clean_log(log_path, 4000);
  EXPECT_EQ(rig.stop(), 0);
  const Log log = read_log(log_path);
  ASSERT_EQ(log.emf_adc.size(), log.rows());
  EXPECT_TRUE(log.gyro.empty());
  EXPECT_EQ(log.meta("emf_wheel").value_or("?"), "right");
  EXPECT_EQ(log.meta("adc_reference_V").value_or("?"), "5");
  EXPECT_NEAR(log.meta_number("emf_divider_gain").value_or(0), gain, 1e-6);
  RunResult fit = run_boram({"fit", "back-emf", log_path, "--json", "--divider-gain-stddev", "0"});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  const auto j = nlohmann::json::parse(fit.out);
  EXPECT_NEAR(j["K_Nm_per_A"].get<double>(), 0.4199, 0.015 * 0.4199) << j.dump();
  EXPECT_NEAR(j["bias_V"].get<double>(), 2.5 * (1 - gain), 0.01) << j.dump();
}

TEST(CaptureSimrig, TorqueSpeedFitGivesThePlantsMotorConstants) {
  TempDir dir;
  const std::string pty = dir.file("robot.pty");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot, "--pty", pty, "--fast"});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string exp = write(dir.file("ts.toml"),
                                "format = \"boram-experiment/1\"\n"
                                "experiment = \"torque-speed\"\n"
                                "sample_rate_hz = 500\nduration_s = 6\npwm_hz = 31370\n"
                                "duties = [0.333, 1.0]\nstep_s = 1.5\nrest_s = 1.5\n");
  const std::string log = dir.file("ts.csv");
  RunResult cap =
      run_boram({"capture", "--port", pty, "--experiment", exp, "-o", log, "--params", kRobot});
  ASSERT_EQ(cap.exit_code, 0) << cap.err;
  expect_clean_log(log, 2900);
  RunResult fit = run_boram({"fit", "torque-speed", log, "--params", kRobot, "--json"});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  auto j = nlohmann::json::parse(fit.out);
  ASSERT_GE(j["curves"].size(), 2u) << fit.out;
  for (const auto& c : j["curves"]) {
    EXPECT_NEAR(c["K_Nm_per_A"].get<double>(), 0.4199, 0.02 * 0.4199) << c.dump();
    EXPECT_NEAR(c["R_ohm"].get<double>(), 119.1, 0.02 * 119.1) << c.dump();
  }
}

// The bundled validation experiment through the real data path: the logger
// runs its schedule (two schedule frames), and the captured duty column is
// the schedule, sign and all, with every boundary within one sample of the
// experiment file's time; both wheels turn the way their duty says.
TEST(CaptureSimrig, ValidationRunFollowsTheSchedule) {
  TempDir dir;
  const std::string pty = dir.file("robot.pty");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot, "--pty", pty, "--fast"});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string exp = std::string(BORAM_SOURCE_DIR) + "/experiments/validation.toml";
  const std::string log = dir.file("validation.csv");
  RunResult cap =
      run_boram({"capture", "--port", pty, "--experiment", exp, "-o", log, "--params", kRobot});
  ASSERT_EQ(cap.exit_code, 0) << cap.err;
  const toml::table file = toml::parse_file(exp);
  std::vector<double> duties, ends;
  double t = 0;
  for (auto&& d : *file["duties"].as_array()) duties.push_back(d.value<double>().value());
  for (auto&& d : *file["segment_s"].as_array()) ends.push_back(t += d.value<double>().value());
  ASSERT_EQ(duties.size(), ends.size());
  const double rate = file["sample_rate_hz"].value<double>().value();
  const auto rows = static_cast<std::size_t>(std::lround(ends.back() * rate));
  expect_clean_log(log, rows);
  const Log l = read_log(log);
  EXPECT_EQ(l.experiment, "validation");
  EXPECT_EQ(l.rows(), rows);
  ASSERT_TRUE(l.meta("segment_s").has_value());
  const double ts = 1 / rate;
  auto duty_at = [&](double time) {  // the schedule's duty, as the firmware quantises it
    std::size_t i = 0;
    while (i + 1 < ends.size() && time >= ends[i]) ++i;
    return static_cast<double>(std::lround(duties[i] * 255)) / 255.0;
  };
  std::size_t off_boundary = 0;
  for (std::size_t i = 0; i < l.rows(); ++i) {
    const double want = duty_at(l.t_s[i]);
    EXPECT_EQ(l.duty_left[i], l.duty_right[i]) << "row " << i;
    if (std::abs(l.duty_left[i] - want) < 1e-6) continue;
    // A mismatch only beside a boundary, with the neighbouring segment's duty.
    bool near = false;
    for (double e : ends) {
      if (std::abs(l.t_s[i] - e) <= ts * 1.0001 &&
          (std::abs(l.duty_left[i] - duty_at(e - ts / 2)) < 1e-6 ||
           std::abs(l.duty_left[i] - duty_at(e + ts / 2)) < 1e-6)) {
        near = true;
      }
    }
    EXPECT_TRUE(near) << "row " << i << " t " << l.t_s[i] << " duty " << l.duty_left[i] << " want "
                      << want;
    ++off_boundary;
  }
  EXPECT_LE(off_boundary, duties.size());
  // Signs through the plant: over the last 0.2 s of each long segment, both
  // wheels turn in the duty's direction.
  double start = 0;
  int checked = 0;
  for (std::size_t k = 0; k < duties.size(); start = ends[k], ++k) {
    if (ends[k] - start < 0.9 || duties[k] == 0) continue;
    const auto a = static_cast<std::size_t>(std::lround((ends[k] - 0.2) * rate));
    const auto b = static_cast<std::size_t>(std::lround(ends[k] * rate)) - 1;
    for (const auto* enc : {&l.enc_left, &l.enc_right}) {
      const double moved = static_cast<double>((*enc)[b] - (*enc)[a]);
      EXPECT_GT(moved * duties[k], 0) << "segment " << k + 1;
    }
    ++checked;
  }
  EXPECT_GE(checked, 6);
}

// A run cut short keeps every row received, and the file is a valid log:
// Ctrl-C ends it cleanly (STOP sent, the counters final), and even SIGKILL
// leaves whole rows and readable counters.
TEST(CaptureSimrig, RunCutShortKeepsAValidLog) {
  TempDir dir;
  const std::string pty = dir.file("robot.pty");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot, "--pty", pty});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string exp = write(dir.file("free.toml"),
                                "format = \"boram-experiment/1\"\nexperiment = \"free\"\n"
                                "sample_rate_hz = 500\nduration_s = 60\n");
  for (int sig : {SIGINT, SIGKILL}) {
    const std::string log = dir.file(sig == SIGINT ? "int.csv" : "kill.csv");
    Simrig cap({"capture", "--port", pty, "--experiment", exp, "-o", log, "--supply-v", "9",
                "--encoder-cpr", "128"},
               BORAM_EXE);
    std::this_thread::sleep_for(std::chrono::milliseconds(2500));
    const int status = cap.stop(sig);
    Log l = read_log(log);
    EXPECT_GT(l.rows(), 100u) << "signal " << sig;
    if (sig == SIGINT) {
      EXPECT_EQ(status, 0);
      EXPECT_EQ(l.meta("end").value_or("?"), "interrupted");
      EXPECT_EQ(l.meta("samples").value_or("?"), std::to_string(l.rows()));
      EXPECT_EQ(l.meta("frames_lost").value_or("?"), "0");
    } else {
      EXPECT_EQ(l.meta("end").value_or("?"), "running");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
}

TEST(CaptureSimrig, NoAnswerWithinThreeSecondsNamesThePortAndKeepsTheOutput) {
  TempDir dir;
  const std::string exp = write(dir.file("imu.toml"),
                                "format = \"boram-experiment/1\"\nexperiment = \"imu\"\n"
                                "sample_rate_hz = 500\nduration_s = 1\n");
  const std::string log = dir.file("out.csv");
  write(log, "keep me\n");
  // No port at all.
  RunResult missing = run_boram({"capture", "--port", dir.file("no-such-port"), "--experiment", exp,
                                 "-o", log, "--params", kRobot, "--force"});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("error: " + dir.file("no-such-port")), std::string::npos)
      << missing.err;
  // A port nobody answers on: a pseudo-terminal whose master stays quiet.
  int master = posix_openpt(O_RDWR | O_NOCTTY);
  ASSERT_GE(master, 0);
  ASSERT_EQ(grantpt(master), 0);
  ASSERT_EQ(unlockpt(master), 0);
  const std::string slave = ptsname(master);
  const auto t0 = std::chrono::steady_clock::now();
  RunResult quiet = run_boram(
      {"capture", "--port", slave, "--experiment", exp, "-o", log, "--params", kRobot, "--force"});
  const double waited =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  close(master);
  EXPECT_EQ(quiet.exit_code, 1);
  EXPECT_NE(quiet.err.find("error: " + slave + ": the logging firmware did not answer within 3 s"),
            std::string::npos)
      << quiet.err;
  EXPECT_GE(waited, 2.9);
  EXPECT_LT(waited, 6.0);
  EXPECT_EQ(read_text(log), "keep me\n");
}

#if defined(BORAM_FIRMWARE_BALANCE_ELF) && defined(BORAM_FIRMWARE_BALANCE_SCENARIO_ELF)
// capture against the balancing firmware: it answers HELLO but not a
// configuration; capture names it and writes no log.
TEST(CaptureSimrig, TheBalancingFirmwareIsNamedAndNoLogIsWritten) {
  TempDir dir;
  const std::string pty = dir.file("robot");
  Simrig rig({"--firmware", BORAM_FIRMWARE_BALANCE_ELF, "--plant", kRobot, "--apparatus", "balance",
              "--pty", pty});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string log = dir.file("drop.csv");
  RunResult cap = run_boram({"capture", "--port", pty, "--experiment",
                             std::string(BORAM_SOURCE_DIR) + "/experiments/drop-weight.toml", "-o",
                             log, "--params", kRobot});
  EXPECT_EQ(cap.exit_code, 1);
  EXPECT_NE(cap.err.find("error: " + pty + ": the firmware is boram-balance 1 (atmega168"),
            std::string::npos)
      << cap.err;
  EXPECT_NE(cap.err.find("not the logging firmware"), std::string::npos) << cap.err;
  EXPECT_FALSE(std::filesystem::exists(log));
}

TEST(GainsUploadSimrig, TheBalancingFirmwareStoresGainsForItsPeriodAndRefusesOthers) {
  TempDir dir;
  const std::string pty = dir.file("robot");
  Simrig rig({"--firmware", BORAM_FIRMWARE_BALANCE_ELF, "--plant", kRobot, "--apparatus", "balance",
              "--pty", pty});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string filter = std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/filter.toml";
  RunResult ok = run_boram({"gains", kRobot, filter, "--upload", "--port", pty, "--json"});
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  nlohmann::json j = nlohmann::json::parse(ok.out);
  EXPECT_EQ(j["uploaded"]["port"], pty);
  EXPECT_EQ(j["uploaded"]["firmware"].get<std::string>().rfind("boram-balance 1 (atmega168", 0),
            0u);
  EXPECT_NE(ok.err.find("stored the gains"), std::string::npos) << ok.err;
  // The header's period is 20 ms: gains for 10 ms are refused, and said so.
  RunResult other = run_boram({"gains", kRobot, "--ts", "0.01", "--upload", "--port", pty});
  EXPECT_EQ(other.exit_code, 1);
  EXPECT_EQ(other.err.rfind("error: " + pty +
                                ": the firmware refused the gains: gains for another "
                                "sample period",
                            0),
            0u)
      << other.err;
  EXPECT_EQ(other.err.find('\n'), other.err.size() - 1) << other.err;
}

// --envelope runs core/envelope.hpp's search on the compiled firmware: the
// tilt bound it finds is one scenario file away, as simulate's is (the
// contract's scenario): at the largest tilt that stayed up the firmware
// stays up, at the smallest that fell it falls.
TEST(SimrigBalance, TheEnvelopeOfTheCompiledFirmwareIsItsOwnScenarioRuns) {
  TempDir dir;
  RunResult e = run_program(
      BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_BALANCE_ELF, "--plant", kRobot, "--apparatus",
                         "balance", "--envelope", "--envelope-resolution", "0.2"});
  ASSERT_EQ(e.exit_code, 0) << e.out << e.err;
  std::smatch m;
  const std::regex tilt(R"(tilt knock +([0-9.]+) rad \(falls at ([0-9.]+)\))");
  ASSERT_TRUE(std::regex_search(e.out, m, tilt)) << e.out;
  const double up = std::stod(m[1]), down = std::stod(m[2]);
  EXPECT_GT(up, 0.05);
  EXPECT_LE(down, 1.2 * up * 1.001);
  EXPECT_NE(e.out.find("centre-of-gravity shift"), std::string::npos) << e.out;
  EXPECT_NE(e.out.find("push (0.2 s body-rate pulse)"), std::string::npos) << e.out;
  auto run_tilt = [&](double size, const std::string& name) {
    write(dir.file(name),
          fmt::format("format = \"boram-scenario/1\"\nduration_s = 8\nx_step_m = 0\n"
                      "impulse_rad_s = 0\ntheta_step_rad = {:.17g}\ntheta_step_kind = \"tilt\"\n"
                      "theta_step_time_s = 1.0\n",
                      size));
    return run_program(BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_BALANCE_ELF, "--plant",
                                          kRobot, "--apparatus", "balance", "--scenario",
                                          dir.file(name), "--trace", dir.file(name + ".csv")});
  };
  // The printed values are rounded to 4 digits: just inside each.
  EXPECT_EQ(run_tilt(up * 0.999, "up.toml").exit_code, 0);
  EXPECT_EQ(run_tilt(down * 1.001, "down.toml").exit_code, 1);
  // Only with the balance apparatus, and not with a pty or a trace.
  RunResult free = run_program(BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_BALANCE_ELF,
                                                  "--plant", kRobot, "--envelope"});
  EXPECT_EQ(free.exit_code, 2) << free.err;
  EXPECT_EQ(free.err.rfind("error: --envelope", 0), 0u) << free.err;
}

TEST(SimrigBalance, TraceRunExitsZeroWhenUpAndOneWhenFallen) {
  TempDir dir;
  const std::string trace = dir.file("trace.csv");
  RunResult up = run_program(BORAM_SIMRIG_EXE,
                             {"--firmware", BORAM_FIRMWARE_BALANCE_SCENARIO_ELF, "--plant", kRobot,
                              "--apparatus", "balance", "--duration", "3", "--trace", trace});
  ASSERT_EQ(up.exit_code, 0) << up.err;
  EXPECT_NE(up.out.find("stayed up for 3.000 s"), std::string::npos) << up.out;
  EXPECT_NE(up.out.find("firmware: mode balancing, faults 0x00, gains from the header"),
            std::string::npos)
      << up.out;
  const std::string text = read_text(trace);
  EXPECT_EQ(text.rfind("t_s,x_m,theta_rad,x_dot_m_s,theta_dot_rad_s,v_left_V,v_right_V\n", 0), 0u);
  EXPECT_NEAR(static_cast<double>(std::count(text.begin(), text.end(), '\n')), 1501, 3);
  // The same run with the motors wired the other way round cannot be
  // simulated from the command line; a robot twice as tall as the header's
  // gains were designed for falls, and the trace is still written.
  write(dir.file("tall.toml"),
        "format = \"boram-params/1\"\n[body]\ncg_distance_m = 0.3\ninertia_kgm2 = 0.04\n");
  const std::string fell_trace = dir.file("fell.csv");
  RunResult fell =
      run_program(BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_BALANCE_SCENARIO_ELF, "--plant",
                                     kRobot, dir.file("tall.toml"), "--apparatus", "balance",
                                     "--duration", "6", "--trace", fell_trace});
  EXPECT_EQ(fell.exit_code, 1) << fell.out << fell.err;
  EXPECT_NE(fell.out.find("fell at"), std::string::npos) << fell.out;
  EXPECT_NE(read_text(fell_trace).find("t_s,x_m"), std::string::npos);
  // Usage: neither a pty nor a trace; a trace without the balance.
  RunResult neither = run_program(BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_BALANCE_ELF,
                                                     "--plant", kRobot, "--apparatus", "balance"});
  EXPECT_EQ(neither.exit_code, 2) << neither.err;
  RunResult free = run_program(BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_BALANCE_ELF,
                                                  "--plant", kRobot, "--trace", trace});
  EXPECT_EQ(free.exit_code, 2) << free.err;
  // Every usage error is one `error:` line; a file that is not firmware is
  // named as such, with nothing of simavr's own ("could not read", "Success").
  for (const RunResult& r : {neither, free}) {
    EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  }
  write(dir.file("robot.elf"), "format = \"boram-params/1\"\n");
  write(dir.file("empty.elf"), "");
  for (const auto& [file, why] :
       {std::pair<std::string, std::string>{"robot.elf", "not an ELF file"},
        {"empty.elf", "the firmware file is empty"}}) {
    RunResult bad = run_program(BORAM_SIMRIG_EXE, {"--firmware", dir.file(file), "--plant", kRobot,
                                                   "--apparatus", "balance", "--trace", trace});
    EXPECT_EQ(bad.exit_code, 1) << bad.err;
    EXPECT_EQ(bad.err.rfind("error: " + dir.file(file) + ": " + why, 0), 0u) << bad.err;
    EXPECT_EQ(bad.err.find('\n'), bad.err.size() - 1) << bad.err;
  }
}

// The encoder's counts per revolution reach the firmware through the header
// (sensors.encoder_cpr): built from a header that says 360, the firmware
// keeps a robot with a 360-count encoder up, and lets the same robot with
// the paper's 128 counts fall (it reads 2.8 times too little travel).
TEST(BuildBalanceFirmware, TheEncodersCountsPerRevolutionComeFromTheHeader) {
  TempDir dir;
  const std::string filter = source_path("datasets/boram-paper/filter.toml");
  write(dir.file("enc360.toml"), "format = \"boram-params/1\"\n[sensors]\nencoder_cpr = 360\n");
  RunResult gains =
      run_boram({"gains", kRobot, filter, dir.file("enc360.toml"), "-o", dir.file("g.h")});
  ASSERT_EQ(gains.exit_code, 0) << gains.err;
  EXPECT_EQ(gains.err.find("sensors.encoder_cpr is not given"), std::string::npos) << gains.err;
  EXPECT_NE(read_text(dir.file("g.h")).find("#define BORAM_ENCODER_CPR 360L"), std::string::npos);
  RunResult build = run_program(source_path("scripts/build-balance-firmware.sh"),
                                {dir.file("g.h"), dir.file("fw")});
  ASSERT_EQ(build.exit_code, 0) << build.err;
  const std::string elf = dir.file("fw/firmware_balance.elf");
  RunResult right =
      run_program(BORAM_SIMRIG_EXE,
                  {"--firmware", elf, "--plant", kRobot, dir.file("enc360.toml"), "--apparatus",
                   "balance", "--duration", "6", "--trace", dir.file("a.csv")});
  EXPECT_EQ(right.exit_code, 0) << right.out << right.err;
  EXPECT_NE(right.out.find("stayed up for 6.000 s"), std::string::npos) << right.out;
  RunResult wrong =
      run_program(BORAM_SIMRIG_EXE, {"--firmware", elf, "--plant", kRobot, "--apparatus", "balance",
                                     "--duration", "6", "--trace", dir.file("b.csv")});
  EXPECT_EQ(wrong.exit_code, 1) << wrong.out << wrong.err;
  EXPECT_NE(wrong.out.find("fell at"), std::string::npos) << wrong.out;
}

// scripts/build-balance-firmware.sh builds the firmware around a header of
// the user's own: gains designed for a robot with its centre of gravity five
// times higher keep that robot up in simavr, where the committed header's
// let it fall (above). Unusable headers are one error line, exit 1, and
// nothing written.
TEST(BuildBalanceFirmware, TheUsersHeaderReachesTheFirmware) {
  TempDir dir;
  const std::string script = source_path("scripts/build-balance-firmware.sh");
  const std::string filter = source_path("datasets/boram-paper/filter.toml");
  write(dir.file("tall.toml"),
        "format = \"boram-params/1\"\n[body]\ncg_distance_m = 0.3\ninertia_kgm2 = 0.04\n");
  RunResult gains =
      run_boram({"gains", kRobot, filter, dir.file("tall.toml"), "-o", dir.file("tall.h")});
  ASSERT_EQ(gains.exit_code, 0) << gains.err;
  RunResult build = run_program(script, {dir.file("tall.h"), dir.file("fw"), "--scenario"});
  ASSERT_EQ(build.exit_code, 0) << build.err;
  EXPECT_TRUE(std::filesystem::exists(dir.file("fw/firmware_balance.hex")));
  RunResult up =
      run_program(BORAM_SIMRIG_EXE, {"--firmware", dir.file("fw/firmware_balance.elf"), "--plant",
                                     kRobot, dir.file("tall.toml"), "--apparatus", "balance",
                                     "--duration", "6", "--trace", dir.file("trace.csv")});
  EXPECT_EQ(up.exit_code, 0) << up.out << up.err;
  EXPECT_NE(up.out.find("stayed up for 6.000 s"), std::string::npos) << up.out;
  // The other microcontroller builds too, within its budgets.
  RunResult uno = run_program(script, {dir.file("tall.h"), dir.file("uno"), "--mcu", "atmega328p"});
  EXPECT_EQ(uno.exit_code, 0) << uno.err;
  EXPECT_NE(uno.out.find("(atmega328p)"), std::string::npos) << uno.out;
  // Unusable: not a header, another layout, a header that does not compile.
  write(dir.file("not.h"), "int x;\n");
  std::string v2 = read_text(dir.file("tall.h"));
  v2.replace(v2.find("BORAM_GAINS_HEADER_VERSION 4"), 28, "BORAM_GAINS_HEADER_VERSION 3");
  write(dir.file("v2.h"), v2);
  std::string broken = read_text(dir.file("tall.h"));
  broken.replace(broken.find("#define BORAM_K_X "), 18, "#define BORAM_K_X }");
  write(dir.file("broken.h"), broken);
  for (const char* bad : {"not.h", "v2.h", "broken.h", "absent.h"}) {
    RunResult r = run_program(script, {dir.file(bad), dir.file("bad")});
    EXPECT_EQ(r.exit_code, 1) << bad;
    EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << bad << ": " << r.err;
    EXPECT_NE(r.err.find(bad), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir.file("bad/firmware_balance.elf"))) << bad;
  }
  RunResult mcu = run_program(script, {dir.file("tall.h"), dir.file("bad"), "--mcu", "atmega8"});
  EXPECT_EQ(mcu.exit_code, 1);
  RunResult usage = run_program(script, {dir.file("tall.h")});
  EXPECT_EQ(usage.exit_code, 2);
}

TEST(GainsUploadSimrig, TheLoggingFirmwareIsNotTakenForTheBalancingOne) {
  TempDir dir;
  const std::string pty = dir.file("robot");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot, "--pty", pty});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  RunResult r = run_boram({"gains", kRobot, "--upload", "--port", pty});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("not the balancing firmware"), std::string::npos) << r.err;
}
#endif

}  // namespace capture_simrig_test
}  // namespace boram::testing

#endif
