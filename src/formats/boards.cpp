#include "formats/boards.hpp"

namespace boram {

const std::vector<ArduinoBoard>& arduino_boards() {
  // The boot loader takes the top of flash: ATmegaBOOT 2 KiB, optiboot 512
  // bytes.
  static const std::vector<ArduinoBoard> boards{
      {"diecimila", "Diecimila (ATmega168, ATmegaBOOT)", "atmega168", "atmega168", 19200, 0x3800,
       false, "atmega/ATmegaBOOT_168_diecimila.hex"},
      {"uno", "Uno (ATmega328P, optiboot)", "atmega328p", "atmega328p", 115200, 0x7E00, true,
       "optiboot/optiboot_atmega328.hex"},
      {"nano", "Nano (ATmega328P, optiboot: the boot loader Nanos ship with since 2018)",
       "atmega328p", "atmega328p", 115200, 0x7E00, true, "optiboot/optiboot_atmega328.hex"},
      {"nano-old", "Nano with the old boot loader (ATmega328P, ATmegaBOOT)", "atmega328p",
       "atmega328p", 57600, 0x7800, false, "atmega/ATmegaBOOT_168_atmega328.hex"},
  };
  return boards;
}

const ArduinoBoard* find_arduino_board(const std::string& name) {
  for (const ArduinoBoard& b : arduino_boards()) {
    if (b.name == name) return &b;
  }
  return nullptr;
}

std::vector<std::string> arduino_board_names() {
  std::vector<std::string> names;
  for (const ArduinoBoard& b : arduino_boards()) names.push_back(b.name);
  return names;
}

std::string arduino_board_list(const std::string& separator) {
  std::string list;
  for (const ArduinoBoard& b : arduino_boards()) list += (list.empty() ? "" : separator) + b.name;
  return list;
}

const std::vector<AvrMcu>& avr_mcus() {
  // The data sheet (ATmega48A/PA/88A/PA/168A/PA/328/P): 16 and 32 KiB of
  // flash, boot sections of 128 or 256 words and up to eight times that.
  static const std::vector<AvrMcu> mcus{{"atmega168", 16384, 256}, {"atmega328p", 32768, 512}};
  return mcus;
}

const AvrMcu* find_avr_mcu(const std::string& name) {
  for (const AvrMcu& m : avr_mcus()) {
    if (m.name == name) return &m;
  }
  return nullptr;
}

}  // namespace boram
