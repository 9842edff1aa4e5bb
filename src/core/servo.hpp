// The motor position servo of the seed paper's section 8.1 (docs/servo.md):
// one motor with its wheel turning freely, the encoder angle sampled every
// ts, the voltage u = C(z) (r - theta) held over the next period (zero-order
// hold), C(z) = gain prod(z - z_i) / prod(z - p_i). Simulated on the
// nonlinear plant (core/plant.hpp: Coulomb friction, the drive, the supply's
// saturation, the encoder's quantisation) or on the linear model alone; its
// step metrics, the closed loop's poles and margins; and a lead-lag design
// for an overshoot and a settling time. Pure computation.
#pragma once

#include <Eigen/Dense>
#include <array>
#include <complex>
#include <optional>
#include <string>
#include <vector>

#include "core/margins.hpp"
#include "core/plant.hpp"
#include "core/robot.hpp"
#include "core/servo_loop.hpp"

namespace boram {

struct ServoOptions {
  double ts_s = 0.02;
  double step_rad = 1.5707963267948966;  // the paper's 90 degree step
  double duration_s = 5;
  bool linear = false;  // the linear model alone (no friction, quantisation, saturation)
  int wheel = 1;        // 0 left, 1 right (the paper's Table 2 motor)
  double pwm_hz = 0;    // the PWM frequency driven; 0: the parameter files' drive.pwm_hz
};

// The linear model: J w_dot = (K/R) u - (K^2/R + b) w, theta_dot = w,
// discretised exactly with a zero-order hold at ts (state theta, w).
struct ServoPlant {
  Eigen::Matrix2d A;
  Eigen::Vector2d B;
  double a_per_s = 0, g_rad_per_V_s2 = 0;  // w_dot = -a w + g u
};
ServoPlant servo_plant(const RobotParams& p, double viscous_Nm_s_per_rad, double ts_s);

struct ServoResponse {
  std::vector<double> t_s, reference_rad, theta_rad, measured_rad, voltage_V, applied_V;
  double overshoot_percent = 0;
  double rise_time_s = 0;      // 10 to 90 % of the step; NaN when it never gets there
  double settling_time_s = 0;  // within 2 % of the step for good, from the step; NaN: not settled
  double peak_abs_voltage_V = 0;  // what the controller asked for (before saturation)
  double saturated_fraction = 0;  // of the samples whose request exceeded the supply
  double final_error_rad = 0;
  std::vector<std::complex<double>> closed_loop_poles;  // of the linear loop
  std::optional<LoopMargins>
      margins;  // of the linear loop broken at the plant input; nullopt: unstable
};

// Runs the step from rest. `sim` is the plant's hardware (drive, encoder);
// `viscous` the linear model's b. Throws boram::Error for a controller that
// is not proper, or a ts or step that is not positive.
ServoResponse simulate_servo(const RobotParams& plant, const SimulationParams& sim,
                             const ServoController& controller, const ServoOptions& options);

// A servo run as measured (the logging firmware's loop on each wheel,
// docs/servo.md): the controller and the step it ran, the sample period, the
// supply the controller was scaled by, and each wheel's encoder angle
// (count 2 pi / cpr) and voltage (duty x supply_V).
struct ServoRun {
  std::string name;
  ServoController controller;
  double ts_s = 0, step_rad = 0, supply_V = 0;
  double pwm_hz = 0;  // 0: the parameter files'
  int encoder_cpr = 0;
  std::vector<double> t_s;
  // The sample index of each row from the run's start (a lost frame leaves
  // a gap): the simulation is compared at these samples.
  std::vector<std::size_t> sample;
  std::array<std::vector<double>, 2> angle_rad, voltage_V;  // left, right
};

// One wheel of a run set beside the model's simulation of the same loop.
struct ServoWheelComparison {
  int wheel = 0;                  // 0 left, 1 right
  ServoResponse simulated;        // the model's loop at the run's ts, step and counts
  StepMetrics measured_metrics;   // of the encoder angle
  StepMetrics simulated_metrics;  // of the simulated encoder angle, alike
  bool moved = true;              // false: the wheel's encoder never changed (no fit)
  double fit_percent = 0;         // fit_percent of the encoder angles; NaN: no fit
  double rms_error_rad = 0;
  std::string likely_cause;  // how the model's step differs from the wheel's, in words
};

// Below this fit (percent), with an RMS error above one encoder count, the
// model is said not to predict the run.
inline constexpr double kServoFitWarnPercent = 90;

// Simulates `run`'s loop on `plant` (its supply and encoder counts taken from
// the run) for wheel `wheel` and compares the encoder angles.
ServoWheelComparison compare_servo_wheel(const ServoRun& run, int wheel, RobotParams plant,
                                         SimulationParams sim, bool linear);

// A design must hold with the friction anywhere from none to twice the
// identified (docs/servo.md, "Design"): the Coulomb friction tau_f and the
// viscous friction b both times each of these factors. The search judges a
// candidate at kServoSearchFrictionFactors, the design found is checked at
// every one of kServoFrictionFactors.
inline constexpr double kServoFrictionFactors[] = {0, 0.5, 1, 1.5, 2};
inline constexpr double kServoSearchFrictionFactors[] = {0, 1, 2};

// The plant with its friction (tau_f and the viscous b) times `factor`.
void scale_servo_friction(RobotParams& plant, SimulationParams& sim, double factor);

struct ServoFrictionCase {
  double factor = 1;       // times the identified friction
  ServoResponse response;  // in the nonlinear loop with that friction
  bool meets = false;      // overshoot, settling, the supply and a stable linear loop
};

struct ServoDesign {
  ServoController controller;
  ServoResponse response;  // in the nonlinear loop, with the identified friction
  // The design at each of kServoFrictionFactors; `meets` only when every one does.
  std::vector<ServoFrictionCase> friction_cases;
  bool meets = false;   // overshoot, settling and the supply all met at every friction
  std::string why_not;  // when not: where, and what the best design reached there
  int evaluations = 0;
};

// A lead-lag C(z) = gain (z - z1) / (z - p1), searched on a grid and refined by
// Nelder-Mead, for the fastest settling in the nonlinear loop with the
// overshoot at most the spec's and the voltage asked at most the supply, the
// worst over the friction factors above.
ServoDesign design_servo(const RobotParams& plant, const SimulationParams& sim,
                         const ServoSpec& spec, const ServoOptions& options);

}  // namespace boram
