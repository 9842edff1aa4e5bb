// The logging firmware's ELF in simavr (the build's ATmega168 image): the
// tick, the encoders, the ADC, the PWM registers, overruns, the safety
// stops and the servo loop, each against what the test itself applied to
// the pins (the servo: against the host's build of the same loop).
#if defined(BORAM_HAVE_SIMULATED_BOARD)

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <numeric>
#include <string>
#include <utility>

#include "firmware_board.hpp"
#include "onboard/boram_servo.h"

namespace boram::test {
namespace firmware_sim_test {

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

// Both firmwares' HELLO names the MCU the build is for (boram_board.h's
// BORAM_MCU), which boram capture and boram gains --upload show: the
// balancing firmware said "atmega168" in its ATmega328P builds too.
TEST(FirmwareSim, EachFirmwaresHelloNamesItsMcu) {
  const std::pair<const char*, const char*> cases[] = {
      {BORAM_FIRMWARE_LOGGER_ELF, "atmega168"},
      {BORAM_FIRMWARE_LOGGER_328P_ELF, "atmega328p"},
      {BORAM_FIRMWARE_BALANCE_ELF, "atmega168"},
      {BORAM_FIRMWARE_BALANCE_SCENARIO_328P_ELF, "atmega328p"},
      {BORAM_FIRMWARE_BALANCE_SCENARIO_TB6612_ELF, "atmega328p"},
  };
  for (const auto& [elf, mcu] : cases) {
    SCOPED_TRACE(elf);
    Board b(elf);
    b.send(BP_HELLO_REQUEST);
    auto hello = b.wait_for(BP_HELLO, 0.2);
    ASSERT_TRUE(hello.has_value());
    EXPECT_STREQ(hello->u.hello.mcu, mcu);
  }
}

// The firmware checks the host's frames with avr-libc's CRC routine
// (_crc_xmodem_update, boram_frame.c) and the host with the portable one:
// CONFIGURE frames whose free fields (durations, watchdog, the unused duty
// slots) are random, until every byte value has passed through the CRC, are
// each accepted, and the replies the AVR checksummed decode; a frame with
// its CRC off by one bit is refused.
TEST(FirmwareSim, AvrCrcAgreesWithHost) {
  Board b;
  std::uint32_t state = 12345;
  auto next = [&]() {
    state = state * 1664525u + 1013904223u;
    return state >> 8;
  };
  std::array<bool, 256> seen{};
  int frames = 0;
  while (std::count(seen.begin(), seen.end(), true) < 256 && frames < 200) {
    bp_configure c = make_config(BP_EXP_IMU, static_cast<std::uint16_t>(31 + next() % 9970), 0);
    c.duration_ticks = next();
    c.step_ticks = next();
    c.rest_ticks = next();
    c.watchdog_ms = static_cast<std::uint16_t>(next());
    for (auto& d : c.duties) d = static_cast<std::int16_t>(next());  // n_duties 0: not checked
    bp_message m{};
    m.type = BP_CONFIGURE;
    m.seq = b.tx_seq;
    m.u.configure = c;
    std::uint8_t wire[BP_MAX_WIRE], payload[BP_MAX_PAYLOAD];
    const std::size_t n = bp_encode(&m, wire);
    const std::size_t p = bf_cobs_decode(wire, n - 1, payload, sizeof payload);
    for (std::size_t i = 0; i < p; ++i) seen[payload[i]] = true;
    const std::size_t replies = b.of_type(BP_CONFIGURED).size();
    b.configure(c);
    ASSERT_EQ(b.of_type(BP_CONFIGURED).size(), replies + 1) << "frame " << frames;
    ++frames;
  }
  EXPECT_EQ(std::count(seen.begin(), seen.end(), true), 256) << frames << " frames";
  EXPECT_TRUE(b.of_type(BP_ERROR).empty());
  EXPECT_EQ(b.corrupt, 0);
  // The CRC's last bit flipped, the COBS still well formed.
  std::uint8_t payload[] = {BP_PING, b.tx_seq, 0, 0};
  bf_put_u16be(payload + 2, static_cast<std::uint16_t>(bf_crc16(payload, 2) ^ 1u));
  std::uint8_t wire[8];
  const std::size_t n = bf_cobs_encode(payload, sizeof payload, wire);
  wire[n] = 0;
  b.rig.uart_send(wire, n + 1);
  auto err = b.wait_for(BP_ERROR, 0.05);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->u.error.code, BP_ERR_BAD_FRAME);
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

// The quadrature channels of `count` (one count per edge): 00 10 11 01.
std::array<bool, 2> gray(std::int64_t count) {
  const int phase = static_cast<int>(((count % 4) + 4) % 4);
  static constexpr bool kA[4] = {false, true, true, false}, kB[4] = {false, false, true, true};
  return {kA[phase], kB[phase]};
}

// Starts a run and returns the cycle of tick 0's compare match.
std::uint64_t start_and_find_tick0(Board& b) {
  b.rig.timer1_matches().clear();
  b.send(BP_START);
  while (b.rig.timer1_matches().empty()) b.run(200);
  return b.rig.timer1_matches().front();
}

// Encoder edges scheduled at known cycles, up to ten times the fastest wheel
// speed of the paper's robot (9 V / K = 21.4 rad/s: 436 counts/s at 128
// counts per turn), both directions: every sample holds exactly the edges
// before its tick.
TEST(FirmwareSim, EncoderCountsAreExactAgainstTheEdges) {
  Board b;
  const std::uint16_t rate = 500;
  const std::uint32_t ticks = 150;
  const std::uint32_t period = b.configure(make_config(BP_EXP_IMU, rate, ticks));
  const std::uint64_t t0 = start_and_find_tick0(b);
  // Segments of 50 ticks: signed counts per second for (left, right).
  const double speeds[3][2] = {{436, -1000}, {5000, 4360}, {-2000, 0}};
  struct Edge {
    std::uint64_t cycle;
    int wheel, delta;
  };
  std::vector<Edge> edges;
  for (int w = 0; w < 2; ++w) {
    double c = static_cast<double>(t0) + 1000;
    for (int seg = 0; seg < 3; ++seg) {
      const double v = speeds[seg][w];
      const double seg_end = static_cast<double>(t0 + (seg + 1) * 50ull * period);
      if (v == 0) {
        c = seg_end;
        continue;
      }
      const double spacing = 16e6 / std::fabs(v);
      for (; c < seg_end; c += spacing) {
        const auto cycle = static_cast<std::uint64_t>(c);
        // Keep edges clear of the instant the interrupt latches the counts.
        const std::uint64_t phase = (cycle - t0) % period;
        if (phase < 600 || phase > period - 50) continue;
        edges.push_back({cycle, w, v > 0 ? 1 : -1});
      }
    }
  }
  std::sort(edges.begin(), edges.end(),
            [](const Edge& x, const Edge& y) { return x.cycle < y.cycle; });
  std::int64_t count[2] = {0, 0};
  for (const Edge& e : edges) {
    count[e.wheel] += e.delta;
    auto ab = gray(count[e.wheel]);
    b.rig.schedule_encoder(e.wheel, e.cycle, ab[0], ab[1]);
  }
  ASSERT_TRUE(b.wait_for(BP_FINISHED, 1.0).has_value());
  auto samples = b.of_type(BP_SAMPLE);
  ASSERT_EQ(samples.size(), ticks);
  std::size_t next = 0;
  std::int64_t expect[2] = {0, 0};
  for (std::uint32_t k = 0; k < ticks; ++k) {
    const std::uint64_t tick_cycle = t0 + static_cast<std::uint64_t>(k) * period;
    for (; next < edges.size() && edges[next].cycle < tick_cycle; ++next) {
      expect[edges[next].wheel] += edges[next].delta;
    }
    EXPECT_EQ(samples[k].u.sample.enc_left, static_cast<std::int16_t>(expect[0])) << "tick " << k;
    EXPECT_EQ(samples[k].u.sample.enc_right, static_cast<std::int16_t>(expect[1])) << "tick " << k;
  }
  EXPECT_GT(edges.size(), 1000u);
}

// ADC: A1 -> accel_x, A2 -> accel_y, A3 -> gyro, the 10-bit result
// unchanged. simavr converts millivolts as floor(mV * 1023 / AVcc) (the
// datasheet's 1024 differs by under one count); the rig's set_adc_counts
// inverts that, so that the firmware reads exactly the counts the plant asks.
TEST(FirmwareSim, AdcChannelsMapAsSpecified) {
  Board b;
  const int counts[][3] = {{252, 512, 819}, {0, 1023, 511}, {1, 1022, 700}};
  for (const auto& v : counts) {
    for (int ch = 0; ch < 3; ++ch) b.rig.set_adc_counts(ch + 1, v[ch]);
    b.rig.set_adc_counts(0, 512);
    b.run_s(0.002);  // a full round of conversions (3 x 104 us)
    // The swing test logs every channel as an imu run does.
    for (std::uint8_t experiment : {std::uint8_t{BP_EXP_IMU}, std::uint8_t{BP_EXP_SWING}}) {
      b.messages.clear();
      b.configure(make_config(experiment, 500, 3));
      b.send(BP_START);
      ASSERT_TRUE(b.wait_for(BP_FINISHED, 0.1).has_value());
      auto samples = b.of_type(BP_SAMPLE);
      ASSERT_EQ(samples.size(), 3u) << int{experiment};
      for (const auto& m : samples) {
        EXPECT_EQ(m.u.sample.accel_x, v[0]) << int{experiment};
        EXPECT_EQ(m.u.sample.accel_y, v[1]) << int{experiment};
        EXPECT_EQ(m.u.sample.gyro, v[2]) << int{experiment};
      }
    }
  }
  // Millivolts straight in: simavr's conversion.
  b.rig.set_adc_mV(1, 2500);
  b.rig.set_adc_mV(2, 4000);
  b.rig.set_adc_mV(3, 1234);
  b.run_s(0.002);
  b.messages.clear();
  b.configure(make_config(BP_EXP_IMU, 500, 2));
  b.send(BP_START);
  ASSERT_TRUE(b.wait_for(BP_FINISHED, 0.1).has_value());
  auto samples = b.of_type(BP_SAMPLE);
  ASSERT_EQ(samples.size(), 2u);
  EXPECT_EQ(samples[1].u.sample.accel_x, 2500 * 1023 / 5000);
  EXPECT_EQ(samples[1].u.sample.accel_y, 4000 * 1023 / 5000);
  EXPECT_EQ(samples[1].u.sample.gyro, 1234 * 1023 / 5000);
}

// The back-emf option (BP_OPT_EMF_A5, docs/protocol.md): a drop-weight run
// converts A5 in place of A3 and flags every sample; any other experiment,
// or an option bit the logger does not know, is refused; without the option
// the gyro field is A3 again.
TEST(FirmwareSim, EmfOptionSamplesA5InPlaceOfTheGyroInDropWeightRunsOnly) {
  Board b;
  b.rig.set_adc_counts(1, 300);
  b.rig.set_adc_counts(2, 400);
  b.rig.set_adc_counts(3, 512);
  b.rig.set_adc_counts(5, 777);
  b.run_s(0.002);
  bp_configure c = make_config(BP_EXP_DROP_WEIGHT, 500, 4);
  c.options = BP_OPT_EMF_A5;
  for (std::uint8_t other : {BP_EXP_TORQUE_SPEED, BP_EXP_IMU, BP_EXP_VALIDATION, BP_EXP_SWING}) {
    bp_configure bad = c;
    bad.experiment = other;
    if (other == BP_EXP_TORQUE_SPEED) {
      bad.n_duties = 1;
      bad.duties[0] = 100;
      bad.step_ticks = 2;
    }
    b.messages.clear();
    b.send(BP_CONFIGURE, &bad);
    auto err = b.wait_for(BP_ERROR, 0.05);
    ASSERT_TRUE(err.has_value()) << int(other);
    EXPECT_EQ(err->u.error.code, BP_ERR_BAD_CONFIG);
  }
  bp_configure unknown = c;
  unknown.options = 0x40;
  b.messages.clear();
  b.send(BP_CONFIGURE, &unknown);
  auto err = b.wait_for(BP_ERROR, 0.05);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->u.error.code, BP_ERR_BAD_CONFIG);

  b.messages.clear();
  EXPECT_GT(b.configure(c), 0u);
  b.send(BP_START);
  ASSERT_TRUE(b.wait_for(BP_FINISHED, 0.1).has_value());
  auto samples = b.of_type(BP_SAMPLE);
  ASSERT_EQ(samples.size(), 4u);
  for (const auto& m : samples) {
    EXPECT_EQ(m.u.sample.gyro, 777);
    EXPECT_EQ(m.u.sample.accel_x, 300);
    EXPECT_EQ(m.u.sample.accel_y, 400);
    EXPECT_EQ(m.u.sample.flags & (BP_FLAG_EMF_A5 | BP_FLAG_DRIVER_ON), BP_FLAG_EMF_A5);
  }
  c.options = 0;
  b.messages.clear();
  b.configure(c);
  b.send(BP_START);
  ASSERT_TRUE(b.wait_for(BP_FINISHED, 0.1).has_value());
  samples = b.of_type(BP_SAMPLE);
  ASSERT_EQ(samples.size(), 4u);
  // The conversion under way at the start may still be A5's; then A3.
  EXPECT_EQ(samples.back().u.sample.gyro, 512);
  for (const auto& m : samples) EXPECT_EQ(m.u.sample.flags & BP_FLAG_EMF_A5, 0);
}

// Torque-speed: Timer0 phase-correct at prescaler 1 or 8, the compare
// registers and the L293D inputs hold each step's duty while it runs, and a
// rest brakes (enable on, inputs low).
TEST(FirmwareSim, PwmRegistersHoldTheCommandedDutyAtBothFrequencies) {
  for (std::uint8_t pwm : {std::uint8_t{BP_PWM_31370_HZ}, std::uint8_t{BP_PWM_3921_HZ}}) {
    Board b;
    bp_configure c = make_config(BP_EXP_TORQUE_SPEED, 500, 0);
    c.pwm = pwm;
    c.step_ticks = 20;
    c.rest_ticks = 10;
    c.n_duties = 3;
    c.duties[0] = 85;
    c.duties[1] = -142;
    c.duties[2] = 255;
    b.configure(c);
    int checked = 0;
    b.on_message = [&](const bp_message& m) {
      if (m.type != BP_SAMPLE) return;
      const std::uint16_t k = m.u.sample.tick;
      const int step = k / 30, in_step = k % 30;
      const int want = in_step < 20 ? c.duties[step] : 0;
      EXPECT_EQ(m.u.sample.duty_left, want) << "tick " << k;
      EXPECT_EQ(m.u.sample.duty_right, want) << "tick " << k;
      ++checked;
      if (k == 89) return;  // the last sample: the run ends in its interrupt
      // Registers now: what runs from this tick to the next.
      EXPECT_EQ(b.rig.io_register(0x44), 0xA1) << "TCCR0A at tick " << k;
      EXPECT_EQ(b.rig.io_register(0x45), pwm == BP_PWM_3921_HZ ? 0x02 : 0x01) << "TCCR0B";
      const int ocr = want == 0 ? 255 : std::abs(want);
      EXPECT_EQ(b.rig.io_register(0x47), ocr) << "OCR0A at tick " << k;
      EXPECT_EQ(b.rig.io_register(0x48), ocr) << "OCR0B at tick " << k;
      simrig::BoardDrive d = b.rig.drive();
      EXPECT_NEAR(d.pwm_hz, pwm == BP_PWM_3921_HZ ? 3921.57 : 31372.5, 0.1);
      for (int w = 0; w < 2; ++w) {
        EXPECT_FALSE(d.motor[w].coast);
        EXPECT_NEAR(d.motor[w].duty, want / 255.0, 1e-12) << "tick " << k;
      }
    };
    b.send(BP_START);
    auto fin = b.wait_for(BP_FINISHED, 0.5);
    ASSERT_TRUE(fin.has_value());
    EXPECT_EQ(fin->u.finished.reason, BP_FINISH_DONE);
    EXPECT_EQ(fin->u.finished.ticks, 90u);
    EXPECT_EQ(checked, 90);
    b.on_message = nullptr;
    // After the run: driver disabled, motors coasting.
    simrig::BoardDrive d = b.rig.drive();
    EXPECT_TRUE(d.motor[0].coast);
    EXPECT_TRUE(d.motor[1].coast);
  }
}

// Drop-weight, IMU and swing runs: the driver stays disabled all along, the state
// that brakes least (docs/drop-weight.md): both enable pins driven low as
// outputs (a floating TTL input would read high), the PWM disconnected from
// them, so the L293D's outputs are off and current can flow only through its
// clamp diodes. The rig maps that to coast, not to brake.
TEST(FirmwareSim, DropWeightImuAndSwingKeepTheDriverDisabled) {
  constexpr int kDdrD = 0x2A, kPortD = 0x2B, kTccr0A = 0x44;
  constexpr std::uint8_t kEnables = (1 << 5) | (1 << 6);  // D5 1,2EN; D6 3,4EN
  for (std::uint8_t experiment :
       {std::uint8_t{BP_EXP_DROP_WEIGHT}, std::uint8_t{BP_EXP_IMU}, std::uint8_t{BP_EXP_SWING}}) {
    Board b;
    b.configure(make_config(experiment, 500, 50));
    int checked = 0;
    b.on_message = [&](const bp_message& m) {
      if (m.type != BP_SAMPLE) return;
      simrig::BoardDrive d = b.rig.drive();
      EXPECT_TRUE(d.motor[0].coast && d.motor[1].coast);
      EXPECT_EQ(b.rig.io_register(kDdrD) & kEnables, kEnables);
      EXPECT_EQ(b.rig.io_register(kPortD) & kEnables, 0);
      EXPECT_EQ(b.rig.io_register(kTccr0A) & 0xF0, 0);  // COM0A/COM0B: not on the pins
      EXPECT_EQ(m.u.sample.flags & BP_FLAG_DRIVER_ON, 0);
      ++checked;
    };
    b.send(BP_START);
    ASSERT_TRUE(b.wait_for(BP_FINISHED, 0.5).has_value());
    EXPECT_EQ(checked, 50) << "experiment " << int{experiment};
  }
}

// Validation: the schedule's segments in turn with no rest between them (the
// duty changes exactly at each segment's first tick, both motors, the segment
// index in the flags), then braked at duty 0 and flagged resting until the
// duration. Ten segments: two schedule frames.
TEST(FirmwareSim, ValidationRunsTheSegmentsBackToBackThenBrakes) {
  Board b;
  const std::vector<bp_segment> segments = {{85, 7}, {-142, 3}, {0, 2},   {255, 11}, {-255, 5},
                                            {40, 1}, {-40, 4},  {200, 9}, {-90, 6},  {120, 8}};
  std::vector<int> want;  // the duty of each tick
  std::vector<int> index;
  for (std::size_t i = 0; i < segments.size(); ++i) {
    for (int k = 0; k < segments[i].ticks; ++k) {
      want.push_back(segments[i].duty);
      index.push_back(static_cast<int>(i));
    }
  }
  const std::size_t scheduled = want.size(), tail = 12;
  b.send_schedule(segments);
  bp_configure c =
      make_config(BP_EXP_VALIDATION, 500, static_cast<std::uint32_t>(scheduled + tail));
  c.n_duties = static_cast<std::uint8_t>(segments.size());
  b.configure(c);
  std::size_t checked = 0;
  b.on_message = [&](const bp_message& m) {
    if (m.type != BP_SAMPLE) return;
    const std::uint16_t k = m.u.sample.tick;
    const bool after = k >= scheduled;
    const int duty = after ? 0 : want[k];
    EXPECT_EQ(m.u.sample.duty_left, duty) << "tick " << k;
    EXPECT_EQ(m.u.sample.duty_right, duty) << "tick " << k;
    EXPECT_TRUE(m.u.sample.flags & BP_FLAG_DRIVER_ON) << "tick " << k;
    EXPECT_EQ((m.u.sample.flags & BP_FLAG_RESTING) != 0, after) << "tick " << k;
    EXPECT_EQ(m.u.sample.flags >> BP_FLAG_STEP_SHIFT,
              after ? static_cast<int>(segments.size()) - 1 : index[k])
        << "tick " << k;
    ++checked;
    if (k + 1u == scheduled + tail) return;  // the run ends in this interrupt
    simrig::BoardDrive d = b.rig.drive();
    for (int w = 0; w < 2; ++w) {
      EXPECT_FALSE(d.motor[w].coast) << "tick " << k;  // duty 0 brakes
      EXPECT_NEAR(d.motor[w].duty, duty / 255.0, 1e-12) << "tick " << k;
    }
  };
  b.send(BP_START);
  auto fin = b.wait_for(BP_FINISHED, 0.5);
  ASSERT_TRUE(fin.has_value());
  EXPECT_EQ(fin->u.finished.reason, BP_FINISH_DONE);
  EXPECT_EQ(fin->u.finished.ticks, scheduled + tail);
  EXPECT_EQ(checked, scheduled + tail);
  b.on_message = nullptr;
  EXPECT_EQ(b.corrupt, 0);
}

// A validation CONFIGURE needs every segment since the last CONFIGURE; a bad
// segment is refused naming its frame; no schedule while running.
TEST(FirmwareSim, ValidationScheduleIsCheckedAndConsumed) {
  Board b;
  bp_configure c = make_config(BP_EXP_VALIDATION, 500, 0);
  c.n_duties = 10;
  b.send_schedule({{10, 1}, {20, 1}, {30, 1}, {40, 1}, {50, 1}, {60, 1}, {70, 1}, {80, 1}});
  b.send(BP_CONFIGURE, &c);  // segments 8 and 9 never came
  auto err = b.wait_for(BP_ERROR, 0.05);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->u.error.code, BP_ERR_BAD_CONFIG);
  // A segment of zero ticks, a duty beyond 255, a frame beyond segment 15.
  for (bp_segment bad : {bp_segment{10, 0}, bp_segment{300, 5}}) {
    bp_message m{};
    m.type = BP_SCHEDULE;
    m.u.schedule.first = 3;
    m.u.schedule.count = 1;
    m.u.schedule.segments[0] = bad;
    b.send(m);
    err = b.wait_for(BP_ERROR, 0.05);
    ASSERT_TRUE(err.has_value());
    EXPECT_EQ(err->u.error.code, BP_ERR_BAD_CONFIG);
    EXPECT_EQ(err->u.error.detail, 3);
  }
  bp_message over{};
  over.type = BP_SCHEDULE;
  over.u.schedule.first = 12;
  over.u.schedule.count = 5;
  for (auto& g : over.u.schedule.segments) g = {1, 1};
  b.send(over);
  err = b.wait_for(BP_ERROR, 0.05);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->u.error.code, BP_ERR_BAD_CONFIG);
  // The whole schedule: accepted; a second CONFIGURE without it: refused.
  std::vector<bp_segment> ten(10, bp_segment{-100, 50});
  b.send_schedule(ten);
  EXPECT_GT(b.configure(c), 0u);
  b.send(BP_CONFIGURE, &c);
  err = b.wait_for(BP_ERROR, 0.05);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->u.error.code, BP_ERR_BAD_CONFIG);
  b.send_schedule(ten);
  b.configure(c);
  b.send(BP_START);
  ASSERT_TRUE(b.wait_for(BP_SAMPLE, 0.05).has_value());
  b.send_schedule(ten);
  err = b.wait_for(BP_ERROR, 0.05);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->u.error.code, BP_ERR_BUSY);
  // With duration 0 the run ends with its schedule (10 x 50 samples).
  auto fin = b.wait_for(BP_FINISHED, 1.2);
  ASSERT_TRUE(fin.has_value());
  EXPECT_EQ(fin->u.finished.reason, BP_FINISH_DONE);
  EXPECT_EQ(fin->u.finished.ticks, 500u);
}

// Drop-weight: the driver stays disabled all along.
TEST(FirmwareSim, DropWeightKeepsTheDriverDisabled) {
  Board b;
  b.configure(make_config(BP_EXP_DROP_WEIGHT, 500, 50));
  int checked = 0;
  b.on_message = [&](const bp_message& m) {
    if (m.type != BP_SAMPLE) return;
    simrig::BoardDrive d = b.rig.drive();
    EXPECT_TRUE(d.motor[0].coast && d.motor[1].coast);
    EXPECT_EQ(m.u.sample.flags & BP_FLAG_DRIVER_ON, 0);
    ++checked;
  };
  b.send(BP_START);
  ASSERT_TRUE(b.wait_for(BP_FINISHED, 0.5).has_value());
  EXPECT_EQ(checked, 50);
}

// Too high a rate for the UART: samples that cannot be sent are counted and
// reported, and every tick is either a sample received or a reported skip.
TEST(FirmwareSim, OverrunIsReportedWhenTheRateIsTooHigh) {
  Board b;
  const std::uint32_t ticks = 1500;
  b.configure(make_config(BP_EXP_IMU, 5000, ticks));  // 95 kB/s into 25 kB/s
  b.send(BP_START);
  auto fin = b.wait_for(BP_FINISHED, 1.0);
  ASSERT_TRUE(fin.has_value());
  EXPECT_EQ(fin->u.finished.ticks, ticks);
  b.run_s(0.01);
  std::vector<int> seen(ticks, 0);
  std::uint32_t samples = 0, flagged = 0, total_skipped = 0, reports = 0;
  for (const auto& m : b.messages) {
    if (m.type == BP_SAMPLE) {
      ++samples;
      ++seen[m.u.sample.tick];
      if (m.u.sample.flags & BP_FLAG_OVERRUN) ++flagged;
    } else if (m.type == BP_OVERRUN) {
      EXPECT_GE(m.u.overrun.total_skipped, total_skipped);  // cumulative
      total_skipped = m.u.overrun.total_skipped;
      ++reports;
    }
  }
  EXPECT_GT(total_skipped, ticks / 2);
  EXPECT_GT(flagged, 0u);
  EXPECT_GT(reports, 0u);
  // Every tick is either a sample received once or counted as skipped.
  EXPECT_EQ(samples + total_skipped, ticks);
  for (std::uint32_t k = 0; k < ticks; ++k) EXPECT_LE(seen[k], 1) << "tick " << k;
  EXPECT_EQ(b.corrupt, 0);
}

// The host goes silent: the motors stop and the firmware says why.
TEST(FirmwareSim, MotorsStopWhenTheHostIsSilent) {
  Board b;
  bp_configure c = make_config(BP_EXP_FREE, 500, 0);
  c.watchdog_ms = 100;
  c.n_duties = 1;
  c.duties[0] = 200;
  b.configure(c);
  b.send(BP_START);
  // Fed: keeps running.
  for (int i = 0; i < 6; ++i) {
    b.run_s(0.05);
    b.send(BP_PING);
  }
  EXPECT_TRUE(b.of_type(BP_FINISHED).empty());
  EXPECT_FALSE(b.rig.drive().motor[0].coast);
  // Silent.
  auto err = b.wait_for(BP_ERROR, 0.3);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->u.error.code, BP_ERR_HOST_SILENT);
  auto fin = b.wait_for(BP_FINISHED, 0.05);
  ASSERT_TRUE(fin.has_value());
  EXPECT_EQ(fin->u.finished.reason, BP_FINISH_ERROR);
  // Stopped between 100 and 110 ms after the last ping.
  EXPECT_NEAR(static_cast<double>(fin->u.finished.ticks), 0.3 * 500 + 50, 6);
  EXPECT_TRUE(b.rig.drive().motor[0].coast);
  EXPECT_TRUE(b.rig.drive().motor[1].coast);
}

TEST(FirmwareSim, StopEndsTheRunAndAGarbledFrameStopsTheMotors) {
  Board b;
  bp_configure c = make_config(BP_EXP_FREE, 500, 0);
  c.n_duties = 1;
  c.duties[0] = -100;
  b.configure(c);
  b.send(BP_START);
  b.run_s(0.1);
  EXPECT_NEAR(b.rig.drive().motor[0].duty, -100 / 255.0, 1e-12);
  b.send(BP_STOP);
  auto fin = b.wait_for(BP_FINISHED, 0.05);
  ASSERT_TRUE(fin.has_value());
  EXPECT_EQ(fin->u.finished.reason, BP_FINISH_STOPPED);
  EXPECT_TRUE(b.rig.drive().motor[0].coast);

  b.send(BP_START);
  b.run_s(0.05);
  EXPECT_FALSE(b.rig.drive().motor[1].coast);
  const std::uint8_t garbage[] = {0x05, 0x11, 0x22, 0x33, 0x44, 0x00};
  b.rig.uart_send(garbage, sizeof garbage);
  auto err = b.wait_for(BP_ERROR, 0.05);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->u.error.code, BP_ERR_BAD_FRAME);
  EXPECT_TRUE(b.rig.drive().motor[1].coast);
}

// AvrRig::reset (boram-simrig's SIGUSR1): the firmware starts again as after
// power-on: no more samples, motors off, a fresh HELLO (its frame numbering
// back at 0), a STOP answered with 0 samples taken. The clock goes on, and a
// new run at 1250 Hz (95 % of the line at 250000 baud) skips nothing: the
// UART's byte time is corrected again after the firmware sets its baud.
TEST(FirmwareSim, ResetMidRunStartsTheFirmwareAgain) {
  Board b;
  bp_configure c = make_config(BP_EXP_FREE, 500, 0);
  c.n_duties = 1;
  c.duties[0] = 200;
  b.configure(c);
  b.send(BP_START);
  b.run_s(0.1);
  ASSERT_GE(b.of_type(BP_SAMPLE).size(), 45u);
  EXPECT_FALSE(b.rig.drive().motor[0].coast);
  const std::uint64_t before = b.rig.cycle();
  b.rig.reset();
  EXPECT_EQ(b.rig.cycle(), before);
  EXPECT_EQ(b.rig.resets(), 1u);
  b.run_s(0.05);              // boot
  bp_reader_init(&b.reader);  // a frame cut by the reset is not the firmware's doing
  const std::size_t samples = b.of_type(BP_SAMPLE).size();
  b.run_s(0.1);
  EXPECT_EQ(b.of_type(BP_SAMPLE).size(), samples);
  EXPECT_TRUE(b.rig.drive().motor[0].coast);
  EXPECT_TRUE(b.rig.drive().motor[1].coast);
  b.send(BP_HELLO_REQUEST);
  auto hello = b.wait_for(BP_HELLO, 0.1);
  ASSERT_TRUE(hello.has_value());
  EXPECT_EQ(hello->seq, 0);
  b.send(BP_STOP);
  auto fin = b.wait_for(BP_FINISHED, 0.1);
  ASSERT_TRUE(fin.has_value());
  EXPECT_EQ(fin->u.finished.ticks, 0u);

  const std::uint32_t ticks = 1250;
  b.configure(make_config(BP_EXP_IMU, 1250, ticks));
  const std::size_t first = b.messages.size();
  b.send(BP_START);
  fin = b.wait_for(BP_FINISHED, 1.2);
  ASSERT_TRUE(fin.has_value());
  EXPECT_EQ(fin->u.finished.ticks, ticks);
  std::uint32_t new_samples = 0;
  for (std::size_t i = first; i < b.messages.size(); ++i) {
    EXPECT_NE(b.messages[i].type, BP_OVERRUN);
    if (b.messages[i].type == BP_SAMPLE) ++new_samples;
  }
  EXPECT_EQ(new_samples, ticks);
}

// ---- The servo experiment (BP_EXP_SERVO, docs/servo.md) --------------------

bp_servo make_servo(std::uint8_t order, std::int16_t step_counts, std::vector<float> b,
                    std::vector<float> a) {
  bp_servo sv{};
  sv.order = order;
  sv.step_counts = step_counts;
  std::copy(b.begin(), b.end(), sv.b);
  std::copy(a.begin(), a.end(), sv.a);
  return sv;
}

void send_servo(Board& b, const bp_servo& sv) {
  bp_message m{};
  m.type = BP_SERVO;
  m.u.servo = sv;
  b.send(m);
}

// Sends a frame and returns the error it draws within 50 ms (0 when none).
int error_after(Board& b, const std::function<void()>& send) {
  b.messages.clear();
  send();
  auto err = b.wait_for(BP_ERROR, 0.05);
  return err ? err->u.error.code : 0;
}

// One wheel turning at `counts_per_s` from cycle `from` to `to`, its channels
// continuing from `count`; returns the count at `to`.
std::int64_t move_wheel(Board& b, int wheel, std::int64_t count, double counts_per_s,
                        std::uint64_t from, std::uint64_t to) {
  if (counts_per_s == 0) return count;
  const double spacing = simrig::kFcpuHz / std::fabs(counts_per_s);
  for (double c = static_cast<double>(from) + spacing / 2; c < static_cast<double>(to);
       c += spacing) {
    count += counts_per_s > 0 ? 1 : -1;
    const auto ab = gray(count);
    b.rig.schedule_encoder(wheel, static_cast<std::uint64_t>(c), ab[0], ab[1]);
  }
  return count;
}

// Each wheel through segments of `ticks_per_segment` samples at the speeds
// given (counts/s), from tick 0 at cycle `t0`.
void move_wheels(Board& b, std::uint64_t t0, std::uint32_t period, std::uint32_t ticks_per_segment,
                 const std::vector<std::array<double, 2>>& speeds) {
  std::int64_t count[2] = {0, 0};
  for (std::size_t seg = 0; seg < speeds.size(); ++seg) {
    const std::uint64_t from = t0 + seg * ticks_per_segment * std::uint64_t{period};
    const std::uint64_t to = from + ticks_per_segment * std::uint64_t{period};
    for (int w = 0; w < 2; ++w) count[w] = move_wheel(b, w, count[w], speeds[seg][w], from, to);
  }
}

// The duties the host's own build of boram_servo.c gives over the samples'
// own encoder counts: the firmware must have sent exactly these.
void expect_duties_replay(const bp_servo& sv, const std::vector<bp_message>& samples) {
  bs_loop left, right;
  bs_loop_reset(&left);
  bs_loop_reset(&right);
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const bp_sample& s = samples[k].u.sample;
    ASSERT_EQ(s.tick, static_cast<std::uint16_t>(k)) << "a sample missing";
    EXPECT_EQ(s.duty_left, bs_loop_step(&left, &sv, s.enc_left)) << "tick " << k;
    EXPECT_EQ(s.duty_right, bs_loop_step(&right, &sv, s.enc_right)) << "tick " << k;
  }
}

// A servo CONFIGURE needs a BP_SERVO since the previous CONFIGURE (any
// CONFIGURE, accepted or not, consumes it), no duties and at most 1000 Hz;
// a BP_SERVO the loop cannot run, or one while running, is refused.
TEST(FirmwareSim, ServoConfigureNeedsAFreshServoAndAtMost1000Hz) {
  Board b;
  const bp_servo p = make_servo(0, 64, {2.0f}, {});
  const bp_configure c = make_config(BP_EXP_SERVO, 1000, 20);
  auto configure_frame = [&b](const bp_configure& cc) {
    return [&b, cc] { b.send(BP_CONFIGURE, &cc); };
  };
  auto servo_frame = [&b](const bp_servo& sv) { return [&b, sv] { send_servo(b, sv); }; };
  EXPECT_EQ(error_after(b, configure_frame(c)), BP_ERR_BAD_CONFIG) << "no BP_SERVO yet";
  // Refused BP_SERVOs: an order past 3, a coefficient in use that is not
  // finite (avr-libc's float checks, not the host's). None counts as received.
  bp_servo order4 = make_servo(3, 64, {1, 1, 1, 1}, {0, 0, 0});
  order4.order = BP_SERVO_MAX_ORDER + 1;
  EXPECT_EQ(error_after(b, servo_frame(order4)), BP_ERR_BAD_CONFIG);
  EXPECT_EQ(error_after(b, configure_frame(c)), BP_ERR_BAD_CONFIG);
  EXPECT_EQ(error_after(b, servo_frame(make_servo(1, 64, {1, NAN}, {0}))), BP_ERR_BAD_CONFIG);
  EXPECT_EQ(error_after(b, servo_frame(make_servo(2, 64, {1, 0, 0}, {0, -INFINITY}))),
            BP_ERR_BAD_CONFIG);
  // A valid one, then a refused one: the CONFIGURE must not run the older.
  EXPECT_EQ(error_after(b, servo_frame(p)), 0);
  EXPECT_EQ(error_after(b, servo_frame(make_servo(0, 64, {NAN}, {}))), BP_ERR_BAD_CONFIG);
  EXPECT_EQ(error_after(b, configure_frame(c)), BP_ERR_BAD_CONFIG);
  // Above 1000 Hz; with duties. Each refusal consumes the servo.
  bp_configure fast = c;
  fast.sample_rate_hz = 1001;
  bp_configure duties = c;
  duties.n_duties = 1;
  duties.duties[0] = 100;
  for (const bp_configure& bad : {fast, duties}) {
    EXPECT_EQ(error_after(b, servo_frame(p)), 0);
    EXPECT_EQ(error_after(b, configure_frame(bad)), BP_ERR_BAD_CONFIG) << bad.sample_rate_hz;
    EXPECT_EQ(error_after(b, configure_frame(c)), BP_ERR_BAD_CONFIG) << "consumed";
  }
  // A servo sent before another experiment's CONFIGURE is consumed by it.
  EXPECT_EQ(error_after(b, servo_frame(p)), 0);
  EXPECT_GT(b.configure(make_config(BP_EXP_IMU, 500, 5)), 0u);
  EXPECT_EQ(error_after(b, configure_frame(c)), BP_ERR_BAD_CONFIG);
  // Accepted at 1000 Hz; then consumed.
  EXPECT_EQ(error_after(b, servo_frame(p)), 0);
  EXPECT_EQ(b.configure(c), 16000u);
  EXPECT_EQ(error_after(b, configure_frame(c)), BP_ERR_BAD_CONFIG);
  // A BP_SERVO changes the configured run's controller: configure again.
  EXPECT_EQ(error_after(b, servo_frame(p)), 0);
  EXPECT_EQ(error_after(b, [&b] { b.send(BP_START); }), BP_ERR_NOT_CONFIGURED);
  // So does one refused: the run never starts on the controller it replaced.
  EXPECT_EQ(error_after(b, servo_frame(p)), 0);
  EXPECT_GT(b.configure(c), 0u);
  EXPECT_EQ(error_after(b, servo_frame(make_servo(0, 64, {NAN}, {}))), BP_ERR_BAD_CONFIG);
  EXPECT_EQ(error_after(b, [&b] { b.send(BP_START); }), BP_ERR_NOT_CONFIGURED);
  EXPECT_EQ(error_after(b, servo_frame(p)), 0);
  EXPECT_GT(b.configure(c), 0u);
  // Not while running.
  b.messages.clear();
  b.send(BP_START);
  ASSERT_TRUE(b.wait_for(BP_SAMPLE, 0.05).has_value());
  EXPECT_EQ(error_after(b, servo_frame(p)), BP_ERR_BUSY);
  auto fin = b.wait_for(BP_FINISHED, 0.1);
  ASSERT_TRUE(fin.has_value());
  EXPECT_EQ(fin->u.finished.reason, BP_FINISH_DONE);
  EXPECT_EQ(fin->u.finished.ticks, 20u);
}

// A servo run: each motor's duty is the shared loop (boram_servo.c) on its
// own encoder's count of the same sample, the duty the sample reports is the
// one in the PWM registers until the next tick, and the flags say driven,
// step 0. The wheels are moved by the test (no plant): left towards the
// step and past it, right away from it, then both still.
TEST(FirmwareSim, ServoDutiesAreTheSharedLoopOnEachEncoder) {
  struct Case {
    bp_servo servo;
    std::uint8_t pwm;
  };
  // A proportional gain, and the lead-lag C(z) = 5.672 (z - 0.840) / (z - 0.607)
  // of docs/servo.md scaled to duty steps per count (255/9 duty/V, 2 pi/128
  // rad/count: 1.391 duty/count).
  const float k = 5.672f * 1.391f;
  const Case cases[] = {{make_servo(0, 60, {2.5f}, {}), BP_PWM_31370_HZ},
                        {make_servo(1, 60, {k, -k * 0.840f}, {-0.607f}), BP_PWM_3921_HZ}};
  for (const Case& cs : cases) {
    Board b;
    const std::uint32_t ticks = 200;
    send_servo(b, cs.servo);
    bp_configure c = make_config(BP_EXP_SERVO, 500, ticks);
    c.pwm = cs.pwm;
    const std::uint32_t period = b.configure(c);
    ASSERT_EQ(period, 32000u);
    int checked = 0, forward[2] = {0, 0}, backward[2] = {0, 0}, saturated = 0;
    b.on_message = [&](const bp_message& m) {
      if (m.type != BP_SAMPLE) return;
      const bp_sample& s = m.u.sample;
      EXPECT_EQ(s.flags, BP_FLAG_DRIVER_ON | (cs.pwm == BP_PWM_3921_HZ ? BP_FLAG_PWM_3921 : 0))
          << "tick " << s.tick;
      ++checked;
      if (s.tick + 1u == ticks) return;  // the run ends in this interrupt
      EXPECT_EQ(b.rig.io_register(0x44), 0xA1) << "TCCR0A at tick " << s.tick;
      EXPECT_EQ(b.rig.io_register(0x45), cs.pwm == BP_PWM_3921_HZ ? 0x02 : 0x01) << "TCCR0B";
      const int duty[2] = {s.duty_left, s.duty_right};
      // OCR0B drives motor 1 (left), OCR0A motor 2 (right); 0 brakes at 255.
      EXPECT_EQ(b.rig.io_register(0x48), duty[0] == 0 ? 255 : std::abs(duty[0])) << s.tick;
      EXPECT_EQ(b.rig.io_register(0x47), duty[1] == 0 ? 255 : std::abs(duty[1])) << s.tick;
      const simrig::BoardDrive d = b.rig.drive();
      for (int w = 0; w < 2; ++w) {
        EXPECT_FALSE(d.motor[w].coast) << "tick " << s.tick;
        EXPECT_NEAR(d.motor[w].duty, duty[w] / 255.0, 1e-12)
            << "wheel " << w << ", tick " << s.tick;
        forward[w] += duty[w] > 0;
        backward[w] += duty[w] < 0;
        saturated += std::abs(duty[w]) == 255;
      }
    };
    const std::uint64_t t0 = start_and_find_tick0(b);
    // 50 ticks a segment (0.1 s): left 0 -> 40 -> 100 -> 70 counts, right 0 -> -50.
    move_wheels(b, t0, period, 50, {{400, -500}, {600, 0}, {-300, 0}, {0, 0}});
    auto fin = b.wait_for(BP_FINISHED, 1.0);
    ASSERT_TRUE(fin.has_value());
    EXPECT_EQ(fin->u.finished.reason, BP_FINISH_DONE);
    b.on_message = nullptr;
    const auto samples = b.of_type(BP_SAMPLE);
    ASSERT_EQ(samples.size(), ticks);
    EXPECT_EQ(checked, static_cast<int>(ticks));
    EXPECT_TRUE(b.of_type(BP_OVERRUN).empty());
    expect_duties_replay(cs.servo, samples);
    // The encoders did move as scheduled, and the loop drove both ways.
    EXPECT_EQ(samples[100].u.sample.enc_left, 100);
    EXPECT_EQ(samples.back().u.sample.enc_left, 70);
    EXPECT_EQ(samples.back().u.sample.enc_right, -50);
    EXPECT_GT(forward[0], 0);
    EXPECT_GT(backward[0], 0);
    EXPECT_GT(forward[1], 0);
    EXPECT_EQ(backward[1], 0);
    EXPECT_GT(saturated, 0);
    // After the run: driver disabled, motors coasting.
    EXPECT_TRUE(b.rig.drive().motor[0].coast);
    EXPECT_TRUE(b.rig.drive().motor[1].coast);
  }
}

// The loop's float arithmetic runs in the tick interrupt: at order 3 and
// 1000 Hz it must leave most of the 1 ms period to the main loop (the UART's
// frames, the host's). Measured on the debug pin D13 (high from just after
// the interrupt's entry to just before its exit, the UART and encoder
// interrupts it lets in meanwhile included), each pulse on its own, against
// an IMU run's interrupt; every sample still arrives, and the duties are
// still the host's replay of the loop.
TEST(FirmwareSim, ServoInterruptAtOrderThreeFitsTheMillisecond) {
  // The sisotool design's magnitudes, one more pole: every coefficient
  // in use and none trivial for the float routines.
  const bp_servo sv =
      make_servo(3, 90, {10.11f, -0.3722f, -9.538f, 0.1243f}, {-0.7305f, -0.6917f, 0.4223f});
  struct Pulses {
    std::uint64_t max_cycles = 0, total_cycles = 0, count = 0, isr_cycles = 0;
  };
  auto measure = [&](std::uint8_t experiment, std::vector<bp_message>* samples_out) {
    Board b;
    const std::uint32_t ticks = 1000;
    if (experiment == BP_EXP_SERVO) send_servo(b, sv);
    const std::uint32_t period = b.configure(make_config(experiment, 1000, ticks));
    EXPECT_EQ(period, 16000u);
    bool finished = false;
    b.on_message = [&](const bp_message& m) { finished = finished || m.type == BP_FINISHED; };
    Pulses p;
    auto& pin = b.rig.debug_pin();
    const std::uint64_t isr_before = b.rig.sampling_isr_cycles();
    const std::uint64_t t0 = start_and_find_tick0(b);
    // Both wheels turning back and forth past the step, up to 1000 counts/s
    // (over twice the robot's fastest, 436 counts/s).
    move_wheels(b, t0, period, 125,
                {{1000, -700},
                 {-500, 800},
                 {300, -1000},
                 {-700, 400},
                 {900, 0},
                 {-300, -600},
                 {600, 1000},
                 {-1000, -200}});
    // Each pulse alone: look every 400 cycles (the pulses are 16000 apart),
    // take the high time added since the pin was last seen low with exactly
    // one rise between.
    std::uint64_t seen_high = pin.high_cycles, seen_rises = pin.rise_count;
    const std::uint64_t end = b.rig.cycle() + 2 * simrig::kFcpuHz;
    while (!finished && b.rig.cycle() < end) {
      b.rig.run_until(b.rig.cycle() + 400);
      b.drain();
      if (pin.high) continue;
      if (pin.rise_count == seen_rises + 1) {
        const std::uint64_t width = pin.high_cycles - seen_high;
        p.max_cycles = std::max(p.max_cycles, width);
        p.total_cycles += width;
        ++p.count;
      }
      seen_high = pin.high_cycles;
      seen_rises = pin.rise_count;
    }
    EXPECT_TRUE(finished);
    p.isr_cycles = b.rig.sampling_isr_cycles() - isr_before;
    b.on_message = nullptr;
    *samples_out = b.of_type(BP_SAMPLE);
    EXPECT_EQ(samples_out->size(), ticks);
    EXPECT_TRUE(b.of_type(BP_OVERRUN).empty());
    // Tick 0's pulse may have begun before the watch did.
    EXPECT_GE(p.count, ticks - 1);
    return p;
  };
  std::vector<bp_message> samples, imu_samples;
  const Pulses servo = measure(BP_EXP_SERVO, &samples);
  const Pulses imu = measure(BP_EXP_IMU, &imu_samples);
  ASSERT_GT(servo.count, 0u);
  ASSERT_GT(imu.count, 0u);
  expect_duties_replay(sv, samples);
  auto us = [](std::uint64_t cycles, std::uint64_t n = 1) {
    return static_cast<double>(cycles) / static_cast<double>(n) * 1e6 / simrig::kFcpuHz;
  };
  const double servo_max_us = us(servo.max_cycles);
  const double servo_mean_us = us(servo.total_cycles, servo.count);
  const double imu_mean_us = us(imu.total_cycles, imu.count);
  std::printf(
      "[ servo ISR ] order 3 at 1000 Hz, D13 high: max %.1f us, mean %.1f us; whole routine "
      "(entry to reti) mean %.1f us; imu run: D13 max %.1f us, mean %.1f us\n",
      servo_max_us, servo_mean_us, us(servo.isr_cycles, servo.count), us(imu.max_cycles),
      imu_mean_us);
  // Half the period at most: the rest is the main loop's, which must send a
  // 19-byte frame (0.76 ms at 250000 baud) every millisecond.
  EXPECT_LT(servo_max_us, 500.0);
  EXPECT_GT(servo_mean_us, imu_mean_us);
}

// The end of a run follows its last sample. A servo run keeps the main loop
// busy when the last tick comes; had the loop tested "no sample pending"
// before "finish pending", that tick could fall between the two and
// FINISHED overtake the last sample (4 of these 60 runs did, before the
// tests were swapped). Every run length from 1 to 60 ticks: all samples,
// then FINISHED, then nothing.
TEST(FirmwareSim, ServoRunsSendTheirLastSampleBeforeFinished) {
  const bp_servo sv =
      make_servo(3, 90, {10.11f, -0.3722f, -9.538f, 0.1243f}, {-0.7305f, -0.6917f, 0.4223f});
  Board b;
  for (std::uint32_t n = 1; n <= 60; ++n) {
    send_servo(b, sv);
    b.configure(make_config(BP_EXP_SERVO, 1000, n));
    const std::size_t first = b.messages.size();
    b.send(BP_START);
    ASSERT_TRUE(b.wait_for(BP_FINISHED, 0.5).has_value()) << n << " ticks";
    b.run_s(0.005);
    std::uint32_t samples = 0;
    bool finished = false;
    for (std::size_t i = first; i < b.messages.size(); ++i) {
      const bp_message& m = b.messages[i];
      if (m.type == BP_FINISHED) {
        EXPECT_EQ(m.u.finished.ticks, n);
        finished = true;
      } else if (m.type == BP_SAMPLE) {
        EXPECT_FALSE(finished) << "a sample after FINISHED, run of " << n << " ticks";
        EXPECT_EQ(m.u.sample.tick, samples) << n << " ticks";
        ++samples;
      }
    }
    EXPECT_EQ(samples, n);
  }
}

TEST(FirmwareSim, RejectsBadConfigurationAndStartBeforeConfigure) {
  Board b;
  b.send(BP_START);
  auto err = b.wait_for(BP_ERROR, 0.05);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->u.error.code, BP_ERR_NOT_CONFIGURED);
  bp_configure c = make_config(BP_EXP_TORQUE_SPEED, 500, 0);  // no duties
  b.send(BP_CONFIGURE, &c);
  err = b.wait_for(BP_ERROR, 0.05);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->u.error.code, BP_ERR_BAD_CONFIG);
  // An experiment past the last one the logger knows (BP_EXP_SERVO).
  c = make_config(BP_EXP_SERVO + 1, 500, 10);
  b.messages.clear();
  b.send(BP_CONFIGURE, &c);
  err = b.wait_for(BP_ERROR, 0.05);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->u.error.code, BP_ERR_BAD_CONFIG);
  EXPECT_TRUE(b.of_type(BP_SAMPLE).empty());
}

}  // namespace firmware_sim_test
}  // namespace boram::test

#endif
