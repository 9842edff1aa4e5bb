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

// A and B of eq. 20 from the physical parameters, in the mechanics that
// p.mechanics names (core/balance_mechanics.hpp: the drive's inertia turning
// with the body, or the paper's eqs. 18-19). Throws boram::Error when a
// parameter is not positive or the equations are singular.
BalanceModel balance_model(const RobotParams& p);

// The design's weights and its two options. Integral action (LQI): the state
// gains xi[k+1] = xi[k] + Ts (x[k] - x_ref), the integral of the wheel's
// position error in m s, weighted by q_integral; 0 leaves it out. The
// actuation delay: the input takes effect latency_s after the sample, and the
// design's state gains the previous input u[k-1] (zero_order_hold_delayed);
// 0 leaves it out.
struct LqrWeights {
  Eigen::Vector4d q{100, 100, 1, 1};  // Q = diag(q)
  double r = 1;                       // R
  double q_integral = 0;              // weight on xi [1/(m^2 s^2)]; 0: no integrator
  double latency_s = 0;               // sample to actuation [s], in [0, Ts); 0: none
};

// The weight on the integral of `boram gains --lqi` (docs/balancing.md,
// "Integral action": the smallest that kept the compiled firmware up on the
// bundled hardware model through the section 10 scenario for every noise
// seed tried in simavr).
inline constexpr double kDefaultIntegralWeight = 300;

struct BalanceDesign {
  double ts_s = 0;
  LqrWeights weights;
  BalanceModel continuous;
  Eigen::Matrix4d Ad;
  Eigen::Vector4d Bd;
  Controllability controllability;  // of the discrete pair (Ad, Bd)
  Eigen::Matrix4d P;                // DARE solution (its plant block when augmented)
  int dare_iterations = 0;
  double dare_relative_residual = 0;
  Eigen::RowVector4d K;  // v = -K x + Nbar x_ref - K_integral xi - K_u u[k-1]
  double Nbar = 0;       // wheel-position reference scale (0 with the integrator: xi takes x_ref)
  bool integral = false;
  double K_integral = 0;  // V/(m s), on xi; 0 without the integrator
  double K_u = 0;         // V/V, on the previous command u[k-1]; 0 without the delay
  Eigen::Vector4d Gamma0 = Eigen::Vector4d::Zero(), Gamma1 = Eigen::Vector4d::Zero();
  // The loop the design closes, state [x, theta, x_dot, theta_dot] then xi
  // (with the integrator) then u[k-1] (with the delay): A_loop, B_loop and
  // K_loop = [K, K_integral, K_u]. Without either option (Ad, Bd, K).
  Eigen::MatrixXd A_loop, B_loop, P_loop;
  Eigen::RowVectorXd K_loop;
  std::vector<std::complex<double>> open_loop_poles;    // eigenvalues of Ad
  std::vector<std::complex<double>> closed_loop_poles;  // of A_loop - B_loop K_loop
  // Of the loop broken at the plant input, L(z) = K_loop (zI - A_loop)^-1 B_loop
  // (core/margins.hpp): the integrator is the controller's, the delay the plant's.
  LoopMargins margins;
};

// The balancing firmware's delay from sampling its sensors to driving the
// motors, as measured in simavr (docs/benchmarks.md, "The balancing firmware
// in simavr"): the worst control step, 16560 cycles at 16 MHz, plus the ADC
// readings, up to 0.4 ms old when the step starts. The delay margin is set
// against it.
inline constexpr double kFirmwareSampleToActuation_s = 16560.0 / 16e6 + 0.4e-3;

// Model, zero-order hold, controllability, DARE, K, Nbar and poles, as
// `boram gains` and `boram simulate` both use it, on the plant augmented with
// the integrator and the held input when the weights ask for them. Throws
// boram::Error for a model that is not controllable, a Q that is not positive
// semi-definite, an r that is not positive, a negative q_integral or a
// latency outside [0, Ts).
BalanceDesign design_balance_controller(const RobotParams& p, double ts_s,
                                        const LqrWeights& weights);

}  // namespace boram
