#include "link/gains_upload.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <functional>

#include "core/error.hpp"
#include "onboard/boram_frame.h"
#include "onboard/boram_protocol.h"

namespace boram {
namespace {

const char* status_text(int status) {
  switch (status) {
    case BB_RECORD_OK:
      return "stored";
    case BB_RECORD_STALE:
      return "gains for another sample period than the firmware's header (rebuild the firmware "
             "with a header for this --ts, or upload gains for its period)";
    case BB_RECORD_INVALID:
      return "unusable values (non-finite gains or non-positive filter constants)";
    case BB_RECORD_CORRUPT:
      return "EEPROM did not read back what was written (worn or failing EEPROM)";
    default:
      return "an unknown status";
  }
}

// Frames from the link, split at the 0x00 delimiters by the frame layer's
// splitter, until `accept` takes one or the deadline passes. A frame longer
// than either message set's is skipped (neither decoder would accept it).
class FrameReader {
 public:
  explicit FrameReader(ByteLink& link) : link_(link) { bf_splitter_init(&split_); }
  // `resend`, when given, is called every `resend_s` while nothing is
  // accepted: a board that reset when the port opened is in its boot loader
  // for the first second or two and loses what arrives then.
  template <typename Accept>
  bool wait(double timeout_s, Accept accept, double resend_s = 0,
            const std::function<void()>& resend = {}) {
    using Clock = std::chrono::steady_clock;
    const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
    auto last_send = Clock::now();
    std::uint8_t buf[256];
    while (Clock::now() < deadline) {
      if (resend && std::chrono::duration<double>(Clock::now() - last_send).count() >= resend_s) {
        resend();
        last_send = Clock::now();
      }
      const long n = link_.read(buf, sizeof buf, 50);
      if (n < 0) throw Error(fmt::format("{}: the link is gone", link_.name()), ErrorKind::kDevice);
      for (long i = 0; i < n; ++i) {
        const int len =
            bf_splitter_feed(&split_, frame_, static_cast<std::uint8_t>(sizeof frame_), buf[i]);
        if (len > 0 && accept(frame_, static_cast<std::size_t>(len))) return true;
      }
    }
    return false;
  }

 private:
  ByteLink& link_;
  bf_splitter split_{};
  std::uint8_t frame_[BP_MAX_WIRE > BB_MAX_WIRE ? BP_MAX_WIRE : BB_MAX_WIRE]{};
};

}  // namespace

GainsUploadResult upload_gains(ByteLink& link, const bb_gains& gains, double timeout_s) {
  if (bb_gains_valid(&gains) == 0) {
    throw Error(
        fmt::format("{}: not sending gains the firmware would refuse (non-finite or "
                    "non-positive values)",
                    link.name()));
  }
  FrameReader reader(link);
  std::uint8_t wire[BP_MAX_WIRE > BB_MAX_WIRE ? BP_MAX_WIRE : BB_MAX_WIRE];
  // Which firmware answers?
  bp_message hello{};
  hello.type = BP_HELLO_REQUEST;
  const std::size_t hn = bp_encode(&hello, wire);
  auto send_hello = [&] {
    if (!link.write(wire, hn))
      throw Error(fmt::format("{}: the link is gone", link.name()), ErrorKind::kDevice);
  };
  GainsUploadResult result;
  bp_message m{};
  const bool answered = reader.wait(
      timeout_s,
      [&](const std::uint8_t* f, std::size_t n) {
        return bp_decode(f, n, &m) != 0 && m.type == BP_HELLO;
      },
      0.5, send_hello);
  if (!answered) {
    throw Error(
        fmt::format(
            "{}: no answer from the firmware within {:g} s; likely: the board is still in its boot "
            "loader after the reset that opening the port gives an Uno, a Nano or a Diecimila, the "
            "balancing firmware is not flashed, or the baud rate is not its (--baud)",
            link.name(), timeout_s),
        ErrorKind::kDevice);
  }
  const std::string name(m.u.hello.name, strnlen(m.u.hello.name, BP_NAME_LEN));
  const std::string mcu(m.u.hello.mcu, strnlen(m.u.hello.mcu, BP_MCU_LEN));
  result.firmware = fmt::format("{} ({}, {} Hz)", name, mcu, m.u.hello.f_cpu_hz);
  if (name.rfind("boram-balance", 0) != 0) {
    throw Error(fmt::format("{}: the firmware is {}, not the balancing firmware", link.name(),
                            result.firmware),
                ErrorKind::kDevice);
  }
  bb_body body{};
  body.gains = gains;
  const std::size_t gn = bb_encode(BB_GAINS, 0, &body, wire);
  if (!link.write(wire, gn))
    throw Error(fmt::format("{}: the link is gone", link.name()), ErrorKind::kDevice);
  int status = -1;
  const bool acked = reader.wait(timeout_s, [&](const std::uint8_t* f, std::size_t n) {
    std::uint8_t type = 0, seq = 0;
    bb_body reply{};
    if (bb_decode(f, n, &type, &seq, &reply) == 0 || type != BB_GAINS_ACK) {
      return false;
    }
    status = reply.ack_status;
    return true;
  });
  if (!acked) {
    throw Error(fmt::format("{}: {} did not acknowledge the gains within {:g} s", link.name(),
                            result.firmware, timeout_s),
                ErrorKind::kDevice);
  }
  if (status != BB_RECORD_OK) {
    throw Error(
        fmt::format("{}: the firmware refused the gains: {}", link.name(), status_text(status)),
        ErrorKind::kDevice);
  }
  return result;
}

}  // namespace boram
