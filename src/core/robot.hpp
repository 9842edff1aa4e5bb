// Physical parameters of the robot, in SI units, as in docs/formats.md
// and the BoRam paper's nomenclature (its Appendix A).
#pragma once

namespace boram {

struct RobotParams {
  double body_mass_kg = 0;              // M: everything that tilts above the axle
  double body_inertia_kgm2 = 0;         // I: body about its centre of gravity
  double body_cg_distance_m = 0;        // l: axle to centre of gravity
  double wheel_mass_kg = 0;             // m: each wheel
  double wheel_radius_m = 0;            // r
  double torque_constant_Nm_per_A = 0;  // K (= Ke in V s/rad), eq. 1 and 4
  double resistance_ohm = 0;            // R, eq. 6
  double motor_inertia_kgm2 = 0;        // J: rotor, gears, shaft and wheel
  double friction_torque_Nm = 0;        // tau_f: constant (Coulomb) friction
  double supply_V = 0;                  // battery voltage at full duty
  double pwm_hz = 0;                    // motor PWM frequency
  double gravity_m_s2 = 9.81;           // g
};

}  // namespace boram
