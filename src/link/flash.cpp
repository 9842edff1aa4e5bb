#include "link/flash.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <utility>

#include "core/error.hpp"
#include "formats/elf_device.hpp"
#include "formats/intel_hex.hpp"

namespace boram {

const ArduinoBoard& flash_board(const std::string& name) {
  if (const ArduinoBoard* b = find_arduino_board(name)) return *b;
  throw Error(
      fmt::format("--board {}: not a board boram flashes ({})", name, arduino_board_list()));
}

FlashImage check_flash_image(const std::string& path, const ArduinoBoard& board) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(fmt::format("{}: cannot open the firmware file", path));
  char head[4] = {};
  in.read(head, sizeof head);
  FlashImage image;
  image.path = path;
  if (in.gcount() == 4 && head[0] == 0x7f && head[1] == 'E' && head[2] == 'L' && head[3] == 'F') {
    image.elf = true;
    const std::optional<ElfDevice> dev = read_elf_device(path);
    if (dev && !dev->name.empty()) {
      image.mcu = dev->name;
      if (dev->name != board.mcu) {
        std::string boards;
        for (const ArduinoBoard& b : arduino_boards()) {
          if (b.mcu == dev->name) boards += (boards.empty() ? "" : " or ") + b.name;
        }
        throw Error(fmt::format(
            "{}: built for the {}, not the {} of --board {}; rebuild it for the {} (the "
            "firmware's {} target, or scripts/build-balance-firmware.sh --mcu {}){}",
            path, dev->name, board.mcu, board.name, board.mcu, board.mcu, board.mcu,
            boards.empty() ? std::string() : ", or give --board " + boards));
      }
    } else {
      image.warnings.push_back(fmt::format(
          "{}: the ELF does not say which MCU it is built for (no .note.gnu.avr.deviceinfo); "
          "only its size is checked against the {}",
          path, board.mcu));
    }
    const ElfFlashExtent e = read_elf_flash_extent(path);
    image.end_bytes = e.end_bytes;
    image.total_bytes = e.total_bytes;
  } else if (in.gcount() >= 1 && head[0] == ':') {
    const HexImage hex = read_intel_hex(path);
    image.end_bytes = hex.end_bytes();
    image.total_bytes = hex.total_bytes();
    image.warnings.push_back(fmt::format(
        "{}: a HEX file does not say which MCU it is built for; only its size and addresses are "
        "checked (give the .elf to have its MCU checked against the {})",
        path, board.mcu));
  } else {
    throw Error(fmt::format(
        "{}: neither an ELF nor an Intel HEX file (give the firmware build's .elf or .hex)", path));
  }
  if (image.end_bytes > board.boot_start_bytes) {
    throw Error(fmt::format(
        "{}: {} bytes reaching 0x{:04X}: more than the {} bytes of flash the {} has below its "
        "boot loader",
        path, image.total_bytes, image.end_bytes, board.boot_start_bytes, board.description));
  }
  return image;
}

std::vector<std::string> avrdude_args(const ArduinoBoard& board, const std::string& port,
                                      const FlashImage& image, int attempts) {
  std::vector<std::string> args{
      "-c", "arduino", "-p", board.avrdude_part, "-b", std::to_string(board.baud), "-P", port};
  if (attempts > 0) {
    args.push_back("-x");
    args.push_back(fmt::format("attempts={}", attempts));
  }
  // Debian's avrdude 7.1 reads ELF (it links libelf): the ELF goes as it is.
  args.push_back("-U");
  args.push_back(fmt::format("flash:w:{}:{}", image.path, image.elf ? "e" : "i"));
  return args;
}

std::string avrdude_failure_message(const std::string& out, const ArduinoBoard& board,
                                    const std::string& port) {
  auto has = [&out](const char* s) { return out.find(s) != std::string::npos; };
  // avrdude's first "error" line, for what the classes below do not cover.
  std::string first_error;
  {
    std::stringstream lines(out);
    std::string line;
    while (std::getline(lines, line)) {
      if (line.find("error") != std::string::npos && line.find("TIOCM") == std::string::npos) {
        first_error = line;
        break;
      }
    }
  }
  if (has("cannot open port") || has("can't open device")) {
    return fmt::format(
        "{}: avrdude cannot open the port ({}): is the board plugged in (boram ports lists the "
        "ports), and may you open it (the dialout group: adduser $USER dialout, then log in "
        "again)?",
        port, first_error);
  }
  if (has("not in sync") || has("programmer is not responding")) {
    std::string other;
    for (const ArduinoBoard& b : arduino_boards()) {
      if (b.name != board.name && b.baud != board.baud) {
        other += fmt::format("{}{} ({} baud)", other.empty() ? "" : ", ", b.name, b.baud);
      }
    }
    return fmt::format(
        "{}: the board's boot loader does not answer (avrdude: not in sync) at the {}'s {} "
        "baud; likely causes: the wrong --board (try {}; a Nano bought before 2018, or a "
        "clone, often has the old boot loader: nano-old), the port busy (close boram capture, "
        "the Arduino serial monitor or anything else that has it open), or the cable or port "
        "(a USB cable that carries data; boram ports shows which port is the board)",
        port, board.name, board.baud, other);
  }
  if (has("expected signature")) {
    // The signature avrdude read, as the chip it names.
    static const std::pair<const char*, const char*> kChips[] = {
        {"0x1e9406", "atmega168"}, {"0x1e940b", "atmega168p"}, {"0x1e950f", "atmega328p"},
        {"0x1e9514", "atmega328"}, {"0x1e9307", "atmega8"},    {"0x1e9801", "atmega2560"}};
    std::string chip, boards;
    const std::size_t at = out.find("device signature = ");
    if (at != std::string::npos) {
      const std::string sig = out.substr(at + 19, 8);
      chip = "signature " + sig;
      for (const auto& [code, mcu] : kChips) {
        if (sig == code) chip = fmt::format("an {} (signature {})", mcu, sig);
        if (sig != code) continue;
        for (const ArduinoBoard& b : arduino_boards()) {
          if (b.mcu == mcu) boards += (boards.empty() ? "" : " or ") + b.name;
        }
      }
    }
    return fmt::format("{}: the chip on the board is {}, not the {} of --board {}: {}", port,
                       chip.empty() ? std::string("another MCU (") + first_error + ")" : chip,
                       board.mcu, board.name,
                       boards.empty()
                           ? std::string("boram flash has no board with that chip")
                           : "give --board " + boards + " (and a firmware built for it)");
  }
  if (has("verification mismatch") || has("verification error")) {
    return fmt::format(
        "{}: the flash read back differs from the firmware written ({}): flash again; if it "
        "keeps failing the board's flash is worn or the line is noisy",
        port, first_error);
  }
  return fmt::format("{}: avrdude failed: {}", port,
                     first_error.empty() ? std::string("see its output above") : first_error);
}

}  // namespace boram
