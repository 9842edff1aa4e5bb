// `boram kalman` end to end on a synthetic IMU log whose truth is known: a
// body tilted 0.05 rad at rest, swung, then at rest again, read through the
// data sheets' sensor scales and a floor-quantising 10-bit ADC, with a known
// gyro offset and known white noise on all three channels. The measured bias
// and noise must be those, the stillest stretch must lie in a still part,
// the written parameter file must reach the gains header, and bad input must
// fail with one error line.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>

#include "cli_runner.hpp"
#include "core/constants.hpp"
#include "core/imu_kalman.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"

namespace boram {
namespace kalman_cli_test {

using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

constexpr double kLsbV = 5.0 / 1024;

struct Truth {
  double dt_s = 0.002;
  double tilt_rad = 0.05;
  double gyro_bias_rad_s = 2.0 * kPi / 180;
  double gyro_noise_V = 0.003;   // 0.6 deg/s
  double accel_noise_V = 0.005;  // 5 mg
  double still1_s = 6, swing_s = 10, still2_s = 14;
  double swing_rad = 0.3, swing_hz = 0.8;
  double imu_height_m = 0.06;  // the swing's tangential acceleration reaches the IMU
  unsigned seed = 42;
};

// The sensors as the data sheets describe them, independent of
// src/onboard/boram_kalman.c: volts = 2.5 + sensitivity * quantity + noise,
// counts = floor(volts / 5 V * 1024).
Log synthetic_imu_log(const Truth& t, bool still_parts = true) {
  std::mt19937 rng(t.seed);
  std::normal_distribution<double> n01(0, 1);
  auto adc = [](double volts) { return std::clamp(std::floor(volts / 5.0 * 1024), 0.0, 1023.0); };
  Log log;
  log.path = "<synthetic>";
  log.experiment = "imu";
  log.encoder_cpr = 128;
  log.metadata = {{"format", "boram-log/1"},
                  {"experiment", "imu"},
                  {"encoder_cpr", "128"},
                  {"sample_period_s", fmt::format("{}", t.dt_s)}};
  const double total = t.still1_s + t.swing_s + t.still2_s;
  const auto n = static_cast<std::size_t>(total / t.dt_s);
  const double w = 2 * kPi * t.swing_hz;
  for (std::size_t k = 0; k < n; ++k) {
    const double time = static_cast<double>(k) * t.dt_s;
    double theta = t.tilt_rad, theta_dot = 0, theta_ddot = 0;
    const double s = time - t.still1_s;
    if (!still_parts || (s > 0 && s < t.swing_s)) {
      // A whole number of periods, so the swing starts and ends at rest angle.
      theta += t.swing_rad * std::sin(w * s);
      theta_dot = t.swing_rad * w * std::cos(w * s);
      theta_ddot = -t.swing_rad * w * w * std::sin(w * s);
    }
    const double g = 9.81;
    // Specific force in the IMU's axes (eq. 21's orientation: at rest
    // ax = sin(theta), ay = -cos(theta), in g) of a point at imu_height on a
    // body swinging about a fixed axle: gravity plus its tangential and
    // centripetal accelerations.
    const double ax = std::sin(theta) - t.imu_height_m * theta_ddot / g;
    const double ay = -std::cos(theta) + t.imu_height_m * theta_dot * theta_dot / g;
    log.t_s.push_back(time);
    log.seq.push_back(static_cast<std::int64_t>(k % 256));
    log.enc_left.push_back(0);
    log.enc_right.push_back(0);
    log.accel_x.push_back(adc(2.5 + 1.0 * ax + t.accel_noise_V * n01(rng)));
    log.accel_y.push_back(adc(2.5 + 1.0 * ay + t.accel_noise_V * n01(rng)));
    log.gyro.push_back(
        adc(2.5 + 0.005 * 180 / kPi * (theta_dot + t.gyro_bias_rad_s) + t.gyro_noise_V * n01(rng)));
  }
  return log;
}

// One line on stderr, starting "error: " and containing `part`.
void expect_one_error_line(const testing::RunResult& r, const std::string& part) {
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find(part), std::string::npos) << part << " in: " << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
}

TEST(KalmanCli, MeasuresTheKnownBiasAndNoiseOnAStillStretch) {
  TempDir dir;
  const Truth truth;
  const std::string log = dir.file("imu.csv");
  write_log(log, synthetic_imu_log(truth));
  auto r = run_boram({"kalman", log, "--json", "-o", dir.file("trace.csv")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_NEAR(j["sample_period_s"].get<double>(), truth.dt_s, 1e-12);
  const auto& st = j["still"];
  // In a still part: before the swing or after it.
  const double t0 = st["t_start_s"], t1 = st["t_end_s"];
  EXPECT_TRUE(t1 <= truth.still1_s || t0 >= truth.still1_s + truth.swing_s) << t0 << " " << t1;
  EXPECT_NEAR(t1 - t0, 2.0, 0.01);
  EXPECT_TRUE(st["is_still"].get<bool>());
  // The floor quantiser reads half a count low on average (the noise dithers
  // it), in rad/s: 0.5 * 4.88 mV / 5 mV/(deg/s).
  const double gyro_lsb = kLsbV / 0.005 * kPi / 180;
  const double bias = truth.gyro_bias_rad_s - 0.5 * gyro_lsb;
  EXPECT_NEAR(st["gyro_bias_rad_s"].get<double>(), bias,
              4 * st["gyro_bias_stddev_rad_s"].get<double>());
  // Noise: the sensor's and the quantiser's (one count / sqrt 12) add.
  const double gyro_noise =
      std::hypot(truth.gyro_noise_V, kLsbV / std::sqrt(12.0)) / 0.005 * kPi / 180;
  EXPECT_NEAR(st["gyro_noise_rad_s"].get<double>(), gyro_noise, 0.1 * gyro_noise);
  // Near upright the angle moves with ax: one volt per g, one g per radian.
  const double angle_noise =
      std::hypot(truth.accel_noise_V, kLsbV / std::sqrt(12.0)) * std::cos(truth.tilt_rad);
  EXPECT_NEAR(st["accel_angle_noise_rad"].get<double>(), angle_noise, 0.1 * angle_noise);
  EXPECT_NEAR(st["accel_angle_mean_rad"].get<double>(), truth.tilt_rad, 0.005);

  // The suggestion: Q_angle is the gyro noise's angle random walk, R at
  // least the accelerometer's rest variance and here more (the swing's
  // tangential acceleration reaches the accelerometer).
  const auto& sug = j["suggested"];
  EXPECT_NEAR(sug["q_angle_rad2_per_s"].get<double>(), gyro_noise * gyro_noise * truth.dt_s,
              0.2 * gyro_noise * gyro_noise * truth.dt_s);
  EXPECT_GE(sug["r_angle_rad2"].get<double>(), angle_noise * angle_noise * 0.8);
  EXPECT_GT(sug["r_motion_rad2"].get<double>(), sug["r_still_rad2"].get<double>());
  EXPECT_EQ(sug["reasoning"].size(), 3u);
  // The suggested filter follows the bias within the default 10 s.
  EXPECT_LE(sug["steady_state"]["time_constants_s"][1].get<double>(), 10.0 * 1.001);

  // The filter ends at the rest tilt with the bias found, where the raw
  // integrated gyro has drifted by bias * 30 s.
  const auto& s = j["summary"];
  EXPECT_NEAR(s["final_kalman_angle_rad"].get<double>(), truth.tilt_rad, 0.02);
  EXPECT_NEAR(s["final_bias_rad_s"].get<double>(), bias, 0.01);
  EXPECT_NEAR(s["gyro_drift_rad"].get<double>(), bias * 30, 0.1);

  // The trace: one row per sample and the stretch marked.
  const std::string trace = read_text(dir.file("trace.csv"));
  EXPECT_EQ(trace.rfind("t_s,accel_angle_rad,gyro_rate_rad_s,gyro_angle_rad,kalman_angle_rad,", 0),
            0u);
  EXPECT_EQ(static_cast<std::size_t>(std::count(trace.begin(), trace.end(), '\n')),
            j["samples"].get<std::size_t>() + 1);
}

TEST(KalmanCli, WrittenTuningReachesTheGainsHeader) {
  TempDir dir;
  const std::string log = dir.file("imu.csv"), params = dir.file("identified.toml");
  write_log(log, synthetic_imu_log(Truth{}));
  // An existing identified file keeps its other values.
  write_text(params,
             "format = \"boram-params/1\"\n[motor]\ninertia_kgm2 = 0.0006\n"
             "[kalman]\nr_angle_rad2 = 99.0\n[provenance.drop_weight]\nlog = \"dw.csv\"\n");
  auto r = run_boram({"kalman", log, "--write-params", params, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ParamSet p = ParamSet::load({params});
  EXPECT_TRUE(p.warnings().empty());
  EXPECT_EQ(p.number("motor.inertia_kgm2"), 0.0006);
  const auto& sug = j["suggested"];
  EXPECT_EQ(p.number("kalman.q_angle_rad2_per_s"), sug["q_angle_rad2_per_s"].get<double>());
  EXPECT_EQ(p.number("kalman.q_gyro_rad2_per_s3"), sug["q_gyro_rad2_per_s3"].get<double>());
  // A still log's R_angle (the accelerometer's noise alone) is below what
  // the balancing loop holds with: it is kept as provenance, not written
  // where gains takes it, and the file's own value stays.
  ASSERT_LT(sug["r_angle_rad2"].get<double>(), kBalancingMinRAngle_rad2);
  EXPECT_EQ(p.number("kalman.r_angle_rad2"), 99.0);
  EXPECT_EQ(p.number("provenance.kalman.suggested_r_angle_rad2"),
            sug["r_angle_rad2"].get<double>());
  EXPECT_NE(r.err.find(params + " gets no kalman.r_angle_rad2"), std::string::npos) << r.err;
  EXPECT_EQ(p.number("kalman.gyro_bias_rad_s"), j["still"]["gyro_bias_rad_s"].get<double>());
  EXPECT_EQ(p.optional_string("provenance.kalman.log"), "imu.csv");
  EXPECT_EQ(p.optional_string("provenance.drop_weight.log"), "dw.csv");

  // Replaying with the written file uses its tuning.
  auto again = run_boram({"kalman", log, "--params", params, "--json"});
  ASSERT_EQ(again.exit_code, 0) << again.err;
  const nlohmann::json replayed = nlohmann::json::parse(again.out)["tuning"];
  for (const char* key : {"q_angle_rad2_per_s", "q_gyro_rad2_per_s3"}) {
    EXPECT_EQ(replayed[key], sug[key]) << key;
  }
  EXPECT_EQ(replayed["r_angle_rad2"], 99.0);

  // gains puts them into the header; without [kalman] it writes the paper's.
  const std::string header = dir.file("gains.h");
  auto g =
      run_boram({"gains", source_path("datasets/boram-paper/robot.toml"), params, "-o", header});
  ASSERT_EQ(g.exit_code, 0) << g.err;
  const std::string text = read_text(header);
  auto macro = [&text](const std::string& name) {
    const auto at = text.find("#define " + name + " ");
    EXPECT_NE(at, std::string::npos) << name;
    return std::stod(text.substr(at + name.size() + 9));
  };
  EXPECT_NEAR(macro("BORAM_KALMAN_Q_ANGLE"), sug["q_angle_rad2_per_s"].get<double>(),
              1e-7 * sug["q_angle_rad2_per_s"].get<double>());
  EXPECT_NEAR(macro("BORAM_KALMAN_Q_GYRO"), sug["q_gyro_rad2_per_s3"].get<double>(),
              1e-7 * sug["q_gyro_rad2_per_s3"].get<double>());
  EXPECT_NEAR(macro("BORAM_KALMAN_R_ANGLE"), 99.0, 1e-6);
  // A header made without the tuning is stale for the inputs with it.
  auto stale = run_boram({"gains", source_path("datasets/boram-paper/robot.toml"),
                          source_path("datasets/boram-paper/filter.toml"), params, "--check",
                          source_path("firmware_balance/boram_gains.h")});
  EXPECT_EQ(stale.exit_code, 1);
  auto paper = run_boram({"gains", source_path("datasets/boram-paper/robot.toml"), "-o", header});
  ASSERT_EQ(paper.exit_code, 0) << paper.err;
  const std::string paper_text = read_text(header);
  EXPECT_NE(paper_text.find("#define BORAM_KALMAN_Q_ANGLE 0.001f"), std::string::npos);
  EXPECT_NE(paper_text.find("#define BORAM_KALMAN_Q_GYRO 0.003f"), std::string::npos);
  EXPECT_NE(paper_text.find("#define BORAM_KALMAN_R_ANGLE 0.3f"), std::string::npos);
}

TEST(KalmanCli, WarnsThatAStillLogsRAngleIsTooSmallForBalancing) {
  // The bundled log is still: its R_angle is the accelerometer's noise alone.
  auto r = run_boram({"kalman", source_path("datasets/boram-paper/imu.csv"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  const double suggested = j["suggested"]["r_angle_rad2"].get<double>();
  EXPECT_LT(suggested, 0.05);
  EXPECT_NE(r.err.find("warning: " + source_path("datasets/boram-paper/imu.csv") +
                       ": the suggested R_angle"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("below 0.05 rad^2"), std::string::npos) << r.err;
  // gains takes such a value only with a warning naming its file and line.
  TempDir dir;
  write_text(dir.file("k.toml"), "format = \"boram-params/1\"\n[kalman]\nr_angle_rad2 = 0.01\n");
  auto g = run_boram({"gains", source_path("datasets/boram-paper/robot.toml"), dir.file("k.toml"),
                      "-o", dir.file("g.h")});
  ASSERT_EQ(g.exit_code, 0) << g.err;
  EXPECT_NE(g.err.find("warning: " + dir.file("k.toml") +
                       ":3: kalman.r_angle_rad2 = 0.01 rad^2 "
                       "is below 0.05"),
            std::string::npos)
      << g.err;
}

TEST(KalmanCli, RefusesToWriteFromALogWithoutAStillStretch) {
  TempDir dir;
  const std::string log = dir.file("moving.csv"), params = dir.file("identified.toml");
  Truth t;
  t.swing_rad = 0.5;
  t.swing_hz = 1.5;
  write_log(log, synthetic_imu_log(t, /*still_parts=*/false));
  auto r = run_boram({"kalman", log, "--write-params", params});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("no still stretch"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(params));
  // Without --write-params it still replays, with a warning.
  auto replay = run_boram({"kalman", log});
  EXPECT_EQ(replay.exit_code, 0) << replay.err;
  EXPECT_NE(replay.err.find("warning:"), std::string::npos);
}

TEST(KalmanCli, BadInputFailsWithOneErrorLine) {
  TempDir dir;
  // No IMU columns.
  const std::string no_imu = dir.file("no_imu.csv");
  write_text(no_imu,
             "# format = boram-log/1\n# experiment = free\n# encoder_cpr = 128\n"
             "t_s,enc_left\n0,0\n0.002,1\n");
  auto r = run_boram({"kalman", no_imu});
  EXPECT_EQ(r.exit_code, 1);
  expect_one_error_line(r, "no_imu.csv: an IMU log needs the columns accel_x, accel_y and gyro");
  // Missing file.
  r = run_boram({"kalman", dir.file("missing.csv")});
  EXPECT_EQ(r.exit_code, 1);
  expect_one_error_line(r, "missing.csv");
  // Too short.
  const std::string short_log = dir.file("short.csv");
  write_text(short_log,
             "# format = boram-log/1\n# experiment = imu\n# encoder_cpr = 128\n"
             "t_s,enc_left,accel_x,accel_y,gyro\n0,0,512,307,512\n0.002,0,512,307,512\n");
  r = run_boram({"kalman", short_log});
  EXPECT_EQ(r.exit_code, 1);
  expect_one_error_line(r, "short.csv: IMU record: 2 samples, at least 10 needed");
  // A tuning value out of its range and a bad window (usage, exit 2).
  const std::string log = dir.file("imu.csv");
  write_log(log, synthetic_imu_log(Truth{}));
  r = run_boram({"kalman", log, "--q-angle", "-1"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err.rfind("error: --q-angle: -1 is out of range", 0), 0u) << r.err;
  r = run_boram({"kalman", log, "--still-s", "0"});
  EXPECT_EQ(r.exit_code, 2);
  r = run_boram({"kalman"});
  EXPECT_EQ(r.exit_code, 2);
  // A bad parameter file for --write-params is refused (usage, exit 2,
  // before the log is read) and left untouched.
  const std::string bad = dir.file("bad.toml");
  write_text(bad, "format = \"something-else/9\"\n");
  r = run_boram({"kalman", log, "--write-params", bad});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err.rfind("error: " + bad, 0), 0u) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  EXPECT_EQ(read_text(bad), "format = \"something-else/9\"\n");
}

// The analysis in the core: the stillest window is found where it is.
TEST(ImuAnalysis, FindsTheStillestStretch) {
  Truth t;
  t.still1_s = 1;  // shorter than the window: only the second still part fits
  const Log log = synthetic_imu_log(t);
  ImuSamples s{log.t_s, log.accel_x, log.accel_y, log.gyro};
  ImuAnalysisOptions o;
  o.still_window_s = 3;
  const ImuAnalysis a = analyze_imu(s, KalmanTuning{}, o);
  EXPECT_GE(a.still.t_start_s, t.still1_s + t.swing_s);
  EXPECT_NEAR(a.still.t_end_s - a.still.t_start_s, 3, 0.01);
  EXPECT_EQ(a.trace.kalman_angle_rad.size(), log.rows());
}

}  // namespace kalman_cli_test
}  // namespace boram
