/* The frame layer both firmwares and the host use for every message
 * (docs/protocol.md, "Framing"): the logger's message set
 * (boram_protocol.h) and the balancing firmware's (boram_balance.h) are
 * bodies carried by it. Plain C99, no allocation, no I/O.
 *
 *   payload = type u8 | seq u8 | body ... | crc16 u16 big-endian
 *   wire    = COBS(payload) 0x00
 *
 * The CRC is CRC-16/CCITT-FALSE (poly 0x1021, init 0xffff, no reflection,
 * no xorout) over type, seq and body. COBS removes every 0x00, so 0x00 only
 * ends a frame. Multi-byte body fields are little-endian (the packers
 * below). */
#ifndef BORAM_FRAME_H
#define BORAM_FRAME_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---- CRC-16/CCITT-FALSE ----------------------------------------------------
 * On the AVR bf_crc16_update (and every CRC below) is avr-libc's
 * _crc_xmodem_update (<util/crc16.h>: inline assembly, the same polynomial,
 * no reflection); elsewhere it is bf_crc16_update_bitwise, the portable
 * version (one bit at a time), which every build keeps. tests/frame_test.cpp
 * and FirmwareSim.AvrCrcAgreesWithHost check that the two agree. */
#define BF_CRC16_INIT 0xffffu
uint16_t bf_crc16_update(uint16_t crc, uint8_t byte);
uint16_t bf_crc16_update_bitwise(uint16_t crc, uint8_t byte);
/* The CRC of `len` bytes from BF_CRC16_INIT. */
uint16_t bf_crc16(const uint8_t* data, size_t len);

/* ---- COBS ------------------------------------------------------------------
 * bf_cobs_encode writes at most len + len/254 + 1 bytes (no delimiter) and
 * returns the count. bf_cobs_decode returns the decoded length, or 0 when the
 * input is not valid COBS or does not fit in `cap`. */
size_t bf_cobs_encode(const uint8_t* in, size_t len, uint8_t* out);
size_t bf_cobs_decode(const uint8_t* in, size_t len, uint8_t* out, size_t cap);

/* ---- Frames ---------------------------------------------------------------- */

/* The bytes on the wire of a frame with a body of `body` bytes (body + 4 below
 * 254: one COBS code byte and the delimiter), and the most any frame takes. */
#define BF_WIRE_BYTES(body) ((body) + 4 + ((body) + 4) / 254 + 1 + 1)

/* Encodes type, seq and the body's `len` bytes, with the CRC, as a whole wire
 * frame (COBS and the 0x00 delimiter) into `out` (BF_WIRE_BYTES(len) bytes),
 * in one pass over the bytes. Returns the frame's length. */
size_t bf_encode(uint8_t type, uint8_t seq, const uint8_t* body, size_t len, uint8_t* out);

/* Checks one frame's COBS bytes (without the delimiter) and decodes it into
 * `payload` (`cap` bytes: type, seq, body and the two CRC bytes): returns the
 * body's length (payload[0] the type, payload[1] the seq, the body from
 * payload + 2) when COBS is well formed, the frame holds at least type, seq
 * and CRC and the CRC is right; -1 otherwise. */
int bf_decode(const uint8_t* frame, size_t len, uint8_t* payload, size_t cap);

/* Splits a byte stream at the 0x00 delimiters, one byte at a time, keeping the
 * frame's bytes in the caller's `buf` of `cap` bytes (at most 255). Returns
 *   n > 0  a delimiter ended a frame of n bytes, in buf[0..n) until the next
 *          call (give them to bf_decode or a message decoder);
 *   0      no frame yet, or an empty one (two delimiters in a row);
 *   -1     a delimiter ended a frame longer than `cap` (its bytes are lost).
 * bf_splitter_init starts it (or starts it again: a partial frame is
 * dropped). */
struct bf_splitter {
  uint8_t len;
  uint8_t overflow;
};
void bf_splitter_init(struct bf_splitter* s);
int bf_splitter_feed(struct bf_splitter* s, uint8_t* buf, uint8_t cap, uint8_t byte);

/* ---- Packers: little-endian body fields (the CRC: big-endian) ----------------
 * The put functions return the byte after the field. Floats are IEEE-754
 * binary32 on both sides (avr-gcc's float and double, the host's float): their
 * bits go as a little-endian u32. */
typedef char bf_float_is_32_bits[sizeof(float) == 4 ? 1 : -1];

static inline uint8_t* bf_put_u16le(uint8_t* p, uint16_t v) {
  p[0] = (uint8_t)(v & 0xff);
  p[1] = (uint8_t)(v >> 8);
  return p + 2;
}
static inline uint8_t* bf_put_u32le(uint8_t* p, uint32_t v) {
  p[0] = (uint8_t)(v & 0xff);
  p[1] = (uint8_t)((v >> 8) & 0xff);
  p[2] = (uint8_t)((v >> 16) & 0xff);
  p[3] = (uint8_t)(v >> 24);
  return p + 4;
}
static inline uint8_t* bf_put_f32le(uint8_t* p, float f) {
  uint32_t v;
  memcpy(&v, &f, sizeof v);
  return bf_put_u32le(p, v);
}
static inline uint8_t* bf_put_u16be(uint8_t* p, uint16_t v) {
  p[0] = (uint8_t)(v >> 8);
  p[1] = (uint8_t)(v & 0xff);
  return p + 2;
}
static inline uint16_t bf_get_u16le(const uint8_t* p) {
  return (uint16_t)(p[0] | ((uint16_t)p[1] << 8));
}
static inline uint32_t bf_get_u32le(const uint8_t* p) {
  return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static inline float bf_get_f32le(const uint8_t* p) {
  uint32_t v = bf_get_u32le(p);
  float f;
  memcpy(&f, &v, sizeof f);
  return f;
}
static inline uint16_t bf_get_u16be(const uint8_t* p) {
  return (uint16_t)(((uint16_t)p[0] << 8) | p[1]);
}

#ifdef __cplusplus
}
#endif

#endif /* BORAM_FRAME_H */
