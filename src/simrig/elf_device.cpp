#include "simrig/elf_device.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <optional>

#include "core/error.hpp"
#include "formats/elf_device.hpp"

namespace boram::simrig {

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
