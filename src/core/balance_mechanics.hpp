// The balancing robot's rigid-body mechanics, derived once (docs/theory.md,
// "The mechanics from the Lagrangian"): the linear model of `boram gains`
// (core/balance_model), the simulated plant of `boram simulate`, `boram synth`
// and `boram-simrig` (core/plant) and the feasibility oracle's Ceres problem
// (core/feasibility, with T a ceres::Jet) all take their accelerations from
// here.
//
// Coordinates: x, the axle's travel along the ground (m); theta, the body's
// tilt from the true vertical (rad, positive forward); the ground rises by
// `slope_rad` in +x. Per side, the wheel's own inertia J_w turns at x_dot / r,
// and the drive's J_d (rotor and gears reflected to the axle) at the wheel's
// rate relative to the body, x_dot / r - theta_dot: its housing is bolted to
// the body (BalanceMechanics::kDriveOnBody; kPaper puts J_d = 0 and the whole
// of J on the wheel). The Lagrangian, for both sides together,
//
//   T_kin = (M + 2m) x_dot^2 / 2 + M l cos(psi + slope) x_dot theta_dot
//           + (I + M l^2) theta_dot^2 / 2 + J_w (x_dot / r)^2
//           + J_d (x_dot / r - theta_dot)^2
//   V     = (M + 2m) g x sin(slope) + M g l cos(psi),   psi = theta + cg_offset
//
// with the motors' torque T (both sides, what the wheels receive from the body
// through the drive: motor minus friction) doing work T d(x/r - theta), gives
//
//   m_x x_dd + (M l c - 2 J_d / r) th_dd = T / r + M l s th_d^2 - (M + 2m) g sin(slope)
//   (M l c - 2 J_d / r) x_dd + (I + M l^2 + 2 J_d) th_dd = -T + M g l sin(psi)
//
// with m_x = M + 2m + 2 J / r^2, c = cos(psi + slope), s = sin(psi + slope).
// With J_d = 0 and no slope these are the paper's eqs. 7-13; linearised, with
// eq. 26 for T, its eqs. 18-19 (and, with J_d, core/balance_model's).
#pragma once

#include <cmath>

#include "core/robot.hpp"

namespace boram {

// The constant coefficients of the mass matrix and the forces.
struct BalanceMassTerms {
  double mass_x_kg = 0;            // m_x = M + 2m + 2J/r^2
  double body_moment_kg_m = 0;     // M l
  double drive_coupling_kg_m = 0;  // 2 J_d / r
  double tilt_inertia_kgm2 = 0;    // I + M l^2 + 2 J_d
  double gravity_moment_Nm = 0;    // M g l
  double rolling_weight_N = 0;     // (M + 2m) g, along a slope
  double wheel_radius_m = 0;       // r
};

inline BalanceMassTerms balance_mass_terms(const RobotParams& p) {
  const InertiaSplit split = inertia_split(p);
  const double M = p.body_mass_kg, l = p.body_cg_distance_m, r = p.wheel_radius_m;
  BalanceMassTerms k;
  k.mass_x_kg = M + 2 * p.wheel_mass_kg + 2 * p.motor_inertia_kgm2 / (r * r);
  k.body_moment_kg_m = M * l;
  k.drive_coupling_kg_m = 2 * split.drive_kgm2 / r;
  k.tilt_inertia_kgm2 = p.body_inertia_kgm2 + M * l * l + 2 * split.drive_kgm2;
  k.gravity_moment_Nm = M * p.gravity_m_s2 * l;
  k.rolling_weight_N = (M + 2 * p.wheel_mass_kg) * p.gravity_m_s2;
  k.wheel_radius_m = r;
  return k;
}

// The accelerations [x_dd, th_dd] of the equations above, for psi = theta +
// cg_offset, the body's rate theta_dot and the torque sum T. T is double or
// a ceres::Jet (psi, theta_dot and torque then Jets).
template <typename T>
void balance_accelerations(const BalanceMassTerms& k, const T& psi, const T& theta_dot,
                           const T& torque, double slope_rad, T& x_ddot, T& theta_ddot) {
  using std::cos;
  using std::sin;
  const T c = cos(psi + slope_rad), s = sin(psi + slope_rad);
  const T a12 = k.body_moment_kg_m * c - k.drive_coupling_kg_m;
  const T b1 = torque / k.wheel_radius_m + k.body_moment_kg_m * s * theta_dot * theta_dot -
               k.rolling_weight_N * std::sin(slope_rad);
  const T b2 = -torque + k.gravity_moment_Nm * sin(psi);
  // det > 0: the mass matrix is positive definite (the kinetic energy is).
  const T det = k.mass_x_kg * k.tilt_inertia_kgm2 - a12 * a12;
  x_ddot = (b1 * k.tilt_inertia_kgm2 - a12 * b2) / det;
  theta_ddot = (k.mass_x_kg * b2 - a12 * b1) / det;
}

// The kinetic plus potential energy of the equations above (the potential's
// zero at x = 0), for the energy ledgers of the tests.
inline double balance_energy_J(const BalanceMassTerms& k, double x_m, double psi_rad,
                               double x_dot_m_s, double theta_dot_rad_s, double slope_rad) {
  const double a12 = k.body_moment_kg_m * std::cos(psi_rad + slope_rad) - k.drive_coupling_kg_m;
  return 0.5 * k.mass_x_kg * x_dot_m_s * x_dot_m_s + a12 * x_dot_m_s * theta_dot_rad_s +
         0.5 * k.tilt_inertia_kgm2 * theta_dot_rad_s * theta_dot_rad_s +
         k.rolling_weight_N * std::sin(slope_rad) * x_m + k.gravity_moment_Nm * std::cos(psi_rad);
}

}  // namespace boram
