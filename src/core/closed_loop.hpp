// The balancing closed loop of `boram simulate`: the nonlinear plant
// (core/plant.hpp) under the discrete LQR of core/balance_model.hpp, with the
// real loop's sample-and-hold, voltage saturation and encoder quantisation,
// through the BoRam paper's section 10 scenario or another.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include "core/balance_model.hpp"
#include "core/drive_inverse.hpp"
#include "core/firmware_gains.hpp"
#include "core/plant.hpp"
#include "onboard/boram_balance.h"

namespace boram {

enum class ThetaStepKind {
  kCg,    // the centre of gravity moves theta_step_rad ahead of the body axis (persistent)
  kTilt,  // the body is knocked theta_step_rad over, once (in theta_step_duration_s)
};

// How long a tilt knock takes by default: a tap by hand, about 50 ms.
inline constexpr double kKnockDuration_s = 0.05;

// Defaults: the paper's section 10 (docs/simulation.md).
struct Scenario {
  double duration_s = 10;
  double initial_theta_rad = 0;
  double x_step_m = 0.2;  // wheel-position reference step
  double x_step_time_s = 1;
  double impulse_rad_s = 0.1;  // body-rate pulses added to d(theta)/dt
  double impulse_width_s = 0.2;
  double impulse_period_s = 2;
  double impulse_start_s = 2;
  double theta_step_rad = 0.1;  // body-angle step
  double theta_step_time_s = 5;
  ThetaStepKind theta_step_kind = ThetaStepKind::kCg;
  // kTilt: the knock turns the body through theta_step_rad at a constant rate
  // over this time, a body-rate pulse that the gyro sees as it sees any
  // rotation. 0: the angle jumps with no rate at all, which no real knock
  // does and no rate sensor can see (docs/simulation.md, "The tilt knock").
  double theta_step_duration_s = kKnockDuration_s;
};

// The scenario's disturbances at time t (from its start): the body-rate
// pulses added to d(theta)/dt (section 10's, and a kTilt knock's) and the
// centre-of-gravity offset (kCg).
struct ScenarioDisturbance {
  double body_rate_rad_s = 0;
  double cg_offset_rad = 0;
};
ScenarioDisturbance scenario_disturbance(const Scenario& s, double t_s);

// A kTilt knock with no duration: the angle jumps at theta_step_time_s, and
// the caller sets the plant's state.
bool knock_is_a_jump(const Scenario& s);

// Throws boram::Error naming the first unusable value of the scenario.
void check_scenario(const Scenario& s);

struct TraceRow {
  double t_s, x_m, theta_rad, x_dot_m_s, theta_dot_rad_s, v_left_V, v_right_V, x_ref_m, x_est_m;
};

struct ClosedLoopResult {
  bool stayed_up = true;
  double fall_time_s = std::numeric_limits<double>::quiet_NaN();
  double max_abs_theta_rad = 0;
  // 2 % settling time of the wheel-position step, from a run of the same
  // loop with the disturbances left out; NaN when it never settles.
  double settling_time_s = std::numeric_limits<double>::quiet_NaN();
  double final_x_error_m = 0;      // x - x_ref at the end (true x)
  double saturation_fraction = 0;  // of the controller's samples
  double max_abs_voltage_V = 0;    // commanded, before saturation
  double duration_s = 0;
  double voltage_limit_V = 0;
  std::vector<TraceRow> trace;
};

struct ClosedLoopOptions {
  double gain_scale = 1;          // multiplies K and Nbar (detuning without redesign)
  double trace_period_s = 0.002;  // trace rows (and plant chunks) per controller sample
  // The duty for the controller's voltage: each wheel's (left, right) drive
  // inverse, as the firmware applies it (drive_inverse_duty); without it the
  // paper's v / supply_V.
  std::optional<std::array<DriveInverse, 2>> drive_inverse;
  // The plant gets each new command this long after its sample (the
  // firmware's computation, and any latency beyond it), the earlier ones
  // until then; 0: at the sample. In [0, 1) s: longer than Ts, the commands
  // queue.
  double actuation_delay_s = 0;
  // The floor rises by this ahead (+x): the robot stands on a slope.
  double slope_rad = 0;
  // The centre of gravity this far ahead of the body's axis from the start,
  // on top of the scenario's CG step.
  double cg_offset_rad = 0;
  // Software in the loop: the firmware's own control step
  // (bb_controller_step: the paper's Kalman filter on the plant's IMU read
  // through the 10-bit ADC, with the sensor model's noise and bias, eq. 22 on
  // the encoders, the gains in float, the anti-windup), its voltage mapped by
  // each wheel's law in the firmware's floats to 8-bit duty counts
  // (bb_drive_duty). With config.imu_mpu6050 (firmware_config's
  // FirmwareImu::mpu6050) the IMU is an MPU-6050's int16 readings instead
  // (core/mpu6050: the rig's motion, noise and rounding), each the burst the
  // firmware started one period before. Without it the controller measures
  // theta and theta_dot exactly (below).
  struct Firmware {
    bb_gains gains{};
    bb_config config{};
    std::array<bb_drive_inverse, 2> drive{};
  };
  std::optional<Firmware> firmware;
  std::uint64_t noise_seed = 1;  // the plant's sensor noise (with `firmware`)
};

// What a trace says of its run (the compiled firmware's in simavr, read back
// from `boram-simrig --trace`): fallen from the first row where |theta|
// reaches pi/2 (the plant's own criterion), the largest |theta| and |v|
// before then, and the trace's length.
struct TraceSummary {
  bool stayed_up = true;
  double fall_time_s = std::numeric_limits<double>::quiet_NaN();
  double max_abs_theta_rad = 0;
  double max_abs_voltage_V = 0;
  double duration_s = 0;
};
TraceSummary summarise_trace(const std::vector<TraceRow>& rows);

// Runs the scenario on a plant with `plant_params` under the controller of
// `design` (designed for possibly different parameters). Without
// options.firmware the controller measures theta and theta_dot exactly (the
// IMU and its Kalman filter are the firmware's), x from the left encoder's
// counts with eq. 22, and x_dot by the difference of successive x estimates;
// with it, the firmware's step does all of that from the sensors. With the design's integrator, as
// the firmware (bb_controller_step): v = -K x + Nbar x_ref - K_integral xi - K_u u[k-1], saturated;
// xi += Ts (x - x_ref) after each sample whose command was not saturated (the anti-windup: no
// integration while saturated). Throws boram::Error for an unusable scenario.
ClosedLoopResult simulate_closed_loop(const BalanceDesign& design, const RobotParams& plant_params,
                                      const SimulationParams& sim, const Scenario& scenario,
                                      const ClosedLoopOptions& options = {});

// The scenario's run alone, as simulate_closed_loop's first: no trace and no
// second run for the settling time (left NaN). For callers that run a loop
// many times (robustness sampling).
ClosedLoopResult closed_loop_outcome(const BalanceDesign& design, const RobotParams& plant_params,
                                     const SimulationParams& sim, const Scenario& scenario,
                                     const ClosedLoopOptions& options = {});

}  // namespace boram
