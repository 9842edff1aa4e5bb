#include "formats/boards.hpp"

namespace boram {

const std::vector<ArduinoBoard>& arduino_boards() {
  static const std::vector<ArduinoBoard> boards{
#define BORAM_MCU(...)
#define BORAM_BOARD(name, description, mcu, part, baud, boot_start, optiboot, hex) \
  {name, description, mcu, part, baud, boot_start, optiboot, hex},
#include "formats/boards.def"
#undef BORAM_BOARD
#undef BORAM_MCU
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
  static const std::vector<AvrMcu> mcus{
#define BORAM_BOARD(...)
#define BORAM_MCU(name, flash, ram, smallest_boot, sketch_flash, sketch_ram, tag, sub) \
  {name, flash, ram, smallest_boot, sketch_flash, sketch_ram, tag, sub},
#include "formats/boards.def"
#undef BORAM_MCU
#undef BORAM_BOARD
  };
  return mcus;
}

const AvrMcu* find_avr_mcu(const std::string& name) {
  for (const AvrMcu& m : avr_mcus()) {
    if (m.name == name) return &m;
  }
  return nullptr;
}

}  // namespace boram
