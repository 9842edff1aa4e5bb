// Whether this build has the simulated board: boram-simrig and both
// firmwares (tests/CMakeLists.txt). The tests that run them compile only when
// it does; without it this test is reported skipped, naming what was left
// out, instead of the suite shrinking in silence.
#include <gtest/gtest.h>

#include <filesystem>

namespace boram::testing {
namespace simulated_board_test {

TEST(SimulatedBoard, IsBuilt) {
#if defined(BORAM_HAVE_SIMULATED_BOARD)
  for (const char* path : {BORAM_SIMRIG_EXE, BORAM_FIRMWARE_LOGGER_ELF, BORAM_FIRMWARE_BALANCE_ELF,
                           BORAM_FIRMWARE_BALANCE_SCENARIO_ELF, BORAM_FIRMWARE_LOGGER_328P_ELF,
                           BORAM_FIRMWARE_BALANCE_SCENARIO_328P_ELF}) {
    EXPECT_TRUE(std::filesystem::is_regular_file(path)) << path;
  }
#else
  GTEST_SKIP() << "no simulated board in this build (simavr or the AVR toolchain is missing): the "
                  "firmware and rig tests were left out; scripts/setup.sh installs them";
#endif
}

}  // namespace simulated_board_test
}  // namespace boram::testing
