#include "simrig/mpu6050_model.hpp"

#include <algorithm>
#include <cmath>

#include "onboard/boram_kalman.h"

namespace boram::simrig {
namespace {
constexpr double kPi = 3.14159265358979323846;
// Registers the master cannot write: the data, WHO_AM_I.
bool read_only(std::uint8_t r) {
  return (r >= 0x3B && r <= 0x60) || r == kMpuRegWhoAmI || r == 0x72 || r == 0x73 || r == 0x74;
}
}  // namespace

Mpu6050Model::Mpu6050Model(std::uint64_t seed) : rng_(seed) { power_up(); }

void Mpu6050Model::power_up() {
  regs_.fill(0);
  regs_[kMpuRegPwrMgmt1] = 0x40;  // SLEEP
  regs_[kMpuRegWhoAmI] = kMpuAddress;
  next_sample_s_ = -1;
}

double Mpu6050Model::sample_rate_Hz() const {
  const int dlpf = regs_[kMpuRegConfig] & 7;
  const double gyro_rate = (dlpf == 0 || dlpf == 7) ? 8000.0 : 1000.0;
  return gyro_rate / (1 + regs_[kMpuRegSmplrtDiv]);
}

double Mpu6050Model::accel_lsb_per_g() const {
  return bk_mpu6050_accel_lsb_per_g(regs_[kMpuRegAccelConfig] >> 3);
}

double Mpu6050Model::gyro_lsb_per_deg_s() const {
  return bk_mpu6050_gyro_lsb_per_deg_s(regs_[kMpuRegGyroConfig] >> 3);
}

bool Mpu6050Model::start(std::uint8_t address_byte) {
  selected_ = (address_byte >> 1) == kMpuAddress;
  if (!selected_) return false;
  reading_ = (address_byte & 1) != 0;
  pointer_set_ = false;
  if (reading_) shadow_ = regs_;  // a burst reads one sample
  return true;
}

bool Mpu6050Model::write(std::uint8_t byte) {
  if (!selected_ || reading_) return false;
  if (!pointer_set_) {
    pointer_ = byte & 0x7f;
    pointer_set_ = true;
    return true;
  }
  const std::uint8_t r = pointer_;
  pointer_ = static_cast<std::uint8_t>((pointer_ + 1) & 0x7f);
  if (read_only(r)) return true;  // acknowledged, ignored
  if (r == kMpuRegPwrMgmt1 && (byte & 0x80) != 0) {
    power_up();  // DEVICE_RESET
    return true;
  }
  regs_[r] = byte;
  return true;
}

std::uint8_t Mpu6050Model::read() {
  if (!selected_ || !reading_) return 0xff;  // nobody drives SDA: the pull-up
  const std::uint8_t v = shadow_[pointer_];
  pointer_ = static_cast<std::uint8_t>((pointer_ + 1) & 0x7f);
  return v;
}

void Mpu6050Model::stop() {
  selected_ = false;
  reading_ = false;
}

void Mpu6050Model::latch(const MpuMotion& m) {
  const std::array<std::int16_t, 6> v =
      mpu6050_sample(m, noise_, accel_lsb_per_g(), gyro_lsb_per_deg_s() * 180 / kPi, rng_);
  auto put = [this](int reg, std::int16_t value) {
    const auto u = static_cast<std::uint16_t>(value);
    regs_[static_cast<std::size_t>(reg)] = static_cast<std::uint8_t>(u >> 8);
    regs_[static_cast<std::size_t>(reg + 1)] = static_cast<std::uint8_t>(u & 0xff);
  };
  for (std::size_t i = 0; i < 3; ++i) {
    put(kMpuRegAccelXoutH + 2 * static_cast<int>(i), v[i]);
    put(0x43 + 2 * static_cast<int>(i), v[3 + i]);
  }
  const double raw = std::clamp(std::round((m.temperature_C - 36.53) * 340), -32768.0, 32767.0);
  put(0x41, static_cast<std::int16_t>(raw));
  ++samples_;
}

void Mpu6050Model::advance(double t_s, const MpuMotion& motion) {
  if (asleep()) {
    next_sample_s_ = -1;
    return;
  }
  const double period = 1 / sample_rate_Hz();
  if (next_sample_s_ < 0)
    next_sample_s_ = t_s + period;  // the first sample one period after waking
  if (t_s < next_sample_s_) return;
  latch(motion);
  // Samples missed between two calls (a call more than a period apart) are
  // one: the registers hold only the last.
  next_sample_s_ += period * std::max(1.0, std::floor((t_s - next_sample_s_) / period) + 1);
}

}  // namespace boram::simrig
