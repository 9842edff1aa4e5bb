// The MPU-6050 as an I2C slave for boram-simrig (docs/firmware.md, "The
// rig's MPU-6050"): its register file as the register map (RM-MPU-6000A)
// describes it, without simavr (AvrRig::attach_mpu6050 wires it to the TWI).
//
// - Address 0x68 (AD0 low); WHO_AM_I (0x75) reads 0x68.
// - Power-up: PWR_MGMT_1 (0x6B) = 0x40, asleep: the data registers hold
//   their values (0 from power-up) until SLEEP is cleared; DEVICE_RESET
//   (bit 7) restores the power-up values.
// - The sample clock: the data registers (0x3B-0x48) take a new reading at
//   the sample rate, gyro output rate / (1 + SMPLRT_DIV) with the gyro at
//   8 kHz for DLPF_CFG 0 or 7 and 1 kHz otherwise (the accelerometer's own
//   rate is 1 kHz: above it the same accelerometer reading repeats). The
//   DLPF's filtering itself is not modelled, only its rate.
// - Scales: ACCEL_CONFIG AFS_SEL 16384, 8192, 4096, 2048 LSB/g; GYRO_CONFIG
//   FS_SEL 131, 65.5, 32.8, 16.4 LSB/(deg/s); readings saturate at the int16
//   range; temperature raw = (T_degC - 36.53) * 340.
// - Reads: the register pointer auto-increments; a read transaction serves a
//   copy of the registers taken at its address byte, so a burst is one
//   sample (the sensor's own read shadowing).
// - Noise (white, per sample, each axis) and a gyro bias, in physical units.
#pragma once

#include <array>
#include <cstdint>
#include <random>

#include "core/mpu6050.hpp"

namespace boram::simrig {

inline constexpr std::uint8_t kMpuAddress = 0x68;
inline constexpr std::uint8_t kMpuRegSmplrtDiv = 0x19, kMpuRegConfig = 0x1A,
                              kMpuRegGyroConfig = 0x1B, kMpuRegAccelConfig = 0x1C,
                              kMpuRegAccelXoutH = 0x3B, kMpuRegPwrMgmt1 = 0x6B,
                              kMpuRegWhoAmI = 0x75;

// MpuMotion and MpuNoise: core/mpu6050.hpp (the host's firmware step reads
// the same samples).

class Mpu6050Model {
 public:
  explicit Mpu6050Model(std::uint64_t seed = 1);

  // The bus, one call per event of an I2C transaction. start: an address byte
  // (7-bit address << 1 | R/W) after a START or repeated START; true when it
  // is this sensor's (ACK). write: a data byte from the master (the first of
  // a write transaction sets the register pointer); true for ACK. read: the
  // next byte to the master. stop: the STOP condition.
  bool start(std::uint8_t address_byte);
  bool write(std::uint8_t byte);
  std::uint8_t read();
  void stop();

  // The sample clock: takes `motion` into the data registers at every sample
  // instant up to `t_s` (called each plant step; `motion` is what the sensor
  // feels now), with noise and bias. Asleep, nothing is sampled.
  void advance(double t_s, const MpuMotion& motion);
  void set_noise(const MpuNoise& noise) { noise_ = noise; }

  std::uint8_t reg(std::uint8_t address) const { return regs_[address & 0x7f]; }
  bool asleep() const { return (regs_[kMpuRegPwrMgmt1] & 0x40) != 0; }
  double sample_rate_Hz() const;
  double accel_lsb_per_g() const;
  double gyro_lsb_per_deg_s() const;
  std::uint64_t samples() const { return samples_; }

 private:
  void power_up();
  void latch(const MpuMotion& motion);

  std::array<std::uint8_t, 128> regs_{};
  std::array<std::uint8_t, 128> shadow_{};  // what a read transaction serves
  std::uint8_t pointer_ = 0;
  bool selected_ = false, reading_ = false, pointer_set_ = false;
  double next_sample_s_ = -1;  // < 0: not yet awake
  std::uint64_t samples_ = 0;
  MpuNoise noise_;
  std::mt19937_64 rng_;
};

}  // namespace boram::simrig
