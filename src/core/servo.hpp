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
#include <complex>
#include <optional>
#include <string>
#include <vector>

#include "core/margins.hpp"
#include "core/plant.hpp"
#include "core/robot.hpp"

namespace boram {

struct ServoController {
  double gain = 1;
  std::vector<double> zeros, poles;  // real, at most as many zeros as poles
};

// The controller as a difference equation in z^-1:
//   u_k = sum_j b_j e_{k-j} - sum_{j>=1} a_j u_{k-j},  a_0 = 1.
struct DifferenceEquation {
  std::vector<double> b, a;
};
// Throws boram::Error for more zeros than poles, or a value that is not finite.
DifferenceEquation difference_equation(const ServoController& c);

struct ServoOptions {
  double ts_s = 0.02;
  double step_rad = 1.5707963267948966;  // the paper's 90 degree step
  double duration_s = 5;
  bool linear = false;  // the linear model alone (no friction, quantisation, saturation)
  int wheel = 1;        // 0 left, 1 right (the paper's Table 2 motor)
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

struct ServoSpec {
  double overshoot_percent = 10;
  double settling_time_s = 1;
};

struct ServoDesign {
  ServoController controller;
  ServoResponse response;  // in the nonlinear loop
  bool meets = false;      // overshoot, settling and the supply all met
  std::string why_not;     // when not: which, and the best reached
  int evaluations = 0;
};

// A lead-lag C(z) = gain (z - z1) / (z - p1), searched on a grid and refined by
// Nelder-Mead, for the fastest settling in the nonlinear loop with the
// overshoot at most the spec's and the voltage asked at most the supply.
ServoDesign design_servo(const RobotParams& plant, const SimulationParams& sim,
                         const ServoSpec& spec, const ServoOptions& options);

}  // namespace boram
