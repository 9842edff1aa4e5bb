#include "simrig/elf_device.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cstring>
#include <optional>

#include "core/error.hpp"
#include "formats/boards.hpp"
#include "formats/elf_device.hpp"
#include "onboard/boram_wiring.h"

namespace boram::simrig {

std::optional<std::string> read_elf_wiring(const std::string& elf_path) {
  return read_elf_section_string(elf_path, ".boram.wiring");
}

const std::vector<std::string>& supported_wirings() {
  static const std::vector<std::string> wirings{BORAM_L293D_NAME, BORAM_TB6612_NAME};
  return wirings;
}

namespace {
bool is_supported_wiring(const std::string& wiring) {
  const auto& wirings = supported_wirings();
  return std::find(wirings.begin(), wirings.end(), wiring) != wirings.end();
}
bool is_supported_mcu(const std::string& mcu) {
  const auto& mcus = supported_mcus();
  return std::find(mcus.begin(), mcus.end(), mcu) != mcus.end();
}
}  // namespace

void check_wiring(const std::string& requested) {
  if (!is_supported_wiring(requested)) {
    throw Error(fmt::format("--wiring {}: the rig decodes {} only", requested,
                            fmt::join(supported_wirings(), ", ")));
  }
}

void check_mcu(const std::string& requested) {
  if (!is_supported_mcu(requested)) {
    throw Error(fmt::format("--mcu {}: the rig simulates {} only", requested,
                            fmt::join(supported_mcus(), ", ")));
  }
}

std::string choose_wiring(const std::string& elf_path, const std::string& requested) {
  const auto& wirings = supported_wirings();
  if (!requested.empty()) check_wiring(requested);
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
  if (!is_supported_wiring(*own)) {
    throw Error(fmt::format("{}: built for the {} wiring; the rig decodes {} only", elf_path, *own,
                            fmt::join(wirings, ", ")));
  }
  return *own;
}

std::string read_elf_imu(const std::string& elf_path) {
  return read_elf_section_string(elf_path, ".boram.imu").value_or("");
}

const std::vector<std::string>& supported_mcus() {
  static const std::vector<std::string> mcus = [] {
    std::vector<std::string> names;
    for (const AvrMcu& m : avr_mcus()) names.push_back(m.name);
    return names;
  }();
  return mcus;
}

std::string choose_mcu(const std::string& elf_path, const std::string& requested) {
  const auto& mcus = supported_mcus();
  if (!requested.empty()) check_mcu(requested);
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
  if (!is_supported_mcu(dev->name)) {
    throw Error(fmt::format("{}: built for the {}; the rig simulates {} only", elf_path, dev->name,
                            fmt::join(mcus, ", ")));
  }
  return dev->name;
}

}  // namespace boram::simrig
