// boram flash end to end through the Arduino boot loaders, with no board:
// boram-simrig starts with only a boot loader in flash (erased below it, as
// a fresh board), boram flash writes the logging firmware through avrdude
// over the rig's pty (the rig resets into the boot loader when avrdude opens
// the port, as DTR does), the boot loader starts it, and boram capture
// records a drop-weight run whose fit gives the plant's J and tau_f back.
// The Diecimila runs Debian's ATmegaBOOT_168_diecimila.hex (19200 baud), the
// Uno optiboot built from the core's source (115200). Then the refusals.
#if defined(BORAM_HAVE_SIMULATED_BOARD)

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/stat.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "background_program.hpp"
#include "cli_runner.hpp"
#include "core/error.hpp"
#include "formats/elf_device.hpp"
#include "formats/intel_hex.hpp"
#include "formats/log.hpp"
#include "simrig/avr_rig.hpp"

namespace boram::testing {
namespace flash_simrig_test {

const std::string kRobot = std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/robot.toml";

std::string hex_of(const std::string& elf) {
  return elf.substr(0, elf.size() - 4) + ".hex";  // the firmware build writes both
}

// Flashes `firmware` with `--board board` into a rig that holds only
// `bootloader`, then captures a 0.3 m drop-weight run and fits it.
void flash_then_capture(const std::string& bootloader, const std::string& board,
                        const std::string& firmware, const std::string& mcu) {
  TempDir dir;
  const std::string pty = dir.file("board.pty");
  // Paced to real time: avrdude waits 0.3 s after opening the port before
  // it speaks, and optiboot gives up after 1 s of its own time.
  Simrig rig({"--bootloader", bootloader, "--plant", kRobot, "--pty", pty, "--apparatus",
              "drop-weight", "--drop-m", "0.3", "--release-after-s", "0.5"});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);

  const auto t0 = std::chrono::steady_clock::now();
  RunResult flash = run_boram({"flash", "--port", pty, "--board", board, firmware, "--json"});
  const double flash_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(flash.exit_code, 0) << flash.err;
  const nlohmann::json j = nlohmann::json::parse(flash.out);
  EXPECT_TRUE(j["written"].get<bool>());
  EXPECT_EQ(j["mcu"], mcu);
  fmt::print(stderr, "flashed {} bytes in {:.1f} s\n", j["bytes"].get<int>(), flash_s);

  const std::string exp = dir.file("drop.toml");
  write_text(exp,
             "format = \"boram-experiment/1\"\nexperiment = \"drop-weight\"\n"
             "sample_rate_hz = 500\nduration_s = 8\nload_mass_kg = 0.059\n"
             "pulley_radius_m = 0.0293\n");
  const std::string log_path = dir.file("drop.csv");
  // Opening the port resets the board again: the boot loader waits for a
  // programmer first (optiboot up to 1 s, ATmegaBOOT until five bytes that
  // are not its protocol arrive), then starts the logger.
  RunResult cap = run_boram({"capture", "--port", pty, "--experiment", exp, "-o", log_path,
                             "--params", kRobot, "--handshake-timeout", "8"});
  ASSERT_EQ(cap.exit_code, 0) << cap.err;
  Log log = read_log(log_path);
  EXPECT_EQ(log.meta("end").value_or("?"), "done");
  EXPECT_GE(log.rows(), 3900u);
  EXPECT_NE(log.meta("firmware").value_or("").find("(" + mcu + ","), std::string::npos)
      << "the log does not name the " << mcu;
  RunResult fit = run_boram({"fit", "drop-weight", log_path, "--json"});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  const nlohmann::json f = nlohmann::json::parse(fit.out);
  // The plant's (datasets/boram-paper/robot.toml): the paper's Table 2.
  EXPECT_NEAR(f["J_kgm2"].get<double>(), 0.00053, 0.01 * 0.00053) << f.dump();
  EXPECT_NEAR(f["tau_f_Nm"].get<double>(), 0.0019, 0.01 * 0.0019) << f.dump();
}

// The two readers boram flash checks an image with agree with each other
// and with avr-objcopy: the firmware build's HEX holds exactly the bytes
// the ELF's flash segments hold, from 0; the Diecimila's boot loader sits in
// its 2 KiB boot section.
TEST(FlashCli, TheElfAndItsHexHoldTheSameFlash) {
  for (const std::string elf : {BORAM_FIRMWARE_LOGGER_ELF, BORAM_FIRMWARE_LOGGER_328P_ELF}) {
    SCOPED_TRACE(elf);
    const ElfFlashExtent e = read_elf_flash_extent(elf);
    const HexImage h = read_intel_hex(hex_of(elf));
    EXPECT_EQ(e.begin_bytes, 0u);
    EXPECT_EQ(h.begin_bytes(), 0u);
    EXPECT_EQ(h.end_bytes(), e.end_bytes);
    EXPECT_EQ(h.total_bytes(), e.total_bytes);
    EXPECT_GT(e.total_bytes, 4000u);
  }
  const HexImage boot = read_intel_hex(std::string(BORAM_ARDUINO_BOOTLOADERS_DIR) +
                                       "/atmega/ATmegaBOOT_168_diecimila.hex");
  EXPECT_EQ(boot.begin_bytes(), 0x3800u);
  EXPECT_LE(boot.end_bytes(), 0x4000u);
}

TEST(FlashSimrig, TheDiecimilasBootLoaderTakesTheLoggerElf) {
  flash_then_capture("diecimila", "diecimila", BORAM_FIRMWARE_LOGGER_ELF, "atmega168");
}

TEST(FlashSimrig, TheUnosOptibootTakesTheLoggerHex) {
  flash_then_capture("uno", "uno", hex_of(BORAM_FIRMWARE_LOGGER_328P_ELF), "atmega328p");
}

// Every refusal: exit 1 and one error: line, before avrdude runs (no pty
// is needed for them, and none is given that exists).
void expect_refused(const std::vector<std::string>& args, const std::string& says) {
  RunResult r = run_boram(args);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  std::size_t errors = 0;
  for (std::size_t at = r.err.find("error:"); at != std::string::npos;
       at = r.err.find("error:", at + 1)) {
    ++errors;
  }
  EXPECT_EQ(errors, 1u) << r.err;
  EXPECT_NE(r.err.find(says), std::string::npos) << r.err;
  EXPECT_EQ(r.out, "");
}

TEST(FlashCli, AnAtmega168ElfIsRefusedForTheUno) {
  expect_refused(
      {"flash", "--port", "/nonexistent/tty", "--board", "uno", BORAM_FIRMWARE_LOGGER_ELF},
      "built for the atmega168, not the atmega328p of --board uno");
}

// A HEX image checked against each board's flash below its boot loader:
// the last byte that fits is accepted (the avrdude command printed), one
// more is refused.
std::string hex_image(std::uint32_t bytes) {
  std::string text;
  for (std::uint32_t at = 0; at < bytes; at += 16) {
    const std::uint32_t n = std::min<std::uint32_t>(16, bytes - at);
    unsigned sum = n + (at >> 8 & 0xff) + (at & 0xff);
    text += fmt::format(":{:02X}{:04X}00", n, at & 0xffff);
    for (std::uint32_t i = 0; i < n; ++i) {
      text += "00";  // nop
    }
    text += fmt::format("{:02X}\n", (0x100 - (sum & 0xff)) & 0xff);
  }
  return text + ":00000001FF\n";
}

TEST(FlashCli, AnImageReachingIntoTheBootLoaderIsRefused) {
  TempDir dir;
  struct Case {
    const char* board;
    std::uint32_t app_bytes;  // the boards' upload.maximum_size
  };
  for (const Case c : {Case{"diecimila", 14336}, Case{"uno", 32256}, Case{"nano", 32256},
                       Case{"nano-old", 30720}}) {
    SCOPED_TRACE(c.board);
    const std::string fits = dir.file(std::string(c.board) + "-fits.hex");
    const std::string big = dir.file(std::string(c.board) + "-big.hex");
    write_text(fits, hex_image(c.app_bytes));
    write_text(big, hex_image(c.app_bytes + 1));
    RunResult ok =
        run_boram({"flash", "--port", "/dev/ttyUSB9", "--board", c.board, fits, "--dry-run"});
    EXPECT_EQ(ok.exit_code, 0) << ok.err;
    EXPECT_NE(ok.out.find("-U flash:w:" + fits + ":i"), std::string::npos) << ok.out;
    EXPECT_NE(ok.err.find("a HEX file does not say which MCU"), std::string::npos) << ok.err;
    expect_refused({"flash", "--port", "/dev/ttyUSB9", "--board", c.board, big, "--dry-run"},
                   fmt::format("more than the {} bytes of flash", c.app_bytes));
  }
}

TEST(FlashCli, AMissingFileIsRefused) {
  expect_refused({"flash", "--port", "/dev/ttyUSB9", "--board", "uno", "/nonexistent/fw.elf"},
                 "/nonexistent/fw.elf: cannot open the firmware file");
}

TEST(FlashCli, AMissingAvrdudeSaysHowToInstallIt) {
  const char* path = std::getenv("PATH");
  const std::string saved = path != nullptr ? path : "";
  ::setenv("PATH", "/nonexistent", 1);  // boram itself is run by its path
  RunResult r = run_boram(
      {"flash", "--port", "/dev/ttyUSB9", "--board", "uno", BORAM_FIRMWARE_LOGGER_328P_ELF});
  ::setenv("PATH", saved.c_str(), 1);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("error: avrdude is not installed (not on PATH): apt-get install avrdude"),
            std::string::npos)
      << r.err;
}

// A signal to boram alone while avrdude writes (issue 30, item 7): boram
// forwards it, waits for avrdude to end (so nothing writes on after boram
// has gone), and says that the board may hold a partial image and that
// flashing again fixes it. avrdude here is a stand-in that writes its pid
// and then waits as a long write would.
TEST(FlashCli, AnInterruptedFlashStopsAvrdudeAndSaysToFlashAgain) {
  TempDir dir;
  const std::string bin = dir.file("bin");
  ASSERT_EQ(::mkdir(bin.c_str(), 0755), 0);
  const std::string started = dir.file("avrdude.pid");
  write_text(bin + "/avrdude", "#!/bin/sh\necho $$ > " + started + ".tmp\nmv " + started + ".tmp " +
                                   started + "\nexec sleep 30\n");
  ASSERT_EQ(::chmod((bin + "/avrdude").c_str(), 0755), 0);
  const char* path = std::getenv("PATH");
  const std::string saved = path != nullptr ? path : "";
  ::setenv("PATH", (bin + ":" + saved).c_str(), 1);
  const std::string err = dir.file("flash.err");
  Simrig flash(
      {"flash", "--port", "/dev/ttyUSB9", "--board", "uno", BORAM_FIRMWARE_LOGGER_328P_ELF},
      BORAM_EXE, err);
  ::setenv("PATH", saved.c_str(), 1);
  const auto t0 = std::chrono::steady_clock::now();
  while (read_text(started).empty() &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(10)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const pid_t avrdude = static_cast<pid_t>(std::atol(read_text(started).c_str()));
  ASSERT_GT(avrdude, 0) << read_text(err);
  ASSERT_EQ(::kill(flash.pid(), SIGINT), 0);
  EXPECT_EQ(flash.wait(10), 1) << read_text(err);
  // avrdude has ended, and boram waited for it (no process of that pid).
  EXPECT_EQ(::kill(avrdude, 0), -1);
  EXPECT_EQ(errno, ESRCH);
  if (::kill(avrdude, 0) == 0) ::kill(avrdude, SIGKILL);
  const std::string text = read_text(err);
  EXPECT_NE(text.find("error: /dev/ttyUSB9: flashing interrupted (SIGINT): avrdude was stopped "
                      "and has ended; the board may hold a partial image of "),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("Flashing again fixes it (the boot loader is not written): boram flash "
                      "--port /dev/ttyUSB9 --board uno"),
            std::string::npos)
      << text;
}

// A board whose boot loader does not answer (the logger running with no
// boot loader under it, as on a board whose boot loader was overwritten by
// a programmer): avrdude's sync error becomes the named causes. One sync
// attempt (about 6 s) instead of avrdude's ten.
TEST(FlashSimrig, ABoardThatDoesNotAnswerNamesTheLikelyCauses) {
  TempDir dir;
  const std::string pty = dir.file("board.pty");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_328P_ELF, "--plant", kRobot, "--pty", pty});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const auto t0 = std::chrono::steady_clock::now();
  RunResult r = run_boram({"flash", "--port", pty, "--board", "uno", "--attempts", "1",
                           BORAM_FIRMWARE_LOGGER_328P_ELF});
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_LT(s, 20.0);
  for (const char* cause : {"does not answer (avrdude: not in sync)", "try diecimila", "nano-old",
                            "the port busy", "boram capture", "serial monitor", "the cable"}) {
    EXPECT_NE(r.err.find(cause), std::string::npos) << cause << "\n" << r.err;
  }
  EXPECT_EQ(r.err.find("TIOCM"), std::string::npos) << r.err;
}

// The wrong board for the chip: a Diecimila given as an Uno. On a board the
// Uno's 115200 baud would not reach ATmegaBOOT's 19200 (no sync, above);
// the pty carries any rate, so avrdude gets in and reads the ATmega168's
// signature, 1E 94 06 (the data sheet's), and the message names the board
// to give.
TEST(FlashSimrig, AnotherChipIsNamedWithItsBoard) {
  TempDir dir;
  const std::string pty = dir.file("board.pty");
  Simrig rig({"--bootloader", "diecimila", "--plant", kRobot, "--pty", pty});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  RunResult r = run_boram({"flash", "--port", pty, "--board", "uno", "--attempts", "1",
                           BORAM_FIRMWARE_LOGGER_328P_ELF});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("the chip on the board is an atmega168 (signature 0x1e9406), not the "
                       "atmega328p of --board uno: give --board diecimila"),
            std::string::npos)
      << r.err;
}

// A fresh board: only the boot loader, flash erased below it, no host. On
// the chip the erased words (0xFFFF) run through to the boot loader at the
// top, which starts the "sketch" again; simavr runs them the same way, and
// the rig must keep running, not crash.
TEST(FlashSimrig, AFreshBoardRunsItsBootLoaderForEver) {
  for (const char* board : {"diecimila", "uno", "nano-old"}) {
    SCOPED_TRACE(board);
    TempDir dir;
    const std::string pty = dir.file("board.pty");
    const std::string err = dir.file("rig.err");
    Simrig rig(
        {"--bootloader", board, "--plant", kRobot, "--pty", pty, "--duration", "2", "--fast"},
        BORAM_SIMRIG_EXE, err);
    ASSERT_EQ(rig.first_line(10), "ready " + pty);
    EXPECT_EQ(rig.wait(30), 0);
  }
}

// Debian's optiboot_atmega328.hex (arduino-core-avr, built with avr-gcc
// 5.4) is 532 bytes: 20 past the end of the 328P's flash. The rig refuses
// it, naming where it ends (its --bootloader uno is optiboot built from the
// same source to 512 bytes, cmake/simrig.cmake).
TEST(FlashSimrig, ABootLoaderThatOverflowsItsSectionIsRefused) {
  TempDir dir;
  const std::string debian_optiboot =
      std::string(BORAM_ARDUINO_BOOTLOADERS_DIR) + "/optiboot/optiboot_atmega328.hex";
  RunResult r =
      run_program(BORAM_SIMRIG_EXE, {"--bootloader", debian_optiboot, "--mcu", "atmega328p",
                                     "--plant", kRobot, "--pty", dir.file("board.pty")});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("from 0x7E00 to 0x8014, outside the atmega328p's boot section"),
            std::string::npos)
      << r.err;
}

// A boot loader whose chunk starts at 0xFFFFFFF0 and ends past 4 GiB: its
// end wraps to 0x10 in 32 bits, which passed the boot-section check and
// copied 32 bytes outside simavr's flash. Refused, before anything is copied,
// in process (where the sanitizer build also sees that the MCU the rig had
// made is freed) and by boram-simrig.
TEST(FlashSimrig, ABootLoaderEndingPastFourGibibytesIsRefused) {
  TempDir dir;
  const std::string hex = dir.file("wrap.hex");
  write_text(hex,
             ":02000004FFFFFC\n"
             ":20FFF0000000000000000000000000000000000000000000000000000000000000000000F1\n"
             ":00000001FF\n");
  const std::string says =
      "wrap.hex: holds bytes from 0xFFFFFFF0 to 0x100000010, outside the atmega328p's boot "
      "section (0x7E00 to 0x8000)";
  try {
    simrig::AvrRig rig("", "atmega328p", "", simrig::BootLoader{hex, 0x7E00});
    ADD_FAILURE() << "the rig took the boot loader";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
  }
  RunResult r = run_program(BORAM_SIMRIG_EXE, {"--bootloader", hex, "--mcu", "atmega328p",
                                               "--plant", kRobot, "--pty", dir.file("board.pty")});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find(says), std::string::npos) << r.err;
}

// Every failure after the rig has made its MCU (a firmware simavr cannot
// read, a boot loader that is missing or does not fit) throws from the
// constructor, whose destructor then never runs: the MCU and the ELF's
// buffers must be freed all the same (the sanitizer build's LeakSanitizer
// fails this test otherwise).
TEST(FlashSimrig, ARigThatFailsToStartFreesItsMcu) {
  TempDir dir;
  const std::string missing = dir.file("none.hex");
  EXPECT_THROW(
      simrig::AvrRig(BORAM_FIRMWARE_LOGGER_328P_ELF, "", "", simrig::BootLoader{missing, 0x7E00}),
      Error);
  EXPECT_THROW(simrig::AvrRig("", "atmega168", "", simrig::BootLoader{missing, 0x3800}), Error);
  // A boot section start that is not in the MCU's flash.
  const std::string boot =
      std::string(BORAM_ARDUINO_BOOTLOADERS_DIR) + "/atmega/ATmegaBOOT_168_diecimila.hex";
  EXPECT_THROW(simrig::AvrRig("", "atmega168", "", simrig::BootLoader{boot, 0x4000}), Error);
}

}  // namespace flash_simrig_test
}  // namespace boram::testing

#endif
