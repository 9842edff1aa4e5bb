// boram-simrig runs a firmware on the MCU its ELF is built for
// (simrig/elf_device.hpp): the ATmega168 of the Diecimila or the ATmega328P
// of the Uno and the Nano, read from avr-libc's device note; it refuses an
// --mcu the ELF was not built for, an MCU it does not simulate, and a
// firmware that does not run the apparatus it is given. Both firmwares run
// on both MCUs.
#if defined(BORAM_HAVE_SIMULATED_BOARD)

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>

#include "background_program.hpp"
#include "cli_runner.hpp"
#include "core/error.hpp"
#include "formats/elf_device.hpp"
#include "formats/log.hpp"
#include "simrig/elf_device.hpp"

namespace boram::testing {
namespace simrig_mcu_test {

const std::string kRobot = std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/robot.toml";

std::string error_of(const std::string& elf, const std::string& mcu) {
  try {
    simrig::choose_mcu(elf, mcu);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// The devices' flash, RAM and EEPROM are the data sheets' (ATmega48A/PA/88A/
// PA/168A/PA/328/P, table 1-1): 16 / 1 / 0.5 KiB and 32 / 2 / 1 KiB.
TEST(ElfDevice, EachFirmwareSaysWhichMcuItIsBuiltFor) {
  struct Case {
    const char* elf;
    const char* name;
    std::uint32_t flash, ram, eeprom;
  };
  for (const Case& c :
       {Case{BORAM_FIRMWARE_LOGGER_ELF, "atmega168", 16384, 1024, 512},
        Case{BORAM_FIRMWARE_BALANCE_ELF, "atmega168", 16384, 1024, 512},
        Case{BORAM_FIRMWARE_LOGGER_328P_ELF, "atmega328p", 32768, 2048, 1024},
        Case{BORAM_FIRMWARE_BALANCE_SCENARIO_328P_ELF, "atmega328p", 32768, 2048, 1024}}) {
    const auto dev = read_elf_device(c.elf);
    ASSERT_TRUE(dev.has_value()) << c.elf;
    EXPECT_EQ(dev->name, c.name) << c.elf;
    EXPECT_EQ(dev->flash_bytes, c.flash) << c.elf;
    EXPECT_EQ(dev->ram_bytes, c.ram) << c.elf;
    EXPECT_EQ(dev->eeprom_bytes, c.eeprom) << c.elf;
    EXPECT_EQ(simrig::choose_mcu(c.elf, ""), c.name);
    EXPECT_EQ(simrig::choose_mcu(c.elf, c.name), c.name);
  }
}

TEST(ElfDevice, AMismatchAnUnknownMcuAndASilentElfAreRefused) {
  EXPECT_NE(error_of(BORAM_FIRMWARE_LOGGER_328P_ELF, "atmega168")
                .find("built for the atmega328p, not the atmega168 of --mcu"),
            std::string::npos);
  EXPECT_NE(error_of(BORAM_FIRMWARE_LOGGER_ELF, "atmega2560")
                .find("simulates atmega168, "
                      "atmega328p only"),
            std::string::npos);
  // An ELF with no device note (this test program, a host ELF): the rig
  // cannot tell, and asks for --mcu.
  const std::string host_elf = "/proc/self/exe";
  EXPECT_NE(error_of(host_elf, "").find("does not say which MCU"), std::string::npos);
  EXPECT_EQ(simrig::choose_mcu(host_elf, "atmega328p"), "atmega328p");
  // A note whose descriptor runs past its section.
  TempDir dir;
  std::ifstream in(BORAM_FIRMWARE_LOGGER_ELF, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string head("\x04\x00\x00\x00", 4);
  const std::size_t note = bytes.find(head + std::string("\x2c\x00\x00\x00\x01\x00\x00\x00", 8) +
                                      std::string("AVR\0", 4));
  ASSERT_NE(note, std::string::npos);
  bytes[note + 4] = '\x7f';
  const std::string bad = dir.file("bad.elf");
  std::ofstream(bad, std::ios::binary) << bytes;
  EXPECT_NE(error_of(bad, "").find("note is malformed"), std::string::npos) << error_of(bad, "");
}

// Through the command line: one `error:` line, exit 1 for a mismatch (the
// ELF used to be run as an ATmega168 whatever it was built for, and crashed
// "out of ram"), exit 2 for an MCU that is not an option.
TEST(SimrigMcu, TheCommandRefusesWithOneLine) {
  TempDir dir;
  RunResult mismatch =
      run_program(BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_LOGGER_328P_ELF, "--mcu",
                                     "atmega168", "--plant", kRobot, "--pty", dir.file("p")});
  EXPECT_EQ(mismatch.exit_code, 1);
  RunResult unknown =
      run_program(BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--mcu", "atmega2560",
                                     "--plant", kRobot, "--pty", dir.file("p")});
  EXPECT_EQ(unknown.exit_code, 2);
  for (const RunResult& r : {mismatch, unknown}) {
    EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  }
}

// The logging firmware on the ATmega328P, through capture and the fit: a
// 0.3 m drop with the leads unplugged gives the plant's J and tau_f within
// 1 %, no frame lost.
TEST(SimrigMcu, TheLoggerOnTheAtmega328pCapturesADropWeightRun) {
  TempDir dir;
  const std::string pty = dir.file("uno.pty");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_328P_ELF, "--plant", kRobot, "--pty", pty,
              "--apparatus", "drop-weight", "--drop-m", "0.3", "--release-after-s", "0.5",
              "--motor-leads", "unplugged", "--fast"});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string exp = dir.file("drop.toml");
  std::ofstream(exp) << "format = \"boram-experiment/1\"\nexperiment = \"drop-weight\"\n"
                        "sample_rate_hz = 500\nduration_s = 8\n"
                        "load_mass_kg = 0.059\npulley_radius_m = 0.0293\n";
  const std::string log = dir.file("drop.csv");
  RunResult cap =
      run_boram({"capture", "--port", pty, "--experiment", exp, "-o", log, "--params", kRobot});
  ASSERT_EQ(cap.exit_code, 0) << cap.err;
  EXPECT_EQ(read_log(log).meta("frames_lost").value_or("?"), "0");
  RunResult fit = run_boram({"fit", "drop-weight", log, "--json"});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  const nlohmann::json j = nlohmann::json::parse(fit.out);
  EXPECT_NEAR(j["J_kgm2"].get<double>(), 0.00053, 0.01 * 0.00053) << j.dump();
  EXPECT_NEAR(j["tau_f_Nm"].get<double>(), 0.0019, 0.01 * 0.0019) << j.dump();
  EXPECT_EQ(rig.stop(), 0);
}

// The balancing firmware on the ATmega328P keeps the robot up through the
// section 10 scenario as on the ATmega168: the same code at the same clock,
// so the same largest tilt.
TEST(SimrigMcu, TheBalancingFirmwareStandsOnBothMcus) {
  TempDir dir;
  std::string max_theta[2];
  int i = 0;
  for (const char* elf :
       {BORAM_FIRMWARE_BALANCE_SCENARIO_ELF, BORAM_FIRMWARE_BALANCE_SCENARIO_328P_ELF}) {
    RunResult r = run_program(BORAM_SIMRIG_EXE,
                              {"--firmware", elf, "--plant", kRobot, "--apparatus", "balance",
                               "--duration", "4", "--trace", dir.file("trace.csv")});
    ASSERT_EQ(r.exit_code, 0) << elf << "\n" << r.out << r.err;
    EXPECT_NE(r.out.find("stayed up for 4.000 s"), std::string::npos) << r.out;
    max_theta[i++] = r.out.substr(r.out.find("max |theta|"), 24);
  }
  EXPECT_EQ(max_theta[0], max_theta[1]);
}

// The logging firmware given the balance waits for a host that never comes;
// the rig says so after 2 s of firmware time instead of spinning for ever.
TEST(SimrigMcu, TheLoggerOnTheBalanceIsRefused) {
  TempDir dir;
  for (const char* elf : {BORAM_FIRMWARE_LOGGER_ELF, BORAM_FIRMWARE_LOGGER_328P_ELF}) {
    RunResult r =
        run_program(BORAM_SIMRIG_EXE, {"--firmware", elf, "--plant", kRobot, "--apparatus",
                                       "balance", "--trace", dir.file("trace.csv")});
    EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
    EXPECT_EQ(r.err.rfind("error: the firmware started no control loop in 2 s of firmware time: "
                          "it is not the balancing firmware",
                          0),
              0u)
        << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  }
}

}  // namespace simrig_mcu_test
}  // namespace boram::testing

#endif
