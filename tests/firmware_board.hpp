// Test helper: the logging firmware's ELF on the simulated board
// (simrig/avr_rig.hpp), spoken to through the protocol.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "onboard/boram_protocol.h"
#include "simrig/avr_rig.hpp"

namespace boram::test {

class Board {
 public:
  explicit Board(const char* elf = BORAM_FIRMWARE_LOGGER_ELF) : rig(elf) {
    bp_reader_init(&reader);
    rig.debug_pin().record = true;
    run_s(0.01);  // boot: the core's init() and setup()
  }

  void send(std::uint8_t type, const bp_configure* c = nullptr) {
    bp_message m{};
    m.type = type;
    if (c != nullptr) m.u.configure = *c;
    send(m);
  }
  void send(bp_message m) {
    m.seq = tx_seq++;
    std::vector<std::uint8_t> wire(BP_MAX_WIRE);
    wire.resize(bp_encode(&m, wire.data()));
    rig.uart_send(wire);
  }

  // Runs `cycles` more, collecting the frames that arrive.
  void run(std::uint64_t cycles) {
    const std::uint64_t end = rig.cycle() + cycles;
    while (rig.cycle() < end) {
      rig.run_until(std::min(end, rig.cycle() + 1600));
      drain();
    }
  }
  void run_s(double s) { run(static_cast<std::uint64_t>(s * simrig::kFcpuHz)); }

  // Runs until a frame of `type` arrives (or `timeout_s`); returns it.
  std::optional<bp_message> wait_for(std::uint8_t type, double timeout_s = 1.0) {
    const std::uint64_t end = rig.cycle() + static_cast<std::uint64_t>(timeout_s * simrig::kFcpuHz);
    std::size_t seen = messages.size();
    while (rig.cycle() < end) {
      rig.run_until(rig.cycle() + 1600);
      drain();
      for (; seen < messages.size(); ++seen) {
        if (messages[seen].type == type) return messages[seen];
      }
    }
    return std::nullopt;
  }

  void drain() {
    auto& out = rig.uart_out();
    while (!out.empty()) {
      bp_message m;
      int r = bp_reader_feed(&reader, out.front(), &m);
      out.pop_front();
      if (r > 0) {
        messages.push_back(m);
        if (on_message) on_message(m);
      }
      if (r < 0) ++corrupt;
    }
  }

  std::vector<bp_message> of_type(std::uint8_t type) const {
    std::vector<bp_message> v;
    for (const auto& m : messages) {
      if (m.type == type) v.push_back(m);
    }
    return v;
  }

  // Configures; returns the firmware's period in cycles.
  std::uint32_t configure(const bp_configure& c) {
    send(BP_CONFIGURE, &c);
    auto reply = wait_for(BP_CONFIGURED, 0.2);
    EXPECT_TRUE(reply.has_value()) << "no CONFIGURED";
    return reply ? reply->u.configured.period_cycles : 0;
  }

  // Sends a validation schedule, BP_SCHEDULE_CHUNK segments a frame.
  void send_schedule(const std::vector<bp_segment>& segments) {
    for (std::size_t first = 0; first < segments.size(); first += BP_SCHEDULE_CHUNK) {
      bp_message m{};
      m.type = BP_SCHEDULE;
      m.u.schedule.first = static_cast<std::uint8_t>(first);
      const std::size_t n = std::min<std::size_t>(BP_SCHEDULE_CHUNK, segments.size() - first);
      m.u.schedule.count = static_cast<std::uint8_t>(n);
      for (std::size_t i = 0; i < n; ++i) m.u.schedule.segments[i] = segments[first + i];
      send(m);
    }
  }

  simrig::AvrRig rig;
  bp_reader reader{};
  std::vector<bp_message> messages;
  std::function<void(const bp_message&)> on_message;
  int corrupt = 0;
  std::uint8_t tx_seq = 0;
};

inline bp_configure make_config(std::uint8_t experiment, std::uint16_t rate_hz,
                                std::uint32_t duration_ticks) {
  bp_configure c{};
  c.experiment = experiment;
  c.pwm = BP_PWM_31370_HZ;
  c.sample_rate_hz = rate_hz;
  c.duration_ticks = duration_ticks;
  c.watchdog_ms = 60000;
  return c;
}

}  // namespace boram::test
