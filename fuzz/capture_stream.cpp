// The capture's stream handling (src/link/capture.hpp) on arbitrary firmware
// bytes: a fake ByteLink answers the handshake properly, then delivers what
// the input describes (raw bytes, sample frames with any tick, overruns,
// finish and error frames, damaged frames, read time-outs, in reads of any
// size) and finally vanishes. Whatever arrives, run_capture ends without
// throwing, every row is a valid log row, the file reads with the log reader,
// and its counters agree with the run and with the bytes delivered.
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <deque>
#include <string>
#include <vector>

#include "check.hpp"
#include "core/error.hpp"
#include "formats/log.hpp"
#include "link/capture.hpp"
#include "onboard/boram_protocol.h"

namespace {

using boram::fuzz::check;
using Bytes = std::vector<std::uint8_t>;

using Input = boram::fuzz::FuzzInput;

// Reads hand out one queued chunk at a time (an empty chunk is a time-out);
// when the queue is empty the link is gone.
class FakeLink : public boram::ByteLink {
 public:
  std::deque<Bytes> chunks;
  Bytes delivered;  // every byte run_capture read after the handshake's two reads
  int reads = 0;

  bool write(const std::uint8_t*, std::size_t) override { return true; }
  long read(std::uint8_t* buf, std::size_t cap, unsigned) override {
    if (chunks.empty()) return -1;
    Bytes& c = chunks.front();
    const std::size_t n = c.size() < cap ? c.size() : cap;
    if (n > 0) std::memcpy(buf, c.data(), n);
    if (++reads > 2) delivered.insert(delivered.end(), c.begin(), c.begin() + n);
    c.erase(c.begin(), c.begin() + n);
    if (c.empty()) chunks.pop_front();
    return static_cast<long>(n);
  }
  std::string name() const override { return "fuzz-link"; }
};

Bytes frame(const bp_message& m) {
  std::uint8_t wire[BP_MAX_WIRE];
  const std::size_t n = bp_encode(&m, wire);
  return Bytes(wire, wire + n);
}

bp_message message(std::uint8_t type, std::uint8_t seq) {
  bp_message m;
  std::memset(&m, 0, sizeof m);
  m.type = type;
  m.seq = seq;
  return m;
}

const std::string& out_path() {
  static const std::string path = [] {
    // In memory where there is a tmpfs: the file is rewritten every run.
    const char* dir = ::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : std::getenv("TMPDIR");
    return std::string(dir != nullptr ? dir : "/tmp") + "/boram-fuzz-capture-" +
           std::to_string(::getpid()) + ".csv";
  }();
  return path;
}

std::uint64_t meta_count(const boram::Log& log, const char* key) {
  auto v = log.meta(key);
  check(v.has_value(), std::string("no metadata ") + key);
  return std::stoull(*v);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  std::atexit([] { std::remove(out_path().c_str()); });
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Input in(data, size);
  static constexpr double kRates[] = {500, 1000, 10000};
  const double rate = kRates[in.u8() % 3];
  const std::uint32_t period_cycles = static_cast<std::uint32_t>(16000000 / rate);

  FakeLink link;
  std::uint8_t seq = 0;
  bp_message hello = message(BP_HELLO, seq++);
  hello.u.hello.protocol_version = BP_PROTOCOL_VERSION;
  hello.u.hello.f_cpu_hz = 16000000;
  std::strcpy(hello.u.hello.name, "boram-logger 1.0");
  std::strcpy(hello.u.hello.mcu, "atmega168");
  link.chunks.push_back(frame(hello));
  bp_message configured = message(BP_CONFIGURED, seq++);
  configured.u.configured.period_cycles = period_cycles;
  link.chunks.push_back(frame(configured));

  std::uint16_t tick = 0;
  while (in.more()) {
    const std::uint8_t op = in.u8();
    bp_message m = message(BP_SAMPLE, seq++);
    switch (op % 8) {
      case 0: {  // raw bytes
        Bytes raw(in.u8() % 64);
        for (auto& b : raw) b = in.u8();
        link.chunks.push_back(raw);
        continue;
      }
      case 1:
      case 2:
      case 5: {  // a sample, its tick a small step (0: repeated) or anywhere
        tick = op & 0x80 ? in.u16() : static_cast<std::uint16_t>(tick + in.u8() % 4);
        bp_sample& s = m.u.sample;
        s.tick = tick;
        boram::fuzz::fill_sample(in, s);
        break;
      }
      case 3:
        m = message(BP_OVERRUN, seq++);
        m.u.overrun.total_skipped = in.u32();
        break;
      case 4:
        m = message(in.u8() & 1 ? BP_FINISHED : BP_ERROR, seq++);
        if (m.type == BP_FINISHED) {
          m.u.finished.reason = in.u8() % 3;
          m.u.finished.ticks = in.u32();
        } else {
          m.u.error.code = in.u8();
          m.u.error.detail = in.u8();
        }
        break;
      case 6:  // a read that times out
        link.chunks.emplace_back();
        continue;
      default:  // the handshake's answers again, out of place
        m = op & 0x80 ? hello : configured;
        break;
    }
    Bytes f = frame(m);
    if (op % 8 == 5) f[in.u8() % (f.size() - 1)] ^= static_cast<std::uint8_t>(1u << (in.u8() % 8));
    // Sometimes split across two reads.
    const std::size_t split = op & 0x40 ? in.u8() % f.size() : 0;
    if (split > 0) {
      link.chunks.emplace_back(f.begin(), f.begin() + static_cast<long>(split));
      link.chunks.emplace_back(f.begin() + static_cast<long>(split), f.end());
    } else {
      link.chunks.push_back(f);
    }
  }

  boram::CaptureSetup setup;
  setup.experiment = "free";
  setup.encoder_cpr = 128;
  setup.supply_V = 9.0;
  setup.sample_rate_hz = rate;
  setup.duties = {0.5};
  std::atomic<bool> stop{false};
  boram::CaptureResult result;
  // run_capture never replaces a log it does not back up: start afresh.
  std::remove(out_path().c_str());
  try {
    result = boram::run_capture(link, setup, out_path(), stop);
  } catch (const std::exception& e) {
    boram::fuzz::fail(std::string("run_capture threw after a valid handshake: ") + e.what());
  }

  boram::Log log;
  try {
    log = boram::read_log(out_path());
  } catch (const boram::Error& e) {
    boram::fuzz::fail(std::string("the captured log does not read: ") + e.what());
  }
  const boram::CaptureProgress& p = result.progress;
  check(log.rows() == p.samples, "rows differ from the samples counted");
  check(meta_count(log, "samples") == p.samples, "metadata samples");
  check(meta_count(log, "frames_lost") == p.frames_lost, "metadata frames_lost");
  check(meta_count(log, "frames_corrupt") == p.frames_corrupt, "metadata frames_corrupt");
  check(meta_count(log, "frames_skipped") == p.frames_skipped, "metadata frames_skipped");
  const std::string end = boram::capture_end_name(result.end);
  check(log.meta("end") == end, "metadata end");
  check(result.end == boram::CaptureEnd::kDone || result.end == boram::CaptureEnd::kPortLost ||
            result.end == boram::CaptureEnd::kFirmwareError ||
            result.end == boram::CaptureEnd::kFirmwareReset,
        "end '" + end + "'");
  check(log.seq.size() == log.rows() && log.enc_left.size() == log.rows() &&
            log.enc_right.size() == log.rows() && log.duty_left.size() == log.rows() &&
            log.gyro.size() == log.rows(),
        "a column missing");
  const double period_s = period_cycles / 16e6;
  for (std::size_t i = 0; i < log.rows(); ++i) {
    if (i > 0) check(log.seq[i] > log.seq[i - 1], "seq not increasing");
    check(std::fabs(log.t_s[i] - static_cast<double>(log.seq[i]) * period_s) <= 1e-6,
          "t_s is not seq times the period");
    for (double v : {log.accel_x[i], log.accel_y[i], log.gyro[i]}) {
      check(v >= 0 && v <= 1023 && v == std::floor(v), "an ADC value outside 10 bits");
    }
  }
  // Against the bytes delivered: every corrupt frame counted, no row from
  // anything but a valid sample frame.
  bp_reader r;
  bp_reader_init(&r);
  std::uint64_t samples = 0, corrupt = 0;
  for (std::uint8_t b : link.delivered) {
    bp_message m;
    const int got = bp_reader_feed(&r, b, &m);
    samples += got > 0 && m.type == BP_SAMPLE;
    corrupt += got < 0;
  }
  check(p.frames_corrupt == corrupt, "frames_corrupt " + std::to_string(p.frames_corrupt) +
                                         ", the bytes delivered hold " + std::to_string(corrupt));
  check(p.samples <= samples, "more rows than valid sample frames delivered");
  return 0;
}
