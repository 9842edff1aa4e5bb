/* The logging firmware's serial protocol: see boram_protocol.h and
 * docs/protocol.md. */
#include "boram_protocol.h"

#include <string.h>

uint16_t bp_crc16_update(uint16_t crc, uint8_t byte) {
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

uint16_t bp_crc16(const uint8_t* data, size_t len) {
  uint16_t crc = 0xffffu;
  size_t i;
  for (i = 0; i < len; ++i) crc = bp_crc16_update(crc, data[i]);
  return crc;
}

size_t bp_cobs_encode(const uint8_t* in, size_t len, uint8_t* out) {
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

size_t bp_cobs_decode(const uint8_t* in, size_t len, uint8_t* out, size_t cap) {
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

int bp_body_length(uint8_t type) {
  switch (type) {
    case BP_HELLO_REQUEST:
    case BP_START:
    case BP_STOP:
    case BP_PING:
      return 0;
    case BP_CONFIGURE:
      return 19 + 2 * BP_MAX_DUTIES;
    case BP_SCHEDULE:
      return 2 + 4 * BP_SCHEDULE_CHUNK;
    case BP_SERVO:
      return 3 + 4 * (2 * BP_SERVO_MAX_ORDER + 1);
    case BP_HELLO:
      return 5 + BP_NAME_LEN + BP_MCU_LEN;
    case BP_CONFIGURED:
      return 6;
    case BP_SAMPLE:
      return BP_SAMPLE_BODY_BYTES;
    case BP_FINISHED:
      return 5;
    case BP_ERROR:
      return 2;
    case BP_OVERRUN:
      return 4;
    default:
      return -1;
  }
}

static uint8_t* put16(uint8_t* p, uint16_t v) {
  p[0] = (uint8_t)(v & 0xff);
  p[1] = (uint8_t)(v >> 8);
  return p + 2;
}
static uint8_t* put32(uint8_t* p, uint32_t v) {
  p = put16(p, (uint16_t)(v & 0xffffu));
  return put16(p, (uint16_t)(v >> 16));
}
static uint16_t get16(const uint8_t* p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static uint32_t get32(const uint8_t* p) {
  return (uint32_t)get16(p) | ((uint32_t)get16(p + 2) << 16);
}
/* IEEE-754 binary32 on both sides (avr-gcc's float and double, the host's
 * float): the bits go as a little-endian u32. */
typedef char bp_float_is_32_bits[sizeof(float) == 4 ? 1 : -1];
static uint8_t* put_f32(uint8_t* p, float v) {
  uint32_t bits;
  memcpy(&bits, &v, 4);
  return put32(p, bits);
}
static float get_f32(const uint8_t* p) {
  uint32_t bits = get32(p);
  float v;
  memcpy(&v, &bits, 4);
  return v;
}
static uint8_t magnitude(int16_t duty) {
  int16_t m = duty < 0 ? (int16_t)-duty : duty;
  return (uint8_t)(m > 255 ? 255 : m);
}

/* Sample body (13 bytes):
 *   0-1  tick          u16
 *   2-3  enc_left      i16
 *   4-5  enc_right     i16
 *   6    |duty_left|   u8
 *   7    |duty_right|  u8
 *   8-11 u32: accel_x bits 0-9, accel_y bits 10-19, gyro bits 20-29,
 *        bit 30 duty_left < 0, bit 31 duty_right < 0
 *   12   flags         u8 */
static void pack_sample(const struct bp_sample* s, uint8_t* p) {
  uint32_t packed = ((uint32_t)(s->accel_x & 0x3ffu)) | ((uint32_t)(s->accel_y & 0x3ffu) << 10) |
                    ((uint32_t)(s->gyro & 0x3ffu) << 20);
  if (s->duty_left < 0) packed |= (uint32_t)1 << 30;
  if (s->duty_right < 0) packed |= (uint32_t)1 << 31;
  p = put16(p, s->tick);
  p = put16(p, (uint16_t)s->enc_left);
  p = put16(p, (uint16_t)s->enc_right);
  *p++ = magnitude(s->duty_left);
  *p++ = magnitude(s->duty_right);
  p = put32(p, packed);
  *p = s->flags;
}

static void unpack_sample(const uint8_t* p, struct bp_sample* s) {
  uint32_t packed = get32(p + 8);
  s->tick = get16(p);
  s->enc_left = (int16_t)get16(p + 2);
  s->enc_right = (int16_t)get16(p + 4);
  s->duty_left = (int16_t)((packed >> 30) & 1u ? -(int16_t)p[6] : (int16_t)p[6]);
  s->duty_right = (int16_t)((packed >> 31) & 1u ? -(int16_t)p[7] : (int16_t)p[7]);
  s->accel_x = (uint16_t)(packed & 0x3ffu);
  s->accel_y = (uint16_t)((packed >> 10) & 0x3ffu);
  s->gyro = (uint16_t)((packed >> 20) & 0x3ffu);
  s->flags = p[12];
}

static void pack_fixed_string(uint8_t* p, const char* s, size_t n) {
  size_t i = 0;
  for (; i < n && s[i] != 0; ++i) p[i] = (uint8_t)s[i];
  for (; i < n; ++i) p[i] = 0;
}

size_t bp_encode(const struct bp_message* msg, uint8_t* out) {
  uint8_t payload[BP_MAX_PAYLOAD];
  uint8_t* p = payload + 2;
  int body = bp_body_length(msg->type);
  size_t n, wire;
  uint16_t crc;
  uint8_t i;
  if (body < 0) body = 0;
  payload[0] = msg->type;
  payload[1] = msg->seq;
  switch (msg->type) {
    case BP_CONFIGURE: {
      const struct bp_configure* c = &msg->u.configure;
      *p++ = c->experiment;
      *p++ = (uint8_t)((c->pwm & BP_PWM_MASK) | (c->options & (uint8_t)~BP_PWM_MASK));
      p = put16(p, c->sample_rate_hz);
      p = put32(p, c->duration_ticks);
      p = put32(p, c->step_ticks);
      p = put32(p, c->rest_ticks);
      p = put16(p, c->watchdog_ms);
      *p++ = c->n_duties;
      for (i = 0; i < BP_MAX_DUTIES; ++i) p = put16(p, (uint16_t)c->duties[i]);
      break;
    }
    case BP_SCHEDULE: {
      const struct bp_schedule* sc = &msg->u.schedule;
      *p++ = sc->first;
      *p++ = sc->count;
      for (i = 0; i < BP_SCHEDULE_CHUNK; ++i) {
        p = put16(p, (uint16_t)sc->segments[i].duty);
        p = put16(p, sc->segments[i].ticks);
      }
      break;
    }
    case BP_SERVO: {
      const struct bp_servo* sv = &msg->u.servo;
      *p++ = sv->order;
      p = put16(p, (uint16_t)sv->step_counts);
      for (i = 0; i <= BP_SERVO_MAX_ORDER; ++i) p = put_f32(p, i <= sv->order ? sv->b[i] : 0.0f);
      for (i = 0; i < BP_SERVO_MAX_ORDER; ++i) p = put_f32(p, i < sv->order ? sv->a[i] : 0.0f);
      break;
    }
    case BP_HELLO:
      *p++ = msg->u.hello.protocol_version;
      p = put32(p, msg->u.hello.f_cpu_hz);
      pack_fixed_string(p, msg->u.hello.name, BP_NAME_LEN);
      p += BP_NAME_LEN;
      pack_fixed_string(p, msg->u.hello.mcu, BP_MCU_LEN);
      p += BP_MCU_LEN;
      break;
    case BP_CONFIGURED:
      p = put32(p, msg->u.configured.period_cycles);
      p = put16(p, msg->u.configured.free_ram_bytes);
      break;
    case BP_SAMPLE:
      pack_sample(&msg->u.sample, p);
      p += BP_SAMPLE_BODY_BYTES;
      break;
    case BP_FINISHED:
      *p++ = msg->u.finished.reason;
      p = put32(p, msg->u.finished.ticks);
      break;
    case BP_ERROR:
      *p++ = msg->u.error.code;
      *p++ = msg->u.error.detail;
      break;
    case BP_OVERRUN:
      p = put32(p, msg->u.overrun.total_skipped);
      break;
    default:
      break;
  }
  n = 2 + (size_t)body;
  crc = bp_crc16(payload, n);
  payload[n] = (uint8_t)(crc >> 8);
  payload[n + 1] = (uint8_t)(crc & 0xff);
  wire = bp_cobs_encode(payload, n + 2, out);
  out[wire] = 0;
  return wire + 1;
}

static void unpack_fixed_string(char* s, const uint8_t* p, size_t n) {
  size_t i;
  for (i = 0; i < n; ++i) s[i] = (char)p[i];
  s[n] = 0;
}

int bp_decode(const uint8_t* frame, size_t len, struct bp_message* msg) {
  uint8_t payload[BP_MAX_PAYLOAD];
  const uint8_t* p;
  size_t n = bp_cobs_decode(frame, len, payload, sizeof payload);
  int body;
  uint8_t i;
  if (n < 4) return 0;
  if (bp_crc16(payload, n - 2) != (uint16_t)((payload[n - 2] << 8) | payload[n - 1])) return 0;
  body = bp_body_length(payload[0]);
  if (body < 0 || (size_t)body + 4 != n) return 0;
  memset(msg, 0, sizeof *msg);
  msg->type = payload[0];
  msg->seq = payload[1];
  p = payload + 2;
  switch (msg->type) {
    case BP_CONFIGURE: {
      struct bp_configure* c = &msg->u.configure;
      c->experiment = p[0];
      c->pwm = (uint8_t)(p[1] & BP_PWM_MASK);
      c->options = (uint8_t)(p[1] & (uint8_t)~BP_PWM_MASK);
      c->sample_rate_hz = get16(p + 2);
      c->duration_ticks = get32(p + 4);
      c->step_ticks = get32(p + 8);
      c->rest_ticks = get32(p + 12);
      c->watchdog_ms = get16(p + 16);
      c->n_duties = p[18];
      for (i = 0; i < BP_MAX_DUTIES; ++i) c->duties[i] = (int16_t)get16(p + 19 + 2 * i);
      break;
    }
    case BP_SCHEDULE: {
      struct bp_schedule* sc = &msg->u.schedule;
      sc->first = p[0];
      sc->count = p[1];
      for (i = 0; i < BP_SCHEDULE_CHUNK; ++i) {
        sc->segments[i].duty = (int16_t)get16(p + 2 + 4 * i);
        sc->segments[i].ticks = get16(p + 4 + 4 * i);
      }
      break;
    }
    case BP_SERVO: {
      struct bp_servo* sv = &msg->u.servo;
      sv->order = p[0];
      sv->step_counts = (int16_t)get16(p + 1);
      for (i = 0; i <= BP_SERVO_MAX_ORDER; ++i) sv->b[i] = get_f32(p + 3 + 4 * i);
      for (i = 0; i < BP_SERVO_MAX_ORDER; ++i) sv->a[i] = get_f32(p + 19 + 4 * i);
      break;
    }
    case BP_HELLO:
      msg->u.hello.protocol_version = p[0];
      msg->u.hello.f_cpu_hz = get32(p + 1);
      unpack_fixed_string(msg->u.hello.name, p + 5, BP_NAME_LEN);
      unpack_fixed_string(msg->u.hello.mcu, p + 5 + BP_NAME_LEN, BP_MCU_LEN);
      break;
    case BP_CONFIGURED:
      msg->u.configured.period_cycles = get32(p);
      msg->u.configured.free_ram_bytes = get16(p + 4);
      break;
    case BP_SAMPLE:
      unpack_sample(p, &msg->u.sample);
      break;
    case BP_FINISHED:
      msg->u.finished.reason = p[0];
      msg->u.finished.ticks = get32(p + 1);
      break;
    case BP_ERROR:
      msg->u.error.code = p[0];
      msg->u.error.detail = p[1];
      break;
    case BP_OVERRUN:
      msg->u.overrun.total_skipped = get32(p);
      break;
    default:
      break;
  }
  return 1;
}

void bp_reader_init(struct bp_reader* r) {
  r->len = 0;
  r->overflow = 0;
}

int bp_reader_feed(struct bp_reader* r, uint8_t byte, struct bp_message* msg) {
  if (byte != 0) {
    if (r->len < BP_MAX_WIRE) {
      r->buf[r->len++] = byte;
    } else {
      r->overflow = 1;
    }
    return 0;
  }
  {
    int result;
    if (r->overflow) {
      result = -1;
    } else if (r->len == 0) {
      result = 0;
    } else {
      result = bp_decode(r->buf, r->len, msg) ? 1 : -1;
    }
    r->len = 0;
    r->overflow = 0;
    return result;
  }
}
