/* The logging firmware's serial protocol: see boram_protocol.h and
 * docs/protocol.md. The frames (CRC, COBS, the packers) are boram_frame.c's. */
#include "boram_protocol.h"

#include <string.h>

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
      return 5 + BP_NAME_LEN + BP_MCU_LEN + 6;
    case BP_CONFIGURED:
      return 6;
    case BP_SAMPLE:
      return BP_SAMPLE_BODY_BYTES;
    case BP_SAMPLE_MPU:
      return BP_SAMPLE_MPU_BODY_BYTES;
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
void bp_pack_sample(const struct bp_sample* s, uint8_t* p) {
  /* Bytes 8-11 a byte at a time: avr-gcc shifts a u32 by 10 or 20 one bit a
   * pass in a loop, about 200 cycles a sample. */
  const uint16_t ax = (uint16_t)(s->accel_x & 0x3ffu), ay = (uint16_t)(s->accel_y & 0x3ffu),
                 gyro = (uint16_t)(s->gyro & 0x3ffu);
  p = bf_put_u16le(p, s->tick);
  p = bf_put_u16le(p, (uint16_t)s->enc_left);
  p = bf_put_u16le(p, (uint16_t)s->enc_right);
  *p++ = magnitude(s->duty_left);
  *p++ = magnitude(s->duty_right);
  *p++ = (uint8_t)(ax & 0xff);                                 /* bits 0-7 */
  *p++ = (uint8_t)((ax >> 8) | ((ay & 0x3fu) << 2));           /* 8-15 */
  *p++ = (uint8_t)((ay >> 6) | ((gyro & 0x0fu) << 4));         /* 16-23 */
  *p++ = (uint8_t)((gyro >> 4) | (s->duty_left < 0 ? 0x40 : 0) /* 24-31 */
                   | (s->duty_right < 0 ? 0x80 : 0));
  *p = s->flags;
}

/* BP_SAMPLE_MPU's body:
 *   0-7   as BP_SAMPLE's
 *   8-9   accel_x i16, 10-11 accel_y i16, 12-13 gyro i16
 *   14    bit 0 duty_left < 0, bit 1 duty_right < 0
 *   15    flags */
void bp_pack_sample_mpu(const struct bp_sample* s, uint8_t* p) {
  p = bf_put_u16le(p, s->tick);
  p = bf_put_u16le(p, (uint16_t)s->enc_left);
  p = bf_put_u16le(p, (uint16_t)s->enc_right);
  *p++ = magnitude(s->duty_left);
  *p++ = magnitude(s->duty_right);
  p = bf_put_u16le(p, s->accel_x);
  p = bf_put_u16le(p, s->accel_y);
  p = bf_put_u16le(p, s->gyro);
  *p++ = (uint8_t)((s->duty_left < 0 ? 1 : 0) | (s->duty_right < 0 ? 2 : 0));
  *p = s->flags;
}

static void unpack_sample_mpu(const uint8_t* p, struct bp_sample* s) {
  s->tick = bf_get_u16le(p);
  s->enc_left = (int16_t)bf_get_u16le(p + 2);
  s->enc_right = (int16_t)bf_get_u16le(p + 4);
  s->duty_left = (int16_t)(p[14] & 1 ? -(int16_t)p[6] : (int16_t)p[6]);
  s->duty_right = (int16_t)(p[14] & 2 ? -(int16_t)p[7] : (int16_t)p[7]);
  s->accel_x = bf_get_u16le(p + 8);
  s->accel_y = bf_get_u16le(p + 10);
  s->gyro = bf_get_u16le(p + 12);
  s->flags = p[15];
}

static void unpack_sample(const uint8_t* p, struct bp_sample* s) {
  uint32_t packed = bf_get_u32le(p + 8);
  s->tick = bf_get_u16le(p);
  s->enc_left = (int16_t)bf_get_u16le(p + 2);
  s->enc_right = (int16_t)bf_get_u16le(p + 4);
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
  uint8_t body[BP_MAX_BODY];
  uint8_t* p = body;
  int n = bp_body_length(msg->type);
  uint8_t i;
  if (n < 0) n = 0;
  switch (msg->type) {
    case BP_CONFIGURE: {
      const struct bp_configure* c = &msg->u.configure;
      *p++ = c->experiment;
      *p++ = (uint8_t)((c->pwm & BP_PWM_MASK) | (c->options & (uint8_t)~BP_PWM_MASK));
      p = bf_put_u16le(p, c->sample_rate_hz);
      p = bf_put_u32le(p, c->duration_ticks);
      p = bf_put_u32le(p, c->step_ticks);
      p = bf_put_u32le(p, c->rest_ticks);
      p = bf_put_u16le(p, c->watchdog_ms);
      *p++ = c->n_duties;
      for (i = 0; i < BP_MAX_DUTIES; ++i) p = bf_put_u16le(p, (uint16_t)c->duties[i]);
      break;
    }
    case BP_SCHEDULE: {
      const struct bp_schedule* sc = &msg->u.schedule;
      *p++ = sc->first;
      *p++ = sc->count;
      for (i = 0; i < BP_SCHEDULE_CHUNK; ++i) {
        p = bf_put_u16le(p, (uint16_t)sc->segments[i].duty);
        p = bf_put_u16le(p, sc->segments[i].ticks);
      }
      break;
    }
    case BP_SERVO: {
      const struct bp_servo* sv = &msg->u.servo;
      *p++ = sv->order;
      p = bf_put_u16le(p, (uint16_t)sv->step_counts);
      for (i = 0; i <= BP_SERVO_MAX_ORDER; ++i)
        p = bf_put_f32le(p, i <= sv->order ? sv->b[i] : 0.0f);
      for (i = 0; i < BP_SERVO_MAX_ORDER; ++i) p = bf_put_f32le(p, i < sv->order ? sv->a[i] : 0.0f);
      break;
    }
    case BP_HELLO:
      *p++ = msg->u.hello.protocol_version;
      p = bf_put_u32le(p, msg->u.hello.f_cpu_hz);
      pack_fixed_string(p, msg->u.hello.name, BP_NAME_LEN);
      p += BP_NAME_LEN;
      pack_fixed_string(p, msg->u.hello.mcu, BP_MCU_LEN);
      p += BP_MCU_LEN;
      *p++ = msg->u.hello.imu;
      *p++ = msg->u.hello.imu_status;
      *p++ = msg->u.hello.imu_who_am_i;
      *p++ =
          (uint8_t)((msg->u.hello.imu_accel_afs_sel & 3) | (msg->u.hello.imu_gyro_fs_sel & 3) << 2);
      p = bf_put_u16le(p, msg->u.hello.imu_rate_hz);
      break;
    case BP_CONFIGURED:
      p = bf_put_u32le(p, msg->u.configured.period_cycles);
      p = bf_put_u16le(p, msg->u.configured.free_ram_bytes);
      break;
    case BP_SAMPLE:
      bp_pack_sample(&msg->u.sample, p);
      p += BP_SAMPLE_BODY_BYTES;
      break;
    case BP_SAMPLE_MPU:
      bp_pack_sample_mpu(&msg->u.sample, p);
      p += BP_SAMPLE_MPU_BODY_BYTES;
      break;
    case BP_FINISHED:
      *p++ = msg->u.finished.reason;
      p = bf_put_u32le(p, msg->u.finished.ticks);
      break;
    case BP_ERROR:
      *p++ = msg->u.error.code;
      *p++ = msg->u.error.detail;
      break;
    case BP_OVERRUN:
      p = bf_put_u32le(p, msg->u.overrun.total_skipped);
      break;
    default:
      break;
  }
  return bf_encode(msg->type, msg->seq, body, (size_t)n, out);
}

static void unpack_fixed_string(char* s, const uint8_t* p, size_t n) {
  size_t i;
  for (i = 0; i < n; ++i) s[i] = (char)p[i];
  s[n] = 0;
}

int bp_decode(const uint8_t* frame, size_t len, struct bp_message* msg) {
  uint8_t payload[BP_MAX_PAYLOAD];
  const uint8_t* p;
  const int n = bf_decode(frame, len, payload, sizeof payload);
  uint8_t i;
  if (n < 0 || bp_body_length(payload[0]) != n) return 0;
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
      c->sample_rate_hz = bf_get_u16le(p + 2);
      c->duration_ticks = bf_get_u32le(p + 4);
      c->step_ticks = bf_get_u32le(p + 8);
      c->rest_ticks = bf_get_u32le(p + 12);
      c->watchdog_ms = bf_get_u16le(p + 16);
      c->n_duties = p[18];
      for (i = 0; i < BP_MAX_DUTIES; ++i) c->duties[i] = (int16_t)bf_get_u16le(p + 19 + 2 * i);
      break;
    }
    case BP_SCHEDULE: {
      struct bp_schedule* sc = &msg->u.schedule;
      sc->first = p[0];
      sc->count = p[1];
      for (i = 0; i < BP_SCHEDULE_CHUNK; ++i) {
        sc->segments[i].duty = (int16_t)bf_get_u16le(p + 2 + 4 * i);
        sc->segments[i].ticks = bf_get_u16le(p + 4 + 4 * i);
      }
      break;
    }
    case BP_SERVO: {
      struct bp_servo* sv = &msg->u.servo;
      sv->order = p[0];
      sv->step_counts = (int16_t)bf_get_u16le(p + 1);
      for (i = 0; i <= BP_SERVO_MAX_ORDER; ++i) sv->b[i] = bf_get_f32le(p + 3 + 4 * i);
      for (i = 0; i < BP_SERVO_MAX_ORDER; ++i) sv->a[i] = bf_get_f32le(p + 19 + 4 * i);
      break;
    }
    case BP_HELLO:
      msg->u.hello.protocol_version = p[0];
      msg->u.hello.f_cpu_hz = bf_get_u32le(p + 1);
      unpack_fixed_string(msg->u.hello.name, p + 5, BP_NAME_LEN);
      unpack_fixed_string(msg->u.hello.mcu, p + 5 + BP_NAME_LEN, BP_MCU_LEN);
      p += 5 + BP_NAME_LEN + BP_MCU_LEN;
      msg->u.hello.imu = p[0];
      msg->u.hello.imu_status = p[1];
      msg->u.hello.imu_who_am_i = p[2];
      msg->u.hello.imu_accel_afs_sel = (uint8_t)(p[3] & 3);
      msg->u.hello.imu_gyro_fs_sel = (uint8_t)((p[3] >> 2) & 3);
      msg->u.hello.imu_rate_hz = bf_get_u16le(p + 4);
      break;
    case BP_CONFIGURED:
      msg->u.configured.period_cycles = bf_get_u32le(p);
      msg->u.configured.free_ram_bytes = bf_get_u16le(p + 4);
      break;
    case BP_SAMPLE:
      unpack_sample(p, &msg->u.sample);
      break;
    case BP_SAMPLE_MPU:
      unpack_sample_mpu(p, &msg->u.sample);
      break;
    case BP_FINISHED:
      msg->u.finished.reason = p[0];
      msg->u.finished.ticks = bf_get_u32le(p + 1);
      break;
    case BP_ERROR:
      msg->u.error.code = p[0];
      msg->u.error.detail = p[1];
      break;
    case BP_OVERRUN:
      msg->u.overrun.total_skipped = bf_get_u32le(p);
      break;
    default:
      break;
  }
  return 1;
}

void bp_reader_init(struct bp_reader* r) { bf_splitter_init(&r->split); }

int bp_reader_feed(struct bp_reader* r, uint8_t byte, struct bp_message* msg) {
  const int n = bf_splitter_feed(&r->split, r->buf, (uint8_t)sizeof r->buf, byte);
  if (n <= 0) return n;
  return bp_decode(r->buf, (size_t)n, msg) ? 1 : -1;
}
