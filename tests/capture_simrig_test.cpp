// End to end: boram-simrig runs the built firmware ELF against a plant of
// known J, tau_f, K and R (the paper's values, datasets/boram-paper/robot.toml);
// boram capture records a drop-weight and a torque-speed experiment over the
// pseudo-terminal; the fits must give the plant's values back (drop-weight
// within 1 %, torque-speed within 2 %), with no frame lost or corrupt. And `boram gains --upload`
// against the balancing firmware on `boram-simrig --apparatus balance`.
#if defined(BORAM_HAVE_SIMULATED_BOARD)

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
#include "core/plant.hpp"
#include "core/servo.hpp"
#include "formats/experiment.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "formats/trace_csv.hpp"
#include "onboard/boram_servo.h"
#include "simrig/elf_device.hpp"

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
  // The good log is never replaced by such a run without a word (issue 30,
  // item 1): refused (exit 2, nothing sent); with --force, replaced, the old
  // log kept byte for byte as drop.csv.~1~ and named by both messages.
  const std::string good = read_text(log);
  RunResult over =
      run_boram({"capture", "--port", pty, "--experiment", exp, "-o", log, "--params", kRobot});
  EXPECT_EQ(over.exit_code, 2) << over.err;
  EXPECT_NE(over.err.find("exists and is a boram log; not replacing it"), std::string::npos)
      << over.err;
  EXPECT_EQ(read_text(log), good);
  RunResult forced = run_boram(
      {"capture", "--port", pty, "--experiment", exp, "-o", log, "--params", kRobot, "--force"});
  EXPECT_EQ(forced.exit_code, 0) << forced.err;
  EXPECT_EQ(read_text(log + ".~1~"), good);
  EXPECT_NE(read_text(log), good);
  EXPECT_NE(forced.err.find("the log that was in " + log + " is kept in " + log + ".~1~"),
            std::string::npos)
      << forced.err;
  EXPECT_NE(
      forced.err.find("this run is kept in " + log + ", the log it replaced in " + log + ".~1~"),
      std::string::npos)
      << forced.err;
  EXPECT_EQ(forced.err.find(log + " is kept\n"), std::string::npos) << forced.err;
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

// The swing test (docs/swing.md): the period of a frictionless pendulum of
// inertia `inertia_kgm2` about its pivot and gravity moment `moment_Nm`
// (M g l), let go from rest `amplitude_rad` from hanging straight down:
// T = 4 sqrt(I / (M g l)) K(k), k = sin(A / 2), with the complete elliptic
// integral K(k) = pi / (2 AGM(1, sqrt(1 - k^2))), exact for any amplitude.
double pendulum_period_s(double inertia_kgm2, double moment_Nm, double amplitude_rad) {
  const double k = std::sin(amplitude_rad / 2);
  double a = 1, b = std::sqrt(1 - k * k);
  for (int i = 0; i < 30 && std::abs(a - b) > 1e-15; ++i) {
    const double mean = (a + b) / 2;
    b = std::sqrt(a * b);
    a = mean;
  }
  return 4 * std::sqrt(inertia_kgm2 / moment_Nm) * kPi / (2 * a);
}

// What a swing log shows: when the encoders first moved, which way, how far
// the first swing went, and the period from the encoder's upward crossings
// of its mean (the same count level each time, so the counts' quantisation
// delays every crossing alike and the differences are exact to a sample).
struct SwingSeen {
  double moved_t_s = -1;        // the first row whose count differs from the first row's
  std::int64_t first_step = 0;  // the count change at that row
  double first_peak = 0;        // the extreme of the first half swing, in counts from the start
  double period_s = 0;          // mean of the first `swings` periods
  int swings = 0;
};

SwingSeen see_swing(const Log& l, int swings) {
  SwingSeen s;
  const std::vector<std::int64_t>& e = l.enc_left;
  std::size_t start = 0;
  while (start < e.size() && e[start] == e.front()) ++start;
  if (start == e.size()) return s;
  s.moved_t_s = l.t_s[start];
  s.first_step = e[start] - e.front();
  double mean = 0;
  for (std::size_t i = start; i < e.size(); ++i) mean += static_cast<double>(e[i]);
  mean /= static_cast<double>(e.size() - start);
  std::vector<double> up;
  for (std::size_t i = start + 1; i < e.size(); ++i) {
    if (static_cast<double>(e[i - 1]) < mean && static_cast<double>(e[i]) >= mean) {
      up.push_back((l.t_s[i - 1] + l.t_s[i]) / 2);
    }
  }
  // The first half swing ends at the first downward crossing after the first peak.
  for (std::size_t i = start; i < e.size(); ++i) {
    const double v = static_cast<double>(e[i] - e.front());
    if (std::abs(v) > std::abs(s.first_peak)) s.first_peak = v;
    if (!up.empty() && l.t_s[i] > up[0] && static_cast<double>(e[i]) < mean) break;
  }
  if (static_cast<int>(up.size()) > swings) {
    s.swings = swings;
    s.period_s = (up[static_cast<std::size_t>(swings)] - up[0]) / swings;
  }
  return s;
}

// The rig's swing apparatus (boram-simrig --apparatus swing) through the
// logging firmware (experiment 5: motors off, every channel logged) and
// boram capture: the paper's robot, plain body, held 0.8 rad from hanging
// straight down and let go 1 s after logging starts. The encoders sit still
// until the release, then the body swings with the large-amplitude period of
// the plant's pendulum (I_axle = I + M l^2 + the drives' 2 (J - m r^2 / 2),
// moment M g l; computed here in closed form, friction ignored) to 2 %, and
// nearer it than the small-angle period (4 % shorter at 0.8 rad); the first
// motion is theta falling towards pi, so the counts rise (enc = -(theta -
// theta_0) cpr / 2 pi) to 2 x 0.8 rad of counts; the gyro reads the body's
// rate falling and the accelerometer the held deflection.
TEST(CaptureSimrig, SwingRunLogsThePendulumFromItsRelease) {
  TempDir dir;
  const std::string pty = dir.file("robot.pty");
  const double deflection = 0.8, release_s = 1.0;
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot, "--pty", pty,
              "--apparatus", "swing", "--deflection-rad", fmt::format("{}", deflection),
              "--release-after-s", fmt::format("{}", release_s), "--fast"});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string exp = write(dir.file("swing.toml"),
                                "format = \"boram-experiment/1\"\nexperiment = \"swing\"\n"
                                "sample_rate_hz = 500\nduration_s = 5\n");
  const std::string log_path = dir.file("swing.csv");
  RunResult cap = run_boram(
      {"capture", "--port", pty, "--experiment", exp, "-o", log_path, "--params", kRobot});
  ASSERT_EQ(cap.exit_code, 0) << cap.err;
  EXPECT_EQ(rig.stop(), 0);
  expect_clean_log(log_path, 2500);
  const Log l = read_log(log_path);
  EXPECT_EQ(l.experiment, "swing");
  EXPECT_EQ(l.meta("added_mass_kg").value_or("?"), "0");
  EXPECT_EQ(l.meta("added_mass_distance_m").value_or("?"), "0");
  ASSERT_EQ(l.encoder_cpr, 128);
  ASSERT_EQ(l.enc_right.size(), l.rows());
  ASSERT_EQ(l.gyro.size(), l.rows());
  for (std::size_t i = 0; i < l.rows(); ++i) {
    ASSERT_EQ(l.enc_left[i], l.enc_right[i]) << "row " << i << ": both wheels are clamped";
    ASSERT_EQ(l.duty_left[i], 0) << "row " << i;
  }
  const double counts_per_rad = l.encoder_cpr / (2 * kPi);

  // Held still until the release (the log's t_s starts one sample after the
  // rig's logging start).
  const SwingSeen s = see_swing(l, 3);
  EXPECT_EQ(l.enc_left.front(), 0);
  EXPECT_GT(s.moved_t_s, release_s - 0.01);
  EXPECT_LT(s.moved_t_s, release_s + 0.05);
  // Before it: the accelerometer says theta = pi + deflection (eq. 21,
  // theta = atan2(ax, -ay), each count read at its middle), the gyro is
  // steady.
  const double zero = 512;  // 2.5 V of the 5 V reference
  std::vector<double> held_gyro;
  for (std::size_t i = 0; i < l.rows() && l.t_s[i] < release_s - 0.05; ++i) {
    const double ax = l.accel_x[i] + 0.5 - zero, ay = l.accel_y[i] + 0.5 - zero;
    double theta = std::atan2(ax, -ay);
    if (theta < 0) theta += 2 * kPi;
    EXPECT_NEAR(theta, kPi + deflection, 0.02) << "row " << i;
    held_gyro.push_back(l.gyro[i]);
  }
  ASSERT_GT(held_gyro.size(), 400u);
  const double gyro_rest = held_gyro.front();
  for (double g : held_gyro) EXPECT_EQ(g, gyro_rest);

  // The first motion: theta decreases towards pi, so enc increases, and the
  // gyro (null + sensitivity theta_dot) falls below its rest reading.
  EXPECT_EQ(s.first_step, 1);
  double gyro_after = 0;
  int n_after = 0;
  for (std::size_t i = 0; i < l.rows(); ++i) {
    if (l.t_s[i] >= s.moved_t_s && l.t_s[i] < s.moved_t_s + 0.1) {
      gyro_after += l.gyro[i];
      ++n_after;
    }
  }
  ASSERT_GT(n_after, 0);
  EXPECT_LT(gyro_after / n_after, gyro_rest - 20);
  // The first swing reaches the other side: theta = pi - deflection, enc =
  // 2 deflection cpr / 2 pi (less the friction's loss, under a count).
  EXPECT_NEAR(s.first_peak, 2 * deflection * counts_per_rad, 1.5);

  // The period, against the plant's pendulum.
  const RobotParams robot = robot_params(ParamSet::load({kRobot}));
  const double inertia = swing_inertia_kgm2(robot);
  const double moment = robot.body_mass_kg * robot.gravity_m_s2 * robot.body_cg_distance_m;
  const double large = pendulum_period_s(inertia, moment, deflection);
  const double small = 2 * kPi * std::sqrt(inertia / moment);
  ASSERT_EQ(s.swings, 3) << "too few swings in the log";
  RecordProperty("swing_period_s", fmt::format("{:.5f}", s.period_s));
  RecordProperty("pendulum_period_s", fmt::format("{:.5f}", large));
  EXPECT_NEAR(s.period_s, large, 0.02 * large) << "small-angle period " << small;
  EXPECT_LT(std::abs(s.period_s - large), std::abs(s.period_s - small));
}

// The rig and `boram capture` read one swing experiment file: a 0.1 kg mass
// 0.12 m from the axle, held 0.6 rad out for hold_s = 0.5 s, none of it a
// flag. The log carries the added mass; the body swings with the period of
// the plain body's pendulum plus the point mass (I_axle + m d^2, M g l +
// m g d: the parallel axes, computed here without core/synth's
// with_added_mass). Refused: a swing flag without the swing apparatus, a
// deflection out of (0, 2.5), a mass without its distance, a file of
// another experiment.
TEST(CaptureSimrig, TheRigTakesItsSwingSetUpFromTheExperimentFile) {
  TempDir dir;
  const std::string pty = dir.file("robot.pty");
  const double mass = 0.1, distance = 0.12, deflection = 0.6, hold = 0.5;
  const std::string exp =
      write(dir.file("swing-mass.toml"),
            fmt::format("format = \"boram-experiment/1\"\nexperiment = \"swing\"\n"
                        "sample_rate_hz = 500\nduration_s = 4\nadded_mass_kg = {}\n"
                        "added_mass_distance_m = {}\ndeflection_rad = {}\nhold_s = {}\n",
                        mass, distance, deflection, hold));
  {
    Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot, "--pty", pty,
                "--apparatus", "swing", "--experiment", exp, "--fast"});
    ASSERT_EQ(rig.first_line(10), "ready " + pty);
    const std::string log_path = dir.file("swing-mass.csv");
    RunResult cap = run_boram(
        {"capture", "--port", pty, "--experiment", exp, "-o", log_path, "--params", kRobot});
    ASSERT_EQ(cap.exit_code, 0) << cap.err;
    EXPECT_EQ(rig.stop(), 0);
    expect_clean_log(log_path, 1900);
    const Log l = read_log(log_path);
    EXPECT_EQ(l.experiment, "swing");
    EXPECT_NEAR(l.meta_number("added_mass_kg").value_or(-1), mass, 1e-12);
    EXPECT_NEAR(l.meta_number("added_mass_distance_m").value_or(-1), distance, 1e-12);
    const SwingSeen s = see_swing(l, 3);
    EXPECT_GT(s.moved_t_s, hold - 0.01);
    EXPECT_LT(s.moved_t_s, hold + 0.05);
    EXPECT_EQ(s.first_step, 1);
    EXPECT_NEAR(s.first_peak, 2 * deflection * l.encoder_cpr / (2 * kPi), 1.5);
    const RobotParams robot = robot_params(ParamSet::load({kRobot}));
    const double g = robot.gravity_m_s2;
    const double inertia = swing_inertia_kgm2(robot) + mass * distance * distance;
    const double moment = (robot.body_mass_kg * robot.body_cg_distance_m + mass * distance) * g;
    const double large = pendulum_period_s(inertia, moment, deflection);
    ASSERT_EQ(s.swings, 3) << "too few swings in the log";
    RecordProperty("swing_mass_period_s", fmt::format("{:.5f}", s.period_s));
    RecordProperty("pendulum_mass_period_s", fmt::format("{:.5f}", large));
    EXPECT_NEAR(s.period_s, large, 0.02 * large);
    // The plain body's period is 5 % longer: the mass was really added.
    const double plain = pendulum_period_s(
        swing_inertia_kgm2(robot), robot.body_mass_kg * robot.body_cg_distance_m * g, deflection);
    EXPECT_LT(std::abs(s.period_s - large), std::abs(s.period_s - plain));
  }
  auto simrig = [&](std::vector<std::string> more) {
    std::vector<std::string> args = {"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot,
                                     "--pty",      dir.file("x.pty")};
    args.insert(args.end(), more.begin(), more.end());
    return run_program(BORAM_SIMRIG_EXE, args);
  };
  auto one_error_line = [](const RunResult& r, int code, const std::string& start) {
    EXPECT_EQ(r.exit_code, code) << r.err;
    EXPECT_EQ(r.err.rfind("error: " + start, 0), 0u) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  };
  // Usage errors (exit 2), as the rig's other flags.
  for (const char* flag : {"--deflection-rad", "--added-mass-kg", "--added-mass-distance-m"}) {
    one_error_line(simrig({"--apparatus", "drop-weight", flag, "0.5"}), 2, flag);
  }
  for (const char* bad : {"0", "2.5", "-0.1", "nan"}) {
    one_error_line(simrig({"--apparatus", "swing", "--deflection-rad", bad}), 2,
                   "--deflection-rad");
  }
  one_error_line(simrig({"--apparatus", "free", "--experiment", exp}), 2, "--experiment");
  // The set-up itself (exit 1): a mass without its distance, from the flags
  // or a flag over the file; a file of another experiment.
  one_error_line(simrig({"--apparatus", "swing", "--added-mass-kg", "0.1"}), 1,
                 "added mass 0.1 kg");
  one_error_line(simrig({"--apparatus", "swing", "--experiment", exp, "--added-mass-kg", "0"}), 1,
                 "added mass 0 kg at 0.12 m");
  const std::string imu = write(dir.file("imu.toml"),
                                "format = \"boram-experiment/1\"\nexperiment = \"imu\"\n"
                                "sample_rate_hz = 500\nduration_s = 1\n");
  one_error_line(simrig({"--apparatus", "swing", "--experiment", imu}), 1,
                 imu + ": experiment = 'imu', not swing");
  one_error_line(simrig({"--apparatus", "drop-weight", "--experiment", exp}), 1,
                 exp + ": experiment = 'swing', not drop-weight");
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.pty")));
}

// The swing test end to end (docs/swing.md): the bundled pair of swing
// experiments, the plain body (experiments/swing.toml) and the body with a
// 0.1 kg mass 0.1 m out (experiments/swing-added.toml), each run through
// boram-simrig --apparatus swing (the set-up from the same file: 0.6 rad
// deflection, held 1 s, 15 s logged) with the logging firmware and boram
// capture; then boram fit swing of both logs with the rig's plant file. Two
// set-ups identify I and l together (the file's body.cg_distance_m is not
// used), and they must be the plant's: I within 3 %, l within 2 %, and each
// within 4 of its own standard deviation. The same with the MPU-6050 build
// (its signed GYRO_ZOUT, theta_dot = -gyro_z at the log's scale).
void swing_pair_fit_gives_the_plants_body(const std::string& elf, const std::string& imu) {
  TempDir dir;
  std::vector<std::string> logs;
  for (const char* name : {"swing", "swing-added"}) {
    const std::string exp = std::string(BORAM_SOURCE_DIR) + "/experiments/" + name + ".toml";
    const std::string pty = dir.file(std::string(name) + ".pty");
    Simrig rig({"--firmware", elf, "--plant", kRobot, "--pty", pty, "--apparatus", "swing",
                "--experiment", exp, "--fast"});
    ASSERT_EQ(rig.first_line(10), "ready " + pty);
    const std::string log_path = dir.file(std::string(name) + ".csv");
    RunResult cap = run_boram(
        {"capture", "--port", pty, "--experiment", exp, "-o", log_path, "--params", kRobot});
    ASSERT_EQ(cap.exit_code, 0) << cap.err;
    EXPECT_EQ(rig.stop(), 0);
    expect_clean_log(log_path, 7500);
    EXPECT_EQ(read_log(log_path).meta("imu").value_or("?"), imu);
    logs.push_back(log_path);
  }
  RunResult fit = run_boram({"fit", "swing", logs[0], logs[1], "--params", kRobot, "--json"});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  const auto j = nlohmann::json::parse(fit.out);
  ASSERT_EQ(j["runs"].size(), 2u) << fit.out;
  EXPECT_EQ(j["runs"][1]["added_mass_kg"], 0.1);
  EXPECT_EQ(j["runs"][1]["added_mass_distance_m"], 0.1);
  EXPECT_TRUE(j["cg_identified"].get<bool>()) << fit.out;
  EXPECT_TRUE(j["converged"].get<bool>()) << fit.out;
  const toml::table plant = toml::parse_file(kRobot);
  const double inertia = plant["body"]["inertia_kgm2"].value<double>().value();
  const double cg = plant["body"]["cg_distance_m"].value<double>().value();
  const double I = j["inertia_kgm2"].get<double>(), I_sd = j["inertia_kgm2_stddev"].get<double>();
  const double l = j["cg_distance_m"].get<double>(), l_sd = j["cg_distance_m_stddev"].get<double>();
  ::testing::Test::RecordProperty("inertia_error",
                                  fmt::format("{:+.3f} %", 100 * (I / inertia - 1)));
  ::testing::Test::RecordProperty("inertia_error_sigmas",
                                  fmt::format("{:+.2f}", (I - inertia) / I_sd));
  ::testing::Test::RecordProperty("cg_distance_error",
                                  fmt::format("{:+.3f} %", 100 * (l / cg - 1)));
  ::testing::Test::RecordProperty("cg_distance_error_sigmas",
                                  fmt::format("{:+.2f}", (l - cg) / l_sd));
  EXPECT_NEAR(I, inertia, 0.03 * inertia) << fit.out;
  EXPECT_NEAR(l, cg, 0.02 * cg) << fit.out;
  ASSERT_GT(I_sd, 0) << fit.out;
  ASSERT_GT(l_sd, 0) << fit.out;
  EXPECT_LT(std::abs(I - inertia), 4 * I_sd) << fit.out;
  EXPECT_LT(std::abs(l - cg), 4 * l_sd) << fit.out;
}

TEST(CaptureSimrig, SwingPairFitGivesThePlantsBody) {
  swing_pair_fit_gives_the_plants_body(BORAM_FIRMWARE_LOGGER_ELF, "adxl203+adxrs300");
}

TEST(CaptureSimrig, SwingPairFitWithTheMpu6050GivesThePlantsBody) {
  swing_pair_fit_gives_the_plants_body(BORAM_FIRMWARE_LOGGER_MPU6050_ELF, "mpu6050");
}

// The servo check end to end (docs/servo.md): each bundled servo experiment
// (the paper's P = 2 and its sisotool design) run by the logging firmware in
// simavr on the simulated hardware (sim-hardware.toml: the L293D with its
// drop, friction, 128 counts), captured by boram capture; the log's duties
// are the firmware's loop (onboard/boram_servo.c) on the log's own counts, and
// boram servo --compare with the hardware's own files predicts each wheel's
// step within an encoder count RMS, with no warning. (Where friction stops
// the wheel can move by a count with the loop's timing: the firmware drives
// its duty up to 0.37 ms after it samples, the model at once. On the sisotool
// run that count costs the fit 10 %.)
TEST(CaptureSimrig, ServoRunIsTheFirmwaresLoopAndTheHardwareModelPredictsIt) {
  TempDir dir;
  const std::string hardware =
      std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/sim-hardware.toml";
  for (const char* name : {"servo-p2", "servo-sisotool"}) {
    const std::string exp = std::string(BORAM_SOURCE_DIR) + "/experiments/" + name + ".toml";
    const std::string pty = dir.file(std::string(name) + ".pty");
    Simrig rig(
        {"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", hardware, "--pty", pty, "--fast"});
    ASSERT_EQ(rig.first_line(10), "ready " + pty);
    const std::string log_path = dir.file(std::string(name) + ".csv");
    RunResult cap = run_boram(
        {"capture", "--port", pty, "--experiment", exp, "-o", log_path, "--params", kRobot});
    ASSERT_EQ(cap.exit_code, 0) << cap.err;
    EXPECT_EQ(rig.stop(), 0);
    const ExperimentSpec spec = read_experiment(exp).spec;
    expect_clean_log(log_path, static_cast<std::size_t>(spec.duration_s * spec.sample_rate_hz));
    const Log log = read_log(log_path);
    EXPECT_EQ(parse_controller(log.meta("controller").value_or("?")).gain, spec.controller.gain);
    // The duties are the shared loop replayed on the logged counts.
    const bp_servo fw = firmware_servo(spec.controller, spec.step_rad, 9, 128);
    bs_loop loops[2];
    bs_loop_reset(&loops[0]);
    bs_loop_reset(&loops[1]);
    for (std::size_t k = 0; k < log.rows(); ++k) {
      const std::int64_t counts[2] = {log.enc_left[k], log.enc_right[k]};
      const double duties[2] = {log.duty_left[k], log.duty_right[k]};
      for (int w = 0; w < 2; ++w) {
        const int want = bs_loop_step(&loops[w], &fw, static_cast<std::int16_t>(counts[w]));
        ASSERT_NEAR(duties[w] * 255, want, 1e-3) << name << " row " << k << " wheel " << w;
      }
    }
    RunResult cmp = run_boram({"servo", hardware, "--compare", log_path, "--json"});
    ASSERT_EQ(cmp.exit_code, 0) << cmp.err;
    const auto j = nlohmann::json::parse(cmp.out);
    for (const auto& w : j["wheels"]) {
      RecordProperty(std::string(name) + "_" + w["wheel"].get<std::string>() + "_fit_percent",
                     fmt::format("{:.2f}", w["fit_percent"].get<double>()));
      EXPECT_GE(w["fit_percent"].get<double>(), 85) << name << " " << w;
      EXPECT_LE(w["rms_error_rad"].get<double>(), 2 * kPi / 128) << name << " " << w;
    }
    EXPECT_TRUE(j["warnings"].empty()) << name << " " << j["warnings"];
  }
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

// A second capture on a port the first still records on (issue 30, item
// 6): refused at once, exit 1, saying that the port is in use and by which
// process (the first capture, by its pid and command line), not blamed on
// the boot loader or the baud rate; the first run goes on and ends well.
TEST(CaptureSimrig, ASecondCaptureOnABusyPortNamesTheOneThatHoldsIt) {
  TempDir dir;
  const std::string pty = dir.file("robot.pty");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot, "--pty", pty});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string exp = write(dir.file("free.toml"),
                                "format = \"boram-experiment/1\"\nexperiment = \"free\"\n"
                                "sample_rate_hz = 500\nduration_s = 60\n");
  const std::string first_log = dir.file("first.csv");
  Simrig first({"capture", "--port", pty, "--experiment", exp, "-o", first_log, "--supply-v", "9",
                "--encoder-cpr", "128"},
               BORAM_EXE, dir.file("first.err"));
  // Until the first capture writes rows (it holds the port from its open).
  const auto t0 = std::chrono::steady_clock::now();
  while (read_text(first_log).find("\n0.") == std::string::npos &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(10)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const auto t1 = std::chrono::steady_clock::now();
  RunResult second = run_boram({"capture", "--port", pty, "--experiment", exp, "-o",
                                dir.file("second.csv"), "--supply-v", "9", "--encoder-cpr", "128"});
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  EXPECT_EQ(second.exit_code, 1) << second.err;
  EXPECT_EQ(second.err.rfind("error: " + pty + ": the port is in use by another program: pid " +
                                 std::to_string(first.pid()) + " (" + BORAM_EXE +
                                 " capture --port " + pty,
                             0),
            0u)
      << second.err;
  EXPECT_EQ(second.err.find("boot loader"), std::string::npos) << second.err;
  EXPECT_LT(took, 2.0);  // at once, not after a handshake's 3 s
  EXPECT_FALSE(std::filesystem::exists(dir.file("second.csv")));
  EXPECT_EQ(first.stop(SIGINT), 0) << read_text(dir.file("first.err"));
  const Log l = read_log(first_log);
  EXPECT_EQ(l.meta("end").value_or("?"), "interrupted");
  EXPECT_EQ(l.meta("frames_lost").value_or("?"), "0");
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

// A board that resets when its port is opened (boram-simrig --reset-on-open:
// the firmware restarts and its boot loader swallows what arrives for that
// long): capture's repeated HELLO reaches the sketch once it runs, within the
// 3 s handshake for a 1.5 s boot loader, and a second capture resets it
// again. A boot loader longer than the handshake is refused with a message
// that names it first, and --handshake-timeout reaches past it.
TEST(CaptureSimrig, ABoardThatResetsWhenThePortOpensIsWaitedFor) {
  TempDir dir;
  const std::string exp = write(dir.file("free.toml"),
                                "format = \"boram-experiment/1\"\nexperiment = \"free\"\n"
                                "sample_rate_hz = 200\nduration_s = 1\n");
  for (const char* boot_s : {"1.5", "4"}) {
    const std::string pty = dir.file(std::string("reset-") + boot_s + ".pty");
    const std::string err = dir.file(std::string("rig-") + boot_s + ".err");
    Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot, "--pty", pty,
                "--reset-on-open", boot_s},
               BORAM_SIMRIG_EXE, err);
    ASSERT_EQ(rig.first_line(10), "ready " + pty);
    const std::string log = dir.file(std::string("free-") + boot_s + ".csv");
    RunResult first =
        run_boram({"capture", "--port", pty, "--experiment", exp, "-o", log, "--params", kRobot});
    if (std::string(boot_s) == "1.5") {
      ASSERT_EQ(first.exit_code, 0) << first.err;
      expect_clean_log(log, 200);
      RunResult again = run_boram({"capture", "--port", pty, "--experiment", exp, "-o", log,
                                   "--params", kRobot, "--force"});
      ASSERT_EQ(again.exit_code, 0) << again.err;
      expect_clean_log(log, 200);
      EXPECT_EQ(rig.stop(), 0);
      EXPECT_NE(read_text(err).find("(2 on the host's opening the port)"), std::string::npos)
          << read_text(err);
    } else {
      EXPECT_EQ(first.exit_code, 1);
      EXPECT_NE(first.err.find("did not answer within 3 s; likely: the board is still in its boot "
                               "loader"),
                std::string::npos)
          << first.err;
      RunResult patient = run_boram({"capture", "--port", pty, "--experiment", exp, "-o", log,
                                     "--params", kRobot, "--handshake-timeout", "6"});
      EXPECT_EQ(patient.exit_code, 0) << patient.err;
    }
  }
}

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

// gains --upload to a balancing firmware on a board that resets when the
// port opens: HELLO is repeated until the sketch runs after its 1.5 s boot
// loader, and the gains are stored.
TEST(GainsUploadSimrig, ABoardThatResetsWhenThePortOpensIsWaitedFor) {
  TempDir dir;
  const std::string pty = dir.file("uno");
  const std::string err = dir.file("rig.err");
  Simrig rig({"--firmware", BORAM_FIRMWARE_BALANCE_ELF, "--plant", kRobot, "--apparatus", "balance",
              "--pty", pty, "--reset-on-open", "1.5"},
             BORAM_SIMRIG_EXE, err);
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string filter = std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/filter.toml";
  RunResult ok = run_boram({"gains", kRobot, filter, "--upload", "--port", pty});
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_NE(ok.err.find("stored the gains"), std::string::npos) << ok.err;
  EXPECT_EQ(rig.stop(), 0);
  EXPECT_NE(read_text(err).find("(1 on the host's opening the port)"), std::string::npos)
      << read_text(err);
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
  const std::regex tilt(R"(tilt knock \(in 0\.05 s\) +([0-9.]+) rad \(falls at ([0-9.]+)\))");
  ASSERT_TRUE(std::regex_search(e.out, m, tilt)) << e.out;
  const double up = std::stod(m[1]), down = std::stod(m[2]);
  EXPECT_GT(up, 0.05);
  EXPECT_LE(down, 1.2 * up * 1.001);
  EXPECT_NE(e.out.find("centre-of-gravity shift"), std::string::npos) << e.out;
  EXPECT_NE(e.out.find("push (0.2 s body-rate pulse)"), std::string::npos) << e.out;
  // Why its CG shift and the scenario's can disagree (issue 30, item 9;
  // tests/envelope_timing_test.cpp runs the two moments).
  EXPECT_NE(e.out.find("note: each disturbance comes 1 s into the firmware's control loop, 0.5 s "
                       "after it arms"),
            std::string::npos)
      << e.out;
  EXPECT_NE(e.out.find("the section 10 scenario's centre-of-gravity shift comes at 5 s"),
            std::string::npos)
      << e.out;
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
  // A robot twice as tall as the header's gains were designed for falls, and
  // the trace is still written (motors wired the other way round:
  // BuildBalanceFirmware.TheImusScaleAndTheMotorsPolarityComeFromTheHeader).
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

// The IMU's sensitivities and zeros and the motors' polarity reach the
// firmware through the header too. A robot with an ADXL335-like
// accelerometer (0.3 V/g at 1.5 V, where the paper's ADXL203 has 1 V/g at
// 2.5 V), an ADXRS150-like gyro (12.5 mV/(deg/s), 2.5 times the ADXRS300's)
// and its left motor wired the other way round stands on a firmware built
// from a header that says so, and falls on the committed header's (the
// paper's sensors and wiring). The accelerometers' zero and scale set the
// tilt the loop holds, so they alone make the paper's header fall; the gyro's
// scale alone does not (a 2.5 times larger rate gain), nor would a null
// offset, which the filter's bias state takes up.
TEST(BuildBalanceFirmware, TheImusScaleAndTheMotorsPolarityComeFromTheHeader) {
  TempDir dir;
  const std::string filter = source_path("datasets/boram-paper/filter.toml");
  const std::string sensors =
      "accel_sensitivity_V_per_g = 0.3\naccel_zero_V = 1.5\ngyro_sensitivity_V_per_deg_s = "
      "0.0125\n";
  write(dir.file("plant.toml"),
        "format = \"boram-params/1\"\n[simulation]\n" + sensors + "motor_left_polarity = -1\n");
  write(dir.file("sensors.toml"),
        "format = \"boram-params/1\"\n[sensors]\n" + sensors + "motor_left_polarity = -1\n");
  RunResult gains =
      run_boram({"gains", kRobot, filter, dir.file("sensors.toml"), "-o", dir.file("g.h")});
  ASSERT_EQ(gains.exit_code, 0) << gains.err;
  RunResult build = run_program(source_path("scripts/build-balance-firmware.sh"),
                                {dir.file("g.h"), dir.file("fw"), "--scenario"});
  ASSERT_EQ(build.exit_code, 0) << build.err;
  auto run = [&](const std::string& elf, const std::vector<std::string>& plant) {
    std::vector<std::string> args = {"--firmware", elf, "--plant", kRobot};
    args.insert(args.end(), plant.begin(), plant.end());
    for (const char* a : {"--apparatus", "balance", "--duration", "6", "--trace"})
      args.push_back(a);
    args.push_back(dir.file("t.csv"));
    return run_program(BORAM_SIMRIG_EXE, args);
  };
  const std::string own = dir.file("fw/firmware_balance.elf");
  RunResult up = run(own, {dir.file("plant.toml")});
  EXPECT_EQ(up.exit_code, 0) << up.out << up.err;
  EXPECT_NE(up.out.find("stayed up for 6.000 s"), std::string::npos) << up.out;
  EXPECT_EQ(run(BORAM_FIRMWARE_BALANCE_SCENARIO_ELF, {dir.file("plant.toml")}).exit_code, 1);
  // The accelerometers alone...
  write(dir.file("accel-only.toml"),
        "format = \"boram-params/1\"\n[simulation]\naccel_sensitivity_V_per_g = 0.3\n"
        "accel_zero_V = 1.5\n");
  EXPECT_EQ(run(BORAM_FIRMWARE_BALANCE_SCENARIO_ELF, {dir.file("accel-only.toml")}).exit_code, 1);
  // ...and the left motor alone, against the header that has the paper's
  // sensors but says the motor is reversed.
  write(dir.file("wiring.toml"),
        "format = \"boram-params/1\"\n[sensors]\nmotor_left_polarity = -1\n");
  ASSERT_EQ(run_boram({"gains", kRobot, filter, dir.file("wiring.toml"), "-o", dir.file("w.h")})
                .exit_code,
            0);
  ASSERT_EQ(run_program(source_path("scripts/build-balance-firmware.sh"),
                        {dir.file("w.h"), dir.file("fw-w"), "--scenario"})
                .exit_code,
            0);
  write(dir.file("reversed.toml"),
        "format = \"boram-params/1\"\n[simulation]\nmotor_left_polarity = -1\n");
  const std::string wiring = dir.file("fw-w/firmware_balance.elf");
  EXPECT_EQ(run(wiring, {dir.file("reversed.toml")}).exit_code, 0);
  EXPECT_EQ(run(wiring, {}).exit_code, 1);
  EXPECT_EQ(run(BORAM_FIRMWARE_BALANCE_SCENARIO_ELF, {dir.file("reversed.toml")}).exit_code, 1);
}

// Integral action (`boram gains --lqi`) in the compiled firmware: after a
// persistent 0.1 rad centre-of-gravity shift the paper's loop stands still
// with the body leaning back and the wheels about K_theta 0.1 / K_x = 0.70 m
// away; the integrator brings them back. Both firmwares from their reset,
// built without the reference step (x_ref = 0).
TEST(BuildBalanceFirmware, IntegralActionRemovesTheStandingOffsetOfACgShift) {
  TempDir dir;
  const std::string filter = source_path("datasets/boram-paper/filter.toml");
  RunResult gains = run_boram({"gains", kRobot, filter, "--lqi", "-o", dir.file("lqi.h")});
  ASSERT_EQ(gains.exit_code, 0) << gains.err;
  const std::string header = read_text(dir.file("lqi.h"));
  EXPECT_EQ(header.find("#define BORAM_K_X_INTEGRAL 0.0f"), std::string::npos) << header;
  RunResult build = run_program(source_path("scripts/build-balance-firmware.sh"),
                                {dir.file("lqi.h"), dir.file("fw")});
  ASSERT_EQ(build.exit_code, 0) << build.err;
  write(dir.file("cg.toml"),
        "format = \"boram-scenario/1\"\nduration_s = 16\nx_step_m = 0\nimpulse_rad_s = 0\n"
        "theta_step_rad = 0.1\ntheta_step_kind = \"cg\"\ntheta_step_time_s = 2\n");
  auto final_x = [&](const std::string& elf, const std::string& trace) {
    RunResult r = run_program(BORAM_SIMRIG_EXE,
                              {"--firmware", elf, "--plant", kRobot, "--apparatus", "balance",
                               "--scenario", dir.file("cg.toml"), "--trace", trace});
    EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
    const std::vector<TraceRow> rows = read_closed_loop_trace(trace);
    return rows.empty() ? NAN : rows.back().x_m;
  };
  const double plain = final_x(BORAM_FIRMWARE_BALANCE_ELF, dir.file("plain.csv"));
  const double lqi = final_x(dir.file("fw/firmware_balance.elf"), dir.file("lqi.csv"));
  RecordProperty("final_x_plain_m", fmt::format("{:.4f}", plain));
  RecordProperty("final_x_lqi_m", fmt::format("{:.4f}", lqi));
  EXPECT_GT(plain, 0.5);
  EXPECT_LT(std::abs(lqi), 0.1);  // 0.042 m measured (the integrator hunts against friction)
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
  // Unusable: not a header, older layouts (3, and 4: before the integrator),
  // a header that does not compile.
  write(dir.file("not.h"), "int x;\n");
  std::string v2 = read_text(dir.file("tall.h"));
  v2.replace(v2.find("BORAM_GAINS_HEADER_VERSION 5"), 28, "BORAM_GAINS_HEADER_VERSION 3");
  write(dir.file("v2.h"), v2);
  std::string v4 = read_text(dir.file("tall.h"));
  v4.replace(v4.find("BORAM_GAINS_HEADER_VERSION 5"), 28, "BORAM_GAINS_HEADER_VERSION 4");
  write(dir.file("v4.h"), v4);
  std::string broken = read_text(dir.file("tall.h"));
  broken.replace(broken.find("#define BORAM_K_X "), 18, "#define BORAM_K_X }");
  write(dir.file("broken.h"), broken);
  for (const char* bad : {"not.h", "v2.h", "v4.h", "broken.h", "absent.h"}) {
    RunResult r = run_program(script, {dir.file(bad), dir.file("bad")});
    EXPECT_EQ(r.exit_code, 1) << bad;
    EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << bad << ": " << r.err;
    EXPECT_NE(r.err.find(bad), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir.file("bad/firmware_balance.elf"))) << bad;
  }
  RunResult mcu = run_program(script, {dir.file("tall.h"), dir.file("bad"), "--mcu", "atmega8"});
  EXPECT_EQ(mcu.exit_code, 1);
  // An MPU-6050 build: the rig finds its sensor section, and the firmware
  // balances on it; an unknown IMU is one error line naming the flag.
  RunResult mpu = run_program(script, {dir.file("tall.h"), dir.file("mpu"), "--scenario", "--mcu",
                                       "atmega328p", "--imu", "mpu6050"});
  ASSERT_EQ(mpu.exit_code, 0) << mpu.err;
  EXPECT_EQ(simrig::read_elf_imu(dir.file("mpu/firmware_balance.elf")), "mpu6050");
  EXPECT_EQ(simrig::read_elf_imu(dir.file("fw/firmware_balance.elf")), "");
  RunResult mpu_up =
      run_program(BORAM_SIMRIG_EXE, {"--firmware", dir.file("mpu/firmware_balance.elf"), "--plant",
                                     kRobot, dir.file("tall.toml"), "--apparatus", "balance",
                                     "--duration", "6", "--trace", dir.file("mpu-trace.csv")});
  EXPECT_EQ(mpu_up.exit_code, 0) << mpu_up.out << mpu_up.err;
  EXPECT_NE(mpu_up.out.find("stayed up for 6.000 s"), std::string::npos) << mpu_up.out;
  RunResult imu = run_program(script, {dir.file("tall.h"), dir.file("bad"), "--imu", "bno055"});
  EXPECT_EQ(imu.exit_code, 1);
  EXPECT_EQ(imu.err, "error: --imu bno055: unknown IMU (analog or mpu6050)\n") << imu.err;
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

}  // namespace capture_simrig_test
}  // namespace boram::testing

#endif
