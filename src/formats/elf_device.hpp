// Which AVR a firmware ELF is built for: the device record avr-libc's start-up
// code puts in every ELF it links (the `.note.gnu.avr.deviceinfo` note: the
// device's name, its flash, RAM and EEPROM), and how much flash its program
// takes. Read by boram-simrig (which MCU to simulate) and boram flash (which
// board it fits).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace boram {

struct ElfDevice {
  std::string name;  // avr-gcc's -mmcu name, e.g. "atmega168"
  std::uint32_t flash_bytes = 0, ram_bytes = 0, eeprom_bytes = 0;
};

// The ELF's device record; nullopt when it has none (an ELF linked without
// avr-libc's start-up code). Throws boram::Error naming the file when it is
// not a readable ELF or its record is malformed.
std::optional<ElfDevice> read_elf_device(const std::string& elf_path);

// The bytes of the ELF's section `section` (empty when it has no contents),
// nullopt when the ELF has no such section. Throws boram::Error naming the
// file when it is not a readable ELF.
std::optional<std::vector<std::uint8_t>> read_elf_section(const std::string& elf_path,
                                                          const std::string& section);

// The section `section` read as a NUL-terminated string (its bytes up to the
// first NUL, or all of them), "" when it has no contents, nullopt when the
// ELF has no such section: the names boram's firmwares put in their ELF
// (src/onboard/boram_board.h's .boram.wiring, boram_mpu6050.h's .boram.imu).
// Throws as read_elf_section.
std::optional<std::string> read_elf_section_string(const std::string& elf_path,
                                                   const std::string& section);

// The bytes an ELF puts in flash: its loadable segments below the AVR's data
// space (0x800000), that is .text and .data's initial values. `end_bytes`:
// one past the highest flash address written (what must fit below a boot
// loader).
struct ElfFlashExtent {
  std::uint32_t begin_bytes = 0;
  std::uint64_t end_bytes = 0;  // 64 bits: a crafted segment may end past 4 GiB
  std::uint64_t total_bytes = 0;
};
// Throws boram::Error naming the file when it is not a readable ELF or
// writes nothing to flash.
ElfFlashExtent read_elf_flash_extent(const std::string& elf_path);

}  // namespace boram
