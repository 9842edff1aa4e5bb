// boram balancing firmware: keeps the BoRam robot upright with the discrete
// LQR that `boram gains` designed (docs/balancing.md).
//
// Board: Arduino Diecimila (ATmega168, 16 MHz) or Uno (ATmega328P). Every pin
// is in boram_wiring.h (the same as the logging firmware's); by default the
// BoRam paper's Tables 6 and 7 (below), with -DBORAM_WIRING_TB6612 an Uno with
// a TB6612FNG (docs/firmware.md):
//   D2  INT0  ENCODER_2A (right)     D10 PB2  ENCODER_2B (PCINT2)
//   D3  INT1  ENCODER_1A (left)      D11 PB3  ENCODER_1B (PCINT3)
//   D5  OC0B  L293D 1,2EN (motor 1 = left PWM)    D4 PD4 1A   D9 PB1 2A
//   D6  OC0A  L293D 3,4EN (motor 2 = right PWM)   D7 PD7 3A   D8 PB0 4A
//   A0 2.5 V reference, A1 accel x, A2 accel y, A3 gyro (built with
//   -DBORAM_IMU_MPU6050: an MPU-6050 on the TWI instead, SDA A4, SCL A5,
//   boram_mpu6050.h; a sensor that fails its WHO_AM_I check or stops
//   answering latches BB_FAULT_IMU: never armed); D13 debug (high
//   while the control step runs: a scope, or simavr, measures it).
//
// Every BORAM_TS_US (Timer1 CTC) the tick interrupt takes the encoder counts
// and the latest ADC readings; the main loop then runs the control step
// (boram_balance.c: the paper's Kalman filter, eq. 22 for the wheels,
// v = -K x + Nbar x_ref - K_i xi - K_u v_prev saturated to the supply), maps v to each motor's duty
// by the drive's inverse (the header's BORAM_DRIVE_*), and sets the motors through
// Timer0 phase-correct PWM on D5/D6 and the driver's direction pins. The motors
// are off until the robot is held upright, beyond the tilt limit, and after
// any fault (a step that overran the period, a missing IMU, quadrature
// errors, a non-finite number). Telemetry frames go out at a lower rate in
// the logger's framing.
//
// Gains: those of the generated header boram_gains.h, unless EEPROM holds a
// record uploaded by `boram gains ... --upload` with the right layout, the
// same sample period and a good CRC (then those, from boot on).
//
// The shared C files (boram_kalman, boram_balance, boram_protocol, the frame
// layer boram_frame, and the board: boram_board.h) are symbolic links to the
// project's src/onboard/: edit them there.
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <string.h>

#include "boram_balance.h"
#include "boram_frame.h"
#include "boram_gains.h"
#include "boram_kalman.h"
#include "boram_protocol.h"

#if BORAM_GAINS_HEADER_VERSION != 5
#error "boram_gains.h has another layout: regenerate it with boram gains"
#endif

#ifndef BORAM_BAUD
#define BORAM_BAUD 250000UL
#endif
#include "boram_board.h"
#ifdef BORAM_IMU_MPU6050
#include "boram_mpu6050.h"
static uint8_t imu_status;  // bm_init's self-check
#endif

// The encoder's counts per wheel revolution come from the header
// (sensors.encoder_cpr), never from a default here.
#ifndef BORAM_ENCODER_CPR
#error "boram_gains.h has no BORAM_ENCODER_CPR: regenerate it with boram gains"
#endif
#if !defined(BORAM_ACCEL_V_PER_G) || !defined(BORAM_ACCEL_ZERO_V) || \
    !defined(BORAM_GYRO_V_PER_DEG_S) || !defined(BORAM_GYRO_NULL_V)
#error "boram_gains.h has no IMU constants (BORAM_ACCEL_*, BORAM_GYRO_*): regenerate it"
#endif
#if !defined(BORAM_MOTOR_LEFT_POLARITY) || !defined(BORAM_MOTOR_RIGHT_POLARITY)
#error "boram_gains.h has no motor polarities (BORAM_MOTOR_*_POLARITY): regenerate it"
#endif
#ifndef BORAM_TELEMETRY_DIVIDER
#define BORAM_TELEMETRY_DIVIDER 5  // one telemetry frame every 5 periods (10 Hz at 50 Hz)
#endif
// The scenario build (simavr): the paper's section 10 wheel-position step.
#ifndef BORAM_ARM_TIME_S
#define BORAM_ARM_TIME_S BB_ARM_TIME_S  // held upright this long before balancing
#endif
#ifndef BORAM_REFERENCE_STEP_M
#define BORAM_REFERENCE_STEP_M 0.0f
#endif
#ifndef BORAM_REFERENCE_STEP_S
#define BORAM_REFERENCE_STEP_S 1.0f
#endif

// In flash (PROGMEM), as the drive's laws below: static RAM is 768 bytes.
static const char kFirmwareName[] PROGMEM = "boram-balance 1";

// ---- Timer1: the control period ---------------------------------------------
#define PERIOD_CYCLES ((F_CPU / 1000000UL) * BORAM_TS_US)
#if PERIOD_CYCLES <= 65536UL
#define T1_PRESCALE 1
#define T1_CS (1 << CS10)
#elif PERIOD_CYCLES <= 8UL * 65536UL
#define T1_PRESCALE 8
#define T1_CS (1 << CS11)
#elif PERIOD_CYCLES <= 64UL * 65536UL
#define T1_PRESCALE 64
#define T1_CS ((1 << CS11) | (1 << CS10))
#else
#error "BORAM_TS_US too long for Timer1"
#endif
#define T1_TOP (PERIOD_CYCLES / T1_PRESCALE - 1)

// The UART rings, the encoders and the motors: boram_board.h (shared with the
// logging firmware).

#ifndef BORAM_IMU_MPU6050
// ---- ADC: A0..A3 converted in turn by the ADC interrupt -----------------------
// adc_value[i] holds input ADC_MUX(i) (boram_wiring.h's channels); in both
// wirings they are A0..A3, which costs no table.
#if BORAM_ADC_REFERENCE == 0 && BORAM_ADC_ACCEL_X == 1 && BORAM_ADC_ACCEL_Y == 2 && \
    BORAM_ADC_GYRO == 3
#define ADC_MUX(i) (i)
#else
static const uint8_t kAdcMux[4] = {BORAM_ADC_REFERENCE, BORAM_ADC_ACCEL_X, BORAM_ADC_ACCEL_Y,
                                   BORAM_ADC_GYRO};
#define ADC_MUX(i) kAdcMux[i]
#endif
static volatile uint16_t adc_value[4];
static volatile uint8_t adc_channel;

ISR(ADC_vect) {
  adc_value[adc_channel] = ADC;
  adc_channel = (uint8_t)((adc_channel + 1) & 3);
  ADMUX = (uint8_t)((1 << REFS0) | ADC_MUX(adc_channel));  // AVcc reference
  ADCSRA |= (uint8_t)(1 << ADSC);
}

static void adc_init(void) {
  adc_channel = 0;
  ADMUX = (uint8_t)((1 << REFS0) | ADC_MUX(0));
  ADCSRA = (uint8_t)((1 << ADEN) | (1 << ADIE) | (1 << ADSC) | 7);  // 125 kHz ADC clock
}
#endif

// ---- Motors: the board's, with the PWM started on the first duty -----------
static uint8_t pwm_on;

static void motors_coast(void) {
  motors_off();
  pwm_on = 0;
}

// Signed duties -255..255; zero brakes (v = 0 across the motor).
static void drive_both(int16_t left, int16_t right) {
  if (!pwm_on) {
    // 31.37 kHz (prescaler 1) or 3.92 kHz (8): the frequency the motor was identified at.
    pwm_start(BORAM_PWM_HZ > 10000L ? 0 : 1);
    pwm_on = 1;
  }
  set_duty(left, right);
}

// The drive's inverse from the header (docs/drive-model.md): each motor's duty
// for the controller's voltage, with the dead band and gain per direction.
static const struct bb_drive_inverse drive_left PROGMEM = {
    {BORAM_DRIVE_LEFT_FORWARD_OFFSET_DUTY, BORAM_DRIVE_LEFT_BACKWARD_OFFSET_DUTY},
    {BORAM_DRIVE_LEFT_FORWARD_DUTY_PER_V, BORAM_DRIVE_LEFT_BACKWARD_DUTY_PER_V},
    BORAM_DRIVE_THRESHOLD_V,
    BORAM_MOTOR_LEFT_POLARITY};
static const struct bb_drive_inverse drive_right PROGMEM = {
    {BORAM_DRIVE_RIGHT_FORWARD_OFFSET_DUTY, BORAM_DRIVE_RIGHT_BACKWARD_OFFSET_DUTY},
    {BORAM_DRIVE_RIGHT_FORWARD_DUTY_PER_V, BORAM_DRIVE_RIGHT_BACKWARD_DUTY_PER_V},
    BORAM_DRIVE_THRESHOLD_V,
    BORAM_MOTOR_RIGHT_POLARITY};

// ---- Gains: EEPROM record or the header ---------------------------------------
static struct bb_gains gains;
static uint8_t gains_source;  // 0 the header, 1 EEPROM
static uint8_t eeprom_status;

static uint8_t hex_digit(char c) {
  if (c >= '0' && c <= '9') return (uint8_t)(c - '0');
  if (c >= 'a' && c <= 'f') return (uint8_t)(c - 'a' + 10);
  return 0;
}

static void header_gains(struct bb_gains* g) {
  const char* hash = BORAM_GAINS_INPUT_HASH;
  g->ts_us = BORAM_TS_US;
  g->hash32 = 0;
  for (uint8_t i = 0; i < 8; ++i) g->hash32 = (g->hash32 << 4) | hex_digit(hash[i]);
  g->k[0] = BORAM_K_X;
  g->k[1] = BORAM_K_THETA;
  g->k[2] = BORAM_K_X_DOT;
  g->k[3] = BORAM_K_THETA_DOT;
  g->nbar = BORAM_NBAR;
  g->k_integral = BORAM_K_X_INTEGRAL;
  g->k_u = BORAM_K_U_PREV;
  g->q_angle = BORAM_KALMAN_Q_ANGLE;
  g->q_gyro = BORAM_KALMAN_Q_GYRO;
  g->r_angle = BORAM_KALMAN_R_ANGLE;
}

static void load_gains(void) {
  uint8_t record[BB_RECORD_BYTES];
  eeprom_read_block(record, (const void*)0, sizeof record);
  eeprom_status = bb_record_unpack(record, BORAM_TS_US, &gains);
  if (eeprom_status == BB_RECORD_OK) {
    gains_source = 1;
  } else {
    header_gains(&gains);
    gains_source = 0;
  }
}

// Checks and stores uploaded gains; returns an enum bb_record_status.
static uint8_t store_gains(const struct bb_gains* g) {
  uint8_t record[BB_RECORD_BYTES], back[BB_RECORD_BYTES];
  if (g->ts_us != BORAM_TS_US) return BB_RECORD_STALE;
  if (!bb_gains_valid(g)) return BB_RECORD_INVALID;
  bb_record_pack(g, record);
  eeprom_update_block(record, (void*)0, sizeof record);
  eeprom_read_block(back, (const void*)0, sizeof back);
  struct bb_gains check;
  return bb_record_unpack(back, BORAM_TS_US, &check) == BB_RECORD_OK ? BB_RECORD_OK
                                                                     : BB_RECORD_CORRUPT;
}

// ---- The control period ---------------------------------------------------------
static volatile uint8_t tick_ready, overrun;
static volatile uint16_t tick_count;
static uint16_t snap_adc[4];
static int16_t snap_left, snap_right;

ISR(TIMER1_COMPA_vect) {
  if (tick_ready) overrun = 1;  // the previous step has not finished
  snap_left = enc_left;
  snap_right = enc_right;
#ifdef BORAM_IMU_MPU6050
  // The last complete burst (the MPU's X, Y, Z: docs/firmware.md), and the
  // next one started in the background for the next period.
  snap_adc[0] = 0;
  snap_adc[1] = (uint16_t)bm_latest[0];
  snap_adc[2] = (uint16_t)bm_latest[1];
  snap_adc[3] = (uint16_t)bm_latest[6];
  bm_kick();
#else
  for (uint8_t i = 0; i < 4; ++i) snap_adc[i] = adc_value[i];
#endif
  ++tick_count;
  tick_ready = 1;
}

static struct bb_controller ctl;
static struct bb_config cfg;
static int32_t count_left, count_right;  // unwrapped
static int16_t last_left, last_right;
static float x_ref_m;
static uint16_t step_cycles, step_cycles_max;

static void control_step(void) {
  uint16_t adc[4];
  int16_t left, right;
  uint16_t tick;
  cli();
  for (uint8_t i = 0; i < 4; ++i) adc[i] = snap_adc[i];
  left = snap_left;
  right = snap_right;
  tick = tick_count;
  uint8_t faults = overrun ? BB_FAULT_OVERRUN : 0;
  if (enc_errors > 8) faults |= BB_FAULT_ENCODER;
#ifdef BORAM_IMU_MPU6050
  if (bm_fault != BP_IMU_OK) faults |= BB_FAULT_IMU;
#endif
  sei();
  count_left += (int16_t)(left - last_left);
  count_right += (int16_t)(right - last_right);
  last_left = left;
  last_right = right;
  if (faults) bb_controller_fault(&ctl, faults);
#if defined(BORAM_SCENARIO)
  x_ref_m = (float)tick * BORAM_TS_S >= BORAM_REFERENCE_STEP_S ? BORAM_REFERENCE_STEP_M : 0.0f;
#else
  (void)tick;
#endif
  float v = bb_controller_step(&ctl, &gains, &cfg, adc, count_left, count_right, x_ref_m);
  if (ctl.mode == BB_MODE_BALANCING) {
    struct bb_drive_inverse left_law, right_law;
    memcpy_P(&left_law, &drive_left, sizeof left_law);
    memcpy_P(&right_law, &drive_right, sizeof right_law);
    drive_both(bb_drive_duty(&left_law, v, 255), bb_drive_duty(&right_law, v, 255));
  } else {
    motors_coast();
  }
}

// ---- Frames ---------------------------------------------------------------------
static uint8_t tx_seq;
static uint8_t wire[BP_MAX_WIRE > BB_MAX_WIRE ? BP_MAX_WIRE : BB_MAX_WIRE];
// One message of each kind, used in turn for what comes in and what goes out
// (RAM is 1 KB): a reply is built only after the request has been used.
static struct bp_message msg;
static union bb_body body;

static void send_reply_wire(uint8_t n) {
  while (tx_free() < n) {
  }
  tx_write(wire, n);
  ++tx_seq;
}

static void send_telemetry(void) {
  struct bb_telemetry* t = &body.telemetry;
  t->tick = tick_count;
  t->mode = ctl.mode;
  t->faults = ctl.faults;
  t->gains_source = gains_source;
  t->x_m = ctl.state[0];
  t->theta_rad = ctl.state[1];
  t->x_dot_m_s = ctl.state[2];
  t->theta_dot_rad_s = ctl.state[3];
  t->v_V = ctl.v;
  t->gyro_bias_rad_s = ctl.kf.bias_rad_s;
  t->step_cycles = step_cycles;
  t->step_cycles_max = step_cycles_max;
  uint8_t n = (uint8_t)bb_encode(BB_TELEMETRY, tx_seq, &body, wire);
  if (tx_free() >= n) {  // telemetry never blocks the loop: a full buffer drops it
    tx_write(wire, n);
    ++tx_seq;
  }
}

static uint8_t frame[BB_MAX_WIRE > BP_MAX_WIRE ? BB_MAX_WIRE : BP_MAX_WIRE];
static struct bf_splitter split;  // zero: no frame begun

static void handle_frame(uint8_t frame_len) {
  uint8_t type, seq;
  if (bp_decode(frame, frame_len, &msg)) {
    if (msg.type == BP_HELLO_REQUEST) {
      memset(&msg, 0, sizeof msg);  // the names go out NUL padded
      msg.type = BP_HELLO;
      msg.seq = tx_seq;
      msg.u.hello.protocol_version = BP_PROTOCOL_VERSION;
      msg.u.hello.f_cpu_hz = F_CPU;
      uint8_t i;
      for (i = 0; i < BP_NAME_LEN && pgm_read_byte(&kFirmwareName[i]); ++i) {
        msg.u.hello.name[i] = (char)pgm_read_byte(&kFirmwareName[i]);
      }
      msg.u.hello.name[i] = 0;
      const char* mcu = BORAM_MCU;  // boram_board.h: the MCU of this build
      for (i = 0; mcu[i] != 0 && i < BP_MCU_LEN; ++i) msg.u.hello.mcu[i] = mcu[i];
      msg.u.hello.mcu[i] = 0;
#ifdef BORAM_IMU_MPU6050
      bm_hello(&msg.u.hello, imu_status);
#endif
      send_reply_wire((uint8_t)bp_encode(&msg, wire));
    }
    return;
  }
  if (!bb_decode(frame, frame_len, &type, &seq, &body)) return;
  if (type == BB_GAINS) {
    motors_coast();  // EEPROM writes take milliseconds: do not balance through them
    bb_controller_fault(&ctl, 0);
    const uint8_t status = store_gains(&body.gains);
    body.ack_status = status;
    send_reply_wire((uint8_t)bb_encode(BB_GAINS_ACK, tx_seq, &body, wire));
  } else if (type == BB_REFERENCE) {
    if (body.x_ref_m > -10.0f && body.x_ref_m < 10.0f) x_ref_m = body.x_ref_m;
  }
}

static void read_host(void) {
  while (rx_tail != rx_head) {
    uint8_t b = rx_buf[rx_tail];
    rx_tail = (uint8_t)((rx_tail + 1) & (BOARD_RX_SIZE - 1));
    const int n = bf_splitter_feed(&split, frame, (uint8_t)sizeof frame, b);
    if (n > 0) handle_frame((uint8_t)n);
  }
}

void setup() {
  cli();
  TIMSK0 = 0;  // the core's millis() interrupt: Timer0 is the motors' PWM
  motor_pins_init();
  motors_coast();
  encoders_init();
  uart_init();
#ifdef BORAM_IMU_MPU6050
  sei();  // the set-up's transfers run on the TWI interrupt
  imu_status = bm_init();
  if (imu_status == BP_IMU_OK) {
    bm_first_burst();  // one reading before the first period
  }
  cli();
#else
  adc_init();
#endif
  load_gains();
  cfg.dt_s = BORAM_TS_S;
  cfg.rad_per_count = 2.0f * BK_PI / (float)BORAM_ENCODER_CPR;
  cfg.wheel_radius_m = BORAM_WHEEL_RADIUS_M;
  cfg.supply_V = BORAM_SUPPLY_V;
  cfg.arm_time_s = BORAM_ARM_TIME_S;
#ifdef BORAM_IMU_MPU6050
  // The scales this build sets the sensor to (boram_mpu6050.h), not the
  // header's analog V/g: they are the firmware's own register values.
  bk_imu_init_mpu6050(&cfg.imu, (float)bk_mpu6050_accel_lsb_per_g(BM_ACCEL_AFS_SEL),
                      (float)bk_mpu6050_gyro_lsb_per_deg_s(BM_GYRO_FS_SEL));
  cfg.imu_mpu6050 = 1;
#else
  bk_imu_init(&cfg.imu, BORAM_ACCEL_V_PER_G, BORAM_ACCEL_ZERO_V, BORAM_GYRO_V_PER_DEG_S,
              BORAM_GYRO_NULL_V);
#endif
  bb_controller_init(&ctl, &gains);
#ifdef BORAM_IMU_MPU6050
  // No sensor, no balancing: the fault latches before the first period
  // (the telemetry's faults say BB_FAULT_IMU, HELLO's imu_status why).
  if (imu_status != BP_IMU_OK) bb_controller_fault(&ctl, BB_FAULT_IMU);
#endif
  // Timer1 CTC (WGM 4) at the header's period.
  TCCR1A = 0;
  TCCR1B = 0;
  TCNT1 = 0;
  OCR1A = (uint16_t)T1_TOP;
  TIFR1 = (uint8_t)(1 << OCF1A);
  TIMSK1 = (uint8_t)(1 << OCIE1A);
  TCCR1B = (uint8_t)((1 << WGM12) | T1_CS);
  set_sleep_mode(SLEEP_MODE_IDLE);
  sei();
}

void loop() {
  read_host();
  if (tick_ready) {
    uint16_t start = TCNT1;
    BOARD_DEBUG_HIGH();
    control_step();
    BOARD_DEBUG_LOW();
    uint16_t end = TCNT1;
    uint32_t cycles = (uint32_t)(uint16_t)(end - start) * T1_PRESCALE;
    step_cycles = (uint16_t)(cycles > 65535UL ? 65535UL : cycles);
    if (step_cycles > step_cycles_max) step_cycles_max = step_cycles;
    cli();
    tick_ready = 0;
    sei();
    if (tick_count % BORAM_TELEMETRY_DIVIDER == 0) send_telemetry();
  }
  cli();
  if (!tick_ready && rx_tail == rx_head) {
    sleep_enable();
    sei();
    sleep_cpu();
    sleep_disable();
  }
  sei();
}
