// boram-bench-firmware: what the logging firmware sustains at 115200, 250000
// and 1000000 baud, measured on its ELF in simavr (no plant; the host side
// reads every byte at once, as a PC does):
//  - the highest sample rate with zero loss (no overrun, every sample
//    received and valid) over 60 s of firmware time,
//  - the CPU share of the sampling interrupt (cycles inside TIMER1_COMPA
//    over all cycles), at that rate and at 500 Hz,
//  - the frame stream's bytes per second against the UART's capacity
//    (baud / 10 bits per byte).
// usage: boram-bench-firmware ELF_115200 ELF_250000 ELF_1000000 [--seconds S]
//        [--baud B] (only the row of baud rate B)
#include <fmt/format.h>

#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "onboard/boram_protocol.h"
#include "simrig/avr_rig.hpp"

namespace {

using boram::simrig::AvrRig;
using boram::simrig::kFcpuHz;

struct RunStats {
  std::uint32_t rate_hz = 0;
  std::uint64_t ticks = 0, samples = 0, skipped = 0, corrupt = 0;
  double isr_share = 0;   // sampling interrupt cycles / all cycles
  double stream_Bps = 0;  // frame bytes per second of firmware time
  bool zero_loss() const { return ticks > 0 && samples == ticks && skipped == 0 && corrupt == 0; }
};

std::vector<std::uint8_t> frame(std::uint8_t type, std::uint8_t seq, const bp_configure* c) {
  bp_message m{};
  m.type = type;
  m.seq = seq;
  if (c != nullptr) m.u.configure = *c;
  std::vector<std::uint8_t> w(BP_MAX_WIRE);
  w.resize(bp_encode(&m, w.data()));
  return w;
}

RunStats run(const std::string& elf, std::uint32_t rate_hz, double seconds) {
  AvrRig rig(elf);
  bp_reader reader;
  bp_reader_init(&reader);
  RunStats st;
  st.rate_hz = rate_hz;
  bool finished = false;
  std::uint64_t bytes = 0;
  auto drain = [&]() {
    auto& q = rig.uart_out();
    bytes += q.size();
    while (!q.empty()) {
      bp_message m;
      const int r = bp_reader_feed(&reader, q.front(), &m);
      q.pop_front();
      if (r < 0) ++st.corrupt;
      if (r <= 0) continue;
      if (m.type == BP_SAMPLE) ++st.samples;
      if (m.type == BP_OVERRUN) st.skipped = m.u.overrun.total_skipped;
      if (m.type == BP_FINISHED) {
        finished = true;
        st.ticks = m.u.finished.ticks;
      }
    }
  };
  rig.run_until(kFcpuHz / 100);  // boot
  bp_configure c{};
  c.experiment = BP_EXP_IMU;
  c.sample_rate_hz = static_cast<std::uint16_t>(rate_hz);
  c.duration_ticks = static_cast<std::uint32_t>(seconds * rate_hz);
  c.watchdog_ms = 60000;
  rig.uart_send(frame(BP_CONFIGURE, 0, &c));
  rig.uart_send(frame(BP_START, 1, nullptr));
  const std::uint64_t start = rig.cycle();
  std::uint64_t isr0 = rig.sampling_isr_cycles(), bytes0 = 0;
  bool started = false;
  const std::uint64_t limit = start + static_cast<std::uint64_t>((seconds + 2) * kFcpuHz);
  std::uint64_t last_ping = start, t_begin = start;
  while (!finished && rig.cycle() < limit) {
    rig.run_until(rig.cycle() + 16000);  // 1 ms
    drain();
    if (!started && st.samples > 0) {
      started = true;
      t_begin = rig.cycle();
      isr0 = rig.sampling_isr_cycles();
      bytes0 = bytes;
    }
    if (rig.cycle() - last_ping > kFcpuHz / 10) {
      rig.uart_send(frame(BP_PING, 2, nullptr));
      last_ping = rig.cycle();
    }
  }
  const double span = static_cast<double>(rig.cycle() - t_begin);
  st.isr_share = span > 0 ? static_cast<double>(rig.sampling_isr_cycles() - isr0) / span : 0;
  st.stream_Bps = span > 0 ? static_cast<double>(bytes - bytes0) / (span / kFcpuHz) : 0;
  return st;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> elves;
  double seconds = 60;
  long only_baud = 0;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--seconds") == 0 && i + 1 < argc) {
      seconds = std::atof(argv[++i]);
    } else if (std::strcmp(argv[i], "--baud") == 0 && i + 1 < argc) {
      only_baud = std::atol(argv[++i]);
    } else {
      elves.emplace_back(argv[i]);
    }
  }
  const std::uint32_t bauds[3] = {115200, 250000, 1000000};
  if (elves.size() != 3) {
    fmt::print(stderr,
               "usage: boram-bench-firmware ELF_115200 ELF_250000 ELF_1000000 "
               "[--seconds S] [--baud B]\n");
    return 2;
  }
  // Rates whose period is a whole number of cycles (5120 Hz: 3125 cycles, the
  // last below 1 Mbaud's frame limit of 5263 samples/s).
  const std::uint32_t rates[] = {250,  500,  625,  800,  1000, 1250, 1600, 2000,
                                 2500, 3200, 4000, 5000, 5120, 6250, 8000, 10000};
  fmt::print(
      "Logging firmware on the ATmega168 at 16 MHz in simavr, {} bytes per sample "
      "frame, {:.0f} s of firmware time per confirmed rate\n\n",
      BP_SAMPLE_WIRE_BYTES, seconds);
  fmt::print(
      "| baud | UART capacity [B/s] | frame limit [samples/s] | highest zero-loss rate "
      "[Hz] | stream [B/s] | stream / capacity | sampling ISR CPU at that rate | at 500 "
      "Hz | first failing rate: skipped |\n");
  fmt::print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
  for (int b = 0; b < 3; ++b) {
    if (only_baud != 0 && only_baud != static_cast<long>(bauds[b])) continue;
    const double capacity = bauds[b] / 10.0;
    RunStats best, fail;
    // Screen with short runs, then confirm the best with the full length.
    for (std::uint32_t r : rates) {
      RunStats s = run(elves[b], r, 2.0);
      if (!s.zero_loss()) {
        fail = s;
        break;
      }
      best = s;
    }
    for (;;) {
      RunStats s = run(elves[b], best.rate_hz, seconds);
      if (s.zero_loss() || best.rate_hz == rates[0]) {
        best = s;
        break;
      }
      // Step down one rate.
      std::uint32_t lower = rates[0];
      for (std::uint32_t r : rates) {
        if (r < best.rate_hz) lower = r;
      }
      fail = s;
      best.rate_hz = lower;
    }
    RunStats ref = run(elves[b], 500, 2.0);
    fmt::print(
        "| {} | {:.0f} | {:.0f} | {} | {:.0f} | {:.1f} % | {:.2f} % | {:.2f} % | {} Hz: {} "
        "of {} |\n",
        bauds[b], capacity, capacity / BP_SAMPLE_WIRE_BYTES, best.zero_loss() ? best.rate_hz : 0,
        best.stream_Bps, 100 * best.stream_Bps / capacity, 100 * best.isr_share,
        100 * ref.isr_share, fail.rate_hz, fail.skipped, fail.ticks);
    std::fflush(stdout);
  }
  return 0;
}
