/* Every pin of both firmwares and the motor driver they drive, in one place,
 * chosen at build time. Plain macros and no AVR header, so that the host
 * (boram-simrig, src/simrig/avr_rig.cpp) reads the very same tables.
 *
 * Two wirings, both with an ATmega168 or ATmega328P at 16 MHz and Timer0's
 * phase-correct PWM on OC0B (D5, left motor) and OC0A (D6, right motor):
 *
 * BORAM_WIRING_L293D (the default): the BoRam paper's Tables 6 and 7, an
 * L293D whose enables take the PWM (fast decay through its clamp diodes
 * while an enable is low).
 *   D2  PD2 INT0    encoder 2A (right)    D10 PB2 PCINT2 encoder 2B (right)
 *   D3  PD3 INT1    encoder 1A (left)     D11 PB3 PCINT3 encoder 1B (left)
 *   D5  PD5 OC0B    L293D 1,2EN (left)    D4  PD4 1A     D9 PB1 2A
 *   D6  PD6 OC0A    L293D 3,4EN (right)   D7  PD7 3A     D8 PB0 4A
 *   D13 PB5         debug (high while the sampling interrupt runs)
 *
 * BORAM_WIRING_TB6612 (-DBORAM_WIRING_TB6612): an Uno with a TB6612FNG
 * (motor A left, motor B right). The encoders stay on the external
 * interrupts and D10/D11, the PWM on D5/D6; the direction pins sit beside
 * their PWM pin, STBY on D12. D0/D1 (the serial port) and A4/A5 (the
 * MPU-6050's I2C) stay free of motor and encoder pins.
 *   D5  PD5 OC0B    PWMA                  D4  PD4 AIN1   D7 PD7 AIN2
 *   D6  PD6 OC0A    PWMB                  D8  PB0 BIN1   D9 PB1 BIN2
 *   D12 PB4         STBY (low: every output off)
 *   encoders and debug as the L293D wiring.
 *
 * The ADC inputs (both wirings): A0 the 2.5 V reference, A1/A2 the
 * accelerometer's x and y, A3 the gyro, A5 the back-emf divider of a
 * drop-weight run (docs/firmware.md, docs/drop-weight.md).
 *
 * Pins are given as a port letter and a bit; BORAM_PORT(P) etc. make the
 * register names. BORAM_WIRING_NAME goes into the ELF (boram_board.h's
 * .boram.wiring section), where boram-simrig reads it. */
#ifndef BORAM_WIRING_H
#define BORAM_WIRING_H

#define BORAM_WIRING_CAT_(a, b) a##b
#define BORAM_WIRING_CAT(a, b) BORAM_WIRING_CAT_(a, b)
#define BORAM_PORT(letter) BORAM_WIRING_CAT(PORT, letter)
#define BORAM_PIN(letter) BORAM_WIRING_CAT(PIN, letter)
#define BORAM_DDR(letter) BORAM_WIRING_CAT(DDR, letter)

/* ---- Shared by both wirings ---------------------------------------------- */
/* Encoder A channels on INT1 (left) and INT0 (right), B channels on port B's
 * pin-change interrupt (PCINT0_vect): boram_board.h's vectors assume it. */
#define BORAM_ENC_LEFT_A_PORT D
#define BORAM_ENC_LEFT_A_BIT 3
#define BORAM_ENC_LEFT_B_PORT B
#define BORAM_ENC_LEFT_B_BIT 3
#define BORAM_ENC_RIGHT_A_PORT D
#define BORAM_ENC_RIGHT_A_BIT 2
#define BORAM_ENC_RIGHT_B_PORT B
#define BORAM_ENC_RIGHT_B_BIT 2
/* OC0B drives the left motor's PWM input, OC0A the right's (Timer0). */
#define BORAM_LEFT_PWM_PORT D
#define BORAM_LEFT_PWM_BIT 5
#define BORAM_RIGHT_PWM_PORT D
#define BORAM_RIGHT_PWM_BIT 6
#define BORAM_DEBUG_PORT B
#define BORAM_DEBUG_BIT 5
/* ADC multiplexer channels. */
#define BORAM_ADC_REFERENCE 0
#define BORAM_ADC_ACCEL_X 1
#define BORAM_ADC_ACCEL_Y 2
#define BORAM_ADC_GYRO 3
#define BORAM_ADC_EMF 5

/* ---- The paper's L293D wiring --------------------------------------------- */
#define BORAM_L293D_NAME "l293d"
#define BORAM_L293D_LEFT_IN1_PORT D /* 1A */
#define BORAM_L293D_LEFT_IN1_BIT 4
#define BORAM_L293D_LEFT_IN2_PORT B /* 2A */
#define BORAM_L293D_LEFT_IN2_BIT 1
#define BORAM_L293D_RIGHT_IN1_PORT D /* 3A */
#define BORAM_L293D_RIGHT_IN1_BIT 7
#define BORAM_L293D_RIGHT_IN2_PORT B /* 4A */
#define BORAM_L293D_RIGHT_IN2_BIT 0

/* ---- The Uno's TB6612FNG wiring ------------------------------------------- */
#define BORAM_TB6612_NAME "tb6612"
#define BORAM_TB6612_LEFT_IN1_PORT D /* AIN1 */
#define BORAM_TB6612_LEFT_IN1_BIT 4
#define BORAM_TB6612_LEFT_IN2_PORT D /* AIN2 */
#define BORAM_TB6612_LEFT_IN2_BIT 7
#define BORAM_TB6612_RIGHT_IN1_PORT B /* BIN1 */
#define BORAM_TB6612_RIGHT_IN1_BIT 0
#define BORAM_TB6612_RIGHT_IN2_PORT B /* BIN2 */
#define BORAM_TB6612_RIGHT_IN2_BIT 1
#define BORAM_TB6612_STBY_PORT B
#define BORAM_TB6612_STBY_BIT 4

/* ---- The one this build uses ---------------------------------------------- */
#if defined(BORAM_WIRING_TB6612)
#define BORAM_DRIVER_TB6612 1
#define BORAM_WIRING_NAME BORAM_TB6612_NAME
#define BORAM_LEFT_IN1_PORT BORAM_TB6612_LEFT_IN1_PORT
#define BORAM_LEFT_IN1_BIT BORAM_TB6612_LEFT_IN1_BIT
#define BORAM_LEFT_IN2_PORT BORAM_TB6612_LEFT_IN2_PORT
#define BORAM_LEFT_IN2_BIT BORAM_TB6612_LEFT_IN2_BIT
#define BORAM_RIGHT_IN1_PORT BORAM_TB6612_RIGHT_IN1_PORT
#define BORAM_RIGHT_IN1_BIT BORAM_TB6612_RIGHT_IN1_BIT
#define BORAM_RIGHT_IN2_PORT BORAM_TB6612_RIGHT_IN2_PORT
#define BORAM_RIGHT_IN2_BIT BORAM_TB6612_RIGHT_IN2_BIT
#define BORAM_STBY_PORT BORAM_TB6612_STBY_PORT
#define BORAM_STBY_BIT BORAM_TB6612_STBY_BIT
#else
#define BORAM_DRIVER_L293D 1
#define BORAM_WIRING_NAME BORAM_L293D_NAME
#define BORAM_LEFT_IN1_PORT BORAM_L293D_LEFT_IN1_PORT
#define BORAM_LEFT_IN1_BIT BORAM_L293D_LEFT_IN1_BIT
#define BORAM_LEFT_IN2_PORT BORAM_L293D_LEFT_IN2_PORT
#define BORAM_LEFT_IN2_BIT BORAM_L293D_LEFT_IN2_BIT
#define BORAM_RIGHT_IN1_PORT BORAM_L293D_RIGHT_IN1_PORT
#define BORAM_RIGHT_IN1_BIT BORAM_L293D_RIGHT_IN1_BIT
#define BORAM_RIGHT_IN2_PORT BORAM_L293D_RIGHT_IN2_PORT
#define BORAM_RIGHT_IN2_BIT BORAM_L293D_RIGHT_IN2_BIT
#endif

#endif /* BORAM_WIRING_H */
