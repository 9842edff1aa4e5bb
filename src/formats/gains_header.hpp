// The balancing firmware's gains header (firmware_balance/ includes it).
// The same inputs give a byte-identical header: no time stamp, numbers printed
// round-trip exact, and a hash of the inputs so that a build can refuse a
// header that is stale for the current parameter files.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/balance_model.hpp"
#include "core/drive_inverse.hpp"
#include "core/imu_kalman.hpp"
#include "core/robot.hpp"

namespace boram {

// The drive the header's inverse is of: the parameter files' [drive_model]
// (`boram fit motor`), or the paper's ideal drive without it. One fitted
// wheel's model serves both wheels.
struct HeaderDrive {
  std::string structure = "ideal";  // drive_model.structure, "ideal" without the table
  bool from_files = false;          // the files have [drive_model]
  HBridge drive;                    // drive.ideal without the table
  DriveInverse inverse;             // the common drive's
  // Each wheel's law (left, right): `inverse` for both unless the files have
  // [drive_model.left] and [drive_model.right] (`boram fit motor --wheel
  // both`). Then each wheel's own drops give its law, and its gain is scaled
  // by gain_scale = (K/R of [motor]) / (K/R of that wheel), so that both
  // wheels give the torque per volt the design model assumes
  // (docs/drive-model.md, "Two wheels").
  bool per_wheel = false;
  std::array<DriveInverse, 2> wheel_inverse;
  std::array<double, 2> gain_scale{1, 1};
};
// The ideal drive's (offset 0, gain 1 / supply_V).
HeaderDrive ideal_header_drive(double supply_V);

// What the firmware needs of the robot's sensors and wiring besides the
// gains, each from the parameter files' [sensors] or else the paper's, which
// the caller then says (workflow/header_sensors.hpp):
// - the encoder's counts per wheel revolution (`sensors.encoder_cpr`; the
//   paper's x4 decoding of its 32-line disk);
// - the IMU's sensitivities and zeros (`sensors.accel_sensitivity_V_per_g`,
//   `accel_zero_V`, `gyro_sensitivity_V_per_deg_s`, `gyro_null_V`; the
//   paper's ADXL203 and ADXRS300 data sheets);
// - each motor's polarity against its encoder (`sensors.motor_left_polarity`,
//   `motor_right_polarity`: 1 as the paper wired it, -1 with the leads the
//   other way round).
inline constexpr int kPaperEncoderCpr = 128;
struct HeaderSensors {
  int encoder_cpr = kPaperEncoderCpr;
  bool encoder_cpr_from_files = false;
  double accel_sensitivity_V_per_g = 1.0;
  double accel_zero_V = 2.5;
  double gyro_sensitivity_V_per_deg_s = 0.005;
  double gyro_null_V = 2.5;
  std::array<int, 2> motor_polarity{1, 1};  // left, right
  // The keys above that the files do not give (the paper's value is used).
  std::vector<std::string> defaulted;
};

// FNV-1a, 64 bits, of the canonical text of every input that shapes the gains,
// the attitude filter's constants and the sensors' constants.
std::string gains_input_hash(const RobotParams& p, double ts_s, const LqrWeights& w,
                             const KalmanTuning& kalman, const HeaderDrive& drive,
                             const HeaderSensors& sensors);

// The header text for `design`, designed from `p`, with the attitude filter's
// tuning `kalman` (the paper's section 5.3), the drive's inverse (per
// wheel and direction) and the sensors' constants. `sources` names the parameter files (recorded in
// a comment).
std::string gains_header(const RobotParams& p, const BalanceDesign& design,
                         const std::string& sources, const KalmanTuning& kalman,
                         const HeaderDrive& drive, const HeaderSensors& sensors);

// Compares an existing header with the one these inputs give. Returns an empty
// string when it is current, otherwise why it is stale. The line naming the
// parameter files is left out of the comparison: a renamed or moved file
// with the same contents leaves the header current.
std::string gains_header_staleness(const std::string& existing, const std::string& expected);

}  // namespace boram
