/* See boram_balance.h. Plain C99, float only. */
#include "boram_balance.h"

#include <math.h>
#include <string.h>

#include "boram_frame.h"

/* ---- The gains' body (little-endian: the frame layer's packers) ----------- */

static void pack_gains(const struct bb_gains* g, uint8_t* p) {
  uint8_t i;
  bf_put_u32le(p, g->ts_us);
  bf_put_u32le(p + 4, g->hash32);
  for (i = 0; i < 4; ++i) bf_put_f32le(p + 8 + 4 * i, g->k[i]);
  bf_put_f32le(p + 24, g->nbar);
  bf_put_f32le(p + 28, g->q_angle);
  bf_put_f32le(p + 32, g->q_gyro);
  bf_put_f32le(p + 36, g->r_angle);
  bf_put_f32le(p + 40, g->k_integral);
  bf_put_f32le(p + 44, g->k_u);
}

static void unpack_gains(const uint8_t* p, struct bb_gains* g) {
  uint8_t i;
  g->ts_us = bf_get_u32le(p);
  g->hash32 = bf_get_u32le(p + 4);
  for (i = 0; i < 4; ++i) g->k[i] = bf_get_f32le(p + 8 + 4 * i);
  g->nbar = bf_get_f32le(p + 24);
  g->q_angle = bf_get_f32le(p + 28);
  g->q_gyro = bf_get_f32le(p + 32);
  g->r_angle = bf_get_f32le(p + 36);
  g->k_integral = bf_get_f32le(p + 40);
  g->k_u = bf_get_f32le(p + 44);
}

static int finite_below(float v, float limit) { return isfinite(v) && fabsf(v) < limit; }

int bb_gains_valid(const struct bb_gains* g) {
  uint8_t i;
  for (i = 0; i < 4; ++i) {
    if (!finite_below(g->k[i], 1e5f)) return 0;
  }
  if (!finite_below(g->nbar, 1e5f)) return 0;
  if (!finite_below(g->k_integral, 1e5f) || !finite_below(g->k_u, 1e5f)) return 0;
  if (!(finite_below(g->q_angle, 1e5f) && g->q_angle > 0.0f)) return 0;
  if (!(finite_below(g->q_gyro, 1e5f) && g->q_gyro > 0.0f)) return 0;
  if (!(finite_below(g->r_angle, 1e5f) && g->r_angle > 0.0f)) return 0;
  return g->ts_us > 0;
}

/* ---- EEPROM record ------------------------------------------------------ */

void bb_record_pack(const struct bb_gains* g, uint8_t out[BB_RECORD_BYTES]) {
  uint16_t crc;
  out[0] = 'B';
  out[1] = 'G';
  out[2] = BB_RECORD_LAYOUT;
  pack_gains(g, out + 3);
  crc = bf_crc16(out, BB_RECORD_BYTES - 2);
  bf_put_u16be(out + BB_RECORD_BYTES - 2, crc);
}

uint8_t bb_record_unpack(const uint8_t in[BB_RECORD_BYTES], uint32_t expected_ts_us,
                         struct bb_gains* g) {
  struct bb_gains tmp;
  uint16_t crc;
  if (in[0] != 'B' || in[1] != 'G') return BB_RECORD_BLANK;
  crc = bf_crc16(in, BB_RECORD_BYTES - 2);
  if (crc != bf_get_u16be(in + BB_RECORD_BYTES - 2)) {
    return BB_RECORD_CORRUPT;
  }
  if (in[2] != BB_RECORD_LAYOUT) return BB_RECORD_STALE;
  unpack_gains(in + 3, &tmp);
  if (tmp.ts_us != expected_ts_us) return BB_RECORD_STALE;
  if (!bb_gains_valid(&tmp)) return BB_RECORD_INVALID;
  *g = tmp;
  return BB_RECORD_OK;
}

/* ---- The control step ----------------------------------------------------- */

void bb_controller_init(struct bb_controller* c, const struct bb_gains* g) {
  memset(c, 0, sizeof *c);
  bk_kalman_init(&c->kf, g->q_angle, g->q_gyro, g->r_angle, 0.0f);
  bk_wheel_init(&c->left);
  bk_wheel_init(&c->right);
  c->mode = BB_MODE_WAITING;
}

void bb_controller_fault(struct bb_controller* c, uint8_t faults) {
  c->faults = (uint8_t)(c->faults | faults);
  c->mode = BB_MODE_FAULT;
  c->v = 0.0f;
}

float bb_controller_step(struct bb_controller* c, const struct bb_gains* g,
                         const struct bb_config* cfg, const uint16_t adc[4], int32_t enc_left,
                         int32_t enc_right, float x_ref_m) {
  const uint8_t mpu = cfg->imu_mpu6050;
  const float reference = mpu ? 0.0f : (float)adc[0];
  const float ax =
      bk_imu_accel_g(&cfg->imu, mpu ? (float)(int16_t)adc[1] : (float)adc[1], reference);
  const float ay =
      bk_imu_accel_g(&cfg->imu, mpu ? (float)(int16_t)adc[2] : (float)adc[2], reference);
  const float gyro =
      bk_imu_gyro_rad_s(&cfg->imu, mpu ? (float)(int16_t)adc[3] : (float)adc[3], reference);
  const float angle_m = bk_accel_angle_rad(ax, ay);
  float phi_l, phi_r, w_l, w_r, x, v;
  uint8_t clipped = 0;

  /* The IMU's 2.5 V reference must read near 512 counts (+-0.25 V). */
  if (!mpu && (adc[0] < 461 || adc[0] > 563)) bb_controller_fault(c, BB_FAULT_IMU);

  if (!c->started) {
    bk_kalman_init(&c->kf, g->q_angle, g->q_gyro, g->r_angle, angle_m);
    c->kf.rate_rad_s = gyro;
    c->started = 1;
  } else {
    bk_kalman_predict(&c->kf, gyro, cfg->dt_s);
    bk_kalman_correct(&c->kf, angle_m);
  }
  /* Eq. 22, per wheel, then their mean: the robot's travel and speed. */
  bk_wheel_update(&c->left, enc_left, cfg->rad_per_count, c->kf.angle_rad, c->kf.rate_rad_s,
                  cfg->dt_s, &phi_l, &w_l);
  bk_wheel_update(&c->right, enc_right, cfg->rad_per_count, c->kf.angle_rad, c->kf.rate_rad_s,
                  cfg->dt_s, &phi_r, &w_r);
  x = 0.5f * (phi_l + phi_r) * cfg->wheel_radius_m;
  c->state[1] = c->kf.angle_rad;
  c->state[2] = 0.5f * (w_l + w_r) * cfg->wheel_radius_m;
  c->state[3] = c->kf.rate_rad_s;

  switch (c->mode) {
    case BB_MODE_WAITING:
      /* Held upright long enough: balance from here, at x = 0. */
      if (fabsf(c->state[1]) < BB_ARM_ANGLE_RAD) {
        /* arm_time_s = 0: from the first upright step, never while tilted */
        if (c->upright_s >= cfg->arm_time_s) {
          c->mode = BB_MODE_BALANCING;
          c->x_zero_m = x;
          c->xi = 0.0f;
        }
        c->upright_s += cfg->dt_s;
      } else {
        c->upright_s = 0.0f;
      }
      break;
    case BB_MODE_BALANCING:
      /* Latched: a fallen robot is picked up and reset by hand. */
      if (fabsf(c->state[1]) > BB_TILT_LIMIT_RAD) c->mode = BB_MODE_FALLEN;
      break;
    default:
      break;
  }
  c->state[0] = x - c->x_zero_m;
  if (c->mode != BB_MODE_BALANCING) {
    c->v = 0.0f;
    return 0.0f;
  }
  /* Section 8.2: v = -K x + Nbar x_ref, saturated to the supply; with the
   * integrator's and the previous command's terms (c->v: 0 when balancing
   * begins). */
  v = g->nbar * x_ref_m - (g->k[0] * c->state[0] + g->k[1] * c->state[1] + g->k[2] * c->state[2] +
                           g->k[3] * c->state[3] + g->k_integral * c->xi + g->k_u * c->v);
  if (!isfinite(v)) {
    bb_controller_fault(c, BB_FAULT_NUMERIC);
    return 0.0f;
  }
  if (v > cfg->supply_V) {
    v = cfg->supply_V;
    clipped = 1;
  }
  if (v < -cfg->supply_V) {
    v = -cfg->supply_V;
    clipped = 1;
  }
  /* Anti-windup: the integrator holds while the command is saturated. */
  if (!clipped) c->xi += cfg->dt_s * (c->state[0] - x_ref_m);
  c->v = v;
  return v;
}

/* ---- The drive's inverse ---------------------------------------------------- */

int16_t bb_drive_duty(const struct bb_drive_inverse* d, float v_V, int16_t full_scale) {
  const float u_V = d->polarity < 0 ? -v_V : v_V;
  const uint8_t back = u_V < 0.0f;
  const float magnitude = back ? -u_V : u_V;
  float counts;
  int16_t n;
  if (!(magnitude > d->threshold_V)) return 0; /* also NaN */
  counts = (d->offset_duty[back] + magnitude * d->duty_per_volt[back]) * (float)full_scale;
  n = counts >= (float)full_scale ? full_scale : (int16_t)(counts + 0.5f);
  return back ? (int16_t)-n : n;
}

/* ---- Messages ------------------------------------------------------------- */

int bb_body_length(uint8_t type) {
  switch (type) {
    case BB_GAINS:
      return BB_GAINS_BODY_BYTES;
    case BB_REFERENCE:
      return 4;
    case BB_GAINS_ACK:
      return 1;
    case BB_TELEMETRY:
      return BB_TELEMETRY_BODY_BYTES;
    default:
      return -1;
  }
}

size_t bb_encode(uint8_t type, uint8_t seq, const union bb_body* body, uint8_t* out) {
  uint8_t p[BB_GAINS_BODY_BYTES];
  int n = bb_body_length(type);
  if (n < 0) return 0;
  switch (type) {
    case BB_GAINS:
      pack_gains(&body->gains, p);
      break;
    case BB_REFERENCE:
      bf_put_f32le(p, body->x_ref_m);
      break;
    case BB_GAINS_ACK:
      p[0] = body->ack_status;
      break;
    case BB_TELEMETRY: {
      const struct bb_telemetry* t = &body->telemetry;
      bf_put_u16le(p, t->tick);
      p[2] = t->mode;
      p[3] = t->faults;
      p[4] = t->gains_source;
      bf_put_f32le(p + 5, t->x_m);
      bf_put_f32le(p + 9, t->theta_rad);
      bf_put_f32le(p + 13, t->x_dot_m_s);
      bf_put_f32le(p + 17, t->theta_dot_rad_s);
      bf_put_f32le(p + 21, t->v_V);
      bf_put_f32le(p + 25, t->gyro_bias_rad_s);
      bf_put_u16le(p + 29, t->step_cycles);
      bf_put_u16le(p + 31, t->step_cycles_max);
      break;
    }
    default:
      break;
  }
  return bf_encode(type, seq, p, (size_t)n, out);
}

int bb_decode(const uint8_t* frame, size_t len, uint8_t* type, uint8_t* seq, union bb_body* body) {
  uint8_t payload[BB_GAINS_BODY_BYTES + 4];
  const uint8_t* p = payload + 2;
  const int n = bf_decode(frame, len, payload, sizeof payload);
  if (n < 0 || bb_body_length(payload[0]) != n) return 0;
  *type = payload[0];
  *seq = payload[1];
  memset(body, 0, sizeof *body);
  switch (payload[0]) {
    case BB_GAINS:
      unpack_gains(p, &body->gains);
      break;
    case BB_REFERENCE:
      body->x_ref_m = bf_get_f32le(p);
      break;
    case BB_GAINS_ACK:
      body->ack_status = p[0];
      break;
    case BB_TELEMETRY: {
      struct bb_telemetry* t = &body->telemetry;
      t->tick = bf_get_u16le(p);
      t->mode = p[2];
      t->faults = p[3];
      t->gains_source = p[4];
      t->x_m = bf_get_f32le(p + 5);
      t->theta_rad = bf_get_f32le(p + 9);
      t->x_dot_m_s = bf_get_f32le(p + 13);
      t->theta_dot_rad_s = bf_get_f32le(p + 17);
      t->v_V = bf_get_f32le(p + 21);
      t->gyro_bias_rad_s = bf_get_f32le(p + 25);
      t->step_cycles = bf_get_u16le(p + 29);
      t->step_cycles_max = bf_get_u16le(p + 31);
      break;
    }
    default:
      break;
  }
  return 1;
}
