// The serial protocol (src/onboard/boram_protocol.c): framing, checks and
// resynchronisation, against independent truth (the CRC's published check
// value, the COBS paper's examples) and exhaustive corruption.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "core/error.hpp"
#include "link/capture.hpp"
#include "onboard/boram_protocol.h"

namespace protocol_test {

using Bytes = std::vector<std::uint8_t>;

Bytes encode(const bp_message& m) {
  Bytes out(BP_MAX_WIRE);
  out.resize(bp_encode(&m, out.data()));
  return out;
}

bp_message sample_message(std::uint8_t seq, std::uint16_t tick) {
  bp_message m{};
  m.type = BP_SAMPLE;
  m.seq = seq;
  m.u.sample.tick = tick;
  m.u.sample.enc_left = -12345;
  m.u.sample.enc_right = 32767;
  m.u.sample.duty_left = -255;
  m.u.sample.duty_right = 85;
  m.u.sample.accel_x = 1023;
  m.u.sample.accel_y = 0;
  m.u.sample.gyro = 512;
  m.u.sample.flags = BP_FLAG_DRIVER_ON | (3 << BP_FLAG_STEP_SHIFT);
  return m;
}

bp_message configure_message() {
  bp_message m{};
  m.type = BP_CONFIGURE;
  m.seq = 7;
  bp_configure& c = m.u.configure;
  c.experiment = BP_EXP_TORQUE_SPEED;
  c.pwm = BP_PWM_3921_HZ;
  c.sample_rate_hz = 500;
  c.duration_ticks = 14000;
  c.step_ticks = 1500;
  c.rest_ticks = 2000;
  c.watchdog_ms = 1000;
  c.n_duties = 4;
  const std::int16_t duties[] = {85, 142, -198, 255};
  for (int i = 0; i < 4; ++i) c.duties[i] = duties[i];
  return m;
}

// A validation schedule's second frame: segments 8-12, at their extremes.
bp_message schedule_message() {
  bp_message m{};
  m.type = BP_SCHEDULE;
  m.seq = 8;
  bp_schedule& s = m.u.schedule;
  s.first = 8;
  s.count = 5;
  const std::int16_t duties[] = {-255, 255, 0, -1, 128};
  const std::uint16_t ticks[] = {1, 65535, 75, 256, 575};
  for (int i = 0; i < 5; ++i) s.segments[i] = {duties[i], ticks[i]};
  return m;
}

// A third-order servo controller (docs/servo.md): every coefficient in use,
// none exact in few bits, the step negative.
bp_message servo_message() {
  bp_message m{};
  m.type = BP_SERVO;
  m.seq = 9;
  bp_servo& sv = m.u.servo;
  sv.order = 3;
  sv.step_counts = -32;
  const float b[] = {94.62f, -2.0925f, -91.14f, 0.3125f}, a[] = {0.27f, -0.6958f, -1.0e-3f};
  for (int i = 0; i < 4; ++i) sv.b[i] = b[i];
  for (int i = 0; i < 3; ++i) sv.a[i] = a[i];
  return m;
}

std::uint32_t bits(float v) {
  std::uint32_t u;
  std::memcpy(&u, &v, 4);
  return u;
}

// Feeds bytes to a reader and collects what comes out.
struct Collected {
  std::vector<bp_message> valid;
  int corrupt = 0;
};
Collected feed(const Bytes& bytes) {
  bp_reader r;
  bp_reader_init(&r);
  Collected c;
  for (std::uint8_t b : bytes) {
    bp_message m;
    int result = bp_reader_feed(&r, b, &m);
    if (result > 0) c.valid.push_back(m);
    if (result < 0) ++c.corrupt;
  }
  return c;
}

TEST(Protocol, Crc16CcittFalseCheckValue) {
  // The catalogue's check value of CRC-16/CCITT-FALSE over "123456789".
  const char* text = "123456789";
  EXPECT_EQ(bf_crc16(reinterpret_cast<const std::uint8_t*>(text), 9), 0x29B1);
}

TEST(Protocol, CobsMatchesPublishedExamples) {
  // Cheshire and Baker (1999) / the usual examples.
  struct Case {
    Bytes in, out;
  };
  const Case cases[] = {{{0x00}, {0x01, 0x01}},
                        {{0x00, 0x00}, {0x01, 0x01, 0x01}},
                        {{0x11, 0x22, 0x00, 0x33}, {0x03, 0x11, 0x22, 0x02, 0x33}},
                        {{0x11, 0x22, 0x33, 0x44}, {0x05, 0x11, 0x22, 0x33, 0x44}},
                        {{0x11, 0x00, 0x00, 0x00}, {0x02, 0x11, 0x01, 0x01, 0x01}}};
  for (const Case& c : cases) {
    Bytes out(c.in.size() + 2);
    out.resize(bf_cobs_encode(c.in.data(), c.in.size(), out.data()));
    EXPECT_EQ(out, c.out);
    Bytes back(c.in.size() + 4);
    back.resize(bf_cobs_decode(out.data(), out.size(), back.data(), back.size()));
    EXPECT_EQ(back, c.in);
  }
}

TEST(Protocol, SampleFrameIsNineteenBytesOnTheWire) {
  Bytes wire = encode(sample_message(1, 2));
  EXPECT_EQ(wire.size(), static_cast<std::size_t>(BP_SAMPLE_WIRE_BYTES));
  EXPECT_EQ(wire.size(), 19u);
  EXPECT_EQ(wire.back(), 0);
  for (std::size_t i = 0; i + 1 < wire.size(); ++i) EXPECT_NE(wire[i], 0) << "byte " << i;
}

TEST(Protocol, RoundTripEveryMessageType) {
  std::vector<bp_message> messages;
  messages.push_back(sample_message(200, 65535));
  messages.push_back(configure_message());
  messages.push_back(schedule_message());
  messages.push_back(servo_message());
  bp_message hello{};
  hello.type = BP_HELLO;
  hello.u.hello.protocol_version = BP_PROTOCOL_VERSION;
  hello.u.hello.f_cpu_hz = 16000000;
  std::strcpy(hello.u.hello.name, "boram-logger 1.0");
  std::strcpy(hello.u.hello.mcu, "atmega168");
  messages.push_back(hello);
  bp_message configured{};
  configured.type = BP_CONFIGURED;
  configured.u.configured.period_cycles = 32000;
  configured.u.configured.free_ram_bytes = 301;
  messages.push_back(configured);
  bp_message finished{};
  finished.type = BP_FINISHED;
  finished.u.finished.reason = BP_FINISH_STOPPED;
  finished.u.finished.ticks = 0x01020304;
  messages.push_back(finished);
  bp_message error{};
  error.type = BP_ERROR;
  error.u.error.code = BP_ERR_HOST_SILENT;
  error.u.error.detail = 9;
  messages.push_back(error);
  bp_message overrun{};
  overrun.type = BP_OVERRUN;
  overrun.u.overrun.total_skipped = 70000;
  messages.push_back(overrun);
  for (std::uint8_t type : {BP_HELLO_REQUEST, BP_START, BP_STOP, BP_PING}) {
    bp_message m{};
    m.type = type;
    m.seq = 255;
    messages.push_back(m);
  }
  for (const bp_message& m : messages) {
    Bytes wire = encode(m);
    ASSERT_LE(wire.size(), static_cast<std::size_t>(BP_MAX_WIRE));
    bp_message back;
    ASSERT_EQ(bp_decode(wire.data(), wire.size() - 1, &back), 1) << "type " << int(m.type);
    EXPECT_EQ(back.type, m.type);
    EXPECT_EQ(back.seq, m.seq);
    EXPECT_EQ(std::memcmp(&back.u, &m.u, sizeof m.u), 0) << "type " << int(m.type);
  }
}

// Every experiment value goes through CONFIGURE unchanged, and the values
// are the wire's (docs/protocol.md): a logger and a host built apart agree.
TEST(Protocol, EveryExperimentRoundTripsThroughConfigure) {
  EXPECT_EQ(BP_EXP_DROP_WEIGHT, 0);
  EXPECT_EQ(BP_EXP_TORQUE_SPEED, 1);
  EXPECT_EQ(BP_EXP_IMU, 2);
  EXPECT_EQ(BP_EXP_FREE, 3);
  EXPECT_EQ(BP_EXP_VALIDATION, 4);
  EXPECT_EQ(BP_EXP_SWING, 5);
  EXPECT_EQ(BP_EXP_SERVO, 6);
  for (int experiment = BP_EXP_DROP_WEIGHT; experiment <= BP_EXP_SERVO; ++experiment) {
    bp_message m = configure_message();
    m.u.configure.experiment = static_cast<std::uint8_t>(experiment);
    const Bytes wire = encode(m);
    bp_message back;
    ASSERT_EQ(bp_decode(wire.data(), wire.size() - 1, &back), 1) << experiment;
    EXPECT_EQ(back.u.configure.experiment, experiment);
    EXPECT_EQ(std::memcmp(&back.u.configure, &m.u.configure, sizeof m.u.configure), 0)
        << experiment;
  }
}

// A full schedule (BP_MAX_SEGMENTS) goes in BP_SCHEDULE_CHUNK-segment frames
// that fit the buffers every reader has (BP_MAX_WIRE), and comes back whole:
// signed duties and 16-bit lengths.
TEST(Protocol, ScheduleFramesCarrySignedDutiesAndLengths) {
  static_assert(BP_MAX_SEGMENTS % BP_SCHEDULE_CHUNK == 0, "whole frames");
  EXPECT_LE(bp_body_length(BP_SCHEDULE), BP_MAX_BODY);
  Bytes stream;
  std::vector<bp_segment> sent;
  for (int first = 0; first < BP_MAX_SEGMENTS; first += BP_SCHEDULE_CHUNK) {
    bp_message m{};
    m.type = BP_SCHEDULE;
    m.seq = static_cast<std::uint8_t>(first);
    m.u.schedule.first = static_cast<std::uint8_t>(first);
    m.u.schedule.count = BP_SCHEDULE_CHUNK;
    for (int i = 0; i < BP_SCHEDULE_CHUNK; ++i) {
      const int k = first + i;
      const bp_segment g{static_cast<std::int16_t>((k % 2 ? -1 : 1) * (k * 17 % 256)),
                         static_cast<std::uint16_t>(k == 15 ? 65535 : 1 + k * 1000)};
      m.u.schedule.segments[i] = g;
      sent.push_back(g);
    }
    Bytes wire = encode(m);
    EXPECT_LE(wire.size(), static_cast<std::size_t>(BP_MAX_WIRE));
    stream.insert(stream.end(), wire.begin(), wire.end());
  }
  Collected c = feed(stream);
  ASSERT_EQ(c.valid.size(), 2u);
  EXPECT_EQ(c.corrupt, 0);
  std::vector<bp_segment> back;
  for (const bp_message& m : c.valid) {
    ASSERT_EQ(m.type, BP_SCHEDULE);
    EXPECT_EQ(m.u.schedule.first, back.size());
    for (int i = 0; i < m.u.schedule.count; ++i) back.push_back(m.u.schedule.segments[i]);
  }
  ASSERT_EQ(back.size(), sent.size());
  for (std::size_t i = 0; i < sent.size(); ++i) {
    EXPECT_EQ(back[i].duty, sent[i].duty) << i;
    EXPECT_EQ(back[i].ticks, sent[i].ticks) << i;
  }
  EXPECT_EQ(back[15].ticks, 65535);
  EXPECT_EQ(back[1].duty, -17);
}

// BP_SERVO (docs/protocol.md): 31 bytes of body, order, step_counts, then
// b0..b3 and a1..a3 as little-endian binary32. The coefficients come back
// bit for bit, the special values too (the firmware, not the codec, refuses
// what is not finite); those past `order` go as zeros whatever the struct
// held.
TEST(Protocol, ServoFrameCarriesTheCoefficientsBitExact) {
  EXPECT_EQ(BP_SERVO, 0x07);
  EXPECT_EQ(bp_body_length(BP_SERVO), 31);
  EXPECT_LE(bp_body_length(BP_SERVO), BP_MAX_BODY);
  const bp_message m = servo_message();
  Bytes wire = encode(m);
  ASSERT_LE(wire.size(), static_cast<std::size_t>(BP_MAX_WIRE));
  // The payload by hand: type, seq, body, CRC.
  Bytes payload(BP_MAX_PAYLOAD);
  payload.resize(bf_cobs_decode(wire.data(), wire.size() - 1, payload.data(), payload.size()));
  ASSERT_EQ(payload.size(), 2u + 31u + 2u);
  EXPECT_EQ(payload[0], BP_SERVO);
  EXPECT_EQ(payload[1], 9);
  EXPECT_EQ(payload[2], 3);     // order
  EXPECT_EQ(payload[3], 0xe0);  // -32, low byte first
  EXPECT_EQ(payload[4], 0xff);
  auto f32_at = [&](std::size_t at) {
    return static_cast<std::uint32_t>(payload[at] | (payload[at + 1] << 8) |
                                      (payload[at + 2] << 16) |
                                      (static_cast<std::uint32_t>(payload[at + 3]) << 24));
  };
  for (int i = 0; i < 4; ++i) EXPECT_EQ(f32_at(5 + 4 * i), bits(m.u.servo.b[i])) << "b" << i;
  for (int i = 0; i < 3; ++i) EXPECT_EQ(f32_at(21 + 4 * i), bits(m.u.servo.a[i])) << "a" << i + 1;
  bp_message back;
  ASSERT_EQ(bp_decode(wire.data(), wire.size() - 1, &back), 1);
  ASSERT_EQ(back.type, BP_SERVO);
  EXPECT_EQ(back.u.servo.order, 3);
  EXPECT_EQ(back.u.servo.step_counts, -32);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(bits(back.u.servo.b[i]), bits(m.u.servo.b[i])) << i;
  for (int i = 0; i < 3; ++i) EXPECT_EQ(bits(back.u.servo.a[i]), bits(m.u.servo.a[i])) << i;

  // Special values: the bits go through unchanged.
  bp_message odd = servo_message();
  odd.u.servo.step_counts = 32767;
  odd.u.servo.b[0] = -0.0f;
  odd.u.servo.b[1] = std::nanf("0x2a");
  odd.u.servo.b[2] = std::numeric_limits<float>::denorm_min();
  odd.u.servo.b[3] = -std::numeric_limits<float>::infinity();
  odd.u.servo.a[0] = std::numeric_limits<float>::max();
  wire = encode(odd);
  ASSERT_EQ(bp_decode(wire.data(), wire.size() - 1, &back), 1);
  EXPECT_EQ(back.u.servo.step_counts, 32767);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(bits(back.u.servo.b[i]), bits(odd.u.servo.b[i])) << i;
  for (int i = 0; i < 3; ++i) EXPECT_EQ(bits(back.u.servo.a[i]), bits(odd.u.servo.a[i])) << i;

  // Order 1: b2, b3, a2, a3 are zero on the wire and zero when decoded.
  bp_message first = servo_message();
  first.u.servo.order = 1;
  wire = encode(first);
  payload.assign(BP_MAX_PAYLOAD, 0);
  payload.resize(bf_cobs_decode(wire.data(), wire.size() - 1, payload.data(), payload.size()));
  ASSERT_EQ(payload.size(), 35u);
  for (std::size_t at : {13u, 17u, 25u, 29u}) EXPECT_EQ(f32_at(at), 0u) << "byte " << at;
  EXPECT_EQ(f32_at(5), bits(first.u.servo.b[0]));
  EXPECT_EQ(f32_at(9), bits(first.u.servo.b[1]));
  EXPECT_EQ(f32_at(21), bits(first.u.servo.a[0]));
  ASSERT_EQ(bp_decode(wire.data(), wire.size() - 1, &back), 1);
  EXPECT_EQ(back.u.servo.order, 1);
  EXPECT_EQ(bits(back.u.servo.b[1]), bits(first.u.servo.b[1]));
  EXPECT_EQ(bits(back.u.servo.a[0]), bits(first.u.servo.a[0]));
  for (int i = 2; i < 4; ++i) EXPECT_EQ(bits(back.u.servo.b[i]), 0u) << "b" << i;
  for (int i = 1; i < 3; ++i) EXPECT_EQ(bits(back.u.servo.a[i]), 0u) << "a" << i + 1;
}

TEST(Protocol, SampleFieldsKeepTheirExtremes) {
  for (int duty_i : {-255, -1, 0, 1, 255}) {
    const auto duty = static_cast<std::int16_t>(duty_i);
    for (int adc_i : {0, 1, 511, 1023}) {
      const auto adc = static_cast<std::uint16_t>(adc_i);
      bp_message m = sample_message(0, 0);
      m.u.sample.duty_left = duty;
      m.u.sample.duty_right = static_cast<std::int16_t>(-duty);
      m.u.sample.accel_x = adc;
      m.u.sample.accel_y = static_cast<std::uint16_t>(1023 - adc);
      m.u.sample.gyro = adc;
      m.u.sample.enc_left = -32768;
      Bytes wire = encode(m);
      bp_message back;
      ASSERT_EQ(bp_decode(wire.data(), wire.size() - 1, &back), 1);
      EXPECT_EQ(back.u.sample.duty_left, duty);
      EXPECT_EQ(back.u.sample.duty_right, -duty);
      EXPECT_EQ(back.u.sample.accel_x, adc);
      EXPECT_EQ(back.u.sample.accel_y, 1023 - adc);
      EXPECT_EQ(back.u.sample.gyro, adc);
      EXPECT_EQ(back.u.sample.enc_left, -32768);
    }
  }
}

// Every single-bit flip anywhere in the frame, the delimiter included, must
// leave no valid message; the frame after it must still arrive intact.
void expect_every_flip_caught(const bp_message& m) {
  Bytes wire = encode(m);
  bp_message next = sample_message(99, 1234);
  Bytes after = encode(next);
  for (std::size_t byte = 0; byte < wire.size(); ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      Bytes stream = wire;
      stream[byte] = static_cast<std::uint8_t>(stream[byte] ^ (1u << bit));
      stream.push_back(0);  // the receiver's next delimiter
      stream.insert(stream.end(), after.begin(), after.end());
      Collected c = feed(stream);
      ASSERT_GE(c.valid.size(), 1u);
      EXPECT_EQ(c.valid.size(), 1u) << "flip at byte " << byte << " bit " << bit;
      EXPECT_EQ(c.valid.back().seq, 99) << "flip at byte " << byte << " bit " << bit;
      EXPECT_GE(c.corrupt, 1) << "flip at byte " << byte << " bit " << bit;
    }
  }
}

TEST(Protocol, EverySingleBitFlipIsCaught) {
  expect_every_flip_caught(sample_message(17, 4242));
  expect_every_flip_caught(configure_message());
  expect_every_flip_caught(schedule_message());
  // Fields with zero bytes exercise the COBS code bytes.
  bp_message zeros{};
  zeros.type = BP_SAMPLE;
  expect_every_flip_caught(zeros);
}

TEST(Protocol, TruncatedFramesAreRejected) {
  Bytes wire = encode(sample_message(5, 6));
  for (std::size_t n = 1; n + 1 < wire.size(); ++n) {
    Bytes cut(wire.begin(), wire.begin() + static_cast<long>(n));
    cut.push_back(0);
    Collected c = feed(cut);
    EXPECT_EQ(c.valid.size(), 0u) << n << " bytes";
    EXPECT_EQ(c.corrupt, 1) << n << " bytes";
  }
}

TEST(Protocol, ConcatenatedFramesAllArriveInOrder) {
  Bytes stream;
  for (int i = 0; i < 300; ++i) {
    Bytes w = encode(sample_message(static_cast<std::uint8_t>(i), static_cast<std::uint16_t>(i)));
    stream.insert(stream.end(), w.begin(), w.end());
  }
  Collected c = feed(stream);
  ASSERT_EQ(c.valid.size(), 300u);
  EXPECT_EQ(c.corrupt, 0);
  for (int i = 0; i < 300; ++i) EXPECT_EQ(c.valid[i].u.sample.tick, i);
}

TEST(Protocol, TwoFramesWithTheDelimiterLostBetweenThemAreOneCorruptFrame) {
  Bytes a = encode(sample_message(1, 1));
  Bytes b = encode(sample_message(2, 2));
  Bytes stream(a.begin(), a.end() - 1);  // delimiter lost
  stream.insert(stream.end(), b.begin(), b.end());
  Bytes c3 = encode(sample_message(3, 3));
  stream.insert(stream.end(), c3.begin(), c3.end());
  Collected c = feed(stream);
  ASSERT_EQ(c.valid.size(), 1u);
  EXPECT_EQ(c.valid[0].seq, 3);
  EXPECT_EQ(c.corrupt, 1);
}

TEST(Protocol, ResynchronisesAfterGarbage) {
  std::mt19937 rng(20261213);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int trial = 0; trial < 200; ++trial) {
    Bytes stream;
    int garbage = 1 + trial * 3;
    for (int i = 0; i < garbage; ++i) stream.push_back(static_cast<std::uint8_t>(byte(rng)));
    for (int i = 0; i < 5; ++i) {
      Bytes w = encode(sample_message(static_cast<std::uint8_t>(i), 0));
      stream.insert(stream.end(), w.begin(), w.end());
    }
    Collected c = feed(stream);
    // The first frame may be swallowed by the garbage before it (no
    // delimiter in between); every later one must arrive.
    ASSERT_GE(c.valid.size(), 4u) << "trial " << trial;
    ASSERT_LE(c.valid.size(), 5u) << "trial " << trial;
    EXPECT_EQ(c.valid.back().seq, 4);
    for (const bp_message& m : c.valid) EXPECT_EQ(m.type, BP_SAMPLE);
  }
}

TEST(Protocol, OverlongFrameIsCorruptAndTheNextOneArrives) {
  Bytes stream(BP_MAX_WIRE * 3, 0x55);
  Bytes w = encode(sample_message(8, 8));
  stream.push_back(0);
  stream.insert(stream.end(), w.begin(), w.end());
  Collected c = feed(stream);
  ASSERT_EQ(c.valid.size(), 1u);
  EXPECT_EQ(c.corrupt, 1);
}

TEST(Protocol, SequenceAndTickWrapAround) {
  EXPECT_EQ(bp_seq_gap(255, 0), 1);
  EXPECT_EQ(bp_seq_gap(250, 4), 10);
  EXPECT_EQ(bp_seq_gap(7, 7), 0);
  EXPECT_EQ(bp_tick_gap(65535, 0), 1);
  EXPECT_EQ(bp_tick_gap(65000, 100), 636);
  // Frames across the wrap decode with their own numbers.
  Bytes stream;
  for (int i = 250; i < 262; ++i) {
    Bytes w = encode(sample_message(static_cast<std::uint8_t>(i & 0xff),
                                    static_cast<std::uint16_t>((65530 + i) & 0xffff)));
    stream.insert(stream.end(), w.begin(), w.end());
  }
  Collected c = feed(stream);
  ASSERT_EQ(c.valid.size(), 12u);
  for (std::size_t i = 1; i < c.valid.size(); ++i) {
    EXPECT_EQ(bp_seq_gap(c.valid[i - 1].seq, c.valid[i].seq), 1);
    EXPECT_EQ(bp_tick_gap(c.valid[i - 1].u.sample.tick, c.valid[i].u.sample.tick), 1);
  }
}

TEST(Protocol, UnknownTypeAndWrongLengthAreRejected) {
  // A frame with a good CRC but an unknown type, and one with a known type but
  // the wrong body length.
  for (auto payload : {Bytes{0x42, 0x00}, Bytes{BP_SAMPLE, 0x00, 1, 2, 3}}) {
    std::uint16_t crc = bf_crc16(payload.data(), payload.size());
    payload.push_back(static_cast<std::uint8_t>(crc >> 8));
    payload.push_back(static_cast<std::uint8_t>(crc & 0xff));
    Bytes wire(payload.size() + 2);
    wire.resize(bf_cobs_encode(payload.data(), payload.size(), wire.data()));
    bp_message m;
    EXPECT_EQ(bp_decode(wire.data(), wire.size(), &m), 0);
  }
}

// The host's schedule in samples: each boundary the round of its running
// sum, so that lengths that are not whole samples do not drift (rounding each
// length alone, 13 segments of 0.0031 s at 500 Hz would all come out 2
// samples: 26 in all against 20.15).
TEST(CaptureSchedule, BoundariesStayWithinHalfASample) {
  const double rate = 500;
  const std::vector<double> lengths(13, 0.0031);
  const std::vector<std::uint16_t> n = boram::segment_ticks(lengths, rate);
  ASSERT_EQ(n.size(), lengths.size());
  double end_s = 0;
  long sum = 0;
  for (std::size_t i = 0; i < n.size(); ++i) {
    end_s += lengths[i];
    sum += n[i];
    EXPECT_GE(n[i], 1);
    EXPECT_LE(std::abs(static_cast<double>(sum) - end_s * rate), 0.5) << "boundary " << i;
  }
  EXPECT_EQ(sum, 20);
  // Refused: a segment under one sample, one over 65535, more than 16.
  EXPECT_THROW(boram::segment_ticks({0.5, 0.0004}, rate), boram::Error);
  EXPECT_THROW(boram::segment_ticks({131.1}, rate), boram::Error);
  EXPECT_EQ(boram::segment_ticks({131.07}, rate), (std::vector<std::uint16_t>{65535}));
  EXPECT_THROW(boram::segment_ticks(std::vector<double>(17, 0.1), rate), boram::Error);
}

}  // namespace protocol_test
