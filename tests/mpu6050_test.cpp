// The MPU-6050 option: the rig's register model against the data sheet
// (RM-MPU-6000A: WHO_AM_I, sleep at power-up, the full scales, the sample
// clock, the auto-incrementing burst), and the logging firmware built with
// it, end to end through boram-simrig, boram capture and boram kalman, against
// the simulated body's truth.
#if defined(BORAM_HAVE_SIMULATED_BOARD)

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "background_program.hpp"
#include "cli_runner.hpp"
#include "core/constants.hpp"
#include "formats/log.hpp"
#include "formats/trace_csv.hpp"
#include "simrig/elf_device.hpp"
#include "simrig/mpu6050_model.hpp"

namespace boram::testing {
namespace mpu6050_test {

using boram::MpuMotion;
using simrig::Mpu6050Model;

const std::string kRobot = std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/robot.toml";
constexpr std::uint8_t kWrite = 0x68 << 1, kRead = 0x68 << 1 | 1;

void write_register(Mpu6050Model& m, std::uint8_t reg, std::uint8_t value) {
  ASSERT_TRUE(m.start(kWrite));
  ASSERT_TRUE(m.write(reg));
  ASSERT_TRUE(m.write(value));
  m.stop();
}

// A read transaction as the firmware makes it: the register pointer
// written, a repeated START, n bytes.
std::vector<std::uint8_t> read_registers(Mpu6050Model& m, std::uint8_t reg, int n) {
  std::vector<std::uint8_t> out;
  EXPECT_TRUE(m.start(kWrite));
  EXPECT_TRUE(m.write(reg));
  EXPECT_TRUE(m.start(kRead));
  for (int i = 0; i < n; ++i) out.push_back(m.read());
  m.stop();
  return out;
}

std::int16_t be16(const std::vector<std::uint8_t>& b, int i) {
  return static_cast<std::int16_t>(b[static_cast<std::size_t>(2 * i)] << 8 |
                                   b[static_cast<std::size_t>(2 * i + 1)]);
}

TEST(Mpu6050Model, AnswersAt0x68WithItsWhoAmIAndNowhereElse) {
  Mpu6050Model m;
  EXPECT_FALSE(m.start(0x69 << 1));  // AD0 high's address: not this sensor
  EXPECT_FALSE(m.write(0x75));
  EXPECT_EQ(read_registers(m, 0x75, 1), std::vector<std::uint8_t>{0x68});
}

TEST(Mpu6050Model, SleepsAtPowerUpAndHoldsItsDataUntilWoken) {
  Mpu6050Model m;
  EXPECT_EQ(read_registers(m, 0x6B, 1)[0], 0x40);  // PWR_MGMT_1: SLEEP
  MpuMotion still;
  still.accel_g = {0, 0, 1};
  for (int i = 1; i <= 100; ++i) m.advance(i * 1e-4, still);
  EXPECT_EQ(m.samples(), 0u);
  EXPECT_EQ(be16(read_registers(m, 0x3B, 14), 2), 0);
  write_register(m, 0x6B, 0x01);  // awake, PLL with the X gyro
  for (int i = 101; i <= 200; ++i) m.advance(i * 1e-4, still);
  EXPECT_GT(m.samples(), 0u);
  EXPECT_EQ(be16(read_registers(m, 0x3B, 14), 2), 16384);  // 1 g at +-2 g
  write_register(m, 0x6B, 0x80);                           // DEVICE_RESET: the power-up values
  EXPECT_EQ(read_registers(m, 0x6B, 1)[0], 0x40);
}

// Each AFS_SEL and FS_SEL against the data sheet's sensitivity, the
// temperature against T = raw / 340 + 36.53, and the burst's order: accel
// x, y, z, temperature, gyro x, y, z, big-endian, auto-incrementing.
TEST(Mpu6050Model, FullScalesAreTheDataSheets) {
  const double lsb_per_g[4] = {16384, 8192, 4096, 2048};
  const double lsb_per_deg_s[4] = {131, 65.5, 32.8, 16.4};
  for (int sel = 0; sel < 4; ++sel) {
    Mpu6050Model m;
    write_register(m, 0x6B, 0x01);
    write_register(m, 0x1C, static_cast<std::uint8_t>(sel << 3));
    write_register(m, 0x1B, static_cast<std::uint8_t>(sel << 3));
    MpuMotion mo;
    mo.accel_g = {0.5, -0.25, 0.125};
    mo.gyro_rad_s = {1.0, -0.5, 0.25};
    mo.temperature_C = 30;
    for (int i = 1; i <= 30; ++i) m.advance(i * 1e-4, mo);
    const auto b = read_registers(m, 0x3B, 14);
    for (int a = 0; a < 3; ++a) {
      EXPECT_EQ(be16(b, a), std::lround(mo.accel_g[static_cast<std::size_t>(a)] * lsb_per_g[sel]))
          << "AFS_SEL " << sel << " axis " << a;
      EXPECT_EQ(be16(b, 4 + a), std::lround(mo.gyro_rad_s[static_cast<std::size_t>(a)] * 180 / kPi *
                                            lsb_per_deg_s[sel]))
          << "FS_SEL " << sel << " axis " << a;
    }
    EXPECT_NEAR(be16(b, 3) / 340.0 + 36.53, 30.0, 1.0 / 340);
  }
}

TEST(Mpu6050Model, SaturatesAtTheInt16Range) {
  Mpu6050Model m;
  write_register(m, 0x6B, 0x01);
  MpuMotion mo;
  mo.accel_g = {3, -3, 0};  // beyond +-2 g
  for (int i = 1; i <= 30; ++i) m.advance(i * 1e-4, mo);
  const auto b = read_registers(m, 0x3B, 4);
  EXPECT_EQ(be16(b, 0), 32767);
  EXPECT_EQ(be16(b, 1), -32768);
}

// Sample rate = gyro output rate / (1 + SMPLRT_DIV), the gyro at 8 kHz with
// DLPF_CFG 0 and 1 kHz otherwise; between samples the registers hold.
TEST(Mpu6050Model, TheDataRegistersUpdateAtTheSampleRate) {
  struct Case {
    std::uint8_t dlpf, div;
    double rate_Hz;
  };
  for (const Case c :
       {Case{0, 0, 8000}, Case{0, 7, 1000}, Case{1, 0, 1000}, Case{3, 4, 200}, Case{6, 9, 100}}) {
    Mpu6050Model m;
    write_register(m, 0x6B, 0x01);
    write_register(m, 0x1A, c.dlpf);
    write_register(m, 0x19, c.div);
    EXPECT_DOUBLE_EQ(m.sample_rate_Hz(), c.rate_Hz);
    MpuMotion mo;
    const double step_s = 1e-5;  // finer than the fastest sample clock
    std::int16_t last = 0;
    int changes = 0;
    for (int i = 1; i <= 100000; ++i) {  // 1 s
      mo.accel_g[0] = i * 1e-5;          // a ramp: every sample differs
      m.advance(i * step_s, mo);
      const std::int16_t now = be16(read_registers(m, 0x3B, 2), 0);
      if (now != last) ++changes;
      last = now;
    }
    EXPECT_NEAR(changes, c.rate_Hz, 1)
        << "DLPF_CFG " << int(c.dlpf) << " SMPLRT_DIV " << int(c.div);
  }
}

// A burst is one sample: a sample falling due mid-read does not mix two.
TEST(Mpu6050Model, ABurstReadsOneSample) {
  Mpu6050Model m;
  write_register(m, 0x6B, 0x01);
  MpuMotion a, b;
  a.accel_g = {0.1, 0.1, 0.1};
  b.accel_g = {0.2, 0.2, 0.2};
  m.advance(0.0015, a);
  m.advance(0.0020, a);  // the first sample: a
  ASSERT_TRUE(m.start(kWrite));
  ASSERT_TRUE(m.write(0x3B));
  ASSERT_TRUE(m.start(kRead));
  std::vector<std::uint8_t> bytes{m.read(), m.read()};
  m.advance(0.0030, b);  // the next sample, mid-burst
  for (int i = 0; i < 4; ++i) bytes.push_back(m.read());
  m.stop();
  for (int i = 0; i < 3; ++i) EXPECT_EQ(be16(bytes, i), std::lround(0.1 * 16384));
  EXPECT_EQ(be16(read_registers(m, 0x3B, 2), 0), std::lround(0.2 * 16384));
}

TEST(Mpu6050Elf, TheRigFindsTheSensorTheFirmwareIsBuiltFor) {
  EXPECT_EQ(simrig::read_elf_imu(BORAM_FIRMWARE_LOGGER_MPU6050_ELF), "mpu6050");
  EXPECT_EQ(simrig::read_elf_imu(BORAM_FIRMWARE_LOGGER_328P_ELF), "");
  EXPECT_NE(std::string(BORAM_FIRMWARE_LOGGER_MPU6050_ELF).find("mpu6050"), std::string::npos);
}

// The simulated robot with noisy sensors and a gyro bias: the MPU model
// takes the analog path's (accel_noise_V / 1 V/g = 0.01 g, gyro_noise_V /
// 0.2865 V/(rad/s) = 0.01745 rad/s, 0.02 rad/s of bias).
std::string noisy_plant(const TempDir& dir) {
  const std::string path = dir.file("noisy.toml");
  std::ofstream(path) << "format = \"boram-params/1\"\n[simulation]\naccel_noise_V = 0.01\n"
                         "gyro_noise_V = 0.005\ngyro_bias_rad_s = 0.02\n";
  return path;
}

std::string write_text(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
  return path;
}

const char* kImuExperiment =
    "format = \"boram-experiment/1\"\nexperiment = \"imu\"\nsample_rate_hz = 500\n"
    "duration_s = 4\n";

// The logger with the MPU-6050 on the robot held by its axle (the swing
// apparatus): held at theta = pi + 0.5 rad for 2.5 s, then let go to swing.
// The still part's Kalman angle is the held angle; the swing's gyro,
// integrated, follows the body's angle as the encoders count it (the wheels
// clamped to the holder: enc = -(theta - theta_0) cpr / 2 pi), which tests
// its axis, sign and scale against a sensor the MPU path does not touch.
TEST(Mpu6050Capture, TheKalmanTiltAndTheGyroAreTheBodysOwn) {
  TempDir dir;
  const std::string pty = dir.file("robot.pty");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_MPU6050_ELF, "--plant", kRobot, noisy_plant(dir),
              "--pty", pty, "--apparatus", "swing", "--deflection-rad", "0.5", "--release-after-s",
              "2.5", "--fast"});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string exp = write_text(dir.file("imu.toml"), kImuExperiment);
  const std::string log_path = dir.file("imu.csv");
  RunResult cap = run_boram(
      {"capture", "--port", pty, "--experiment", exp, "-o", log_path, "--params", kRobot});
  ASSERT_EQ(cap.exit_code, 0) << cap.err;
  EXPECT_EQ(rig.stop(), 0);
  const Log log = read_log(log_path);
  ASSERT_EQ(log.rows(), 2000u);
  EXPECT_EQ(log.meta("imu").value_or("?"), "mpu6050");
  EXPECT_EQ(log.meta_number("imu_accel_lsb_per_g").value_or(0), 16384);
  EXPECT_EQ(log.meta_number("imu_gyro_lsb_per_deg_s").value_or(0), 65.5);
  EXPECT_EQ(log.meta_number("imu_rate_hz").value_or(0), 1000);
  EXPECT_EQ(log.meta("frames_lost").value_or("?"), "0");

  // The held part alone through boram kalman.
  std::ifstream in(log_path);
  std::string held_text, line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line[0] == 't' || std::stod(line) < 2.4) {
      held_text += line + "\n";
    }
  }
  const std::string held = write_text(dir.file("held.csv"), held_text);
  RunResult k = run_boram({"kalman", held, "--json"});
  ASSERT_EQ(k.exit_code, 0) << k.err;
  const auto j = nlohmann::json::parse(k.out);
  const double held_rad = kPi + 0.5 - 2 * kPi;  // atan2's range
  EXPECT_NEAR(j["summary"]["final_kalman_angle_rad"].get<double>(), held_rad, 0.01);
  EXPECT_NEAR(j["still"]["accel_angle_mean_rad"].get<double>(), held_rad, 0.002);
  EXPECT_NEAR(j["still"]["gyro_bias_rad_s"].get<double>(), 0.02, 0.003);
  EXPECT_NEAR(j["still"]["gyro_noise_rad_s"].get<double>(), 0.005 / (0.005 * 180 / kPi), 0.003);
  EXPECT_NEAR(j["still"]["accel_x_noise_g"].get<double>(), 0.01, 0.0015);

  // The swing: the gyro (theta_dot = -gyro_z, less the bias) integrated
  // from the release against the encoders' angle.
  const double rad_per_lsb = kPi / 180 / 65.5, rad_per_count = 2 * kPi / 128;
  std::size_t first = 0;
  while (first < log.rows() && log.t_s[first] < 2.6) ++first;
  double gyro_angle = 0, largest = 0, worst = 0;
  for (std::size_t i = first + 1; i < log.rows(); ++i) {
    const double rate = -log.gyro[i] * rad_per_lsb - 0.02;
    gyro_angle += rate * (log.t_s[i] - log.t_s[i - 1]);
    const double enc_angle =
        -static_cast<double>(log.enc_left[i] - log.enc_left[first]) * rad_per_count;
    largest = std::max(largest, std::abs(enc_angle));
    worst = std::max(worst, std::abs(gyro_angle - enc_angle));
  }
  EXPECT_GT(largest, 0.3) << "the body did not swing";
  EXPECT_LT(worst, 0.06) << "the gyro does not follow the encoders (one count: 0.049 rad)";
}

// Nothing at 0x68: the logger's self-check fails, HELLO says so, and capture
// refuses in one error line naming the sensor and its wiring; no log.
TEST(Mpu6050Capture, AnUnpluggedSensorIsOneErrorLineNamingItsWiring) {
  TempDir dir;
  const std::string pty = dir.file("robot.pty");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_MPU6050_ELF, "--plant", kRobot, "--pty", pty,
              "--apparatus", "swing", "--imu", "unplugged", "--fast"});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string exp = write_text(dir.file("imu.toml"), kImuExperiment);
  const std::string log_path = dir.file("imu.csv");
  RunResult cap = run_boram(
      {"capture", "--port", pty, "--experiment", exp, "-o", log_path, "--params", kRobot});
  EXPECT_EQ(rig.stop(), 0);
  EXPECT_EQ(cap.exit_code, 1);
  int errors = 0;
  std::string error;
  std::istringstream lines(cap.err);
  for (std::string l; std::getline(lines, l);) {
    if (l.rfind("error:", 0) == 0) {
      ++errors;
      error = l;
    }
  }
  EXPECT_EQ(errors, 1) << cap.err;
  EXPECT_NE(error.find("MPU-6050 does not answer at I2C address 0x68"), std::string::npos) << error;
  EXPECT_NE(error.find("SDA to A4, SCL to A5"), std::string::npos) << error;
  EXPECT_FALSE(std::ifstream(log_path).good()) << "a log was written";
}

// A log that says mpu6050 must give its scales; an unknown sensor is
// refused: one error line naming the log and the key.
TEST(Mpu6050Kalman, ALogWithoutItsScalesOrOfAnUnknownSensorIsOneErrorLine) {
  TempDir dir;
  std::string rows = "t_s,seq,enc_left,enc_right,accel_x,accel_y,gyro\n";
  for (int i = 0; i < 50; ++i) {
    rows += std::to_string(i * 0.002) + "," + std::to_string(i) + ",0,0,0,-16384,0\n";
  }
  const std::string head = "# format = boram-log/1\n# experiment = imu\n# encoder_cpr = 128\n";
  const std::string no_gyro = write_text(
      dir.file("a.csv"), head + "# imu = mpu6050\n# imu_accel_lsb_per_g = 16384\n" + rows);
  const std::string unknown = write_text(dir.file("b.csv"), head + "# imu = bno055\n" + rows);
  const std::string good =
      write_text(dir.file("c.csv"), head +
                                        "# imu = mpu6050\n# imu_accel_lsb_per_g = 16384\n"
                                        "# imu_gyro_lsb_per_deg_s = 65.5\n" +
                                        rows);
  for (const auto& [log, what] :
       {std::pair<std::string, std::string>{no_gyro, "imu_gyro_lsb_per_deg_s"},
        {unknown, "imu = bno055"}}) {
    RunResult r = run_boram({"kalman", log});
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
    EXPECT_NE(r.err.find(log), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
  }
  // Upright and still at -1 g on y: angle 0 (read as the analog IMU's counts
  // the same numbers would be far off scale).
  RunResult ok = run_boram({"kalman", good, "--json"});
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_NEAR(nlohmann::json::parse(ok.out)["summary"]["final_kalman_angle_rad"].get<double>(), 0,
              1e-6);
  EXPECT_EQ(ok.err.find("--zero-counts"), std::string::npos) << ok.err;
  // --zero-counts is the analog sensors' ADC zero: on this log it changes
  // nothing, and says so (issue 30, item 14).
  RunResult zero = run_boram({"kalman", good, "--json", "--zero-counts", "500"});
  ASSERT_EQ(zero.exit_code, 0) << zero.err;
  EXPECT_EQ(zero.out, ok.out);
  EXPECT_NE(zero.err.find("warning: " + good +
                          ": --zero-counts 500 is ignored: the log's IMU is an MPU-6050"),
            std::string::npos)
      << zero.err;
}

// The balancing firmware with the MPU-6050 through the paper's section 10
// scenario (the reference step, the centre-of-gravity shift at 5 s) on the
// simulated robot: it stays up; the sensor unplugged, the self-check's fault
// latches and the motors are never driven (the robot, standing free, falls).
TEST(Mpu6050Balance, TheBalancingFirmwareKeepsTheRobotUpThroughTheScenario) {
  TempDir dir;
  EXPECT_EQ(simrig::read_elf_imu(BORAM_FIRMWARE_BALANCE_SCENARIO_MPU6050_ELF), "mpu6050");
  RunResult up =
      run_program(BORAM_SIMRIG_EXE,
                  {"--firmware", BORAM_FIRMWARE_BALANCE_SCENARIO_MPU6050_ELF, "--plant", kRobot,
                   noisy_plant(dir), "--apparatus", "balance", "--trace", dir.file("trace.csv")});
  ASSERT_EQ(up.exit_code, 0) << up.out << up.err;
  EXPECT_NE(up.out.find("stayed up for 10.000 s"), std::string::npos) << up.out;
  EXPECT_NE(up.out.find("firmware: mode balancing, faults 0x00"), std::string::npos) << up.out;
}

// RMS differences of b's theta and x from a's at a's times (b's row at or
// after each), over the rows both have.
struct TraceGap {
  double theta_rad = 0, x_m = 0;
};
TraceGap trace_gap(const std::vector<TraceRow>& a, const std::vector<TraceRow>& b) {
  double th = 0, x = 0;
  std::size_t n = 0, j = 0;
  for (const TraceRow& row : a) {
    while (j < b.size() && b[j].t_s < row.t_s - 1e-9) ++j;
    if (j == b.size()) break;
    th += (row.theta_rad - b[j].theta_rad) * (row.theta_rad - b[j].theta_rad);
    x += (row.x_m - b[j].x_m) * (row.x_m - b[j].x_m);
    ++n;
  }
  if (n == 0) return {1e9, 1e9};
  return {std::sqrt(th / static_cast<double>(n)), std::sqrt(x / static_cast<double>(n))};
}

// The host's run of the balancing firmware's step with an MPU-6050
// (`simulate --firmware-step --imu mpu6050`: core/mpu6050's readings, each the
// burst the firmware started one period before) against the compiled MPU-6050
// build in simavr, through the section 10 scenario on the quiet paper robot.
// Measured: RMS 0.0023 rad and 0.0010 m apart; the analog build's host step,
// whose sensor is read at the sample, is 0.0095 rad and 0.026 m from the same
// firmware.
TEST(Mpu6050Balance, TheHostsFirmwareStepFollowsTheCompiledFirmware) {
  TempDir dir;
  const std::string filter = std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/filter.toml";
  const RunResult fw = run_program(
      BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_BALANCE_SCENARIO_MPU6050_ELF, "--plant",
                         kRobot, "--apparatus", "balance", "--trace", dir.file("firmware.csv")});
  ASSERT_EQ(fw.exit_code, 0) << fw.out << fw.err;
  const auto mpu = run_boram({"simulate", kRobot, filter, "--firmware-step", "--imu", "mpu6050",
                              "-o", dir.file("mpu.csv")});
  ASSERT_EQ(mpu.exit_code, 0) << mpu.err;
  const auto analog =
      run_boram({"simulate", kRobot, filter, "--firmware-step", "-o", dir.file("analog.csv")});
  ASSERT_EQ(analog.exit_code, 0) << analog.err;
  const std::vector<TraceRow> firmware = read_closed_loop_trace(dir.file("firmware.csv"));
  ASSERT_GT(firmware.size(), 4000u);
  const TraceGap to_mpu = trace_gap(firmware, read_closed_loop_trace(dir.file("mpu.csv")));
  const TraceGap to_analog = trace_gap(firmware, read_closed_loop_trace(dir.file("analog.csv")));
  EXPECT_LT(to_mpu.theta_rad, 0.005);
  EXPECT_LT(to_mpu.x_m, 0.005);
  EXPECT_GT(to_analog.theta_rad, 2 * to_mpu.theta_rad);
  EXPECT_GT(to_analog.x_m, 4 * to_mpu.x_m);
  // Only the firmware's step reads an IMU: one error line without it.
  const auto bare = run_boram({"simulate", kRobot, filter, "--imu", "mpu6050"});
  EXPECT_EQ(bare.exit_code, 1);
  EXPECT_EQ(bare.err.rfind("error: --imu mpu6050: only the firmware's step reads an IMU", 0), 0u)
      << bare.err;
}

TEST(Mpu6050Balance, WithoutTheSensorItNeverArms) {
  TempDir dir;
  RunResult r = run_program(
      BORAM_SIMRIG_EXE,
      {"--firmware", BORAM_FIRMWARE_BALANCE_SCENARIO_MPU6050_ELF, "--plant", kRobot, "--apparatus",
       "balance", "--imu", "unplugged", "--duration", "3", "--trace", dir.file("trace.csv")});
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_NE(r.out.find("motors never driven"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("firmware: mode fault, faults 0x02"), std::string::npos) << r.out;
}

// The sensor holds the bus low 4 s in (boram-simrig --imu-fails-after-s): no
// START completes and no TWI interrupt reports it, so the firmware must see
// the burst still under way at its next kicks; it faults (BB_FAULT_IMU) and
// cuts the motors instead of balancing on the last, frozen reading.
TEST(Mpu6050Balance, ABusHeldLowMidRunFaultsAndCutsTheMotors) {
  TempDir dir;
  RunResult r = run_program(
      BORAM_SIMRIG_EXE,
      {"--firmware", BORAM_FIRMWARE_BALANCE_SCENARIO_MPU6050_ELF, "--plant", kRobot, "--apparatus",
       "balance", "--imu-fails-after-s", "4", "--duration", "6", "--trace", dir.file("trace.csv")});
  EXPECT_NE(r.out.find("firmware: mode fault, faults 0x02"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("motors cut"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("motors still driven"), std::string::npos) << r.out;
}

// The same stall under the logger: the capture ends with the firmware's
// ERROR 7 (the sensor stopped answering) instead of logging constants.
TEST(Mpu6050Capture, ABusHeldLowMidRunEndsTheCaptureWithTheFirmwaresError) {
  TempDir dir;
  const std::string pty = dir.file("robot.pty");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_MPU6050_ELF, "--plant", kRobot, "--pty", pty,
              "--apparatus", "swing", "--imu-fails-after-s", "2", "--fast"});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string exp = write_text(dir.file("imu.toml"), kImuExperiment);
  const std::string log_path = dir.file("imu.csv");
  RunResult cap = run_boram(
      {"capture", "--port", pty, "--experiment", exp, "-o", log_path, "--params", kRobot});
  EXPECT_EQ(rig.stop(), 0);
  EXPECT_EQ(cap.exit_code, 1) << cap.err;
  const auto at = cap.err.find("error: ");
  ASSERT_NE(at, std::string::npos) << cap.err;
  const std::string error = cap.err.substr(at);
  EXPECT_NE(error.find("the MPU-6050 stopped answering on I2C"), std::string::npos) << error;
  EXPECT_EQ(error.find('\n'), error.size() - 1) << error;  // one line
}

}  // namespace mpu6050_test
}  // namespace boram::testing

#endif  // BORAM_HAVE_SIMULATED_BOARD
