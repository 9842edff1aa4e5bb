/* The frame layer: see boram_frame.h and docs/protocol.md. */
#include "boram_frame.h"

#ifdef __AVR__
#include <util/crc16.h>
#endif

#if defined(__GNUC__)
#define BF_INLINE static inline __attribute__((always_inline))
#else
#define BF_INLINE static inline
#endif

uint16_t bf_crc16_update_bitwise(uint16_t crc, uint8_t byte) {
  uint8_t i;
  crc = (uint16_t)(crc ^ ((uint16_t)byte << 8));
  for (i = 0; i < 8; ++i) {
    if (crc & 0x8000u) {
      crc = (uint16_t)(((unsigned)crc << 1) ^ 0x1021u);
    } else {
      crc = (uint16_t)(crc << 1);
    }
  }
  return crc;
}

/* avr-libc's _crc_xmodem_update is the same CRC (poly 0x1021, most significant
 * bit first, no reflection) in straight-line inline assembly: about 20 cycles
 * a byte inlined (25 called) against about 95 for the bitwise loop on the
 * AVR. */
BF_INLINE uint16_t crc_step(uint16_t crc, uint8_t byte) {
#ifdef __AVR__
  return _crc_xmodem_update(crc, byte);
#else
  return bf_crc16_update_bitwise(crc, byte);
#endif
}
uint16_t bf_crc16_update(uint16_t crc, uint8_t byte) { return crc_step(crc, byte); }

uint16_t bf_crc16(const uint8_t* data, size_t len) {
  uint16_t crc = BF_CRC16_INIT;
  size_t i;
  for (i = 0; i < len; ++i) crc = crc_step(crc, data[i]);
  return crc;
}

size_t bf_cobs_encode(const uint8_t* in, size_t len, uint8_t* out) {
  size_t read = 0, write = 1, code_at = 0;
  uint8_t code = 1;
  while (read < len) {
    if (in[read] == 0) {
      out[code_at] = code;
      code = 1;
      code_at = write++;
      ++read;
    } else {
      out[write++] = in[read++];
      if (++code == 0xff) {
        out[code_at] = code;
        code = 1;
        code_at = write++;
      }
    }
  }
  out[code_at] = code;
  return write;
}

size_t bf_cobs_decode(const uint8_t* in, size_t len, uint8_t* out, size_t cap) {
  size_t read = 0, write = 0;
  while (read < len) {
    uint8_t code = in[read++];
    uint8_t i;
    if (code == 0) return 0;
    for (i = 1; i < code; ++i) {
      if (read >= len || in[read] == 0 || write >= cap) return 0;
      out[write++] = in[read++];
    }
    if (code != 0xff && read < len) {
      if (write >= cap) return 0;
      out[write++] = 0;
    }
  }
  return write;
}

/* COBS one byte at a time, as bf_cobs_encode does for a whole buffer. */
struct cobs_out {
  uint8_t* code_at; /* where the current block's code byte goes */
  uint8_t* write;
  uint8_t code;
};

BF_INLINE void cobs_put(struct cobs_out* c, uint8_t byte) {
  if (byte == 0) {
    *c->code_at = c->code;
    c->code_at = c->write++;
    c->code = 1;
  } else {
    *c->write++ = byte;
    if (++c->code == 0xff) {
      *c->code_at = c->code;
      c->code_at = c->write++;
      c->code = 1;
    }
  }
}

/* flatten: the CRC's assembly inlined in the loop (avr-gcc at -Os calls it
 * otherwise), as is cobs_put. */
#if defined(__GNUC__)
__attribute__((flatten))
#endif
size_t
bf_encode(uint8_t type, uint8_t seq, const uint8_t* body, size_t len, uint8_t* out) {
  struct cobs_out c;
  uint16_t crc = crc_step(crc_step(BF_CRC16_INIT, type), seq);
  size_t i;
  c.code_at = out;
  c.write = out + 1;
  c.code = 1;
  cobs_put(&c, type);
  cobs_put(&c, seq);
  for (i = 0; i < len; ++i) {
    const uint8_t b = body[i];
    crc = crc_step(crc, b);
    cobs_put(&c, b);
  }
  cobs_put(&c, (uint8_t)(crc >> 8));
  cobs_put(&c, (uint8_t)(crc & 0xff));
  *c.code_at = c.code;
  *c.write++ = 0;
  return (size_t)(c.write - out);
}

int bf_decode(const uint8_t* frame, size_t len, uint8_t* payload, size_t cap) {
  const size_t n = bf_cobs_decode(frame, len, payload, cap);
  if (n < 4) return -1;
  if (bf_crc16(payload, n - 2) != bf_get_u16be(payload + n - 2)) return -1;
  return (int)(n - 4);
}

void bf_splitter_init(struct bf_splitter* s) {
  s->len = 0;
  s->overflow = 0;
}

int bf_splitter_feed(struct bf_splitter* s, uint8_t* buf, uint8_t cap, uint8_t byte) {
  int result;
  if (byte != 0) {
    if (s->len < cap) {
      buf[s->len++] = byte;
    } else {
      s->overflow = 1;
    }
    return 0;
  }
  result = s->overflow ? -1 : (int)s->len;
  s->len = 0;
  s->overflow = 0;
  return result;
}
