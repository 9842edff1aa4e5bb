// boram logging firmware: samples the BoRam robot at a fixed rate set by the
// host and streams checked binary frames (docs/protocol.md, docs/firmware.md).
// Besides the open-loop experiments (duty schedules, motors off) it runs the
// position servo (BP_EXP_SERVO, docs/servo.md): each motor's loop, the
// difference equation of a BP_SERVO on its own encoder, computed in the
// sampling interrupt by boram_servo.c.
//
// Board: Arduino Diecimila (ATmega168, 16 MHz) or Uno (ATmega328P). Every pin
// is in boram_wiring.h; by default the BoRam paper's Tables 6 and 7 (below),
// with -DBORAM_WIRING_TB6612 an Uno with a TB6612FNG (docs/firmware.md):
//   D2  INT0  ENCODER_2A (right)     D10 PB2  ENCODER_2B (PCINT2)
//   D3  INT1  ENCODER_1A (left)      D11 PB3  ENCODER_1B (PCINT3)
//   D5  OC0B  L293D 1,2EN (motor 1 = left PWM)    D4 PD4 1A   D9 PB1 2A
//   D6  OC0A  L293D 3,4EN (motor 2 = right PWM)   D7 PD7 3A   D8 PB0 4A
//   A0 2.5 V reference, A1 accel x, A2 accel y, A3 gyro, A5 the back-emf
//   divider of a drop-weight run (docs/drop-weight.md); D13 debug (high
//   while the sampling interrupt runs: a scope, or simavr, measures it).
//   Built with -DBORAM_IMU_MPU6050: an MPU-6050 on the TWI instead of the
//   analog IMU, SDA A4, SCL A5 (so no back-emf channel), boram_mpu6050.h.
//
// Timer0: phase-correct PWM (WGM 1) on OC0A/OC0B, prescaler 1 (31.37 kHz) or
// 8 (3.92 kHz). This breaks millis()/delay(), so nothing here uses them: the
// sample tick comes from Timer1 in CTC mode (WGM 4), whose OC1A/OC1B pins
// (D9, D10) stay plain I/O. The UART is driven directly (not Serial) so that
// the transmit buffer can be checked for room before a frame is queued: a
// sample that does not fit is counted and reported, never dropped silently.
//
// The protocol code (boram_protocol.c/.h and its frame layer
// boram_frame.c/.h), the servo loop (boram_servo.c/.h) and the board
// (boram_board.h) are symbolic links to the project's
// src/onboard/: edit them there.
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

#include "boram_protocol.h"
#include "boram_servo.h"

#ifndef BORAM_BAUD
#define BORAM_BAUD 250000UL
#endif

#include "boram_board.h"
#ifdef BORAM_IMU_MPU6050
#include "boram_mpu6050.h"
#endif

static const char kFirmwareName[] = "boram-logger 1.0";

// The sample frame: the MPU-6050's 16-bit readings need BP_SAMPLE_MPU.
#ifdef BORAM_IMU_MPU6050
#define SAMPLE_TYPE BP_SAMPLE_MPU
#define SAMPLE_BODY_BYTES BP_SAMPLE_MPU_BODY_BYTES
#define SAMPLE_WIRE_BYTES BP_SAMPLE_MPU_WIRE_BYTES
#define pack_sample bp_pack_sample_mpu
#else
#define SAMPLE_TYPE BP_SAMPLE
#define SAMPLE_BODY_BYTES BP_SAMPLE_BODY_BYTES
#define SAMPLE_WIRE_BYTES BP_SAMPLE_WIRE_BYTES
#define pack_sample bp_pack_sample
#endif

// The UART rings, the encoders and the motors: boram_board.h (shared with the
// balancing firmware).

// ---- ADC: A1, A2, A3 (or A5) converted in turn by the ADC interrupt ---------
// (the channels of boram_wiring.h)
static volatile uint16_t adc_value[3];
static volatile uint8_t adc_channel;
// The third input: A3 (gyro), or A5 (the back-emf divider, BP_OPT_EMF_A5).
static volatile uint8_t adc_third_mux = BORAM_ADC_GYRO;

#ifndef BORAM_IMU_MPU6050  // the MPU build converts nothing
ISR(ADC_vect) {
  uint16_t v = ADC;
  adc_value[adc_channel] = v;
  adc_channel = (uint8_t)(adc_channel == 2 ? 0 : adc_channel + 1);
  const uint8_t mux = adc_channel == 2   ? adc_third_mux
                      : adc_channel == 0 ? (uint8_t)BORAM_ADC_ACCEL_X
                                         : (uint8_t)BORAM_ADC_ACCEL_Y;
  ADMUX = (uint8_t)((1 << REFS0) | mux);  // AVcc reference
  ADCSRA |= (uint8_t)(1 << ADSC);
}

static void adc_init(void) {
  adc_channel = 0;
  ADMUX = (uint8_t)((1 << REFS0) | BORAM_ADC_ACCEL_X);
  // Prescaler 128: 125 kHz ADC clock, 104 us a conversion.
  ADCSRA = (uint8_t)((1 << ADEN) | (1 << ADIE) | (1 << ADSC) | 7);
}
#endif

// ---- The run: state shared between the tick interrupt and the main loop -----
static struct bp_configure config;
static uint8_t configured;
static volatile uint8_t running;
static uint32_t watchdog_ticks;
static volatile uint32_t silent_ticks;

// Written by the tick interrupt, read by the main loop.
static volatile uint32_t tick_count;  // samples taken
static struct bp_sample pending;      // the newest sample
static volatile uint8_t pending_full;
static volatile uint32_t skipped_total;  // samples taken but never sent
static uint32_t skipped_reported;
static volatile uint8_t overrun_flag;
static volatile uint8_t finish_pending, finish_reason, error_pending, error_code;

// The flags every sample of the run carries (set by start_run): driver on,
// PWM frequency, the A5 option.
static uint8_t run_flags;

// Schedule (torque-speed, validation): the duty and flags for the interval
// now starting.
static uint32_t phase_left;
static uint8_t step_index, resting;
static int16_t duty_now;

// Validation segments (BP_SCHEDULE frames), and which have arrived since the
// last CONFIGURE (bit i: segment i).
static struct bp_segment segments[BP_MAX_SEGMENTS];
static uint16_t segments_received;

// The servo's controller (BP_SERVO), whether one arrived since the last
// CONFIGURE, and each motor's loop history (reset at START).
static struct bp_servo servo;
static uint8_t servo_received;
static struct bs_loop loop_left, loop_right;

static void count_skip(void) { ++skipped_total; }

#ifdef BORAM_IMU_MPU6050
// The self-check of setup(), and the samples between two bursts: a burst
// every bm_every samples, so the bus runs no faster than the sensor's
// registers update (BM_RATE_HZ) and no faster than 1 kHz (a burst takes
// ~0.4 ms, and bm_kick counts a burst still under way at the next kick as a
// stalled bus). 16 bits: with BM_SMPLRT_DIV overridden the sensor may run
// at 1000 / 256 Hz, and the logger samples at up to 10 kHz.
static uint8_t imu_status;
static uint16_t bm_every, bm_countdown;
#define BM_KICK_HZ (BM_RATE_HZ < 1000u ? BM_RATE_HZ : 1000u)
#endif

// Stops the run from interrupt context: motors off, a FINISHED (and an ERROR)
// queued for the main loop.
static void stop_run(uint8_t reason, uint8_t code) {
  running = 0;
  TIMSK1 = 0;
  motors_off();
  duty_now = 0;
  if (code != BP_ERR_NONE) {
    error_code = code;
    error_pending = 1;
  }
  finish_reason = reason;
  finish_pending = 1;
}

static void schedule_begin(void) {
  step_index = 0;
  resting = 0;
  duty_now = 0;
  phase_left = 0;
  if (config.experiment == BP_EXP_TORQUE_SPEED && config.n_duties > 0) {
    duty_now = config.duties[0];
    phase_left = config.step_ticks;
  } else if (config.experiment == BP_EXP_VALIDATION) {
    duty_now = segments[0].duty;
    phase_left = segments[0].ticks;
  } else if (config.experiment == BP_EXP_FREE && config.n_duties > 0) {
    duty_now = config.duties[0];
  }
}

// Validation: the next segment, with no rest between; after the last, braked
// at duty 0 (flagged resting) until duration_ticks. Returns 0 at the end.
static uint8_t validation_advance(void) {
  if (resting) return 1;
  if (--phase_left != 0) return 1;
  if (++step_index >= config.n_duties) {
    step_index = (uint8_t)(config.n_duties - 1);
    resting = 1;
    duty_now = 0;
    return config.duration_ticks != 0;
  }
  duty_now = segments[step_index].duty;
  phase_left = segments[step_index].ticks;
  return 1;
}

// Advances the schedule by one sample; returns 0 at its end.
static uint8_t schedule_advance(void) {
  if (config.experiment == BP_EXP_VALIDATION) return validation_advance();
  if (config.experiment != BP_EXP_TORQUE_SPEED) return 1;
  if (--phase_left != 0) return 1;
  if (!resting) {
    resting = 1;
    duty_now = 0;
    phase_left = config.rest_ticks;
    if (phase_left != 0) return 1;
  }
  resting = 0;
  if (++step_index >= config.n_duties) return 0;
  duty_now = config.duties[step_index];
  phase_left = config.step_ticks;
  return 1;
}

// The sample tick (Timer1 compare match A, CTC).
ISR(TIMER1_COMPA_vect) {
  BOARD_DEBUG_HIGH();
  if (running) {
    uint32_t t = tick_count;
    if (pending_full) count_skip();  // the previous sample never left
    // The counts latched once: the servo loop runs on the very values the
    // sample reports.
    const int16_t left = enc_left, right = enc_right;
    pending.tick = (uint16_t)t;
    pending.enc_left = left;
    pending.enc_right = right;
#ifdef BORAM_IMU_MPU6050
    // The last complete burst (docs/formats.md: the MPU's X, Y and Z axes);
    // the next one starts in the background.
    pending.accel_x = (uint16_t)bm_latest[0];
    pending.accel_y = (uint16_t)bm_latest[1];
    pending.gyro = (uint16_t)bm_latest[6];
    if (++bm_countdown >= bm_every) {
      bm_countdown = 0;
      bm_kick();
    }
#else
    pending.accel_x = adc_value[0];
    pending.accel_y = adc_value[1];
    pending.gyro = adc_value[2];
#endif
    // The rest with the other interrupts enabled: at 1 Mbaud the UART takes a
    // byte every 160 cycles, and a transmit interrupt kept waiting for this
    // routine (about 300 cycles, docs/benchmarks.md) would leave the line
    // idle; the servo's float arithmetic takes up to 0.3 ms (order 3,
    // docs/firmware.md); encoder edges are counted as they come. This vector
    // is masked so that it cannot nest; a tick falling due waits for the cli()
    // (Timer1 keeps its grid).
    TIMSK1 = 0;
    sei();
    int16_t duty_left = duty_now, duty_right = duty_now;
    if (config.experiment == BP_EXP_SERVO) {
      // Each motor on its own encoder's latched count.
      duty_left = bs_loop_step(&loop_left, &servo, left);
      duty_right = bs_loop_step(&loop_right, &servo, right);
    }
    pending.duty_left = duty_left;
    pending.duty_right = duty_right;
    const uint8_t flags =
        (uint8_t)(run_flags | (step_index << BP_FLAG_STEP_SHIFT) | (resting ? BP_FLAG_RESTING : 0));
    pending.flags = flags;
    pending_full = 1;
    // What runs from this sample to the next one.
    if (flags & BP_FLAG_DRIVER_ON) set_duty(duty_left, duty_right);
    tick_count = ++t;
    if (!schedule_advance() || (config.duration_ticks != 0 && t >= config.duration_ticks)) {
      stop_run(BP_FINISH_DONE, BP_ERR_NONE);
#ifdef BORAM_IMU_MPU6050
    } else if (bm_fault != BP_IMU_OK) {
      stop_run(BP_FINISH_ERROR, BP_ERR_IMU);  // the sensor stopped answering
#endif
    } else if (++silent_ticks > watchdog_ticks) {
      stop_run(BP_FINISH_ERROR, BP_ERR_HOST_SILENT);
    }
    cli();
    if (running) TIMSK1 = (uint8_t)(1 << OCIE1A);  // stop_run leaves it masked
  }
  BOARD_DEBUG_LOW();
}

// ---- Frames out -------------------------------------------------------------
static uint8_t tx_seq;
static uint8_t wire[BP_MAX_WIRE];
static struct bp_message out;

// Queues the frame when it fits with `reserve` bytes to spare.
static uint8_t send(uint8_t type, uint8_t reserve = 0) {
  out.type = type;
  out.seq = tx_seq;
  uint8_t n = (uint8_t)bp_encode(&out, wire);
  if (tx_free() < n + reserve) return 0;
  tx_write(wire, n);
  ++tx_seq;
  return 1;
}

// Blocks until the frame fits (for replies, which are rare and small).
static void send_reply(uint8_t type) {
  while (!send(type)) {
  }
}

static void send_error(uint8_t code, uint8_t detail) {
  out.u.error.code = code;
  out.u.error.detail = detail;
  send_reply(BP_ERROR);
}

static uint16_t free_ram(void) {
  extern int __heap_start, *__brkval;
  int top;
  return (uint16_t)((int)&top - (__brkval == 0 ? (int)&__heap_start : (int)__brkval));
}

// ---- Host frames ------------------------------------------------------------
static uint8_t configure(const struct bp_configure* c) {
  const uint16_t received = segments_received;
  const uint8_t servo_ready = servo_received;
  segments_received = 0;  // a schedule, or a servo, serves one CONFIGURE
  servo_received = 0;
  if (c->experiment > BP_EXP_SERVO || c->pwm > BP_PWM_3921_HZ || c->sample_rate_hz < 31 ||
      c->sample_rate_hz > 10000) {
    return 0;
  }
  // Options: the back-emf channel, for drop-weight runs only (and not with
  // the MPU-6050, whose SCL is A5).
#ifdef BORAM_IMU_MPU6050
  if (c->options & BP_OPT_EMF_A5) return 0;
#endif
  if ((c->options & (uint8_t)~BP_OPT_EMF_A5) != 0 ||
      ((c->options & BP_OPT_EMF_A5) && c->experiment != BP_EXP_DROP_WEIGHT)) {
    return 0;
  }
  if (c->experiment == BP_EXP_VALIDATION) {
    // Every segment of the schedule must have arrived (BP_SCHEDULE).
    if (c->n_duties == 0 || c->n_duties > BP_MAX_SEGMENTS) return 0;
    const uint16_t all = (uint16_t)(c->n_duties == 16 ? 0xffffu : (1u << c->n_duties) - 1u);
    if ((received & all) != all) return 0;
  } else if (c->experiment == BP_EXP_SERVO) {
    // The loop's float arithmetic runs in the tick interrupt (0.3 ms at
    // order 3, docs/firmware.md): at 1000 Hz the main loop keeps the rest.
    if (!servo_ready || c->n_duties != 0 || c->sample_rate_hz > 1000) return 0;
  } else {
    if (c->n_duties > BP_MAX_DUTIES) return 0;
    if (c->experiment == BP_EXP_TORQUE_SPEED && (c->n_duties == 0 || c->step_ticks == 0)) return 0;
    for (uint8_t i = 0; i < c->n_duties; ++i) {
      if (c->duties[i] > 255 || c->duties[i] < -255) return 0;
    }
  }
  config = *c;
  uint16_t wd = c->watchdog_ms == 0 ? 1000 : c->watchdog_ms;
  watchdog_ticks = ((uint32_t)wd * c->sample_rate_hz + 999UL) / 1000UL;
  configured = 1;
  return 1;
}

// Stores segments of a validation schedule; 0 when they are out of range.
static uint8_t schedule(const struct bp_schedule* s) {
  if (s->count == 0 || s->count > BP_SCHEDULE_CHUNK || s->first >= BP_MAX_SEGMENTS ||
      s->count > BP_MAX_SEGMENTS - s->first) {
    return 0;
  }
  for (uint8_t i = 0; i < s->count; ++i) {
    const struct bp_segment* g = &s->segments[i];
    if (g->duty > 255 || g->duty < -255 || g->ticks == 0) return 0;
  }
  // The configured run's segments change: it must be configured again.
  if (config.experiment == BP_EXP_VALIDATION) configured = 0;
  for (uint8_t i = 0; i < s->count; ++i) {
    segments[s->first + i] = s->segments[i];
    segments_received |= (uint16_t)(1u << (s->first + i));
  }
  return 1;
}

// Stores the servo's controller; 0 when bs_servo_valid refuses it (then no
// servo counts as received: a CONFIGURE must not run an older one).
static uint8_t store_servo(const struct bp_servo* s) {
  // The configured run's controller changes (or is refused): it must be
  // configured again.
  if (config.experiment == BP_EXP_SERVO) configured = 0;
  if (!bs_servo_valid(s)) {
    servo_received = 0;
    return 0;
  }
  servo = *s;
  servo_received = 1;
  return 1;
}

// Timer1 CTC at the configured rate; returns the exact period in cycles.
static uint32_t tick_period_cycles(uint8_t* prescale_bits, uint16_t* top) {
  uint32_t cycles = (F_CPU + config.sample_rate_hz / 2) / config.sample_rate_hz;
  if (cycles <= 65536UL) {
    *prescale_bits = (uint8_t)(1 << CS10);
    *top = (uint16_t)(cycles - 1);
    return cycles;
  }
  uint32_t ticks8 = (cycles + 4) / 8;
  *prescale_bits = (uint8_t)(1 << CS11);
  *top = (uint16_t)(ticks8 - 1);
  return ticks8 * 8;
}

static void start_run(void) {
  uint8_t prescale;
  uint16_t top;
  tick_period_cycles(&prescale, &top);
#ifdef BORAM_IMU_MPU6050
  // One burst before the first sample, so that it holds a reading (0.4 ms;
  // the TWI interrupt runs it).
  bm_every = (uint16_t)((config.sample_rate_hz + BM_KICK_HZ - 1) / BM_KICK_HZ);
  bm_countdown = 0;
  bm_first_burst();
#endif
  cli();
  enc_left = 0;
  enc_right = 0;
  tick_count = 0;
  pending_full = 0;
  skipped_total = 0;
  skipped_reported = 0;
  overrun_flag = 0;
  silent_ticks = 0;
  schedule_begin();
  motors_off();
  // The ADC's third input for this run (the conversion under way finishes on
  // the old one: the first samples may hold an A3 reading, within 312 us).
  adc_third_mux = (uint8_t)((config.options & BP_OPT_EMF_A5) ? BORAM_ADC_EMF : BORAM_ADC_GYRO);
  /* Drop-weight, IMU and swing runs never drive: the driver stays as
   * motors_off() left it, outputs off (L293D enables low, TB6612 STBY low).
   * That brakes least: current flows only through the clamp (L293D) or body
   * (TB6612) diodes, once the back-emf K w exceeds the supply plus two diode
   * drops (docs/drop-weight.md says when to unplug the motor leads). Zero
   * duty would brake (short). */
  run_flags = 0;
  if (config.experiment != BP_EXP_DROP_WEIGHT && config.experiment != BP_EXP_IMU &&
      config.experiment != BP_EXP_SWING) {
    run_flags |= BP_FLAG_DRIVER_ON;
  }
  if (config.pwm == BP_PWM_3921_HZ) run_flags |= BP_FLAG_PWM_3921;
  if (config.options & BP_OPT_EMF_A5) run_flags |= BP_FLAG_EMF_A5;  // gyro field: A5
  // The servo starts from rest: no past errors or outputs.
  bs_loop_reset(&loop_left);
  bs_loop_reset(&loop_right);
  if (config.experiment == BP_EXP_TORQUE_SPEED || config.experiment == BP_EXP_FREE ||
      config.experiment == BP_EXP_VALIDATION || config.experiment == BP_EXP_SERVO) {
    pwm_start(config.pwm == BP_PWM_3921_HZ);
  }
  TCCR1A = 0;
  TCCR1B = 0;
  TCNT1 = 0;
  OCR1A = top;
  TIFR1 = (uint8_t)(1 << OCF1A);
  TIMSK1 = (uint8_t)(1 << OCIE1A);
  TCCR1B = (uint8_t)((1 << WGM12) | prescale);  // CTC, TOP = OCR1A
  running = 1;
  sei();
}

static void handle(const struct bp_message* m) {
  cli();
  silent_ticks = 0;
  sei();
  switch (m->type) {
    case BP_HELLO_REQUEST: {
      out.u.hello.protocol_version = BP_PROTOCOL_VERSION;
      out.u.hello.f_cpu_hz = F_CPU;
      uint8_t i;
      for (i = 0; i < BP_NAME_LEN; ++i) out.u.hello.name[i] = kFirmwareName[i];
      out.u.hello.name[BP_NAME_LEN] = 0;
      const char* mcu = BORAM_MCU;
      for (i = 0; mcu[i] != 0 && i < BP_MCU_LEN; ++i) out.u.hello.mcu[i] = mcu[i];
      out.u.hello.mcu[i] = 0;
#ifdef BORAM_IMU_MPU6050
      // A sensor that failed its set-up is set up again, so that HELLO is
      // fresh (boram capture decides on it before it configures): a sensor
      // plugged in since power-up, and WHO_AM_I as it reads now.
      if (!running && imu_status != BP_IMU_OK) imu_status = bm_init();
      bm_hello(&out.u.hello, imu_status);
#else
      out.u.hello.imu = BP_IMU_ANALOG;
      out.u.hello.imu_status = BP_IMU_OK;
      out.u.hello.imu_who_am_i = 0;
      out.u.hello.imu_accel_afs_sel = 0;
      out.u.hello.imu_gyro_fs_sel = 0;
      out.u.hello.imu_rate_hz = 0;
#endif
      send_reply(BP_HELLO);
      break;
    }
    case BP_CONFIGURE:
#ifdef BORAM_IMU_MPU6050
      if (!running && (imu_status != BP_IMU_OK || bm_fault != BP_IMU_OK)) {
        // Set up again: a sensor plugged in since, or one that stopped
        // answering in the last run. No run without it.
        imu_status = bm_init();
        if (imu_status != BP_IMU_OK) {
          send_error(BP_ERR_IMU, imu_status);
          break;
        }
      }
#endif
      if (running) {
        send_error(BP_ERR_BUSY, 0);
      } else if (!configure(&m->u.configure)) {
        send_error(BP_ERR_BAD_CONFIG, 0);
      } else {
        uint8_t prescale;
        uint16_t top;
        out.u.configured.period_cycles = tick_period_cycles(&prescale, &top);
        out.u.configured.free_ram_bytes = free_ram();
        send_reply(BP_CONFIGURED);
      }
      break;
    case BP_SCHEDULE:
      if (running) {
        send_error(BP_ERR_BUSY, 0);
      } else if (!schedule(&m->u.schedule)) {
        send_error(BP_ERR_BAD_CONFIG, m->u.schedule.first);
      }
      break;
    case BP_SERVO:
      if (running) {
        send_error(BP_ERR_BUSY, 0);
      } else if (!store_servo(&m->u.servo)) {
        send_error(BP_ERR_BAD_CONFIG, 0);
      }
      break;
    case BP_START:
      if (!configured) {
        send_error(BP_ERR_NOT_CONFIGURED, 0);
      } else if (!running) {
        start_run();
      }
      break;
    case BP_STOP:
      cli();
      if (running) {
        stop_run(BP_FINISH_STOPPED, BP_ERR_NONE);
      } else {
        finish_reason = BP_FINISH_STOPPED;
        finish_pending = 1;
      }
      sei();
      break;
    case BP_PING:
      break;
    default:
      send_error(BP_ERR_UNKNOWN_TYPE, m->type);
      break;
  }
}

static struct bp_reader reader;
static struct bp_message in;

void setup() {
  cli();
  TIMSK0 = 0;  // the core's millis() overflow interrupt: Timer0 is ours
  TCCR1A = 0;
  TCCR1B = 0;
  TIMSK1 = 0;
  motor_pins_init();
  motors_off();
  encoders_init();
  uart_init();
#ifdef BORAM_IMU_MPU6050
  sei();  // bm_init polls the bus; the UART may run meanwhile
  imu_status = bm_init();
  cli();
#else
  adc_init();
#endif
  set_sleep_mode(SLEEP_MODE_IDLE);
  bp_reader_init(&reader);
  sei();
}

void loop() {
  // Host bytes.
  while (rx_tail != rx_head) {
    uint8_t b = rx_buf[rx_tail];
    rx_tail = (uint8_t)((rx_tail + 1) & (BOARD_RX_SIZE - 1));
    int r = bp_reader_feed(&reader, b, &in);
    if (r > 0) {
      handle(&in);
    } else if (r < 0) {
      cli();
      if (running) stop_run(BP_FINISH_ERROR, BP_ERR_BAD_FRAME);
      sei();
      if (!error_pending) send_error(BP_ERR_BAD_FRAME, 0);
    }
  }
  // Overrun report first, then the newest sample, then the end of the run.
  // During a run a report goes only with room for a sample after it (the
  // sample that carries the overrun flag), and no sample overtakes a report
  // that is due: on a full line the report alone, the smaller frame, would
  // always fit first and starve the samples.
  cli();
  uint32_t total = skipped_total;
  sei();
  uint8_t report_due = 0;
  if (total != skipped_reported) {
    out.u.overrun.total_skipped = total;
    if (send(BP_OVERRUN, running ? SAMPLE_WIRE_BYTES : 0)) {
      skipped_reported = total;
      overrun_flag = 1;
    } else {
      report_due = 1;
    }
  }
  if (pending_full) {
    // The sample's body packed straight from the interrupt's copy and framed
    // by the frame layer (not through bp_encode's struct and type switch):
    // the path every sample takes.
    struct bp_sample sample;
    uint8_t body[SAMPLE_BODY_BYTES];
    cli();
    sample = pending;  // a copy (packing takes longer than a UART byte)
    pending_full = 0;
    sei();
    pack_sample(&sample, body);
    if (!report_due && tx_free() >= SAMPLE_WIRE_BYTES) {
      if (overrun_flag) body[SAMPLE_BODY_BYTES - 1] |= BP_FLAG_OVERRUN;
      tx_write(wire, (uint8_t)bf_encode(SAMPLE_TYPE, tx_seq, body, sizeof body, wire));
      ++tx_seq;
      overrun_flag = 0;
    } else {
      cli();
      count_skip();
      sei();
    }
  }
  // The end of the run after its last sample: finish_pending (or
  // error_pending) is read first, because the interrupt that sets it sets
  // pending_full before; tested the other way round, a tick between the two
  // reads would let FINISHED overtake the last sample.
  if (error_pending && !pending_full) {
    error_pending = 0;
    send_error(error_code, 0);
  }
  if (finish_pending && !pending_full && skipped_reported == skipped_total) {
    out.u.finished.reason = finish_reason;
    cli();
    out.u.finished.ticks = tick_count;
    finish_pending = 0;
    sei();
    send_reply(BP_FINISHED);
  }
  // Idle until the next interrupt when there is nothing to do (sei() lets one
  // more instruction run, so no interrupt slips between the test and sleep).
  cli();
  if (!pending_full && !finish_pending && !error_pending && skipped_total == skipped_reported &&
      rx_tail == rx_head) {
    sleep_enable();
    sei();
    sleep_cpu();
    sleep_disable();
  }
  sei();
}
