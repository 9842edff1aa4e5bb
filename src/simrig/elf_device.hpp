// The MCUs boram-simrig runs, and which of them to run an ELF on (from the
// device record formats/elf_device.hpp reads), and the wiring an ELF is
// built for.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace boram::simrig {

// The IMU the firmware is built for, from its `.boram.imu` section (a
// non-loaded section src/onboard/boram_mpu6050.h puts in the MPU-6050
// builds): "mpu6050", or "" for the analog IMU (no such section). Throws
// boram::Error naming the file when it is not a readable ELF.
std::string read_elf_imu(const std::string& elf_path);

// The MCUs the rig simulates (simavr's names, at 16 MHz): the ATmega168 of the
// Diecimila and the ATmega328P of the Uno and the Nano.
const std::vector<std::string>& supported_mcus();

// The MCU to simulate `elf_path` on: `requested` (empty: the ELF's own)
// checked against the ELF's record. Throws boram::Error, naming the file and
// what to do, for an MCU the rig does not simulate, a request the ELF was not
// built for, or an ELF that does not say and no request.
std::string choose_mcu(const std::string& elf_path, const std::string& requested);

// The wiring a firmware ELF is built for (src/onboard/boram_wiring.h): the
// name boram_board.h puts in its `.boram.wiring` section, nullopt when the
// ELF has no such section. Throws boram::Error naming the file when it is not
// a readable ELF.
std::optional<std::string> read_elf_wiring(const std::string& elf_path);

// The wirings the rig decodes: "l293d" (the paper's) and "tb6612" (an Uno
// with a TB6612FNG).
const std::vector<std::string>& supported_wirings();

// Throw boram::Error, naming --wiring (--mcu) and what the rig supports, for
// a wiring (an MCU) the rig does not decode (simulate).
void check_wiring(const std::string& requested);
void check_mcu(const std::string& requested);

// The wiring to decode `elf_path`'s pins with: `requested` (empty: the ELF's
// own) checked against the ELF's section, as choose_mcu does for the MCU.
std::string choose_wiring(const std::string& elf_path, const std::string& requested);

}  // namespace boram::simrig
