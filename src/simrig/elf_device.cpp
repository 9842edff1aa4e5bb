#include "simrig/elf_device.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <gelf.h>
#include <libelf.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>

#include "core/error.hpp"

namespace boram::simrig {
namespace {

constexpr const char* kNoteSection = ".note.gnu.avr.deviceinfo";

std::uint32_t u32_at(const std::uint8_t* p) {  // the AVR ELF is little-endian
  return static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8 |
         static_cast<std::uint32_t>(p[2]) << 16 | static_cast<std::uint32_t>(p[3]) << 24;
}

// The note's descriptor (avr-libc crt1/gcrt1.S): flash start and size, RAM
// start and size, EEPROM start and size (six words), then a table of string
// offsets whose first word is the table's own size in bytes and whose second
// is the device name's offset in the string table that follows it.
ElfDevice parse_desc(const std::string& path, const std::uint8_t* d, std::size_t n) {
  auto bad = [&path](const char* what) {
    return Error(fmt::format("{}: its {} note is malformed ({})", path, kNoteSection, what));
  };
  if (n < 32) throw bad("too short");
  ElfDevice dev;
  dev.flash_bytes = u32_at(d + 4);
  dev.ram_bytes = u32_at(d + 12);
  dev.eeprom_bytes = u32_at(d + 20);
  const std::uint32_t table_bytes = u32_at(d + 24);
  const std::uint32_t name_offset = u32_at(d + 28);
  if (table_bytes < 8 || 24 + static_cast<std::size_t>(table_bytes) > n) throw bad("offset table");
  const std::size_t strtab = 24 + table_bytes;
  if (strtab + name_offset >= n) throw bad("device name offset");
  const char* name = reinterpret_cast<const char*>(d + strtab + name_offset);
  dev.name.assign(name, strnlen(name, n - strtab - name_offset));
  return dev;
}

}  // namespace

std::optional<ElfDevice> read_elf_device(const std::string& elf_path) {
  if (elf_version(EV_CURRENT) == EV_NONE) throw Error("libelf is out of date");
  const int fd = ::open(elf_path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(fmt::format("{}: cannot open the firmware file", elf_path));
  Elf* elf = elf_begin(fd, ELF_C_READ, nullptr);
  struct Closer {
    int fd;
    Elf* elf;
    ~Closer() {
      if (elf != nullptr) elf_end(elf);
      ::close(fd);
    }
  } closer{fd, elf};
  std::size_t names = 0;
  if (elf == nullptr || elf_kind(elf) != ELF_K_ELF || elf_getshdrstrndx(elf, &names) != 0) {
    throw Error(fmt::format("{}: not a readable ELF file", elf_path));
  }
  for (Elf_Scn* scn = elf_nextscn(elf, nullptr); scn != nullptr; scn = elf_nextscn(elf, scn)) {
    GElf_Shdr shdr;
    if (gelf_getshdr(scn, &shdr) == nullptr) continue;
    const char* name = elf_strptr(elf, names, shdr.sh_name);
    if (name == nullptr || std::strcmp(name, kNoteSection) != 0) continue;
    Elf_Data* data = elf_getdata(scn, nullptr);
    if (data == nullptr || data->d_buf == nullptr) break;
    // The section holds one note: name size, descriptor size, type, the
    // name ("AVR", padded to four bytes), the descriptor.
    const auto* p = static_cast<const std::uint8_t*>(data->d_buf);
    const std::size_t n = data->d_size;
    if (n < 12) break;
    const std::size_t name_bytes = (u32_at(p) + 3u) & ~std::size_t{3};
    const std::size_t desc_bytes = u32_at(p + 4);
    if (12 + name_bytes + desc_bytes > n) {
      throw Error(fmt::format("{}: its {} note is malformed (sizes)", elf_path, kNoteSection));
    }
    return parse_desc(elf_path, p + 12 + name_bytes, desc_bytes);
  }
  return std::nullopt;
}

std::string read_elf_imu(const std::string& elf_path) {
  if (elf_version(EV_CURRENT) == EV_NONE) throw Error("libelf is out of date");
  const int fd = ::open(elf_path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(fmt::format("{}: cannot open the firmware file", elf_path));
  Elf* elf = elf_begin(fd, ELF_C_READ, nullptr);
  struct Closer {
    int fd;
    Elf* elf;
    ~Closer() {
      if (elf != nullptr) elf_end(elf);
      ::close(fd);
    }
  } closer{fd, elf};
  std::size_t names = 0;
  if (elf == nullptr || elf_kind(elf) != ELF_K_ELF || elf_getshdrstrndx(elf, &names) != 0) {
    throw Error(fmt::format("{}: not a readable ELF file", elf_path));
  }
  for (Elf_Scn* scn = elf_nextscn(elf, nullptr); scn != nullptr; scn = elf_nextscn(elf, scn)) {
    GElf_Shdr shdr;
    if (gelf_getshdr(scn, &shdr) == nullptr) continue;
    const char* name = elf_strptr(elf, names, shdr.sh_name);
    if (name == nullptr || std::strcmp(name, ".boram.imu") != 0) continue;
    Elf_Data* data = elf_getdata(scn, nullptr);
    if (data == nullptr || data->d_buf == nullptr) return "";
    const char* text = static_cast<const char*>(data->d_buf);
    return std::string(text, strnlen(text, data->d_size));
  }
  return "";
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
          elf_path, kNoteSection, fmt::join(mcus, " or ")));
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
