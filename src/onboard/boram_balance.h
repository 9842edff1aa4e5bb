/* The balancing firmware's control step, its gains record (EEPROM and
 * upload) and its messages, in plain C99 shared by the firmware
 * (firmware_balance/) and the host (tests, `boram gains --upload`).
 * docs/balancing.md describes them.
 *
 * Messages are frames of the frame layer the logger's protocol uses too
 * (src/onboard/boram_frame.h: COBS, 0x00 delimiter, CRC-16/CCITT-FALSE over
 * type | seq | body) with types of their own; the firmware answers the
 * logger's HELLO_REQUEST (boram_protocol.h) with a HELLO named
 * "boram-balance".
 */
#ifndef BORAM_BALANCE_H
#define BORAM_BALANCE_H

#include <stddef.h>
#include <stdint.h>

#include "boram_kalman.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- Gains ------------------------------------------------------------ */

/* What the controller needs from `boram gains`:
 *   v = -K x + Nbar x_ref - k_integral xi - k_u v_prev
 * with x = [x_m, theta_rad, x_dot_m_s, theta_dot_rad_s], xi the integral of
 * x_m - x_ref (m s; k_integral 0 without integral action) and v_prev the
 * previous step's command (k_u 0 for a design without the actuation delay),
 * and the filter's tuning.
 * `ts_us` is the sample period the gains were designed for and `hash32` the
 * first 32 bits of the header's BORAM_GAINS_INPUT_HASH. */
struct bb_gains {
  uint32_t ts_us;
  uint32_t hash32;
  float k[4];
  float nbar;
  float q_angle, q_gyro, r_angle;
  float k_integral; /* V/(m s) */
  float k_u;        /* V/V */
};
#define BB_GAINS_BODY_BYTES 48

/* 1 when every number is finite, |K|, |Nbar|, |k_integral|, |k_u| < 1e5 and
 * Q, R > 0. */
int bb_gains_valid(const struct bb_gains* g);

/* The EEPROM record: magic "BG", layout version, the gains, CRC-16 of all
 * that (the frame layer's bf_crc16, big-endian). */
#define BB_RECORD_LAYOUT 2 /* 2: k_integral and k_u */
#define BB_RECORD_BYTES (2 + 1 + BB_GAINS_BODY_BYTES + 2)
enum bb_record_status {
  BB_RECORD_OK = 0,
  BB_RECORD_BLANK = 1,   /* erased (0xff) or never written: no magic */
  BB_RECORD_CORRUPT = 2, /* magic right, CRC wrong */
  BB_RECORD_STALE = 3,   /* another layout, or gains for another sample period */
  BB_RECORD_INVALID = 4  /* CRC right but values unusable */
};
void bb_record_pack(const struct bb_gains* g, uint8_t out[BB_RECORD_BYTES]);
/* Unpacks into `g` only when the result is BB_RECORD_OK. */
uint8_t bb_record_unpack(const uint8_t in[BB_RECORD_BYTES], uint32_t expected_ts_us,
                         struct bb_gains* g);

/* ---- The control step --------------------------------------------------- */

/* Modes. */
#define BB_MODE_WAITING 0 /* motors off until held upright (|theta| < 0.05 rad for arm_time_s) */
#define BB_MODE_BALANCING 1
#define BB_MODE_FALLEN 2 /* went beyond the tilt limit: motors off until reset */
#define BB_MODE_FAULT 3  /* a fault latched: motors off until reset */

/* Fault bits (latched). */
#define BB_FAULT_OVERRUN 0x01 /* a control step was still running at the next tick */
#define BB_FAULT_IMU                                                                           \
  0x02                        /* the A0 2.5 V reference is not near 2.5 V: IMU missing; or the \
                                 MPU-6050 does not answer (its build) */
#define BB_FAULT_ENCODER 0x04 /* quadrature errors (both channels changed at once) */
#define BB_FAULT_NUMERIC 0x08 /* a state or voltage is not finite */

#define BB_TILT_LIMIT_RAD 0.6f /* beyond this the robot cannot recover (about 34 deg) */
#define BB_ARM_ANGLE_RAD 0.05f
#define BB_ARM_TIME_S 0.5f /* the default of bb_config.arm_time_s */

struct bb_controller {
  struct bk_kalman kf;
  struct bk_wheel left, right;
  float x_zero_m;  /* wheel travel when balancing began */
  float upright_s; /* time spent within BB_ARM_ANGLE_RAD while not balancing */
  uint8_t started, mode, faults;
  float state[4]; /* x_m, theta_rad, x_dot_m_s, theta_dot_rad_s */
  float v;        /* the command, saturated (the next step's v_prev) */
  float xi;       /* integral of x_m - x_ref, m s; 0 when balancing begins */
};

/* The controller's fixed set-up. */
struct bb_config {
  float dt_s;
  float rad_per_count; /* 2 pi / encoder counts per wheel turn */
  float wheel_radius_m;
  float supply_V;
  float arm_time_s;  /* upright this long before balancing (0: from the first step) */
  struct bk_imu imu; /* the IMU's sensitivities and zeros (the header's) */
  /* 1: adc[1..3] are an MPU-6050's int16 readings (bk_imu_init_mpu6050),
   * adc[0] unused: no A0 reference to check, the firmware checks the sensor
   * itself (BB_FAULT_IMU). */
  uint8_t imu_mpu6050;
};

void bb_controller_init(struct bb_controller* c, const struct bb_gains* g);

/* One period: ADC counts adc[0..3] = A0 (2.5 V reference), A1 accel x, A2
 * accel y, A3 gyro; cumulative encoder counts of the wheels relative to the
 * body. Filters (predict with the gyro, correct with eq. 21), forms the
 * state (eq. 22 for the wheels, both averaged), and returns the voltage for
 * both motors: v = -K x + Nbar x_ref - k_integral xi - k_u v_prev saturated
 * to +-supply, or 0 when not balancing. Then, unless v was saturated (the
 * anti-windup), xi += dt (x_m - x_ref). */
float bb_controller_step(struct bb_controller* c, const struct bb_gains* g,
                         const struct bb_config* cfg, const uint16_t adc[4], int32_t enc_left,
                         int32_t enc_right, float x_ref_m);

/* ---- The drive's inverse (`boram gains`, docs/drive-model.md) ----------- */

/* One motor's law from the commanded voltage to the signed duty, per
 * direction ([0] forward, v > 0; [1] backward): the dead-band compensation
 * offset_duty and the gain duty_per_volt of the drive model's inverse. */
struct bb_drive_inverse {
  float offset_duty[2];
  float duty_per_volt[2];
  float threshold_V; /* |v| at or below this: duty 0 (the brake) */
  /* Negative: the motor's leads are the other way round against its encoder
   * (a positive duty turns the wheel the way its encoder counts down), so
   * the robot's v is -v on this motor's own laws. Otherwise as wired. */
  int8_t polarity;
};

/* The signed duty in counts of `full_scale` (255 for the 8-bit Timer0 PWM)
 * for the motor's own voltage u = v (u = -v for a negative polarity):
 * sign(u) (offset_duty + |u| duty_per_volt) rounded to the nearest count and
 * clamped to +-full_scale, or 0 when |u| <= threshold_V (or u is not
 * finite). offset_duty and duty_per_volt are indexed by the sign of u. */
int16_t bb_drive_duty(const struct bb_drive_inverse* d, float v_V, int16_t full_scale);

/* Latches fault bits: motors off from now on. */
void bb_controller_fault(struct bb_controller* c, uint8_t faults);

/* ---- Messages ----------------------------------------------------------- */

enum bb_type {
  BB_GAINS = 0x10,     /* host to firmware: struct bb_gains, stored in EEPROM */
  BB_REFERENCE = 0x11, /* host to firmware: float x_ref_m */
  BB_GAINS_ACK = 0x90, /* firmware to host: status u8 (enum bb_record_status of the check) */
  BB_TELEMETRY = 0x91  /* firmware to host: struct bb_telemetry */
};

struct bb_telemetry {
  uint16_t tick;
  uint8_t mode, faults;
  uint8_t gains_source; /* 0 the header, 1 EEPROM */
  float x_m, theta_rad, x_dot_m_s, theta_dot_rad_s, v_V, gyro_bias_rad_s;
  uint16_t step_cycles, step_cycles_max; /* the control step, in CPU cycles */
};
#define BB_TELEMETRY_BODY_BYTES 33

union bb_body {
  struct bb_gains gains;
  float x_ref_m;
  uint8_t ack_status;
  struct bb_telemetry telemetry;
};

/* Body length of a balance message type, or -1. */
int bb_body_length(uint8_t type);
/* A whole wire frame (COBS and the delimiter) into `out` (BB_MAX_WIRE bytes);
 * returns its length. */
#define BB_MAX_WIRE (BB_GAINS_BODY_BYTES + 4 + 2 + 1)
size_t bb_encode(uint8_t type, uint8_t seq, const union bb_body* body, uint8_t* out);
/* Checks one frame's COBS bytes (no delimiter): 1 and the message when valid
 * (COBS, CRC, a balance type, its length), 0 otherwise. */
int bb_decode(const uint8_t* frame, size_t len, uint8_t* type, uint8_t* seq, union bb_body* body);

#ifdef __cplusplus
}
#endif

#endif /* BORAM_BALANCE_H */
