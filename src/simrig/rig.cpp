#include "simrig/rig.hpp"

#include <fmt/format.h>

#include <cmath>

#include "core/error.hpp"
#include "onboard/boram_wiring.h"
#include "simrig/elf_device.hpp"

namespace boram::simrig {
namespace {
constexpr int kTimsk1 = 0x6F;  // Timer1 interrupt mask: set when logging runs
}

Rig::Rig(const std::string& elf, const RobotParams& robot, const SimulationParams& sim,
         const RigOptions& options)
    : board_(elf, options.mcu, options.wiring, options.boot_loader),
      plant_(robot, sim, options.apparatus, options.seed),
      options_(options) {
  // The plant's driver is the one the firmware's pins drive: an L293D plant
  // under a TB6612 firmware would decay, and drop, as the wrong chip.
  const bool tb6612 = board_.wiring() == BORAM_TB6612_NAME;
  if (tb6612 != (sim.drive.chip == BridgeChip::kTb6612)) {
    throw Error(fmt::format(
        "{}: built for the {} wiring, but the plant's driver (simulation.driver) is the {}; "
        "give a plant file with simulation.driver = \"{}\"",
        elf, board_.wiring(), tb6612 ? BORAM_L293D_NAME " (the default)" : BORAM_TB6612_NAME,
        tb6612 ? BORAM_TB6612_NAME : BORAM_L293D_NAME));
  }
  step_cycles_ = static_cast<std::uint64_t>(std::llround(options.step_s * kFcpuHz));
  if (step_cycles_ == 0) step_cycles_ = 1;
  if (options.apparatus.kind == ApparatusKind::kSwing) {
    // Held by hand at the deflection until let go; the encoders count from
    // there (enc = -(theta - theta_0) cpr / 2 pi, the wheels clamped).
    PlantState held;
    held.theta_rad = kPi + options.swing_deflection_rad;
    plant_.set_state(held);
    plant_.reset_encoders();
  }
  // Read once the board has loaded the ELF (which names a bad file best).
  // A boot loader alone (erased flash): the sensor is on the bus as on a
  // real board, for whatever firmware `boram flash` writes; an analog
  // firmware never addresses it.
  imu_ = elf.empty() ? std::string("mpu6050") : read_elf_imu(elf);
  if (imu_ == "mpu6050" && !options.imu_unplugged) {
    // Its own noise stream, so that the plant's draws do not change with it.
    mpu_ = std::make_unique<Mpu6050Model>(options.seed * 2654435761u + 17);
    board_.attach_mpu6050(*mpu_);
  }
  const SensorReading r = plant_.sense();
  for (int w = 0; w < 2; ++w) {
    count_[w] = r.encoder_counts[w];
    const auto ab = quadrature_channels(count_[w]);
    board_.set_encoder(w, ab[0], ab[1]);
  }
}

void Rig::step() {
  if (plant_cycle_ == 0) plant_cycle_ = board_.cycle();
  const std::uint64_t now = board_.cycle();
  if (logging_start_cycle_ == 0 && (board_.io_register(kTimsk1) & 0x02) != 0) {
    logging_start_cycle_ = now;
  }
  const bool let_go = options_.apparatus.kind == ApparatusKind::kDropWeight ||
                      options_.apparatus.kind == ApparatusKind::kSwing;
  if (!released_ && logging_start_cycle_ != 0 && let_go &&
      static_cast<double>(now - logging_start_cycle_) / kFcpuHz >= options_.release_after_s) {
    plant_.release_weight();
    released_ = true;
  }
  if (mpu_ && !imu_failed_ && options_.imu_fails_after_s >= 0 &&
      static_cast<double>(now) / kFcpuHz >= options_.imu_fails_after_s) {
    board_.hold_twi_bus_low();
    imu_failed_ = true;
  }
  // The drive the firmware holds now, for the coming step.
  const BoardDrive d = board_.drive();
  DriveInput in;
  for (int m = 0; m < 2; ++m) {
    in.motor[m].duty = options_.motor_sign[static_cast<std::size_t>(m)] * d.motor[m].duty;
    in.motor[m].coast = d.motor[m].coast;
    in.motor[m].disconnected = options_.leads_unplugged || m == options_.emf_wheel;
  }
  in.pwm_hz = d.pwm_hz;
  // The plant follows the board's clock exactly (run_until may end a few
  // cycles late, at the end of an instruction).
  const std::uint64_t target = plant_cycle_ + step_cycles_;
  plant_.step(static_cast<double>(target - plant_cycle_) / kFcpuHz, in);
  const SensorReading r = plant_.sense();
  // Edges of the step, spread evenly over it.
  for (int w = 0; w < 2; ++w) {
    const std::int64_t goal = r.encoder_counts[w];
    const std::int64_t n = goal - count_[w];
    const std::int64_t steps = n < 0 ? -n : n;
    for (std::int64_t j = 1; j <= steps; ++j) {
      count_[w] += n > 0 ? 1 : -1;
      const auto ab = quadrature_channels(count_[w]);
      const std::uint64_t at =
          plant_cycle_ +
          static_cast<std::uint64_t>((static_cast<double>(j) - 0.5) / static_cast<double>(steps) *
                                     static_cast<double>(step_cycles_));
      board_.schedule_encoder(w, at, ab[0], ab[1]);
      ++edges_;
    }
  }
  board_.set_adc_counts(0, r.reference);
  board_.set_adc_counts(1, r.accel_x);
  board_.set_adc_counts(2, r.accel_y);
  board_.set_adc_counts(3, r.gyro);
  if (r.emf_adc >= 0) board_.set_adc_counts(5, r.emf_adc);
  if (mpu_) feed_mpu6050(r, static_cast<double>(target) / kFcpuHz);
  plant_cycle_ = target;
  board_.run_until(target);
}

// The MPU-6050 as docs/firmware.md mounts it, with the analog path's noise
// and gyro bias in its units (core/mpu6050, which the host's run of the
// firmware's step shares).
void Rig::feed_mpu6050(const SensorReading& r, double t_s) {
  mpu_->set_noise(mpu6050_noise(plant_.sim().sensors, r));
  mpu_->advance(t_s, mpu6050_motion(r));
}

}  // namespace boram::simrig
