// The linearised balancing robot of the BoRam paper (eqs. 18-20) and the
// discrete LQR designed on it. State [x, theta, x_dot, theta_dot] (wheel
// travel in m, body tilt in rad, their rates), input the voltage v applied to
// both motors.
#pragma once

#include <Eigen/Dense>
#include <complex>
#include <vector>

#include "core/control.hpp"
#include "core/margins.hpp"
#include "core/robot.hpp"

namespace boram {

struct BalanceModel {
  Eigen::Matrix4d A;  // eq. 20
  Eigen::Vector4d B;  // eq. 20
};

// The coefficients of eqs. 18 and 19 written as
//   a x_ddot + b theta_ddot = v - (K/r) x_dot + K theta_dot     (eq. 18)
//   c x_ddot + d theta_ddot = M g l theta                        (eq. 19)
struct BalanceCoefficients {
  double a, b, c, d;
};
BalanceCoefficients balance_coefficients(const RobotParams& p);

// A and B of eq. 20 from the physical parameters. Throws boram::Error when a
// parameter is not positive or the equations are singular.
BalanceModel balance_model(const RobotParams& p);

struct LqrWeights {
  Eigen::Vector4d q{100, 100, 1, 1};  // Q = diag(q)
  double r = 1;                       // R
};

struct BalanceDesign {
  double ts_s = 0;
  LqrWeights weights;
  BalanceModel continuous;
  Eigen::Matrix4d Ad;
  Eigen::Vector4d Bd;
  Controllability controllability;  // of the discrete pair (Ad, Bd)
  Eigen::Matrix4d P;                // DARE solution
  int dare_iterations = 0;
  double dare_relative_residual = 0;
  Eigen::RowVector4d K;                                 // v = -K x + Nbar x_ref
  double Nbar = 0;                                      // wheel-position reference scale
  std::vector<std::complex<double>> open_loop_poles;    // eigenvalues of Ad
  std::vector<std::complex<double>> closed_loop_poles;  // eigenvalues of Ad - Bd K
  LoopMargins margins;  // of the loop broken at the plant input (core/margins.hpp)
};

// The balancing firmware's delay from sampling its sensors to driving the
// motors, as measured in simavr (docs/benchmarks.md, "The balancing firmware
// in simavr"): the worst control step, 16560 cycles at 16 MHz, plus the ADC
// readings, up to 0.4 ms old when the step starts. The delay margin is set
// against it.
inline constexpr double kFirmwareSampleToActuation_s = 16560.0 / 16e6 + 0.4e-3;

// Model, zero-order hold, controllability, DARE, K, Nbar and poles, as
// `boram gains` and `boram simulate` both use it. Throws boram::Error for a
// model that is not controllable, a Q that is not positive semi-definite or an
// r that is not positive.
BalanceDesign design_balance_controller(const RobotParams& p, double ts_s,
                                        const LqrWeights& weights);

}  // namespace boram
