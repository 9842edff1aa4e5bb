// The code the firmware and the host share exists once, in src/onboard/. The
// sketch folders hold symbolic links to it, so that the Arduino IDE (which
// builds what is in the sketch folder) compiles the very same files.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace firmware_sources_test {

namespace fs = std::filesystem;

void expect_links_to_src_serial(const std::string& sketch_dir,
                                std::initializer_list<const char*> names) {
  const fs::path root(BORAM_SOURCE_DIR);
  for (const char* name : names) {
    const fs::path link = root / sketch_dir / name;
    EXPECT_TRUE(fs::is_symlink(fs::symlink_status(link))) << link << " must be a link";
    EXPECT_EQ(fs::canonical(link), fs::canonical(root / "src/onboard" / name)) << link;
  }
}

TEST(FirmwareSources, LoggerSketchLinksTheSharedCode) {
  expect_links_to_src_serial(
      "firmware_logger", {"boram_protocol.c", "boram_protocol.h", "boram_servo.c", "boram_servo.h",
                          "boram_board.h", "boram_wiring.h"});
}

TEST(FirmwareSources, BalanceSketchLinksTheSharedCode) {
  expect_links_to_src_serial(
      "firmware_balance",
      {"boram_kalman.c", "boram_kalman.h", "boram_balance.c", "boram_balance.h", "boram_protocol.c",
       "boram_protocol.h", "boram_board.h", "boram_wiring.h"});
}

TEST(FirmwareSources, BothSketchesLinkTheFrameLayer) {
  expect_links_to_src_serial("firmware_logger", {"boram_frame.c", "boram_frame.h"});
  expect_links_to_src_serial("firmware_balance", {"boram_frame.c", "boram_frame.h"});
}

TEST(FirmwareSources, BothSketchesLinkTheMpu6050Driver) {
  expect_links_to_src_serial("firmware_logger", {"boram_mpu6050.h", "boram_mpu6050_setup.h"});
  expect_links_to_src_serial("firmware_balance", {"boram_mpu6050.h", "boram_mpu6050_setup.h"});
}

}  // namespace firmware_sources_test
