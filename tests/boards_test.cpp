// The one table of boards and AVRs (src/formats/boards.def): each MCU's build
// budgets follow from its boards and its data sheet, so that one image built
// for an MCU fits every board in the table that carries it.
#include "formats/boards.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>

namespace boram {
namespace {

TEST(Boards, EachMcusFlashBudgetIsTheFlashBelowItsLowestBootLoader) {
  for (const AvrMcu& mcu : avr_mcus()) {
    std::uint32_t lowest = mcu.flash_bytes;
    int boards = 0;
    for (const ArduinoBoard& b : arduino_boards()) {
      if (b.mcu != mcu.name) continue;
      ++boards;
      lowest = std::min(lowest, b.boot_start_bytes);
    }
    EXPECT_GT(boards, 0) << mcu.name << " is on no board";
    EXPECT_EQ(mcu.sketch_flash_bytes, lowest) << mcu.name;
    EXPECT_EQ(mcu.sketch_ram_bytes, mcu.ram_bytes - 256) << mcu.name;
  }
  // The ATmega328P's budget is the old Nano's (ATmegaBOOT, 2 KiB), not the
  // Uno's optiboot (512 bytes): 30720 bytes for every 328P firmware.
  ASSERT_NE(find_avr_mcu("atmega328p"), nullptr);
  EXPECT_EQ(find_avr_mcu("atmega328p")->sketch_flash_bytes, 30720u);
}

TEST(Boards, EachBootSectionIsOneTheFusesCanSet) {
  for (const ArduinoBoard& b : arduino_boards()) {
    const AvrMcu* mcu = find_avr_mcu(b.mcu);
    ASSERT_NE(mcu, nullptr) << b.name << ": " << b.mcu;
    const std::uint32_t boot = mcu->flash_bytes - b.boot_start_bytes;
    // BOOTSZ: the smallest section, or 2, 4 or 8 times it.
    bool settable = false;
    for (std::uint32_t k = 1; k <= 8; k *= 2)
      settable = settable || boot == k * mcu->smallest_boot_bytes;
    EXPECT_TRUE(settable) << b.name << ": a " << boot << "-byte boot section";
    EXPECT_EQ(b.optiboot, boot == 512) << b.name;
  }
}

}  // namespace
}  // namespace boram
