/* The BoRam board as both firmwares drive it (firmware_logger.ino and
 * firmware_balance.ino include this once each; AVR only): the wiring of the
 * paper's Tables 6 and 7, the UART's interrupt-driven rings, x4 quadrature
 * decoding of both encoders, and the two motors through Timer0
 * phase-correct PWM and the L293D.
 *
 *   D2  INT0  ENCODER_2A (right)     D10 PB2  ENCODER_2B (PCINT2)
 *   D3  INT1  ENCODER_1A (left)      D11 PB3  ENCODER_1B (PCINT3)
 *   D5  OC0B  L293D 1,2EN (motor 1 = left PWM)    D4 PD4 1A   D9 PB1 2A
 *   D6  OC0A  L293D 3,4EN (motor 2 = right PWM)   D7 PD7 3A   D8 PB0 4A
 *   D13 debug output
 *
 * Timer0 in phase-correct PWM breaks millis()/delay(): neither firmware
 * uses them. The including sketch defines BORAM_BAUD and, before including,
 * may set BOARD_TX_SIZE / BOARD_RX_SIZE (powers of two). */
#ifndef BORAM_BOARD_H
#define BORAM_BOARD_H

#include <avr/interrupt.h>
#include <avr/io.h>
#include <stdint.h>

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
 * Every edge of A (INT0/INT1) and of B (pin change on PB2/PB3) counts one.
 * Channel state (A << 1) | B runs 0, 2, 3, 1 forwards (A leads B), which is
 * the direction positive duty turns the wheel. */
static volatile int16_t enc_left, enc_right;
static uint8_t enc_state_left, enc_state_right;
static volatile uint8_t enc_errors; /* both channels changed at once */

static int8_t quadrature_step(uint8_t from, uint8_t to) {
  static const int8_t kStep[16] = {0, -1, 1, 2, 1, 0, 2, -1, -1, 2, 0, 1, 2, 1, -1, 0};
  return kStep[(from << 2) | to];
}

static inline uint8_t left_channels(void) { /* 1A on D3 (PD3), 1B on D11 (PB3) */
  return (uint8_t)((((PIND >> 3) & 1) << 1) | ((PINB >> 3) & 1));
}
static inline uint8_t right_channels(void) { /* 2A on D2 (PD2), 2B on D10 (PB2) */
  return (uint8_t)((((PIND >> 2) & 1) << 1) | ((PINB >> 2) & 1));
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
ISR(PCINT0_vect) { /* a B channel changed (PB2 or PB3) */
  update_left();
  update_right();
}

/* Inputs with pull-ups, the present state taken, both edges of A and any
 * change of B interrupting. Call with interrupts off. */
static void encoders_init(void) {
  DDRD &= (uint8_t) ~((1 << 2) | (1 << 3));
  DDRB &= (uint8_t) ~((1 << 2) | (1 << 3));
  PORTD |= (uint8_t)((1 << 2) | (1 << 3));
  PORTB |= (uint8_t)((1 << 2) | (1 << 3));
  enc_state_left = left_channels();
  enc_state_right = right_channels();
  EICRA = (uint8_t)((1 << ISC10) | (1 << ISC00)); /* any edge on INT0, INT1 */
  EIFR = (uint8_t)((1 << INTF0) | (1 << INTF1));
  EIMSK = (uint8_t)((1 << INT0) | (1 << INT1));
  PCMSK0 = (uint8_t)((1 << PCINT2) | (1 << PCINT3));
  PCIFR = (uint8_t)(1 << PCIF0);
  PCICR = (uint8_t)(1 << PCIE0);
}

/* ---- Motors: Timer0 phase-correct PWM and the L293D direction pins --------- */
static void motor_pins_init(void) {
  DDRD |= (uint8_t)((1 << 4) | (1 << 5) | (1 << 6) | (1 << 7)); /* D4 D5 D6 D7 */
  DDRB |= (uint8_t)((1 << 0) | (1 << 1) | (1 << 5));            /* D8 D9 D13 */
  PORTD &= (uint8_t) ~((1 << 4) | (1 << 5) | (1 << 6) | (1 << 7));
  PORTB &= (uint8_t) ~((1 << 0) | (1 << 1) | (1 << 5));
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

/* Disconnects the PWM and drives every driver input low: the L293D outputs go
 * to high impedance and the motors coast. */
static void motors_off(void) {
  TCCR0A = 0;
  OCR0A = 0;
  OCR0B = 0;
  PORTD &= (uint8_t) ~((1 << 4) | (1 << 5) | (1 << 6) | (1 << 7));
  PORTB &= (uint8_t) ~((1 << 0) | (1 << 1));
}

/* Signed duty -255..255 on motor 1 (left: EN D5/OC0B, 1A D4, 2A D9) and
 * motor 2 (right: EN D6/OC0A, 3A D7, 4A D8), the PWM running. Zero brakes:
 * enable on, both inputs low, the motor short-circuited through the L293D
 * (v = 0). */
static void set_duty(int16_t left, int16_t right) {
  uint8_t d = PORTD, b = PORTB;
  d &= (uint8_t) ~((1 << 4) | (1 << 7));
  b &= (uint8_t) ~((1 << 0) | (1 << 1));
  if (left > 0) d |= (uint8_t)(1 << 4);
  if (left < 0) b |= (uint8_t)(1 << 1);
  if (right > 0) d |= (uint8_t)(1 << 7);
  if (right < 0) b |= (uint8_t)(1 << 0);
  OCR0B = (uint8_t)(left == 0 ? 255 : (left < 0 ? -left : left));
  OCR0A = (uint8_t)(right == 0 ? 255 : (right < 0 ? -right : right));
  PORTD = d;
  PORTB = b;
}

#endif /* BORAM_BOARD_H */
