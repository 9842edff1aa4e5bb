// Writing a firmware to an Arduino through its boot loader with avrdude
// (Debian's avrdude 7.1, programmer `arduino`: the STK500v1 protocol that
// ATmegaBOOT and optiboot speak): each board's settings, the checks of the
// image against the board before avrdude runs, avrdude's command line, and
// what its failures mean (docs/firmware.md, "Flashing").
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "formats/boards.hpp"

namespace boram {

// The board of --board (formats/boards.hpp). Throws boram::Error listing the
// boards for an unknown name.
const ArduinoBoard& flash_board(const std::string& name);

struct FlashImage {
  std::string path;
  bool elf = false;  // else Intel HEX
  std::string mcu;   // the ELF's device note; empty for a HEX or a silent ELF
  std::uint64_t end_bytes = 0, total_bytes = 0;  // 64 bits: see HexImage::end_bytes
  std::vector<std::string> warnings;
};

// Reads `path` (an ELF or an Intel HEX file) and checks it against `board`:
// the ELF's MCU, and that the image ends below the boot loader. A HEX file
// does not say its MCU: only its size and addresses are checked (a warning
// says so). Throws boram::Error naming the file and what to do.
FlashImage check_flash_image(const std::string& path, const ArduinoBoard& board);

// avrdude's arguments (without the program): `attempts` > 0 sets the arduino
// programmer's sync attempts (-x attempts=N; avrdude's own default is 10).
std::vector<std::string> avrdude_args(const ArduinoBoard& board, const std::string& port,
                                      const FlashImage& image, int attempts);

// The one-line message for a failed avrdude run, from what it printed: the
// likely causes and what to try.
std::string avrdude_failure_message(const std::string& avrdude_output, const ArduinoBoard& board,
                                    const std::string& port);

}  // namespace boram
