/* The MPU-6050 over I2C (the ATmega's TWI: SDA = A4/PC4, SCL = A5/PC5) for
 * the firmwares built with -DBORAM_IMU_MPU6050 (docs/firmware.md, "The
 * MPU-6050 option"). AVR only; include it from one sketch (it defines the
 * TWI interrupt).
 *
 * - bm_init(): the bus recovered (SCL clocked until SDA is free, a STOP),
 *   400 kHz, wake the sensor (it sleeps at power-up), WHO_AM_I,
 *   the full scales, the DLPF and the sample-rate divider, each waited for
 *   with a time limit (interrupts on), before the sampling starts. Returns
 *   enum bp_imu_status.
 * - bm_kick(): starts one 14-byte burst read of ACCEL_XOUT_H..GYRO_ZOUT_L in
 *   the background (an interrupt-driven state machine; ~0.4 ms at 400 kHz),
 *   unless one is under way. The sampling interrupt never waits for the bus:
 *   it takes bm_latest, the last complete burst. A burst still under way at
 *   two kicks in a row (a bus held low) is abandoned: BP_IMU_READ_FAILED.
 *
 * Registers and scales from the MPU-6000/6050 register map (RM-MPU-6000A):
 * address 0x68 (AD0 low), WHO_AM_I 0x75 = 0x68, PWR_MGMT_1 0x6B, SMPLRT_DIV
 * 0x19, CONFIG 0x1A, GYRO_CONFIG 0x1B, ACCEL_CONFIG 0x1C, the big-endian
 * data from 0x3B (accel x, y, z, temperature, gyro x, y, z). */
#ifndef BORAM_MPU6050_H
#define BORAM_MPU6050_H

#include <avr/interrupt.h>
#include <avr/io.h>
#include <stdint.h>
#include <util/delay.h>

#include "boram_mpu6050_setup.h"
#include "boram_protocol.h"

#define BM_ADDRESS 0x68 /* AD0 to GND */
#define BM_WHO_AM_I_VALUE 0x68
#define BM_REG_SMPLRT_DIV 0x19
#define BM_REG_CONFIG 0x1A
#define BM_REG_GYRO_CONFIG 0x1B
#define BM_REG_ACCEL_CONFIG 0x1C
#define BM_REG_ACCEL_XOUT_H 0x3B
#define BM_REG_PWR_MGMT_1 0x6B
#define BM_REG_WHO_AM_I 0x75
#define BM_BURST_BYTES 14

/* The set-up this build runs (the full scales, DLPF and sample rate):
 * boram_mpu6050_setup.h, which the host shares. */

/* The bus: 400 kHz = F_CPU / (16 + 2 TWBR * prescaler), TWBR 12 at 16 MHz. */
#define BM_TWBR ((F_CPU / 400000UL - 16UL) / 2UL)

/* TWSR status codes (ATmega328P data sheet, section 22.7). */
#define BM_TW_START 0x08
#define BM_TW_REP_START 0x10
#define BM_TW_MT_SLA_ACK 0x18
#define BM_TW_MT_DATA_ACK 0x28
#define BM_TW_MR_SLA_ACK 0x40
#define BM_TW_MR_DATA_ACK 0x50
#define BM_TW_MR_DATA_NACK 0x58

/* The last complete burst, as the sensor sends it (big-endian pairs
 * swapped to int16): [0..2] accel x, y, z, [3] temperature, [4..6] gyro x, y,
 * z. Written by the TWI interrupt; read with interrupts off. */
static volatile int16_t bm_latest[7];
static volatile uint16_t bm_bursts; /* complete bursts since bm_init */
static volatile uint8_t bm_fault;   /* enum bp_imu_status of the last failure, 0 for none */
static volatile uint8_t bm_busy;    /* a burst is under way */
static uint8_t bm_misses;           /* kicks in a row that found the last burst unfinished */
static uint8_t bm_who_am_i;         /* as read by bm_init */
static uint8_t bm_buf[BM_BURST_BYTES];
static volatile uint8_t bm_state, bm_index;

/* A section of the ELF that is not loaded (no flash, no RAM) naming the
 * sensor: boram-simrig reads it and attaches its MPU-6050 model to the TWI
 * (src/simrig/elf_device.hpp read_elf_imu). */
__asm__(".pushsection .boram.imu,\"\",@progbits\n.asciz \"mpu6050\"\n.popsection\n");

/* ---- Transactions, interrupt-driven ------------------------------------
 * One engine for the set-up's register accesses and the burst: START, SLA+W,
 * the register, then either the bytes to write and STOP, or a repeated
 * START, SLA+R and the bytes to read (all ACKed but the last) and STOP.
 * Interrupt-driven for the set-up too: simavr 1.6 keeps TWINT set once it
 * has been raised (its TWI vector is "sticky" and writing TWINT = 1 does
 * not clear it), so a polled driver cannot see a byte's end there; the
 * interrupt it does raise per step. */
enum { BM_S_START, BM_S_SLA_W, BM_S_REG, BM_S_WRITE, BM_S_REP_START, BM_S_SLA_R, BM_S_DATA };

static uint8_t bm_reg, bm_write_value, bm_write_left, bm_read_len;
static uint8_t* bm_read_into;
static volatile uint8_t bm_ok;       /* the last transaction's outcome */
static volatile uint8_t bm_is_burst; /* bm_latest takes the bytes at the end */

static void bm_begin(uint8_t reg, uint8_t write_len, uint8_t value, uint8_t read_len,
                     uint8_t* into) {
  /* The last transaction's STOP must be on the bus before a START is asked
   * for (TWSTO clears itself once it is, within an SCL period: ~2.5 us at
   * 400 kHz; the bound, ~100 iterations of ~5 cycles, is ~30 us). */
  for (uint8_t i = 0; (TWCR & (1 << TWSTO)) && i < 100; ++i) {
  }
  bm_busy = 1;
  bm_ok = 0;
  bm_reg = reg;
  bm_write_left = write_len;
  bm_write_value = value;
  bm_read_len = read_len;
  bm_read_into = into;
  bm_state = BM_S_START;
  TWCR = (uint8_t)((1 << TWINT) | (1 << TWSTA) | (1 << TWEN) | (1 << TWIE));
}

static uint8_t bm_status(void) { return (uint8_t)(TWSR & 0xF8); }

static void bm_end(uint8_t ok) {
  TWCR = (uint8_t)((1 << TWINT) | (1 << TWEN) | (1 << TWSTO));
  bm_ok = ok;
  bm_busy = 0;
}

ISR(TWI_vect) {
  const uint8_t s = bm_status();
  const uint8_t go = (uint8_t)((1 << TWINT) | (1 << TWEN) | (1 << TWIE));
  switch (bm_state) {
    case BM_S_START:
      if (s != BM_TW_START) break;
      TWDR = (uint8_t)(BM_ADDRESS << 1);
      bm_state = BM_S_SLA_W;
      TWCR = go;
      return;
    case BM_S_SLA_W:
      /* simavr 1.6 reports an acknowledged SLA+W as 0x28 (data ACK) rather
       * than 0x18, TWDR having just been written: both mean an answer. */
      if (s != BM_TW_MT_SLA_ACK && s != BM_TW_MT_DATA_ACK) break;
      TWDR = bm_reg;
      bm_state = BM_S_REG;
      TWCR = go;
      return;
    case BM_S_REG:
    case BM_S_WRITE:
      if (s != BM_TW_MT_DATA_ACK) break;
      if (bm_write_left != 0) {
        --bm_write_left;
        TWDR = bm_write_value;
        bm_state = BM_S_WRITE;
        TWCR = go;
        return;
      }
      if (bm_read_len == 0) {
        bm_end(1);
        return;
      }
      bm_state = BM_S_REP_START;
      TWCR = (uint8_t)(go | (1 << TWSTA));
      return;
    case BM_S_REP_START:
      if (s != BM_TW_REP_START) break;
      TWDR = (uint8_t)(BM_ADDRESS << 1 | 1);
      bm_state = BM_S_SLA_R;
      TWCR = go;
      return;
    case BM_S_SLA_R:
      if (s != BM_TW_MR_SLA_ACK) break;
      bm_index = 0;
      bm_state = BM_S_DATA;
      /* ACK while more are to come; the last is NACKed, which ends the
       * sensor's sending. */
      TWCR = (uint8_t)(bm_read_len > 1 ? (go | (1 << TWEA)) : go);
      return;
    case BM_S_DATA:
      if (s != BM_TW_MR_DATA_ACK && s != BM_TW_MR_DATA_NACK) break;
      bm_read_into[bm_index++] = TWDR;
      if (bm_index < bm_read_len) {
        TWCR = (uint8_t)(bm_index == bm_read_len - 1 ? go : (go | (1 << TWEA)));
        return;
      }
      if (bm_is_burst) {
        for (uint8_t i = 0; i < 7; ++i) {
          bm_latest[i] = (int16_t)((uint16_t)bm_buf[2 * i] << 8 | bm_buf[2 * i + 1]);
        }
        ++bm_bursts;
      }
      bm_end(1);
      return;
    default:
      break;
  }
  /* Anything else (a NACK, a lost arbitration, a bus error): release the bus. */
  bm_end(0);
  if (bm_is_burst) bm_fault = BP_IMU_READ_FAILED;
}

/* One set-up transaction, waited for (interrupts must be enabled); 0 when the
 * sensor did not answer, or nothing happened for 10 ms (a bus held low: no
 * pull-ups, no sensor power): BM_WAIT_MS in steps of 10 us (_delay_us counts
 * F_CPU's cycles; the loop's own few cycles and the interrupts add little). */
#define BM_WAIT_MS 10u
static uint8_t bm_wait_for(uint8_t reg, uint8_t write_len, uint8_t value, uint8_t read_len,
                           uint8_t* into) {
  bm_is_burst = 0;
  bm_begin(reg, write_len, value, read_len, into);
  for (uint16_t i = 0; bm_busy; ++i) {
    _delay_us(10);
    if (i >= BM_WAIT_MS * 100u) {
      TWCR = 0; /* give up the bus */
      bm_busy = 0;
      return 0;
    }
  }
  return bm_ok;
}

/* I2C bus recovery (NXP UM10204 3.1.16): an AVR reset does not reset the
 * sensor, and one that lands mid-byte leaves it holding SDA low until it has
 * clocked out its byte. With SDA low, SCL is clocked as a GPIO (open drain:
 * driven low, released to the pull-ups) up to 9 times, until SDA is free,
 * then a STOP (SDA low to high with SCL high) resets its interface. ~100 us
 * at 100 kHz; nothing when SDA is high. Called with the TWI off. */
#define BM_SDA_BIT 4 /* PC4 = A4 */
#define BM_SCL_BIT 5 /* PC5 = A5 */
static void bm_line(uint8_t bit, uint8_t high) {
  if (high) {
    DDRC &= (uint8_t) ~(1 << bit);
    PORTC |= (uint8_t)(1 << bit); /* released, the pull-up */
  } else {
    PORTC &= (uint8_t) ~(1 << bit);
    DDRC |= (uint8_t)(1 << bit); /* driven low */
  }
  _delay_us(5);
}

static void bm_recover_bus(void) {
  bm_line(BM_SDA_BIT, 1);
  bm_line(BM_SCL_BIT, 1);
  if (PINC & (1 << BM_SDA_BIT)) return;
  for (uint8_t i = 0; i < 9 && !(PINC & (1 << BM_SDA_BIT)); ++i) {
    bm_line(BM_SCL_BIT, 0);
    bm_line(BM_SCL_BIT, 1);
  }
  bm_line(BM_SCL_BIT, 0);
  bm_line(BM_SDA_BIT, 0);
  bm_line(BM_SCL_BIT, 1);
  bm_line(BM_SDA_BIT, 1); /* the STOP */
}

/* Sets the sensor up; returns BP_IMU_OK, BP_IMU_NO_ANSWER or BP_IMU_WRONG_ID. */
static uint8_t bm_init(void) {
  TWCR = 0;
  /* Both lines released with the internal pull-ups too (the module's 4.7k do
   * the work). */
  bm_recover_bus();
  TWSR = 0; /* prescaler 1 */
  TWBR = (uint8_t)BM_TWBR;
  bm_busy = 0;
  bm_misses = 0;
  bm_bursts = 0;
  bm_who_am_i = 0;
  bm_fault = BP_IMU_OK;
  uint8_t id = 0;
  if (!bm_wait_for(BM_REG_WHO_AM_I, 0, 0, 1, &id)) return bm_fault = BP_IMU_NO_ANSWER;
  bm_who_am_i = id;
  if (id != BM_WHO_AM_I_VALUE) return bm_fault = BP_IMU_WRONG_ID;
  /* Out of sleep, clocked from the X gyro's PLL (CLKSEL 1, the data sheet's
   * advice over the internal 8 MHz oscillator); then the rate and scales. */
  if (!bm_wait_for(BM_REG_PWR_MGMT_1, 1, 0x01, 0, 0) ||
      !bm_wait_for(BM_REG_SMPLRT_DIV, 1, BM_SMPLRT_DIV, 0, 0) ||
      !bm_wait_for(BM_REG_CONFIG, 1, BM_DLPF_CFG, 0, 0) ||
      !bm_wait_for(BM_REG_GYRO_CONFIG, 1, (uint8_t)(BM_GYRO_FS_SEL << 3), 0, 0) ||
      !bm_wait_for(BM_REG_ACCEL_CONFIG, 1, (uint8_t)(BM_ACCEL_AFS_SEL << 3), 0, 0)) {
    return bm_fault = BP_IMU_NO_ANSWER;
  }
  return bm_fault = BP_IMU_OK;
}

/* Kicks in a row that may find the previous burst unfinished before the
 * bus counts as stalled. A burst takes ~0.4 ms and the kicks come >= 1 ms
 * apart, so one miss is already odd; a bus held low (a sensor hung mid-byte)
 * never completes a START, and no interrupt would ever report it. */
#define BM_MAX_MISSES 2

/* Starts a burst unless one is under way or the sensor failed (call with
 * interrupts off, e.g. from the sampling interrupt). A burst still under way
 * at BM_MAX_MISSES kicks in a row is a stalled bus: the transfer is
 * abandoned and bm_fault set (BP_IMU_READ_FAILED). */
static void bm_kick(void) {
  if (bm_fault != BP_IMU_OK) return;
  if (bm_busy) {
    if (++bm_misses >= BM_MAX_MISSES) {
      TWCR = 0; /* give up the bus */
      bm_busy = 0;
      bm_fault = BP_IMU_READ_FAILED;
    }
    return;
  }
  bm_misses = 0;
  bm_is_burst = 1;
  bm_begin(BM_REG_ACCEL_XOUT_H, 0, 0, BM_BURST_BYTES, bm_buf);
}

/* One reading before the first sample: a burst kicked and waited for
 * (~0.4 ms; the wait gives up after 60000 turns, or at a fault). Leaves the
 * interrupts enabled. */
static void bm_first_burst(void) {
  cli();
  const uint16_t before = bm_bursts;
  bm_kick();
  sei();
  for (uint16_t i = 0; i < 60000u && bm_bursts == before && bm_fault == BP_IMU_OK; ++i) {
  }
}

/* HELLO's IMU fields: this build's sensor and set-up, `status` its
 * self-check (bm_init's). */
static void bm_hello(struct bp_hello* h, uint8_t status) {
  h->imu = BP_IMU_MPU6050;
  h->imu_status = status;
  h->imu_who_am_i = bm_who_am_i;
  h->imu_accel_afs_sel = BM_ACCEL_AFS_SEL;
  h->imu_gyro_fs_sel = BM_GYRO_FS_SEL;
  h->imu_rate_hz = BM_RATE_HZ;
}

#endif /* BORAM_MPU6050_H */
