// The motor position servo's controller and its step, without the plant
// (docs/servo.md): C(z) = gain prod(z - z_i) / prod(z - p_i), its text, its
// difference equation, the same in the logging firmware's units (struct
// bp_servo), a step's metrics and the fit of a response to a measured one.
// Needs neither Eigen nor Ceres, so that the readers of experiment files and
// logs (and their fuzz targets) can use it. Pure computation.
#pragma once

#include <string>
#include <vector>

#include "onboard/boram_protocol.h"

namespace boram {

struct ServoController {
  double gain = 1;
  std::vector<double> zeros, poles;  // real, at most as many zeros as poles
};

// "p:GAIN" or "zpk:GAIN:Z1,Z2,...:P1,P2,..." (an empty list: none), the
// syntax of `boram servo --controller` and of a servo experiment's
// `controller`. Throws boram::Error naming what is wrong.
ServoController parse_controller(const std::string& text);
// The controller in that syntax, every number to 9 significant digits (what
// a servo log records).
std::string controller_text(const ServoController& c);

// The controller as a difference equation in z^-1:
//   u_k = sum_j b_j e_{k-j} - sum_{j>=1} a_j u_{k-j},  a_0 = 1.
struct DifferenceEquation {
  std::vector<double> b, a;
};
// Throws boram::Error for more zeros than poles, or a value that is not finite.
DifferenceEquation difference_equation(const ServoController& c);

// The controller as the logging firmware runs it (BP_EXP_SERVO, struct
// bp_servo): the difference equation with the error in encoder counts and the
// output in duty steps, b_j scaled by (2 pi / encoder_cpr) rad/count and
// 255 / supply_V duty/V (a_j unchanged), and the step rounded to whole counts.
// Throws boram::Error for more than BP_SERVO_MAX_ORDER poles, a step that
// rounds to no count or past the 16-bit counter, or a non-positive supply or
// count.
bp_servo firmware_servo(const ServoController& c, double step_rad, double supply_V,
                        int encoder_cpr);
// The step the firmware runs: whole counts, in rad.
double firmware_step_rad(const bp_servo& s, int encoder_cpr);

// The step's metrics from the angle at the samples (the fields of
// ServoResponse from overshoot_percent to final_error_rad that need no
// voltage): overshoot over the step, 10-90 % rise, 2 % settling from t = 0.
struct StepMetrics {
  double overshoot_percent = 0;
  double rise_time_s = 0;      // NaN when it never gets there
  double settling_time_s = 0;  // NaN: not settled within the run
  double final_error_rad = 0;
};
StepMetrics step_metrics(const std::vector<double>& t_s, const std::vector<double>& theta_rad,
                         double step_rad);

// The normalised fit of a simulated to a measured response, in percent, as
// MATLAB's compare reports it: 100 (1 - |y - y_sim| / |y - mean(y)|). 100 is
// exact, 0 no better than the measured mean; it can be negative. Throws
// boram::Error for lengths that differ or a measured response that is
// constant.
double fit_percent(const std::vector<double>& measured, const std::vector<double>& simulated);

struct ServoSpec {
  double overshoot_percent = 10;
  double settling_time_s = 1;
};

// "overshoot=PCT,settling=S" (`boram servo --design`). Throws boram::Error
// naming what is wrong.
ServoSpec parse_servo_spec(const std::string& text);

}  // namespace boram
