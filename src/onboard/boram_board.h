/* The BoRam board as both firmwares drive it (firmware_logger.ino and
 * firmware_balance.ino include this once each; AVR only): the UART's
 * interrupt-driven rings, x4 quadrature decoding of both encoders, and the
 * two motors through Timer0 phase-correct PWM and the driver of the wiring
 * chosen at build time. Every pin is in boram_wiring.h: the paper's Tables 6
 * and 7 with an L293D (the default), or an Uno with a TB6612FNG
 * (-DBORAM_WIRING_TB6612).
 *
 * Timer0 in phase-correct PWM breaks millis()/delay(): neither firmware
 * uses them. The including sketch defines BORAM_BAUD and, before including,
 * may set BOARD_TX_SIZE / BOARD_RX_SIZE (powers of two). */
#ifndef BORAM_BOARD_H
#define BORAM_BOARD_H

#include <avr/interrupt.h>
#include <avr/io.h>
#include <stdint.h>

#include "boram_wiring.h"

/* The wiring's name, in a section of its own that is not loaded into flash:
 * boram-simrig reads it from the ELF (src/simrig/elf_device.cpp) and refuses
 * to drive the pins of another wiring. */
__asm__(
    ".pushsection .boram.wiring,\"\",@progbits\n"
    ".asciz \"" BORAM_WIRING_NAME
    "\"\n"
    ".popsection\n");

/* The MCU the firmware is built for, by avr-gcc's -mmcu name (avr-libc
 * defines __AVR_<device>__): what both firmwares' HELLO reports
 * (docs/protocol.md) and boram-simrig and boram flash check ELFs against. */
#if defined(__AVR_ATmega168__)
#define BORAM_MCU "atmega168"
#elif defined(__AVR_ATmega328P__)
#define BORAM_MCU "atmega328p"
#else
#define BORAM_MCU "avr" /* another AVR: the host shows it, and checks nothing */
#endif

/* One output pin of boram_wiring.h, by its name without _PORT/_BIT: sbi/cbi
 * on the port (single instructions, so an interrupt cannot tear them). */
#define BOARD_BIT(pin) (uint8_t)(1u << pin##_BIT)
#define BOARD_HIGH(pin) (BORAM_PORT(pin##_PORT) |= BOARD_BIT(pin))
#define BOARD_LOW(pin) (BORAM_PORT(pin##_PORT) &= (uint8_t)~BOARD_BIT(pin))
#define BOARD_OUTPUT(pin) (BORAM_DDR(pin##_PORT) |= BOARD_BIT(pin))
#define BOARD_INPUT_PULLUP(pin) \
  (BORAM_DDR(pin##_PORT) &= (uint8_t)~BOARD_BIT(pin), BORAM_PORT(pin##_PORT) |= BOARD_BIT(pin))
#define BOARD_READ(pin) ((uint8_t)((BORAM_PIN(pin##_PORT) >> pin##_BIT) & 1u))
#define BOARD_SET(pin, level) ((level) ? BOARD_HIGH(pin) : BOARD_LOW(pin))
/* The debug pin (D13 in both wirings). */
#define BOARD_DEBUG_HIGH() BOARD_HIGH(BORAM_DEBUG)
#define BOARD_DEBUG_LOW() BOARD_LOW(BORAM_DEBUG)

#ifndef BOARD_TX_SIZE
#define BOARD_TX_SIZE 128
#endif
#ifndef BOARD_RX_SIZE
#define BOARD_RX_SIZE 64
#endif

/* ---- UART: interrupt-driven rings ---------------------------------------- */
static volatile uint8_t tx_buf[BOARD_TX_SIZE];
static volatile uint8_t tx_head, tx_tail;
static volatile uint8_t rx_buf[BOARD_RX_SIZE];
static volatile uint8_t rx_head, rx_tail;

static void uart_init(void) {
  /* Double speed: 16 MHz / (8 * (UBRR + 1)) is exact for 250k, 500k, 1M. */
  uint16_t ubrr = (uint16_t)((F_CPU + 4UL * BORAM_BAUD) / (8UL * BORAM_BAUD) - 1UL);
  UBRR0H = (uint8_t)(ubrr >> 8);
  UBRR0L = (uint8_t)ubrr;
  UCSR0A = (uint8_t)(1 << U2X0);
  UCSR0C = (uint8_t)((1 << UCSZ01) | (1 << UCSZ00)); /* 8N1 */
  UCSR0B = (uint8_t)((1 << RXEN0) | (1 << TXEN0) | (1 << RXCIE0));
}

static uint8_t tx_free(void) {
  return (uint8_t)(BOARD_TX_SIZE - 1 - (uint8_t)((tx_head - tx_tail) & (BOARD_TX_SIZE - 1)));
}

/* Queues a whole frame; the caller checked tx_free(). */
static void tx_write(const uint8_t* p, uint8_t n) {
  uint8_t head = tx_head;
  for (uint8_t i = 0; i < n; ++i) {
    tx_buf[head] = p[i];
    head = (uint8_t)((head + 1) & (BOARD_TX_SIZE - 1));
  }
  tx_head = head;
  UCSR0B |= (uint8_t)(1 << UDRIE0);
}

ISR(USART_UDRE_vect) {
  uint8_t tail = tx_tail;
  if (tail == tx_head) {
    UCSR0B &= (uint8_t) ~(1 << UDRIE0);
    return;
  }
  UDR0 = tx_buf[tail];
  tx_tail = (uint8_t)((tail + 1) & (BOARD_TX_SIZE - 1));
}

ISR(USART_RX_vect) {
  uint8_t b = UDR0;
  uint8_t next = (uint8_t)((rx_head + 1) & (BOARD_RX_SIZE - 1));
  if (next != rx_tail) {
    rx_buf[rx_head] = b;
    rx_head = next;
  }
}

/* ---- Encoders: x4 quadrature decoding --------------------------------------
 * Every edge of A (INT0/INT1) and of B (pin change on port B) counts one.
 * Channel state (A << 1) | B runs 0, 2, 3, 1 forwards (A leads B), which is
 * the direction positive duty turns the wheel. */
static volatile int16_t enc_left, enc_right;
static uint8_t enc_state_left, enc_state_right;
static volatile uint8_t enc_errors; /* both channels changed at once */

static int8_t quadrature_step(uint8_t from, uint8_t to) {
  static const int8_t kStep[16] = {0, -1, 1, 2, 1, 0, 2, -1, -1, 2, 0, 1, 2, 1, -1, 0};
  return kStep[(from << 2) | to];
}

static inline uint8_t left_channels(void) { /* 1A, 1B */
  return (uint8_t)((BOARD_READ(BORAM_ENC_LEFT_A) << 1) | BOARD_READ(BORAM_ENC_LEFT_B));
}
static inline uint8_t right_channels(void) { /* 2A, 2B */
  return (uint8_t)((BOARD_READ(BORAM_ENC_RIGHT_A) << 1) | BOARD_READ(BORAM_ENC_RIGHT_B));
}

static void update_left(void) {
  uint8_t now = left_channels();
  int8_t d = quadrature_step(enc_state_left, now);
  enc_state_left = now;
  if (d == 2) {
    ++enc_errors;
  } else {
    enc_left = (int16_t)(enc_left + d);
  }
}

static void update_right(void) {
  uint8_t now = right_channels();
  int8_t d = quadrature_step(enc_state_right, now);
  enc_state_right = now;
  if (d == 2) {
    ++enc_errors;
  } else {
    enc_right = (int16_t)(enc_right + d);
  }
}

ISR(INT1_vect) { update_left(); }
ISR(INT0_vect) { update_right(); }
ISR(PCINT0_vect) { /* a B channel changed */
  update_left();
  update_right();
}

/* Inputs with pull-ups, the present state taken, both edges of A and any
 * change of B interrupting. Call with interrupts off. */
/* The vectors above are INT1 (left A), INT0 (right A) and port B's pin
 * change (both B): boram_wiring.h must put the channels there. */
#if BORAM_ENC_LEFT_A_BIT != 3 || BORAM_ENC_RIGHT_A_BIT != 2
#error "boram_wiring.h: the encoders' A channels must be on INT1 (PD3, left) and INT0 (PD2, right)"
#endif
#define BOARD_PORT_IS_B_B 1
#define BOARD_IS_PORT_B(letter) BORAM_WIRING_CAT(BOARD_PORT_IS_B_, letter)
#if !BOARD_IS_PORT_B(BORAM_ENC_LEFT_B_PORT) || !BOARD_IS_PORT_B(BORAM_ENC_RIGHT_B_PORT)
#error "boram_wiring.h: the encoders' B channels must be on port B (PCINT0_vect)"
#endif

/* Inputs with pull-ups, the present state taken, both edges of A and any
 * change of B interrupting. Call with interrupts off. */
static void encoders_init(void) {
  BOARD_INPUT_PULLUP(BORAM_ENC_LEFT_A);
  BOARD_INPUT_PULLUP(BORAM_ENC_LEFT_B);
  BOARD_INPUT_PULLUP(BORAM_ENC_RIGHT_A);
  BOARD_INPUT_PULLUP(BORAM_ENC_RIGHT_B);
  enc_state_left = left_channels();
  enc_state_right = right_channels();
  EICRA = (uint8_t)((1 << ISC10) | (1 << ISC00)); /* any edge on INT0, INT1 */
  EIFR = (uint8_t)((1 << INTF0) | (1 << INTF1));
  EIMSK = (uint8_t)((1 << INT0) | (1 << INT1));
  /* PCINT0..7 are PB0..PB7. */
  PCMSK0 = (uint8_t)(BOARD_BIT(BORAM_ENC_LEFT_B) | BOARD_BIT(BORAM_ENC_RIGHT_B));
  PCIFR = (uint8_t)(1 << PCIF0);
  PCICR = (uint8_t)(1 << PCIE0);
}

/* ---- Motors: Timer0 phase-correct PWM and the driver's input pins --------- */
/* Every driver input low: PWM (enable) and direction pins of both motors. */
static void driver_inputs_low(void) {
  BOARD_LOW(BORAM_LEFT_PWM);
  BOARD_LOW(BORAM_RIGHT_PWM);
  BOARD_LOW(BORAM_LEFT_IN1);
  BOARD_LOW(BORAM_LEFT_IN2);
  BOARD_LOW(BORAM_RIGHT_IN1);
  BOARD_LOW(BORAM_RIGHT_IN2);
}

static void motor_pins_init(void) {
  driver_inputs_low();
  BOARD_LOW(BORAM_DEBUG);
  BOARD_OUTPUT(BORAM_LEFT_PWM);
  BOARD_OUTPUT(BORAM_RIGHT_PWM);
  BOARD_OUTPUT(BORAM_LEFT_IN1);
  BOARD_OUTPUT(BORAM_LEFT_IN2);
  BOARD_OUTPUT(BORAM_RIGHT_IN1);
  BOARD_OUTPUT(BORAM_RIGHT_IN2);
  BOARD_OUTPUT(BORAM_DEBUG);
#ifdef BORAM_DRIVER_TB6612
  BOARD_LOW(BORAM_STBY); /* standby until the first duty */
  BOARD_OUTPUT(BORAM_STBY);
#endif
}

/* Prescaler 1 (31.37 kHz) or, with `slow`, 8 (3.92 kHz). */
static void pwm_start(uint8_t slow) {
  OCR0A = 0;
  OCR0B = 0;
  TCNT0 = 0;
  /* COM0A1/COM0B1: non-inverting; WGM 1: phase correct, TOP 0xff. */
  TCCR0A = (uint8_t)((1 << COM0A1) | (1 << COM0B1) | (1 << WGM00));
  TCCR0B = (uint8_t)(slow ? (1 << CS01) : (1 << CS00));
}

/* Disconnects the PWM and drives every driver input low. The L293D's outputs
 * go to high impedance (enables low); the TB6612's STBY low turns all its
 * outputs off. Either way the motors coast: current flows only through the
 * clamp (L293D) or body (TB6612) diodes once the back-emf exceeds the supply. */
static void motors_off(void) {
  TCCR0A = 0;
  OCR0A = 0;
  OCR0B = 0;
  driver_inputs_low();
#ifdef BORAM_DRIVER_TB6612
  BOARD_LOW(BORAM_STBY);
#endif
}

/* Signed duty -255..255 on the left motor (PWM on OC0B) and the right (OC0A),
 * the PWM running; IN1 high drives forwards, IN2 high backwards. Zero brakes,
 * the motor short-circuited (v = 0):
 * - L293D: enable on, both inputs low, both outputs sinking. The PWM's
 *   off-time turns both outputs off (fast decay through the clamp diodes).
 * - TB6612: both inputs high (short brake), STBY high. The PWM's off-time is
 *   a short brake too (slow decay through the low-side MOSFETs); both inputs
 *   low would be its stop (outputs off, coast), which set_duty never uses. */
static void set_duty(int16_t left, int16_t right) {
#ifdef BORAM_DRIVER_TB6612
  const uint8_t brake = 1;
#else
  const uint8_t brake = 0;
#endif
  BOARD_SET(BORAM_LEFT_IN1, left > 0 || (left == 0 && brake));
  BOARD_SET(BORAM_LEFT_IN2, left < 0 || (left == 0 && brake));
  BOARD_SET(BORAM_RIGHT_IN1, right > 0 || (right == 0 && brake));
  BOARD_SET(BORAM_RIGHT_IN2, right < 0 || (right == 0 && brake));
  OCR0B = (uint8_t)(left == 0 ? 255 : (left < 0 ? -left : left));
  OCR0A = (uint8_t)(right == 0 ? 255 : (right < 0 ? -right : right));
#ifdef BORAM_DRIVER_TB6612
  BOARD_HIGH(BORAM_STBY);
#endif
}

#endif /* BORAM_BOARD_H */
