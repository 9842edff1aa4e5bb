// The simulated robot of boram-simrig (docs/firmware.md): the
// firmware on the simulated board (simrig/avr_rig.hpp) wired to the plant
// (core/plant.hpp). Each plant step (20 us) reads the drive (L293D or
// TB6612FNG, as the ELF is wired) from the board, advances the plant, and schedules the encoder
// edges that the step's motion produced at their cycles within the next step; the IMU's ADC inputs
// follow the plant's sensor model.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "core/plant.hpp"
#include "simrig/avr_rig.hpp"
#include "simrig/mpu6050_model.hpp"

namespace boram::simrig {

struct RigOptions {
  Apparatus apparatus;
  // The MCU to simulate (simrig/elf_device.hpp); empty: the one the ELF is
  // built for.
  std::string mcu;
  // The wiring whose pins to decode (simrig/elf_device.hpp choose_wiring);
  // empty: the one the ELF is built for. The plant's driver
  // (simulation.driver) must be that wiring's.
  std::string wiring;
  // A boot loader at the top of flash (simrig/avr_rig.hpp); with it the ELF
  // may be empty: erased flash, for `boram flash` to write.
  BootLoader boot_loader;
  // Drop weight, swing: let go this long after the firmware starts logging.
  double release_after_s = 1.0;
  // Swing (docs/swing.md): the body held this far from hanging straight
  // down, theta = pi + swing_deflection_rad, until let go.
  double swing_deflection_rad = 0.8;
  double step_s = 20e-6;   // plant step (320 cycles at 16 MHz)
  std::uint64_t seed = 1;  // the plant's noise (core/plant.hpp)
  // -1: that motor (left, right) wired the other way round at the L293D.
  std::array<int, 2> motor_sign{1, 1};
  // The motors' leads pulled off the driver (docs/drop-weight.md): no current
  // whatever the firmware does, not even through the clamp diodes.
  bool leads_unplugged = false;
  // The wheel (0, 1) whose motor leads are on the back-emf divider into A5
  // instead of the driver (docs/drop-weight.md); -1: none. The plant's
  // SensorModel::emf_divider_gain gives A5's reading.
  int emf_wheel = -1;
  // An ELF built with the MPU-6050 (its .boram.imu section) gets the rig's
  // sensor model on the TWI; this leaves it unplugged (the firmware's fault).
  bool imu_unplugged = false;
  // >= 0: the MPU-6050 holds the bus low from this many seconds after the
  // firmware starts (AvrRig::hold_twi_bus_low): its readings stop mid-run.
  double imu_fails_after_s = -1;
};

class Rig {
 public:
  Rig(const std::string& elf, const RobotParams& robot, const SimulationParams& sim,
      const RigOptions& options);

  // Advances board and plant together by one plant step.
  void step();
  // Resets the firmware (AvrRig::reset); the plant runs on.
  void reset_firmware() {
    board_.reset();
    logging_start_cycle_ = 0;
  }
  double time_s() const { return static_cast<double>(board_.cycle()) / kFcpuHz; }
  AvrRig& board() { return board_; }
  Plant& plant() { return plant_; }
  bool logging_started() const { return logging_start_cycle_ != 0; }
  // The IMU the ELF is built for: "mpu6050" or "" (the analog one).
  const std::string& imu() const { return imu_; }
  // The attached MPU-6050 model, or null (analog IMU, or unplugged).
  Mpu6050Model* mpu6050() { return mpu_.get(); }
  std::uint64_t edges() const { return edges_; }

 private:
  std::string imu_;
  std::unique_ptr<Mpu6050Model> mpu_;  // before board_: it outlives the board's callbacks
  AvrRig board_;
  Plant plant_;
  void feed_mpu6050(const SensorReading& r, double t_s);
  RigOptions options_;
  std::uint64_t step_cycles_;
  std::uint64_t plant_cycle_ = 0;  // the plant's time, in board cycles
  std::array<std::int64_t, 2> count_{};
  std::uint64_t logging_start_cycle_ = 0;
  bool released_ = false;
  bool imu_failed_ = false;  // RigOptions::imu_fails_after_s has passed
  std::uint64_t edges_ = 0;
};

}  // namespace boram::simrig
