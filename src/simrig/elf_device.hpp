// Which AVR a firmware ELF is built for: the device record avr-libc's start-up
// code puts in every ELF it links (the `.note.gnu.avr.deviceinfo` note: the
// device's name, its flash, RAM and EEPROM), and the MCUs boram-simrig runs.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace boram::simrig {

struct ElfDevice {
  std::string name;  // avr-gcc's -mmcu name, e.g. "atmega168"
  std::uint32_t flash_bytes = 0, ram_bytes = 0, eeprom_bytes = 0;
};

// The ELF's device record; nullopt when it has none (an ELF linked without
// avr-libc's start-up code). Throws boram::Error naming the file when it is
// not a readable ELF or its record is malformed.
std::optional<ElfDevice> read_elf_device(const std::string& elf_path);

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

}  // namespace boram::simrig
