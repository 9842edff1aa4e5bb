#include "formats/intel_hex.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <fstream>

#include "core/error.hpp"

namespace boram {

std::uint32_t HexImage::begin_bytes() const {
  std::uint32_t b = chunks.empty() ? 0 : chunks.front().address_bytes;
  for (const HexChunk& c : chunks) b = std::min(b, c.address_bytes);
  return b;
}

std::uint64_t HexImage::end_bytes() const {
  std::uint64_t e = 0;
  for (const HexChunk& c : chunks) {
    e = std::max(e, std::uint64_t{c.address_bytes} + c.data.size());
  }
  return e;
}

std::uint32_t HexImage::total_bytes() const {
  std::uint32_t n = 0;
  for (const HexChunk& c : chunks) n += static_cast<std::uint32_t>(c.data.size());
  return n;
}

namespace {

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

HexImage read_intel_hex(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(fmt::format("{}: cannot open the HEX file", path));
  HexImage image;
  std::uint32_t base = 0;  // from the 02 and 04 records
  bool ended = false;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    auto bad = [&](const std::string& why) {
      return Error(fmt::format("{}:{}: not an Intel HEX file ({})", path, line_no, why));
    };
    if (ended) throw bad("a record after the end-of-file record");
    if (line[0] != ':' || line.size() < 11 || (line.size() - 1) % 2 != 0) {
      throw bad("a line that is not a ':' record");
    }
    std::vector<std::uint8_t> bytes;
    for (std::size_t i = 1; i + 1 < line.size(); i += 2) {
      const int hi = hex_digit(line[i]), lo = hex_digit(line[i + 1]);
      if (hi < 0 || lo < 0) throw bad("a character that is not a hex digit");
      bytes.push_back(static_cast<std::uint8_t>(hi * 16 + lo));
    }
    const std::size_t count = bytes[0];
    if (bytes.size() != count + 5) throw bad("the byte count does not match the record's length");
    std::uint8_t sum = 0;
    for (std::uint8_t b : bytes) sum = static_cast<std::uint8_t>(sum + b);
    if (sum != 0) throw bad("bad checksum");
    const std::uint32_t offset = static_cast<std::uint32_t>(bytes[1] << 8 | bytes[2]);
    const std::uint8_t type = bytes[3];
    const std::uint8_t* data = bytes.data() + 4;
    switch (type) {
      case 0x00: {
        const std::uint32_t at = base + offset;
        if (!image.chunks.empty() &&
            std::uint64_t{image.chunks.back().address_bytes} + image.chunks.back().data.size() ==
                at) {
          image.chunks.back().data.insert(image.chunks.back().data.end(), data, data + count);
        } else {
          image.chunks.push_back({at, std::vector<std::uint8_t>(data, data + count)});
        }
        break;
      }
      case 0x01:
        ended = true;
        break;
      case 0x02:
        if (count != 2) throw bad("an extended segment address record of the wrong length");
        base = static_cast<std::uint32_t>(data[0] << 8 | data[1]) << 4;
        break;
      case 0x04:
        if (count != 2) throw bad("an extended linear address record of the wrong length");
        base = static_cast<std::uint32_t>(data[0] << 8 | data[1]) << 16;
        break;
      case 0x03:
      case 0x05:
        break;  // start addresses: nothing in flash
      default:
        throw bad(fmt::format("unknown record type {:02X}", type));
    }
  }
  if (line_no == 0) throw Error(fmt::format("{}: the HEX file is empty", path));
  if (!ended) {
    throw Error(
        fmt::format("{}: not a whole Intel HEX file (no end-of-file record ':00000001FF')", path));
  }
  if (image.total_bytes() == 0) throw Error(fmt::format("{}: the HEX file holds no data", path));
  return image;
}

}  // namespace boram
