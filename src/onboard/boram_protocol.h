/* The logging firmware's serial protocol (docs/protocol.md): COBS framing with
 * a 0x00 delimiter, CRC-16/CCITT-FALSE, an 8-bit sequence number and a message
 * type. Plain C99, compiled by the firmware (avr-gcc) and by the host, so the
 * frame layout exists once. No allocation, no I/O.
 *
 * The frames are the frame layer's (boram_frame.h, shared with the balancing
 * firmware's messages):
 *   payload (before COBS):  type u8 | seq u8 | body ... | crc16 u16 (big-endian)
 *   on the wire:            COBS(payload) 0x00
 * The CRC covers type, seq and body. Multi-byte body fields are little-endian.
 */
#ifndef BORAM_PROTOCOL_H
#define BORAM_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

#include "boram_frame.h"

#ifdef __cplusplus
extern "C" {
#endif

/* 2: the HELLO names the firmware's IMU (struct bp_hello's imu fields). */
#define BP_PROTOCOL_VERSION 2

/* Largest body of any message, and the buffers that hold a frame. */
#define BP_MAX_BODY 40
#define BP_MAX_PAYLOAD (BP_MAX_BODY + 4)
/* COBS adds one byte per 254 and the delimiter one more. */
#define BP_MAX_WIRE (BP_MAX_PAYLOAD + 2 + 1)

/* Message types. Host to firmware: 0x01-0x7f; firmware to host: 0x80-0xff. */
enum bp_type {
  BP_HELLO_REQUEST = 0x01, /* empty; the firmware answers BP_HELLO */
  BP_CONFIGURE = 0x02,     /* struct bp_configure; answered BP_CONFIGURED or BP_ERROR */
  BP_START = 0x03,         /* empty; samples flow until finished */
  BP_STOP = 0x04,          /* empty; motors off, answered BP_FINISHED */
  BP_PING = 0x05,          /* empty; keeps the host-silence watchdog fed */
  BP_SCHEDULE = 0x06,      /* struct bp_schedule; before a validation CONFIGURE; no answer
                              unless refused (BP_ERROR) */
  BP_SERVO = 0x07,         /* struct bp_servo; before a servo CONFIGURE; no answer unless
                              refused (BP_ERROR) */
  BP_HELLO = 0x81,         /* struct bp_hello */
  BP_CONFIGURED = 0x82,    /* struct bp_configured */
  BP_SAMPLE = 0x83,        /* struct bp_sample */
  BP_FINISHED = 0x84,      /* struct bp_finished */
  BP_ERROR = 0x85,         /* struct bp_error */
  BP_OVERRUN = 0x86,       /* struct bp_overrun */
  BP_SAMPLE_MPU = 0x87     /* struct bp_sample with 16-bit IMU fields: the MPU-6050 logger's
                              samples (protocol 2) */
};

/* Experiments (docs/formats.md). */
enum bp_experiment {
  BP_EXP_DROP_WEIGHT = 0,  /* driver disabled, motors coasting */
  BP_EXP_TORQUE_SPEED = 1, /* duty steps with rests, both motors */
  BP_EXP_IMU = 2,          /* motors off */
  BP_EXP_FREE = 3,         /* duties[0] on both motors for the whole run */
  BP_EXP_VALIDATION = 4,   /* the BP_SCHEDULE segments in turn, no rests, both motors */
  BP_EXP_SWING = 5,        /* motors off, as BP_EXP_IMU (the swing test, docs/swing.md) */
  BP_EXP_SERVO = 6         /* the position loop of BP_SERVO on each motor from its own
                              encoder, the reference stepped at the first sample
                              (docs/servo.md) */
};

enum bp_pwm { BP_PWM_31370_HZ = 0, BP_PWM_3921_HZ = 1 };

/* Options of a CONFIGURE, sent in the high bits of its pwm byte (so the frame
 * keeps its length; a logger that predates an option refuses it as a bad pwm).
 * BP_OPT_EMF_A5: drop-weight only: the ADC converts A5 (the back-emf divider,
 * docs/drop-weight.md) in place of A3, and the samples carry it in the gyro
 * field, flagged BP_FLAG_EMF_A5. */
#define BP_OPT_EMF_A5 0x80
#define BP_PWM_MASK 0x0f

enum bp_error_code {
  BP_ERR_NONE = 0,
  BP_ERR_BAD_FRAME = 1,      /* a host frame failed its check */
  BP_ERR_BAD_CONFIG = 2,     /* configure values out of range */
  BP_ERR_NOT_CONFIGURED = 3, /* start before configure */
  BP_ERR_HOST_SILENT = 4,    /* no host frame within the watchdog time: motors stopped */
  BP_ERR_UNKNOWN_TYPE = 5,
  BP_ERR_BUSY = 6, /* configure, schedule or servo while running */
  BP_ERR_IMU = 7   /* the MPU-6050 build: the sensor did not answer or is not one (detail:
                      enum bp_imu_status) */
};

/* The IMU a firmware is built with (HELLO's imu), and how its self-check went
 * (HELLO's imu_status, BP_ERR_IMU's detail). */
enum bp_imu { BP_IMU_ANALOG = 0 /* ADXL203 + ADXRS300 on A1-A3 */, BP_IMU_MPU6050 = 1 };
enum bp_imu_status {
  BP_IMU_OK = 0,
  BP_IMU_NO_ANSWER = 1,  /* no ACK at I2C address 0x68 (or the bus is stuck) */
  BP_IMU_WRONG_ID = 2,   /* WHO_AM_I (0x75) did not read 0x68: who_am_i holds it */
  BP_IMU_READ_FAILED = 3 /* a burst read failed during a run */
};

enum bp_finish_reason {
  BP_FINISH_DONE = 0,    /* the schedule or the duration completed */
  BP_FINISH_STOPPED = 1, /* the host asked */
  BP_FINISH_ERROR = 2    /* an error stopped the run (an error frame precedes it) */
};

/* Status flags of a sample. */
#define BP_FLAG_OVERRUN 0x01   /* samples were skipped just before this one */
#define BP_FLAG_DRIVER_ON 0x02 /* the L293D enables are driven */
#define BP_FLAG_RESTING                                                                   \
  0x04                        /* torque-speed: in a rest between steps; validation: after \
                                 the last segment (braked at duty 0) */
#define BP_FLAG_PWM_3921 0x08 /* Timer0 prescaler 8 (3.92 kHz), else 31.37 kHz */
/* Bits 4-7 with BP_FLAG_DRIVER_ON: torque-speed step index or validation
 * segment index (0-15). Without it (drop-weight, imu, swing: no schedule) bit 4 is
 * BP_FLAG_EMF_A5: the gyro field holds A5's reading, not A3's. */
#define BP_FLAG_STEP_SHIFT 4
#define BP_FLAG_EMF_A5 0x10

#define BP_NAME_LEN 16
#define BP_MCU_LEN 12
#define BP_MAX_DUTIES 8
/* Validation: at most BP_MAX_SEGMENTS segments, sent BP_SCHEDULE_CHUNK to a
 * frame; each at most 65535 samples long (the firmware keeps 4 bytes a
 * segment: 64 bytes of the ATmega168's 1 KB). */
#define BP_MAX_SEGMENTS 16
#define BP_SCHEDULE_CHUNK 8
#define BP_MAX_SEGMENT_TICKS 65535u

struct bp_hello {
  uint8_t protocol_version;
  uint32_t f_cpu_hz;
  char name[BP_NAME_LEN + 1]; /* NUL-terminated, e.g. "boram-logger 1.0" */
  char mcu[BP_MCU_LEN + 1];   /* e.g. "atmega168" */
  /* Protocol 2: the IMU (docs/protocol.md, "HELLO"). For BP_IMU_ANALOG the
   * rest is 0. For BP_IMU_MPU6050: the self-check at power-up, the WHO_AM_I
   * it read, the full scales (AFS_SEL, FS_SEL of the data sheet) and the
   * rate at which the sensor's data registers update. */
  uint8_t imu;               /* enum bp_imu */
  uint8_t imu_status;        /* enum bp_imu_status */
  uint8_t imu_who_am_i;      /* WHO_AM_I as read (0x68 for an MPU-6050) */
  uint8_t imu_accel_afs_sel; /* 0..3: +-2, 4, 8, 16 g */
  uint8_t imu_gyro_fs_sel;   /* 0..3: +-250, 500, 1000, 2000 deg/s */
  uint16_t imu_rate_hz;      /* the data registers' update rate */
};

struct bp_configure {
  uint8_t experiment;            /* enum bp_experiment */
  uint8_t pwm;                   /* enum bp_pwm (bits 0-3 on the wire) */
  uint8_t options;               /* BP_OPT_* (bits 4-7 of the pwm byte on the wire) */
  uint16_t sample_rate_hz;       /* 31..10000 */
  uint32_t duration_ticks;       /* samples to take; 0 = until stopped or the schedule ends */
  uint32_t step_ticks;           /* torque-speed: samples at each duty */
  uint32_t rest_ticks;           /* torque-speed: samples at zero duty after each step */
  uint16_t watchdog_ms;          /* motors stop when the host is silent this long; 0 = 1000 */
  uint8_t n_duties;              /* 0..BP_MAX_DUTIES; validation: segments, 1..BP_MAX_SEGMENTS */
  int16_t duties[BP_MAX_DUTIES]; /* -255..255: OCR0 value with the sign as direction */
};

/* Segments first .. first + count - 1 of a validation schedule, each a duty
 * held for `ticks` samples, the next following with no rest. The CONFIGURE
 * that follows (experiment BP_EXP_VALIDATION, n_duties = the segment count)
 * is refused unless every one of its segments arrived since the previous
 * CONFIGURE. Entries from `count` on are ignored (zero on the wire). */
struct bp_segment {
  int16_t duty;   /* -255..255, 0 allowed (braked) */
  uint16_t ticks; /* 1..BP_MAX_SEGMENT_TICKS samples */
};
struct bp_schedule {
  uint8_t first; /* index of segments[0] in the schedule */
  uint8_t count; /* 1..BP_SCHEDULE_CHUNK */
  struct bp_segment segments[BP_SCHEDULE_CHUNK];
};

/* The position servo's controller (experiment BP_EXP_SERVO), as the
 * difference equation of C(z) in the firmware's own units: the error e in
 * encoder counts, the output u in duty steps (255 = the full supply),
 *   u_k = sum_{j=0..order} b[j] e_{k-j} - sum_{j=1..order} a[j-1] u_{k-j}.
 * The host scales C(z)'s V/rad by (2 pi / counts per revolution) rad/count and
 * 255 / supply_V duty/V (core/servo.hpp). The CONFIGURE that follows is
 * refused unless one arrived since the previous CONFIGURE. On the wire the
 * coefficients are IEEE-754 binary32, little-endian; those past `order` are
 * zero. */
#define BP_SERVO_MAX_ORDER 3
struct bp_servo {
  uint8_t order;                   /* poles of C(z): 0..BP_SERVO_MAX_ORDER */
  int16_t step_counts;             /* the reference from the first sample on, in encoder counts */
  float b[BP_SERVO_MAX_ORDER + 1]; /* duty steps per count */
  float a[BP_SERVO_MAX_ORDER];     /* a_1 .. a_order */
};

struct bp_configured {
  uint32_t period_cycles; /* CPU cycles between samples (exact) */
  uint16_t free_ram_bytes;
};

/* One sample: 13 bytes of body. */
struct bp_sample {
  uint16_t tick;     /* sample index since start, mod 2^16 */
  int16_t enc_left;  /* cumulative counts mod 2^16 (motor 1: D3/D11) */
  int16_t enc_right; /* motor 2: D2/D10 */
  int16_t duty_left; /* -255..255 as applied during this sample */
  int16_t duty_right;
  uint16_t accel_x; /* A1, 10 bits; MPU-6050 build: ACCEL_XOUT, int16 two's complement */
  uint16_t accel_y; /* A2, 10 bits; MPU-6050 build: ACCEL_YOUT */
  uint16_t gyro;    /* A3, 10 bits; A5 with BP_FLAG_EMF_A5; MPU-6050 build: GYRO_ZOUT */
  uint8_t flags;    /* BP_FLAG_* */
};

struct bp_finished {
  uint8_t reason; /* enum bp_finish_reason */
  uint32_t ticks; /* samples taken */
};

struct bp_error {
  uint8_t code; /* enum bp_error_code */
  uint8_t detail;
};

struct bp_overrun {
  uint32_t total_skipped; /* samples taken but not sent since START, in all */
};

/* A decoded message. */
struct bp_message {
  uint8_t type;
  uint8_t seq;
  union {
    struct bp_hello hello;
    struct bp_configure configure;
    struct bp_schedule schedule;
    struct bp_servo servo;
    struct bp_configured configured;
    struct bp_sample sample;
    struct bp_finished finished;
    struct bp_error error;
    struct bp_overrun overrun;
  } u;
};

/* The body length of a message type (every type has a fixed one), or -1 for
 * an unknown type. */
int bp_body_length(uint8_t type);

/* Encodes a message into a whole wire frame (COBS, then the 0x00 delimiter).
 * `out` holds BP_MAX_WIRE bytes. Returns the frame's length in bytes. */
size_t bp_encode(const struct bp_message* msg, uint8_t* out);

/* The bytes on the wire of one sample frame. */
#define BP_SAMPLE_BODY_BYTES 13
#define BP_SAMPLE_WIRE_BYTES BF_WIRE_BYTES(BP_SAMPLE_BODY_BYTES)
/* BP_SAMPLE_MPU: the MPU-6050's readings whole (int16), not in 10 bits. */
#define BP_SAMPLE_MPU_BODY_BYTES 16
#define BP_SAMPLE_MPU_WIRE_BYTES BF_WIRE_BYTES(BP_SAMPLE_MPU_BODY_BYTES)

/* The BP_SAMPLE_BODY_BYTES bytes of a sample's body (docs/protocol.md,
 * "Sample body") into `body`: what bp_encode sends for a BP_SAMPLE, for a
 * sender that frames it itself (bf_encode). */
void bp_pack_sample(const struct bp_sample* s, uint8_t* body);
/* The BP_SAMPLE_MPU_BODY_BYTES of a BP_SAMPLE_MPU (docs/protocol.md,
 * "Sample body"): accel_x, accel_y and gyro as 16-bit two's complement. */
void bp_pack_sample_mpu(const struct bp_sample* s, uint8_t* body);

/* Checks and unpacks one frame's COBS bytes (without the delimiter).
 * Returns 1 and fills `msg` when the frame is valid: COBS well formed, CRC
 * right, a known type, the body length that type requires. Returns 0 otherwise. */
int bp_decode(const uint8_t* frame, size_t len, struct bp_message* msg);

/* Splits a byte stream into frames (the frame layer's bf_splitter) and
 * decodes them. Feed bytes one at a time; after a 0x00 returns 1 (valid
 * message in `msg`), -1 (a frame that failed its check, counted as corrupt)
 * or 0 (nothing: no delimiter yet, or an empty frame). Bytes beyond
 * BP_MAX_WIRE before a delimiter make the frame corrupt. */
struct bp_reader {
  struct bf_splitter split;
  uint8_t buf[BP_MAX_WIRE];
};
void bp_reader_init(struct bp_reader* r);
int bp_reader_feed(struct bp_reader* r, uint8_t byte, struct bp_message* msg);

/* Unwrapping helpers for the host: the forward distance from `prev` to `next`
 * modulo 2^8 / 2^16. */
static inline uint8_t bp_seq_gap(uint8_t prev, uint8_t next) { return (uint8_t)(next - prev); }
static inline uint16_t bp_tick_gap(uint16_t prev, uint16_t next) { return (uint16_t)(next - prev); }

#ifdef __cplusplus
}
#endif

#endif /* BORAM_PROTOCOL_H */
