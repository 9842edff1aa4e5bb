// The sketch folder's copies of the protocol code are those of src/serial/
// (the Arduino IDE builds only what is in the sketch folder; the project's
// build stages src/serial/ itself). Fix a failure with
// scripts/sync-firmware-sources.sh.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>

namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in) << "cannot read " << path;
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(FirmwareSources, SketchCopiesMatchSrcSerial) {
  for (const char* name : {"boram_protocol.c", "boram_protocol.h"}) {
    std::string shared = slurp(std::string(BORAM_SOURCE_DIR) + "/src/serial/" + name);
    std::string sketch = slurp(std::string(BORAM_SOURCE_DIR) + "/firmware_logger/" + name);
    EXPECT_FALSE(shared.empty());
    EXPECT_EQ(shared, sketch) << name << ": run scripts/sync-firmware-sources.sh";
  }
}

}  // namespace
