// Synthetic experiments: the plant (core/plant.hpp) run through the protocol
// an experiment file describes (docs/formats.md), sampled as the
// logging firmware samples it, with the truth kept beside the samples.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/plant.hpp"
#include "core/servo_loop.hpp"

namespace boram {

// What the logging firmware is told to do (an experiment file, parsed).
struct ExperimentSpec {
  std::string experiment;  // drop-weight | torque-speed | validation | imu | swing | servo | free
  double sample_rate_hz = 500;
  double duration_s = 0;
  double pwm_hz = 31370;
  // torque-speed: one step per duty, each from rest: step_s at the duty, then
  // rest_s braked at zero duty.
  // validation: duties[i] (signed, 0 allowed) for segment_s[i], each segment
  // straight after the one before (no rests); after the last, braked at zero
  // duty until duration_s.
  std::vector<double> duties;
  double step_s = 0, rest_s = 0;
  std::vector<double> segment_s;
  // drop-weight: the weight, the rim, and (synthetic runs only) how far it
  // falls before the string leaves the rim, and when it is let go.
  double load_mass_kg = 0, pulley_radius_m = 0;
  double drop_m = 0.5, release_s = 1.0;
  int drop_wheel = 1;  // 0 left, 1 right (the paper's Table 2: right motor)
  // drop-weight: the back-emf channel on A5 (docs/drop-weight.md): that
  // wheel's motor leads across a divider of gain R2 / (R1 + R2); 0: none.
  double emf_divider_gain = 0;
  int emf_wheel = 1;
  // imu (synthetic runs only): the robot held still on its wheels for
  // still_s, then tilted by hand, theta = A sin(phase), period tilt_period_s
  // in the first half of the swinging and tilt_fast_period_s in the second.
  double still_s = 2, tilt_amplitude_rad = 0.3, tilt_period_s = 2, tilt_fast_period_s = 0.5;
  // swing (docs/swing.md): a known mass added to the body at a known distance
  // along its axis from the axle (0 and 0: the plain body); the log records
  // both. Synthetic runs only: the body is held `deflection_rad` from hanging
  // straight down for hold_s, then let go.
  double added_mass_kg = 0, added_mass_distance_m = 0;
  double deflection_rad = 0.8, hold_s = 1.0;
  // servo (docs/servo.md): each motor under the position loop u = C(z) (r -
  // theta), the reference stepped from 0 to step_rad at the first sample; the
  // sample period is the controller's ts.
  ServoController controller;
  double step_rad = 1.5707963267948966;
};

struct SynthRow {
  double t_s;
  std::int64_t seq;
  std::int64_t enc_left, enc_right;
  double duty_left, duty_right;
  int accel_x, accel_y, gyro;
  int emf_adc = -1;  // A5 (10-bit counts) with the back-emf channel, else -1
};

struct SynthTorqueStep {
  double duty, start_s, end_s;
  double ideal_slope_Nm_s_per_rad, ideal_intercept_Nm;  // eq. 26 with v = duty * supply_V
};

// One validation segment: `duty` on both motors over [start_s, end_s).
struct SynthSegment {
  double duty, start_s, end_s;
};

struct SynthTruth {
  std::string experiment;
  std::uint64_t seed = 0;
  double pwm_hz = 0;
  // drop-weight (eqs. 23-25 with the plant's J and tau_f)
  double release_time_s = -1, detach_time_s = -1;
  double accel_rad_s2 = 0, decel_rad_s2 = 0, tau_g_Nm = 0;
  int wheel = -1;
  // torque-speed
  std::vector<SynthTorqueStep> steps;
  // validation
  std::vector<SynthSegment> segments;
  // imu
  double gyro_bias_start_rad_s = 0, gyro_bias_end_rad_s = 0;
  double max_abs_theta_rad = 0;
  // swing: the body the plant swung (the added mass included) and when it
  // was let go.
  double swing_inertia_kgm2 = 0, swing_moment_kg_m = 0;
  // servo: the step the firmware ran (whole counts) and each wheel's true
  // shaft angle's metrics (left, right).
  double servo_step_rad = 0;
  StepMetrics servo_wheel[2];
};

struct SynthRun {
  std::vector<SynthRow> rows;
  SynthTruth truth;
};

// Runs the experiment. Deterministic for a given seed. Throws boram::Error
// for an experiment the simulation cannot run (e.g. "free"). `progress`, when
// given, is called every 10000 samples with the simulated time so far.
SynthRun synthesize(const RobotParams& robot, const SimulationParams& sim,
                    const ExperimentSpec& spec, std::uint64_t seed,
                    const std::function<void(double t_s)>& progress = {});

// The robot with a point mass `mass_kg` added on the body's axis at
// `distance_m` from the axle: M' = M + m, M' l' = M l + m d, and about the new
// centre of gravity I' = I + M (l - l')^2 + m (d - l')^2.
RobotParams with_added_mass(const RobotParams& robot, double mass_kg, double distance_m);

// The body angle of the imu protocol at time t (s), in rad.
double imu_tilt_rad(const ExperimentSpec& spec, double t_s);

}  // namespace boram
