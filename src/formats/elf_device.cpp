#include "formats/elf_device.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <gelf.h>
#include <libelf.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>

#include "core/error.hpp"

namespace boram {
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

// An ELF file open through libelf, closed with it.
struct OpenElf {
  int fd = -1;
  Elf* elf = nullptr;
  explicit OpenElf(const std::string& path) {
    if (elf_version(EV_CURRENT) == EV_NONE) throw Error("libelf is out of date");
    fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throw Error(fmt::format("{}: cannot open the firmware file", path));
    elf = elf_begin(fd, ELF_C_READ, nullptr);
    if (elf == nullptr || elf_kind(elf) != ELF_K_ELF) {
      close();
      throw Error(fmt::format("{}: not a readable ELF file", path));
    }
  }
  ~OpenElf() { close(); }
  void close() {
    if (elf != nullptr) elf_end(elf);
    elf = nullptr;
    if (fd >= 0) ::close(fd);
    fd = -1;
  }
  OpenElf(const OpenElf&) = delete;
  OpenElf& operator=(const OpenElf&) = delete;
};

}  // namespace

std::optional<std::vector<std::uint8_t>> read_elf_section(const std::string& elf_path,
                                                          const std::string& section) {
  const OpenElf file(elf_path);
  Elf* elf = file.elf;
  std::size_t names = 0;
  if (elf_getshdrstrndx(elf, &names) != 0) {
    throw Error(fmt::format("{}: not a readable ELF file", elf_path));
  }
  for (Elf_Scn* scn = elf_nextscn(elf, nullptr); scn != nullptr; scn = elf_nextscn(elf, scn)) {
    GElf_Shdr shdr;
    if (gelf_getshdr(scn, &shdr) == nullptr) continue;
    const char* name = elf_strptr(elf, names, shdr.sh_name);
    if (name == nullptr || section != name) continue;
    Elf_Data* data = elf_getdata(scn, nullptr);
    if (data == nullptr || data->d_buf == nullptr) return std::vector<std::uint8_t>{};
    const auto* p = static_cast<const std::uint8_t*>(data->d_buf);
    return std::vector<std::uint8_t>(p, p + data->d_size);
  }
  return std::nullopt;
}

std::optional<ElfDevice> read_elf_device(const std::string& elf_path) {
  const auto bytes = read_elf_section(elf_path, kNoteSection);
  if (!bytes || bytes->size() < 12) return std::nullopt;
  // The section holds one note: name size, descriptor size, type, the
  // name ("AVR", padded to four bytes), the descriptor.
  const std::uint8_t* p = bytes->data();
  const std::size_t n = bytes->size();
  const std::size_t name_bytes = (u32_at(p) + 3u) & ~std::size_t{3};
  const std::size_t desc_bytes = u32_at(p + 4);
  if (12 + name_bytes + desc_bytes > n) {
    throw Error(fmt::format("{}: its {} note is malformed (sizes)", elf_path, kNoteSection));
  }
  return parse_desc(elf_path, p + 12 + name_bytes, desc_bytes);
}

std::optional<std::string> read_elf_section_string(const std::string& elf_path,
                                                   const std::string& section) {
  const auto bytes = read_elf_section(elf_path, section);
  if (!bytes) return std::nullopt;
  const char* text = reinterpret_cast<const char*>(bytes->data());
  return std::string(text, strnlen(text, bytes->size()));
}

ElfFlashExtent read_elf_flash_extent(const std::string& elf_path) {
  const OpenElf file(elf_path);
  std::size_t segments = 0;
  if (elf_getphdrnum(file.elf, &segments) != 0) {
    throw Error(fmt::format("{}: not a readable ELF file (no program headers)", elf_path));
  }
  // avr-gcc links flash at 0 and the data space at 0x800000: .data's initial
  // values are loaded from flash (its physical address) after .text.
  constexpr std::uint64_t kDataSpace = 0x800000;
  ElfFlashExtent e;
  bool any = false;
  for (std::size_t i = 0; i < segments; ++i) {
    GElf_Phdr ph;
    if (gelf_getphdr(file.elf, static_cast<int>(i), &ph) == nullptr) continue;
    if (ph.p_type != PT_LOAD || ph.p_filesz == 0 || ph.p_paddr >= kDataSpace) continue;
    const auto begin = static_cast<std::uint32_t>(ph.p_paddr);
    const std::uint64_t end = std::uint64_t{ph.p_paddr} + ph.p_filesz;
    e.begin_bytes = any ? std::min(e.begin_bytes, begin) : begin;
    e.end_bytes = std::max(e.end_bytes, end);
    e.total_bytes += ph.p_filesz;
    any = true;
  }
  if (!any) throw Error(fmt::format("{}: the ELF puts nothing in flash", elf_path));
  return e;
}

}  // namespace boram
