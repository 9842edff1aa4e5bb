// The Arduino boards boram flashes and boram-simrig emulates, and the AVRs
// they carry, in one table (formats/boards.def, which the firmware's build
// reads too): each board's MCU, the boot loader it ships with,
// where that boot loader's section starts and the rate it speaks at (the
// Arduino core's boards.txt: upload.maximum_size, upload.speed,
// bootloader.file). Used by link/flash (avrdude's settings, the image's
// size check), boram flash's --board and boram-simrig's --bootloader.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace boram {

struct ArduinoBoard {
  std::string name;          // diecimila, uno, nano, nano-old
  std::string description;   // for messages
  std::string mcu;           // avr-gcc's -mmcu name (the ELF's device note) and simavr's
  std::string avrdude_part;  // avrdude -p
  int baud = 0;              // the boot loader's rate, avrdude -b
  // The boot section's start (a byte address, the BOOTSZ fuses): the flash
  // below it is the sketch's.
  std::uint32_t boot_start_bytes = 0;
  bool optiboot = false;        // optiboot, else ATmegaBOOT
  std::string boot_loader_hex;  // its file under the core's hardware/arduino/avr/bootloaders/
};

const std::vector<ArduinoBoard>& arduino_boards();
// nullptr for a name not in the table.
const ArduinoBoard* find_arduino_board(const std::string& name);
std::vector<std::string> arduino_board_names();
// "diecimila, uno, nano, nano-old" (with `separator` between).
std::string arduino_board_list(const std::string& separator = ", ");

// The AVRs the boards carry (at 16 MHz).
struct AvrMcu {
  std::string name;  // avr-gcc's -mmcu name and simavr's
  std::uint32_t flash_bytes = 0;
  std::uint32_t ram_bytes = 0;
  std::uint32_t smallest_boot_bytes = 0;  // BOOTSZ's smallest section; the others double it
  // Every firmware built for this MCU is held to these (the build fails
  // beyond them): the flash below the lowest boot loader of the boards that
  // carry it, and the RAM less 256 bytes for the stack.
  std::uint32_t sketch_flash_bytes = 0;
  std::uint32_t sketch_ram_bytes = 0;
  std::string board_tag, board_sub;  // Arduino.mk's BOARD_TAG and BOARD_SUB
};

const std::vector<AvrMcu>& avr_mcus();
// nullptr for a name not in the table.
const AvrMcu* find_avr_mcu(const std::string& name);

}  // namespace boram
