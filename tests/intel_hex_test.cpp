// formats/intel_hex: the records boot loaders and firmware builds write
// (data, end of file, extended segment and linear addresses, start
// addresses), contiguous records merged, and every malformed file refused
// naming the file and line.
#include "formats/intel_hex.hpp"

#include <gtest/gtest.h>

#include "cli_runner.hpp"
#include "core/error.hpp"

namespace boram::testing {
namespace intel_hex_test {

std::string refusal(const std::string& path) {
  try {
    read_intel_hex(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(IntelHex, ReadsDataAtItsAddresses) {
  TempDir dir;
  const std::string path = dir.file("a.hex");
  // Two records back to back at 0x0000 (merged), an extended segment
  // address of 0x1000 (base 0x10000) with two bytes at its 0x0010, a start
  // segment address (nothing in flash), the end. Checksums by hand: the
  // two's complement of the sum of the record's bytes.
  write_text(path,
             ":0200000001FFFE\r\n"
             ":02000200AABB97\n"
             ":020000021000EC\n"
             ":02001000C0DE50\n"
             ":0400000300007E007B\n"
             ":00000001FF\n");
  const HexImage image = read_intel_hex(path);
  ASSERT_EQ(image.chunks.size(), 2u);
  EXPECT_EQ(image.chunks[0].address_bytes, 0u);
  EXPECT_EQ(image.chunks[0].data, (std::vector<std::uint8_t>{0x01, 0xFF, 0xAA, 0xBB}));
  EXPECT_EQ(image.chunks[1].address_bytes, 0x10010u);
  EXPECT_EQ(image.begin_bytes(), 0u);
  EXPECT_EQ(image.end_bytes(), 0x10012u);
  EXPECT_EQ(image.total_bytes(), 6u);
}

// A linear base of 0xFFFF0000 and 32 bytes at its 0xFFF0: the chunk starts
// at 0xFFFFFFF0 and ends past the 32-bit address space. Its end is
// 0x100000010, not the 0x10 a 32-bit sum wraps to (which would pass every
// "ends below the boot loader" check and let the bytes land anywhere).
const char kWrappingHex[] =
    ":02000004FFFFFC\n"
    ":20FFF0000000000000000000000000000000000000000000000000000000000000000000F1\n"
    ":00000001FF\n";

TEST(IntelHex, AChunkEndingPastFourGibibytesKeepsItsEnd) {
  TempDir dir;
  const std::string path = dir.file("wrap.hex");
  write_text(path, kWrappingHex);
  const HexImage image = read_intel_hex(path);
  ASSERT_EQ(image.chunks.size(), 1u);
  EXPECT_EQ(image.chunks[0].address_bytes, 0xFFFFFFF0u);
  EXPECT_EQ(image.begin_bytes(), 0xFFFFFFF0u);
  EXPECT_EQ(image.end_bytes(), 0x100000010ull);
}

// boram flash refuses it: it does not fit below any board's boot loader.
TEST(IntelHex, FlashRefusesAnImageEndingPastFourGibibytes) {
  TempDir dir;
  const std::string path = dir.file("wrap.hex");
  write_text(path, kWrappingHex);
  for (const char* board : {"diecimila", "uno"}) {
    SCOPED_TRACE(board);
    RunResult r =
        run_boram({"flash", "--port", "/dev/ttyUSB9", "--board", board, path, "--dry-run"});
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_NE(r.err.find("error: " + path + ": 32 bytes reaching 0x100000010: more than the"),
              std::string::npos)
        << r.err;
    EXPECT_EQ(r.err.find("error:"), r.err.rfind("error:")) << r.err;  // one error line
    EXPECT_EQ(r.out, "");
  }
}

TEST(IntelHex, MalformedFilesAreRefusedWithTheirLine) {
  TempDir dir;
  struct Case {
    const char* text;
    const char* says;
  };
  const Case cases[] = {
      {":0200000001FFFF\n:00000001FF\n", "a.hex:1: not an Intel HEX file (bad checksum)"},
      {":0200000001FFFE\nhello\n:00000001FF\n", "a.hex:2: not an Intel HEX file (a line that"},
      {":0200000001FFFE\n", "no end-of-file record"},
      {":00000001FF\n", "holds no data"},
      {":0300000001FFFE\n:00000001FF\n", "the byte count does not match"},
      {":0200000601FFF8\n:00000001FF\n", "unknown record type 06"},
      {"", "is empty"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    const std::string path = dir.file("a.hex");
    write_text(path, c.text);
    EXPECT_NE(refusal(path).find(c.says), std::string::npos) << refusal(path);
  }
  EXPECT_NE(refusal(dir.file("none.hex")).find("none.hex: cannot open the HEX file"),
            std::string::npos);
}

}  // namespace intel_hex_test
}  // namespace boram::testing
