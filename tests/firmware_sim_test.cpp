// The logging firmware's ELF in simavr (the build's ATmega168 image): the
// tick, the encoders, the ADC, the PWM registers, overruns and the safety
// stops, each against what the test itself applied to the pins.
#if defined(BORAM_HAVE_SIMAVR) && defined(BORAM_FIRMWARE_LOGGER_ELF)

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <numeric>
#include <string>

#include "firmware_board.hpp"

namespace boram::test {
namespace {

TEST(FirmwareSim, AnswersHello) {
  Board b;
  b.send(BP_HELLO_REQUEST);
  auto hello = b.wait_for(BP_HELLO, 0.1);
  ASSERT_TRUE(hello.has_value());
  EXPECT_EQ(hello->u.hello.protocol_version, BP_PROTOCOL_VERSION);
  EXPECT_EQ(hello->u.hello.f_cpu_hz, 16000000u);
  EXPECT_STREQ(hello->u.hello.name, "boram-logger 1.0");
  EXPECT_STREQ(hello->u.hello.mcu, "atmega168");
  EXPECT_EQ(b.corrupt, 0);
}

// The sample tick is Timer1's compare match: exactly F_CPU / rate cycles
// apart. The interrupt's entry may wait for the instruction in progress or a
// short critical section of the main loop, so single periods jitter by a few
// cycles; their sum never drifts.
TEST(FirmwareSim, TickIsExactInCyclesAtEachSampleRate) {
  for (int rate_i : {100, 250, 500, 1000, 1250}) {
    const auto rate = static_cast<std::uint16_t>(rate_i);
    Board b;
    const std::uint32_t ticks = rate / 5u;  // 0.2 s
    const std::uint32_t period = b.configure(make_config(BP_EXP_IMU, rate, ticks));
    ASSERT_EQ(period, 16000000u / rate) << rate << " Hz";
    b.rig.debug_pin().rises.clear();
    b.rig.timer1_matches().clear();
    b.send(BP_START);
    auto fin = b.wait_for(BP_FINISHED, 0.5);
    ASSERT_TRUE(fin.has_value()) << rate << " Hz";
    EXPECT_EQ(fin->u.finished.reason, BP_FINISH_DONE);
    EXPECT_EQ(fin->u.finished.ticks, ticks);
    // The compare matches themselves lie on the exact grid of one period
    // (simavr notices an event at the end of the instruction in progress:
    // up to 4 cycles late, never accumulating).
    const auto& matches = b.rig.timer1_matches();
    ASSERT_GE(matches.size(), ticks) << rate << " Hz";
    for (std::size_t k = 1; k < ticks; ++k) {
      const std::int64_t off = static_cast<std::int64_t>(matches[k] - matches[0]) -
                               static_cast<std::int64_t>(k * period);
      ASSERT_LE(std::llabs(off), 4) << rate << " Hz, tick " << k;
    }
    const auto& rises = b.rig.debug_pin().rises;
    ASSERT_EQ(rises.size(), ticks) << rate << " Hz";
    std::uint64_t worst = 0;
    for (std::size_t k = 1; k < rises.size(); ++k) {
      const std::uint64_t d = rises[k] - rises[k - 1];
      worst = std::max<std::uint64_t>(worst, d > period ? d - period : period - d);
      // No drift: each entry within the jitter of the ideal grid.
      const std::uint64_t ideal = rises[0] + k * period;
      const std::uint64_t off = rises[k] > ideal ? rises[k] - ideal : ideal - rises[k];
      EXPECT_LE(off, 120u) << rate << " Hz, tick " << k;
    }
    EXPECT_LE(worst, 120u) << rate << " Hz";
    auto samples = b.of_type(BP_SAMPLE);
    ASSERT_EQ(samples.size(), ticks);
    for (std::size_t k = 0; k < samples.size(); ++k) {
      EXPECT_EQ(samples[k].u.sample.tick, static_cast<std::uint16_t>(k));
    }
    EXPECT_TRUE(b.of_type(BP_OVERRUN).empty());
  }
}

// A prescaler-8 rate keeps the exact period the firmware reports.
TEST(FirmwareSim, LowRateUsesThePrescalerAndReportsItsPeriod) {
  Board b;
  const std::uint32_t period = b.configure(make_config(BP_EXP_IMU, 50, 10));
  EXPECT_EQ(period, 320000u);
  b.send(BP_START);
  ASSERT_TRUE(b.wait_for(BP_FINISHED, 0.5).has_value());
  const auto& rises = b.rig.debug_pin().rises;
  ASSERT_EQ(rises.size(), 10u);
  EXPECT_NEAR(static_cast<double>(rises.back() - rises.front()) / 9.0, 320000.0, 5.0);
}

}  // namespace
}  // namespace boram::test

#endif
