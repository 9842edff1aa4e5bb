// The build most balancing robots have today (docs/hardware.md): an Uno
// (ATmega328P) with a TB6612FNG and an MPU-6050, both options of both
// firmwares at once. Each ELF names its MCU, wiring and IMU; the logger's
// torque-speed run, through the rig's TB6612 pins and its MPU-6050 on the
// TWI, identifies the simulated motor; the balancing firmware keeps the
// simulated robot up on that driver with that sensor.
#if defined(BORAM_HAVE_SIMULATED_BOARD)

#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "background_program.hpp"
#include "cli_runner.hpp"
#include "formats/elf_device.hpp"
#include "formats/log.hpp"
#include "simrig/elf_device.hpp"

namespace boram::testing {
namespace modern_build_test {

const std::string kDir = std::string(BORAM_SOURCE_DIR) + "/datasets/";
const std::string kRobot = kDir + "boram-paper/robot.toml";
const std::string kTb6612Hardware = kDir + "uno-tb6612/sim-hardware.toml";
const std::string kTb6612Driver = kDir + "uno-tb6612/driver.toml";

TEST(ModernBuild, EachFirmwareNamesItsMcuWiringAndImu) {
  for (const char* elf : {BORAM_FIRMWARE_LOGGER_TB6612_MPU6050_ELF,
                          BORAM_FIRMWARE_BALANCE_SCENARIO_TB6612_MPU6050_ELF}) {
    EXPECT_EQ(read_elf_device(elf).value_or(ElfDevice{}).name, "atmega328p") << elf;
    EXPECT_EQ(simrig::read_elf_wiring(elf).value_or("?"), "tb6612") << elf;
    EXPECT_EQ(simrig::read_elf_imu(elf), "mpu6050") << elf;
    EXPECT_NE(std::string(elf).find("mpu6050"), std::string::npos) << elf;
  }
}

// The paper's 31.37 kHz torque-speed run on the TB6612 plant (the paper's
// simulated motor, K = 0.9454 N m/A, R = 229.2 ohm, behind 0.5 ohm of
// MOSFETs): captured with no loss, the log says it came from an MPU-6050, and
// `boram fit motor` told the driver finds K within 0.5 % and R within 1 %,
// the short brake chosen.
TEST(ModernBuild, TheLoggersTorqueSpeedRunGivesThePlantsMotor) {
  TempDir dir;
  const std::string pty = dir.file("uno.pty");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_TB6612_MPU6050_ELF, "--plant", kTb6612Hardware,
              "--pty", pty, "--fast"});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string exp = std::string(BORAM_SOURCE_DIR) + "/experiments/torque-speed-31370.toml";
  const std::string log_path = dir.file("ts.csv");
  RunResult cap = run_boram(
      {"capture", "--port", pty, "--experiment", exp, "-o", log_path, "--params", kRobot});
  ASSERT_EQ(cap.exit_code, 0) << cap.err;
  EXPECT_EQ(rig.stop(), 0);
  const Log log = read_log(log_path);
  EXPECT_EQ(log.meta("frames_lost").value_or("?"), "0");
  EXPECT_EQ(log.meta("imu").value_or("?"), "mpu6050");

  RunResult fit =
      run_boram({"fit", "motor", log_path, "--params", kRobot, kTb6612Driver, "--json"});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  const nlohmann::json j = nlohmann::json::parse(fit.out);
  EXPECT_EQ(j["structure"], "mosfet-short-brake") << fit.out;
  EXPECT_NEAR(j["K_Nm_per_A"].get<double>(), 0.9454, 0.005 * 0.9454) << fit.out;
  EXPECT_NEAR(j["R_ohm"].get<double>(), 229.2, 0.01 * 229.2) << fit.out;
}

// The committed gains header (designed on robot.toml) on the same robot with
// the TB6612 driver and a noisy MPU-6050: up through the section 10
// scenario, no fault.
TEST(ModernBuild, TheBalancingFirmwareStaysUpThroughTheScenario) {
  TempDir dir;
  const std::string noisy = dir.file("noisy.toml");
  std::ofstream(noisy) << "format = \"boram-params/1\"\n[simulation]\naccel_noise_V = 0.01\n"
                          "gyro_noise_V = 0.005\ngyro_bias_rad_s = 0.02\n";
  RunResult r = run_program(BORAM_SIMRIG_EXE,
                            {"--firmware", BORAM_FIRMWARE_BALANCE_SCENARIO_TB6612_MPU6050_ELF,
                             "--plant", kRobot, kTb6612Driver, noisy, "--apparatus", "balance",
                             "--duration", "10", "--trace", dir.file("trace.csv")});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("stayed up for 10.000 s"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("faults 0x00"), std::string::npos) << r.out;
}

}  // namespace modern_build_test
}  // namespace boram::testing

#endif  // BORAM_HAVE_SIMULATED_BOARD
