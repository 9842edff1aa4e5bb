// The balancing firmware on the simulated board standing on the floor
// (docs/firmware.md, `--apparatus balance`): the scenario's
// disturbances applied to the plant, timed from the firmware's first tick (the
// scenario build of firmware_balance.ino makes the wheel-position step
// itself, timed the same way), the plant's trace and the firmware's
// telemetry recorded. Used by boram-simrig and the tests.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "core/closed_loop.hpp"
#include "onboard/boram_balance.h"
#include "simrig/rig.hpp"

namespace boram::simrig {

struct BalanceRun {
  bool stayed_up = true;
  double fall_time_s = std::numeric_limits<double>::quiet_NaN();
  double max_abs_theta_rad = 0;
  bool ever_driven = false;        // an L293D enable was ever on
  bool driven_after_fall = false;  // still driven 0.2 s after the fall
  // The plant every trace period: v_left_V, v_right_V are duty * supply (0
  // when the driver's outputs are off); x_ref_m and x_est_m are left 0.
  std::vector<TraceRow> trace;
  std::vector<bb_telemetry> telemetry;
  // The control step's worst case the firmware reported (telemetry's
  // step_cycles_max), in CPU cycles; 0 without telemetry.
  std::uint16_t step_cycles_max = 0;
  std::uint64_t steps = 0;             // control steps (debug pin D13 rises)
  std::uint64_t step_high_cycles = 0;  // cycles D13 was high, all steps
  double duration_s = 0;
};

// The balancing firmware starts its control loop (Timer1) within a few
// milliseconds of its reset; a firmware that has not within this much of its
// time is not the balancing firmware.
inline constexpr double kControlStartTimeout_s = 2.0;

// Runs the scenario (check_scenario'd) on `rig`, whose apparatus must be
// kBalance, from the firmware's start. A fall ends the run 0.3 s later.
// Throws boram::Error when no control loop starts within
// kControlStartTimeout_s (the logging firmware, which waits for a host).
BalanceRun run_balance(Rig& rig, const Scenario& scenario, double trace_period_s = 0.002);

}  // namespace boram::simrig
