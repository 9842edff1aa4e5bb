// Intel HEX files: the firmware images the Arduino IDE exports and the boot
// loaders the Arduino core ships (hardware/arduino/avr/bootloaders/). Data
// records (00), end of file (01) and the extended segment (02) and linear
// (04) address records; the start-address records (03, 05) carry nothing for
// flash and are skipped.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace boram {

struct HexChunk {
  std::uint32_t address_bytes = 0;  // the byte address of data[0]
  std::vector<std::uint8_t> data;
};

struct HexImage {
  std::vector<HexChunk> chunks;  // in file order, contiguous records merged
  std::uint32_t begin_bytes() const;
  // One past the highest byte written, in 64 bits: a chunk may end past
  // the 32-bit address space (a record at 0xFFFFFFF0 of 32 bytes ends at
  // 0x100000010), which the callers' size checks must see rather than 0x10.
  std::uint64_t end_bytes() const;
  std::uint32_t total_bytes() const;
};

// Throws boram::Error naming the file and line for a file that cannot be
// read, a line that is not a record, a bad checksum, an unknown record type,
// no end-of-file record, or no data at all.
HexImage read_intel_hex(const std::string& path);

}  // namespace boram
