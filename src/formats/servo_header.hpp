// The motor position servo's controller header (`boram servo -o HEADER`,
// docs/servo.md), in the style of the balancing gains header: no time stamp,
// numbers printed round-trip exact, a hash of the inputs so that `--check`
// can refuse a header made from other inputs.
#pragma once

#include <string>

#include "core/robot.hpp"
#include "core/servo.hpp"

namespace boram {

// FNV-1a of the canonical text of what shapes the controller and its check:
// the motor, the supply, the encoder, ts, the step and the controller.
std::string servo_input_hash(const RobotParams& p, int encoder_cpr, double ts_s, double step_rad,
                             const ServoController& c);

// The header: the difference equation u_k = sum b_j e_{k-j} - sum a_j
// u_{k-j} (e in rad, u in V) as BORAM_SERVO_B0..BN and BORAM_SERVO_A1..AN, the sample
// period, the supply and the encoder, and as comments the inputs, C(z), and
// the step the nonlinear simulation gave (`response`). `sources` names the
// parameter files.
std::string servo_header(const RobotParams& p, int encoder_cpr, double ts_s, double step_rad,
                         const ServoController& c, const ServoResponse& response,
                         const std::string& sources);

// Why `existing` is not the header `expected` ("" when it is up to date).
std::string servo_header_staleness(const std::string& existing, const std::string& expected);

}  // namespace boram
