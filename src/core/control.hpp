// Linear-system tools for the balancing controller: zero-order-hold
// discretisation, controllability, the discrete algebraic Riccati equation and
// the discrete LQR. Sizes are dynamic so that small systems with closed-form
// answers can test them.
#pragma once

#include <Eigen/Dense>
#include <complex>
#include <vector>

namespace boram {

struct DiscreteSystem {
  Eigen::MatrixXd Ad;  // e^(A Ts)
  Eigen::MatrixXd Bd;  // integral_0^Ts e^(A s) ds B
};

// Zero-order hold at `ts_s`: the exponential of the augmented matrix
// [[A, B], [0, 0]] Ts is [[Ad, Bd], [0, I]] (Franklin, Powell and Workman,
// "Digital Control of Dynamic Systems", section 4.3). Throws boram::Error for
// a non-positive or non-finite period.
DiscreteSystem zero_order_hold(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, double ts_s);

// Zero-order hold with the input applied `delay_s` after the sample
// (0 <= delay_s < Ts): x[k+1] = Ad x[k] + Gamma1 u[k-1] + Gamma0 u[k], with
// Gamma0 = integral_0^(Ts - delay) e^(A s) ds B and
// Gamma1 = e^(A (Ts - delay)) integral_0^delay e^(A s) ds B (Franklin, Powell
// and Workman, section 4.3.4). Gamma0 + Gamma1 is the plain hold's Bd; a zero
// delay gives Gamma0 = Bd, Gamma1 = 0. Throws boram::Error for a period or a
// delay out of range.
struct DelayedDiscreteSystem {
  Eigen::MatrixXd Ad;
  Eigen::MatrixXd Gamma0;  // the new input's share of the period
  Eigen::MatrixXd Gamma1;  // the held previous input's
};
DelayedDiscreteSystem zero_order_hold_delayed(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                                              double ts_s, double delay_s);

struct Controllability {
  Eigen::MatrixXd matrix;   // [B, A B, A^2 B, ..., A^(n-1) B]
  int rank = 0;             // numerical rank (singular values above n eps s_max)
  double condition_number;  // s_max / s_min of `matrix` (infinite when rank < n)
};
Controllability controllability(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B);

// Popov-Belevitch-Hautus test for a discrete pair: every eigenvalue with
// |z| >= 1 can be moved by the input.
bool is_stabilisable_discrete(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B);

struct DareSolution {
  Eigen::MatrixXd P;         // the stabilising solution
  int iterations = 0;        // doubling steps taken
  double relative_residual;  // ||A'PA - P - A'PB (R + B'PB)^-1 B'PA + Q|| / ||P||
};

// Solves P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q by the structured doubling
// algorithm (Chu, Fan and Lin, "A structure-preserving doubling algorithm for
// discrete-time algebraic Riccati equations", Linear Algebra Appl. 396, 2005).
// Throws boram::Error when Q is not symmetric positive semi-definite, R is not
// positive definite, (A, B) is not stabilisable, or no stabilising solution
// is found.
DareSolution solve_dare(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                        const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R);

// The discrete LQR gain K = (R + B'PB)^-1 B'PA for u = -K x.
Eigen::MatrixXd dlqr_gain(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                          const Eigen::MatrixXd& R, const Eigen::MatrixXd& P);

// The reference scale Nbar for u = -K x + Nbar r so that the output C x of the
// closed loop follows a constant r with no steady-state error:
// Nbar = 1 / (C (I - A + B K)^-1 B). Single input, single output.
double reference_gain(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& K,
                      const Eigen::RowVectorXd& C);

std::vector<std::complex<double>> eigenvalues(const Eigen::MatrixXd& M);

// A discrete pole z seen as the continuous pole s = ln(z) / Ts.
struct PoleInfo {
  std::complex<double> z;
  double magnitude = 0;
  double damping_ratio = 0;       // -Re(s) / |s| (1 for a real pole in (0, 1))
  double natural_freq_rad_s = 0;  // |s|
  double time_constant_s = 0;     // -1 / Re(s), infinite on the unit circle
};
PoleInfo describe_discrete_pole(std::complex<double> z, double ts_s);

}  // namespace boram
