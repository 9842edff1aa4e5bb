#include "simrig/elf_device.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cstring>
#include <optional>

#include "core/error.hpp"
#include "formats/elf_device.hpp"
#include "onboard/boram_wiring.h"

namespace boram::simrig {

std::optional<std::string> read_elf_wiring(const std::string& elf_path) {
  const auto bytes = read_elf_section(elf_path, ".boram.wiring");
  if (!bytes) return std::nullopt;
  if (bytes->empty()) return std::string();
  const char* text = reinterpret_cast<const char*>(bytes->data());
  return std::string(text, strnlen(text, bytes->size()));
}

const std::vector<std::string>& supported_wirings() {
  static const std::vector<std::string> wirings{BORAM_L293D_NAME, BORAM_TB6612_NAME};
  return wirings;
}

std::string choose_wiring(const std::string& elf_path, const std::string& requested) {
  const auto& wirings = supported_wirings();
  auto supported = [&wirings](const std::string& w) {
    return std::find(wirings.begin(), wirings.end(), w) != wirings.end();
  };
  if (!requested.empty() && !supported(requested)) {
    throw Error(
        fmt::format("--wiring {}: the rig decodes {} only", requested, fmt::join(wirings, ", ")));
  }
  const std::optional<std::string> own = read_elf_wiring(elf_path);
  if (!own || own->empty()) {
    if (requested.empty()) {
      throw Error(fmt::format(
          "{}: the ELF does not say which wiring it is built for (no .boram.wiring section, "
          "which src/onboard/boram_board.h writes); give --wiring ({})",
          elf_path, fmt::join(wirings, " or ")));
    }
    return requested;
  }
  if (!requested.empty() && requested != *own) {
    throw Error(
        fmt::format("{}: built for the {} wiring, not the {} of --wiring; rebuild it with "
                    "that wiring (src/onboard/boram_wiring.h) or drop --wiring",
                    elf_path, *own, requested));
  }
  if (!supported(*own)) {
    throw Error(fmt::format("{}: built for the {} wiring; the rig decodes {} only", elf_path, *own,
                            fmt::join(wirings, ", ")));
  }
  return *own;
}

std::string read_elf_imu(const std::string& elf_path) {
  const auto bytes = read_elf_section(elf_path, ".boram.imu");
  if (!bytes || bytes->empty()) return "";
  const char* text = reinterpret_cast<const char*>(bytes->data());
  return std::string(text, strnlen(text, bytes->size()));
}

const std::vector<std::string>& supported_mcus() {
  static const std::vector<std::string> mcus{"atmega168", "atmega328p"};
  return mcus;
}

std::string choose_mcu(const std::string& elf_path, const std::string& requested) {
  const auto& mcus = supported_mcus();
  auto supported = [&mcus](const std::string& m) {
    return std::find(mcus.begin(), mcus.end(), m) != mcus.end();
  };
  if (!requested.empty() && !supported(requested)) {
    throw Error(
        fmt::format("--mcu {}: the rig simulates {} only", requested, fmt::join(mcus, ", ")));
  }
  const std::optional<ElfDevice> dev = read_elf_device(elf_path);
  if (!dev || dev->name.empty()) {
    if (requested.empty()) {
      throw Error(fmt::format(
          "{}: the ELF does not say which MCU it is built for (no {} note); give --mcu ({})",
          elf_path, ".note.gnu.avr.deviceinfo", fmt::join(mcus, " or ")));
    }
    return requested;
  }
  if (!requested.empty() && requested != dev->name) {
    throw Error(
        fmt::format("{}: built for the {}, not the {} of --mcu; rebuild it for the {} "
                    "or drop --mcu",
                    elf_path, dev->name, requested, requested));
  }
  if (!supported(dev->name)) {
    throw Error(fmt::format("{}: built for the {}; the rig simulates {} only", elf_path, dev->name,
                            fmt::join(mcus, ", ")));
  }
  return dev->name;
}

}  // namespace boram::simrig
