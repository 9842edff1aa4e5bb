// The frame layer (src/onboard/boram_frame.{h,c}) against independent truth:
// the CRC catalogue's check values, a table-free formulation of the same CRC
// over every (crc, byte) pair, the composition of the separately tested CRC
// and COBS for the fused one-pass encoder, the packers' byte layout, and the
// splitter's handling of empty, overlong and interrupted frames. The AVR's
// own CRC (avr-libc) is checked against the host's in simavr
// (firmware_sim_test.cpp, FirmwareSim.AvrCrcAgreesWithHost).
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

#include "onboard/boram_frame.h"

namespace frame_test {

using Bytes = std::vector<std::uint8_t>;

// CRC-16 poly 0x1021 (MSB first) one byte at a time without a table, as
// avr-libc's _crc_xmodem_update computes it: x = high byte ^ data,
// x ^= x >> 4, crc = (low byte << 8) ^ (x << 12) ^ (x << 5) ^ x.
std::uint16_t crc_bytewise(std::uint16_t crc, std::uint8_t data) {
  unsigned x = ((crc >> 8) ^ data) & 0xffu;
  x ^= x >> 4;
  return static_cast<std::uint16_t>((crc << 8) ^ (x << 12) ^ (x << 5) ^ x);
}

TEST(Frame, Crc16CheckValues) {
  const auto* text = reinterpret_cast<const std::uint8_t*>("123456789");
  // CRC-16/CCITT-FALSE (init 0xffff): catalogue check 0x29B1.
  EXPECT_EQ(bf_crc16(text, 9), 0x29B1);
  // The same update from 0 is CRC-16/XMODEM: catalogue check 0x31C3.
  std::uint16_t xmodem = 0;
  for (int i = 0; i < 9; ++i) xmodem = bf_crc16_update(xmodem, text[i]);
  EXPECT_EQ(xmodem, 0x31C3);
  EXPECT_EQ(bf_crc16(text, 0), 0xFFFF);
}

TEST(Frame, CrcUpdateAgreesWithTheBytewiseFormulaEverywhere) {
  // Every (crc, byte) pair: the update in use, the bitwise reference and the
  // table-free formulation of the AVR's routine.
  int mismatches = 0;
  for (std::uint32_t crc = 0; crc <= 0xffff; ++crc) {
    for (std::uint32_t b = 0; b <= 0xff; ++b) {
      const auto c = static_cast<std::uint16_t>(crc);
      const auto d = static_cast<std::uint8_t>(b);
      const std::uint16_t want = crc_bytewise(c, d);
      if (bf_crc16_update_bitwise(c, d) != want || bf_crc16_update(c, d) != want) ++mismatches;
    }
  }
  EXPECT_EQ(mismatches, 0);
}

// The frame as the separate steps make it: COBS(type | seq | body | crc16
// big-endian), then the delimiter.
Bytes reference_frame(std::uint8_t type, std::uint8_t seq, const Bytes& body) {
  Bytes payload{type, seq};
  payload.insert(payload.end(), body.begin(), body.end());
  const std::uint16_t crc = bf_crc16(payload.data(), payload.size());
  payload.push_back(static_cast<std::uint8_t>(crc >> 8));
  payload.push_back(static_cast<std::uint8_t>(crc & 0xff));
  Bytes wire(payload.size() + payload.size() / 254 + 2);
  wire.resize(bf_cobs_encode(payload.data(), payload.size(), wire.data()));
  wire.push_back(0);
  return wire;
}

TEST(Frame, OnePassEncoderMatchesCrcThenCobs) {
  std::mt19937 rng(13);
  // Lengths across the 254-byte COBS block boundary; bodies with no zeros, all
  // zeros and random bytes.
  for (std::size_t len = 0; len <= 300; ++len) {
    for (int kind = 0; kind < 3; ++kind) {
      Bytes body(len);
      for (auto& b : body) {
        const auto r = static_cast<std::uint32_t>(rng());
        b = static_cast<std::uint8_t>(kind == 0 ? 1 + r % 255
                                                : (kind == 1 || r % 4 == 0 ? 0 : r >> 8));
      }
      const auto type = static_cast<std::uint8_t>(rng() & 0xff);
      const auto seq = static_cast<std::uint8_t>(kind == 1 ? 0 : rng() & 0xff);
      const Bytes want = reference_frame(type, seq, body);
      Bytes wire(BF_WIRE_BYTES(len));
      const std::size_t n = bf_encode(type, seq, body.data(), len, wire.data());
      ASSERT_LE(n, wire.size()) << len;
      wire.resize(n);
      ASSERT_EQ(wire, want) << "body of " << len << " bytes, kind " << kind;
      if (len + 4 < 254) {
        EXPECT_EQ(n, BF_WIRE_BYTES(len)) << len;
      }
      // And back.
      Bytes payload(len + 4);
      ASSERT_EQ(bf_decode(wire.data(), n - 1, payload.data(), payload.size()),
                static_cast<int>(len));
      EXPECT_EQ(payload[0], type);
      EXPECT_EQ(payload[1], seq);
      EXPECT_TRUE(std::equal(body.begin(), body.end(), payload.begin() + 2)) << len;
    }
  }
}

TEST(Frame, DecodeRefusesDamagedAndShortFrames) {
  const Bytes body{0x10, 0x00, 0x20, 0x30, 0x00};
  Bytes wire(BF_WIRE_BYTES(body.size()));
  wire.resize(bf_encode(0x83, 7, body.data(), body.size(), wire.data()));
  Bytes payload(16);
  ASSERT_EQ(bf_decode(wire.data(), wire.size() - 1, payload.data(), payload.size()), 5);
  // Every single-bit error in the frame's bytes is refused.
  for (std::size_t i = 0; i + 1 < wire.size(); ++i) {
    for (int bit = 0; bit < 8; ++bit) {
      Bytes bad = wire;
      bad[i] = static_cast<std::uint8_t>(bad[i] ^ (1u << bit));
      EXPECT_EQ(bf_decode(bad.data(), bad.size() - 1, payload.data(), payload.size()), -1)
          << "byte " << i << " bit " << bit;
    }
  }
  // Too small a buffer, and frames without room for type, seq and CRC.
  EXPECT_EQ(bf_decode(wire.data(), wire.size() - 1, payload.data(), 8), -1);
  const Bytes three{0x04, 0x01, 0x02, 0x03};  // COBS of 3 bytes
  EXPECT_EQ(bf_decode(three.data(), three.size(), payload.data(), payload.size()), -1);
  EXPECT_EQ(bf_decode(wire.data(), 0, payload.data(), payload.size()), -1);
  // The smallest frame: type, seq, CRC and no body.
  Bytes empty(BF_WIRE_BYTES(0));
  empty.resize(bf_encode(0x01, 0, nullptr, 0, empty.data()));
  EXPECT_EQ(empty.size(), 6u);
  EXPECT_EQ(bf_decode(empty.data(), empty.size() - 1, payload.data(), payload.size()), 0);
}

TEST(Frame, PackersLayOutLittleEndianFields) {
  std::uint8_t b[4] = {};
  EXPECT_EQ(bf_put_u16le(b, 0x1234), b + 2);
  EXPECT_EQ(b[0], 0x34);
  EXPECT_EQ(b[1], 0x12);
  EXPECT_EQ(bf_get_u16le(b), 0x1234);
  EXPECT_EQ(bf_put_u32le(b, 0x12345678u), b + 4);
  EXPECT_EQ(Bytes(b, b + 4), (Bytes{0x78, 0x56, 0x34, 0x12}));
  EXPECT_EQ(bf_get_u32le(b), 0x12345678u);
  EXPECT_EQ(bf_put_f32le(b, 1.0f), b + 4);  // 0x3f800000
  EXPECT_EQ(Bytes(b, b + 4), (Bytes{0x00, 0x00, 0x80, 0x3f}));
  EXPECT_EQ(bf_get_f32le(b), 1.0f);
  bf_put_f32le(b, -2.5e-3f);
  EXPECT_EQ(bf_get_f32le(b), -2.5e-3f);
  EXPECT_EQ(bf_put_u16be(b, 0xBEEF), b + 2);
  EXPECT_EQ(b[0], 0xBE);
  EXPECT_EQ(b[1], 0xEF);
  EXPECT_EQ(bf_get_u16be(b), 0xBEEF);
}

TEST(Frame, SplitterFindsFramesAndDropsOverlongOnes) {
  bf_splitter s;
  bf_splitter_init(&s);
  std::uint8_t buf[4];
  std::vector<int> results;
  std::vector<Bytes> frames;
  const Bytes stream{0x00, 0x11, 0x22, 0x00, 0x00, 1, 2, 3, 4, 5, 0x00, 9, 8, 7, 6, 0x00, 0x33};
  for (std::uint8_t byte : stream) {
    const int r = bf_splitter_feed(&s, buf, sizeof buf, byte);
    if (r != 0) results.push_back(r);
    if (r > 0) frames.emplace_back(buf, buf + r);
  }
  // The empty frames are nothing; five bytes overflow four; four fit; the
  // last byte waits for its delimiter.
  EXPECT_EQ(results, (std::vector<int>{2, -1, 4}));
  EXPECT_EQ(frames, (std::vector<Bytes>{{0x11, 0x22}, {9, 8, 7, 6}}));
  EXPECT_EQ(bf_splitter_feed(&s, buf, sizeof buf, 0x00), 1);
  EXPECT_EQ(buf[0], 0x33);
  // init drops a partial frame.
  bf_splitter_feed(&s, buf, sizeof buf, 0x44);
  bf_splitter_init(&s);
  EXPECT_EQ(bf_splitter_feed(&s, buf, sizeof buf, 0x00), 0);
}

}  // namespace frame_test
