// The frame codec (src/onboard/boram_protocol.h: COBS, CRC-16/CCITT-FALSE) on
// arbitrary bytes, against an independent reading of docs/protocol.md:
// - bp_decode accepts a frame exactly when the reference does (COBS well
//   formed, CRC right, a known type with its body length): never a frame
//   whose CRC fails;
// - the stream reader gives the reference's verdict for every delimited run;
// - any message encodes to a frame without zeros but its delimiter, decodes to
//   itself, and any 1, 2 or 3 flipped payload bits make it fail;
// - COBS round-trips any payload and never writes past its buffer.
#include <array>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "check.hpp"
#include "onboard/boram_protocol.h"

namespace {

using boram::fuzz::check;
using Bytes = std::vector<std::uint8_t>;

std::optional<Bytes> ref_cobs_decode(const std::uint8_t* in, std::size_t n) {
  Bytes out;
  std::size_t i = 0;
  while (i < n) {
    const std::size_t code = in[i];
    if (code == 0 || i + code > n) return std::nullopt;
    for (std::size_t j = i + 1; j < i + code; ++j) {
      if (in[j] == 0) return std::nullopt;
      out.push_back(in[j]);
    }
    i += code;
    if (code != 0xff && i < n) out.push_back(0);
  }
  return out;
}

// CRC-16/CCITT-FALSE as polynomial long division of the augmented message,
// the initial 0xffff folded into its first 16 bits (messages of 2+ bytes).
std::uint16_t ref_crc(const std::uint8_t* data, std::size_t n) {
  std::vector<int> bits;
  for (std::size_t i = 0; i < n; ++i) {
    for (int b = 7; b >= 0; --b) bits.push_back((data[i] >> b) & 1);
  }
  for (std::size_t i = 0; i < 16 && i < bits.size(); ++i) bits[i] ^= 1;
  bits.resize(bits.size() + 16, 0);
  const int poly[17] = {1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};  // x^16+x^12+x^5+1
  for (std::size_t i = 0; i + 16 < bits.size(); ++i) {
    if (bits[i] == 0) continue;
    for (int k = 0; k <= 16; ++k) bits[i + k] ^= poly[k];
  }
  std::uint16_t crc = 0;
  for (std::size_t i = bits.size() - 16; i < bits.size(); ++i) {
    crc = static_cast<std::uint16_t>((crc << 1) | bits[i]);
  }
  return crc;
}

int ref_body_length(std::uint8_t type) {
  switch (type) {
    case 0x01:
    case 0x03:
    case 0x04:
    case 0x05:
      return 0;
    case 0x02:
      return 35;
    case 0x06:
      return 34;  // first, count, 8 x (duty, ticks)
    case 0x81:
      return 39;  // protocol 2: version, F_CPU, name, MCU, then the IMU's 6 bytes
    case 0x82:
      return 6;
    case 0x83:
      return 13;
    case 0x84:
      return 5;
    case 0x85:
      return 2;
    case 0x86:
      return 4;
    case 0x87:
      return 16;  // SAMPLE_MPU: the sample with the MPU-6050's int16 readings
    default:
      return -1;
  }
}

bool ref_valid(const std::uint8_t* frame, std::size_t n) {
  auto payload = ref_cobs_decode(frame, n);
  if (!payload || payload->size() < 4) return false;
  const std::size_t m = payload->size();
  const std::uint16_t sent =
      static_cast<std::uint16_t>(((*payload)[m - 2] << 8) | (*payload)[m - 1]);
  if (ref_crc(payload->data(), m - 2) != sent) return false;
  const int body = ref_body_length((*payload)[0]);
  return body >= 0 && static_cast<std::size_t>(body) + 4 == m;
}

// Reads the input as the fields of one message, in the values the wire holds.
using Fields = boram::fuzz::FuzzInput;

bp_message message_from(Fields& f) {
  static constexpr std::uint8_t kTypes[] = {0x01, 0x02, 0x03, 0x04, 0x05, 0x06,
                                            0x81, 0x82, 0x83, 0x84, 0x85, 0x86};
  bp_message m;
  std::memset(&m, 0, sizeof m);
  m.type = kTypes[f.u8() % sizeof kTypes];
  m.seq = f.u8();
  switch (m.type) {
    case BP_CONFIGURE: {
      bp_configure& c = m.u.configure;
      c.experiment = f.u8();
      {
        // The wire's pwm byte: the PWM in bits 0-3, options in bits 4-7.
        const std::uint8_t b = f.u8();
        c.pwm = static_cast<std::uint8_t>(b & BP_PWM_MASK);
        c.options = static_cast<std::uint8_t>(b & ~BP_PWM_MASK);
      }
      c.sample_rate_hz = f.u16();
      c.duration_ticks = f.u32();
      c.step_ticks = f.u32();
      c.rest_ticks = f.u32();
      c.watchdog_ms = f.u16();
      c.n_duties = f.u8();
      for (auto& d : c.duties) d = static_cast<std::int16_t>(f.u16());
      break;
    }
    case BP_SCHEDULE: {
      bp_schedule& s = m.u.schedule;
      s.first = f.u8();
      s.count = f.u8();
      for (auto& g : s.segments) {
        g.duty = static_cast<std::int16_t>(f.u16());
        g.ticks = f.u16();
      }
      break;
    }
    case BP_HELLO: {
      bp_hello& h = m.u.hello;
      h.protocol_version = f.u8();
      h.f_cpu_hz = f.u32();
      // Fixed-width strings: what follows the first NUL is not sent.
      bool end = false;
      for (int i = 0; i < BP_NAME_LEN; ++i)
        h.name[i] = end ? 0 : static_cast<char>(f.u8()), end = end || h.name[i] == 0;
      end = false;
      for (int i = 0; i < BP_MCU_LEN; ++i)
        h.mcu[i] = end ? 0 : static_cast<char>(f.u8()), end = end || h.mcu[i] == 0;
      break;
    }
    case BP_CONFIGURED:
      m.u.configured.period_cycles = f.u32();
      m.u.configured.free_ram_bytes = f.u16();
      break;
    case BP_SAMPLE: {
      bp_sample& s = m.u.sample;
      s.tick = f.u16();
      boram::fuzz::fill_sample(f, s);
      break;
    }
    case BP_FINISHED:
      m.u.finished.reason = f.u8();
      m.u.finished.ticks = f.u32();
      break;
    case BP_ERROR:
      m.u.error.code = f.u8();
      m.u.error.detail = f.u8();
      break;
    case BP_OVERRUN:
      m.u.overrun.total_skipped = f.u32();
      break;
    default:
      break;
  }
  return m;
}

bool same(const bp_message& a, const bp_message& b) {
  if (a.type != b.type || a.seq != b.seq) return false;
  switch (a.type) {
    case BP_CONFIGURE:
      return std::memcmp(&a.u.configure, &b.u.configure, sizeof a.u.configure) == 0;
    case BP_SCHEDULE:
      if (a.u.schedule.first != b.u.schedule.first || a.u.schedule.count != b.u.schedule.count) {
        return false;
      }
      for (int i = 0; i < BP_SCHEDULE_CHUNK; ++i) {
        const bp_segment &x = a.u.schedule.segments[i], &y = b.u.schedule.segments[i];
        if (x.duty != y.duty || x.ticks != y.ticks) return false;
      }
      return true;
    case BP_HELLO:
      return a.u.hello.protocol_version == b.u.hello.protocol_version &&
             a.u.hello.f_cpu_hz == b.u.hello.f_cpu_hz &&
             std::memcmp(a.u.hello.name, b.u.hello.name, sizeof a.u.hello.name) == 0 &&
             std::memcmp(a.u.hello.mcu, b.u.hello.mcu, sizeof a.u.hello.mcu) == 0 &&
             a.u.hello.imu == b.u.hello.imu && a.u.hello.imu_status == b.u.hello.imu_status &&
             a.u.hello.imu_who_am_i == b.u.hello.imu_who_am_i &&
             a.u.hello.imu_rate_hz == b.u.hello.imu_rate_hz;
    case BP_CONFIGURED:
      return a.u.configured.period_cycles == b.u.configured.period_cycles &&
             a.u.configured.free_ram_bytes == b.u.configured.free_ram_bytes;
    case BP_SAMPLE: {
      const bp_sample &x = a.u.sample, &y = b.u.sample;
      return x.tick == y.tick && x.enc_left == y.enc_left && x.enc_right == y.enc_right &&
             x.duty_left == y.duty_left && x.duty_right == y.duty_right && x.accel_x == y.accel_x &&
             x.accel_y == y.accel_y && x.gyro == y.gyro && x.flags == y.flags;
    }
    case BP_FINISHED:
      return a.u.finished.reason == b.u.finished.reason && a.u.finished.ticks == b.u.finished.ticks;
    case BP_ERROR:
      return a.u.error.code == b.u.error.code && a.u.error.detail == b.u.error.detail;
    case BP_OVERRUN:
      return a.u.overrun.total_skipped == b.u.overrun.total_skipped;
    default:
      return true;
  }
}

void check_decoder_is_exact(const std::uint8_t* data, std::size_t size) {
  bp_message m;
  const bool ours = bp_decode(data, size, &m) == 1;
  check(ours == ref_valid(data, size),
        ours ? "bp_decode accepted a frame the reference rejects (bad CRC or shape)"
             : "bp_decode rejected a valid frame");
}

void check_stream_reader(const std::uint8_t* data, std::size_t size) {
  bp_reader r;
  bp_reader_init(&r);
  std::size_t start = 0;
  for (std::size_t i = 0; i < size; ++i) {
    bp_message m;
    const int got = bp_reader_feed(&r, data[i], &m);
    if (data[i] != 0) {
      check(got == 0, "the reader returned a frame before its delimiter");
      continue;
    }
    const std::size_t len = i - start;
    const int want = len == 0 ? 0 : len > BP_MAX_WIRE ? -1 : ref_valid(data + start, len) ? 1 : -1;
    check(got == want, "the reader's verdict on a delimited run differs from the reference's");
    start = i + 1;
  }
}

void check_round_trip(const std::uint8_t* data, std::size_t size) {
  Fields f(data, size);
  const bp_message m = message_from(f);
  std::uint8_t wire[BP_MAX_WIRE];
  const std::size_t n = bp_encode(&m, wire);
  check(n >= 2 && n <= BP_MAX_WIRE, "frame length");
  check(wire[n - 1] == 0, "no delimiter at the end");
  check(std::memchr(wire, 0, n - 1) == nullptr, "a zero inside the frame");
  bp_message back;
  check(bp_decode(wire, n - 1, &back) == 1, "an encoded message does not decode");
  check(same(m, back), "a message does not decode to itself");
  // Through the stream reader, after noise and a delimiter.
  bp_reader r;
  bp_reader_init(&r);
  for (std::uint8_t b : {std::uint8_t{0x37}, std::uint8_t{0x00}}) bp_reader_feed(&r, b, &back);
  int results = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const int got = bp_reader_feed(&r, wire[i], &back);
    check(got == (i + 1 == n ? 1 : 0), "the stream reader on a valid frame");
    results += got;
  }
  check(results == 1 && same(m, back), "the stream reader's message differs");

  // 1 to 3 flipped payload bits are always caught (CRC-16/CCITT: Hamming
  // distance 4 up to 32751 bits).
  std::uint8_t payload[BP_MAX_PAYLOAD + 8];
  const std::size_t p = bf_cobs_decode(wire, n - 1, payload, sizeof payload);
  check(p == static_cast<std::size_t>(ref_body_length(m.type)) + 4, "payload length");
  const std::size_t bits = p * 8;
  const std::size_t flips = 1 + f.u8() % 3;
  std::size_t at[3] = {f.u16() % bits, f.u16() % bits, f.u16() % bits};
  if (at[1] == at[0]) at[1] = (at[0] + 1) % bits;
  while (at[2] == at[0] || at[2] == at[1]) at[2] = (at[2] + 1) % bits;
  for (std::size_t k = 0; k < flips; ++k)
    payload[at[k] / 8] ^= static_cast<std::uint8_t>(1u << (at[k] % 8));
  std::uint8_t bad[BP_MAX_WIRE];
  const std::size_t bn = bf_cobs_encode(payload, p, bad);
  check(bp_decode(bad, bn, &back) == 0,
        "a frame with " + std::to_string(flips) + " flipped bits was accepted");
}

void check_cobs(const std::uint8_t* data, std::size_t size) {
  const std::size_t len = size < 2048 ? size : 2048;
  Bytes encoded(len + len / 254 + 1);
  const std::size_t n = bf_cobs_encode(data, len, encoded.data());
  check(n <= encoded.size(), "COBS wrote more than len + len/254 + 1 bytes");
  check(std::memchr(encoded.data(), 0, n) == nullptr, "a zero in COBS output");
  Bytes decoded(len);  // exactly the room needed: ASan catches a write past it
  const std::size_t d = bf_cobs_decode(encoded.data(), n, decoded.data(), decoded.size());
  check(d == len && (len == 0 || std::memcmp(decoded.data(), data, len) == 0),
        "COBS does not round-trip");
  if (len > 0) {
    Bytes small(len - 1);
    check(bf_cobs_decode(encoded.data(), n, small.data(), small.size()) == 0,
          "COBS decoded into a buffer too small");
  }
  // Decoding arbitrary bytes stays inside its buffer and agrees with the reference.
  Bytes out(len);
  const std::size_t got = bf_cobs_decode(data, len, out.data(), out.size());
  auto ref = ref_cobs_decode(data, len);
  if (got > 0) {
    check(ref && ref->size() == got && std::memcmp(ref->data(), out.data(), got) == 0,
          "COBS decoded what the reference rejects, or differently");
  } else {
    check(!ref || ref->empty() || ref->size() > len, "COBS rejected what the reference decodes");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size <= 4 * BP_MAX_WIRE) check_decoder_is_exact(data, size);
  check_stream_reader(data, size);
  check_round_trip(data, size);
  check_cobs(data, size);
  return 0;
}
