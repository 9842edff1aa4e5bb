// Physical parameters of the robot, in SI units, as in docs/formats.md
// and the BoRam paper's nomenclature (its Appendix A).
#pragma once

#include <cmath>
#include <string>

#include "core/constants.hpp"

namespace boram {

// Where the balance model turns each actuator's inertia J (docs/theory.md,
// "Where the drive's inertia turns").
enum class BalanceMechanics {
  // The wheel's own inertia J_w turns with the wheel; the rest of J, the
  // rotor and gears reflected through the gearbox, turns with the motor's
  // shaft, whose housing is bolted to the body: at the wheel's rate relative
  // to the body. What a real robot has.
  kDriveOnBody,
  // The paper's eqs. 17-19: the whole of J turns with the wheel (as if the
  // motor's housing were fixed in the ground frame).
  kPaper,
};

struct RobotParams {
  double body_mass_kg = 0;                      // M: everything that tilts above the axle
  double body_inertia_kgm2 = 0;                 // I: body about its centre of gravity
  double body_cg_distance_m = 0;                // l: axle to centre of gravity
  double wheel_mass_kg = 0;                     // m: each wheel
  double wheel_radius_m = 0;                    // r
  double torque_constant_Nm_per_A = 0;          // K (= Ke in V s/rad), eq. 1 and 4
  double resistance_ohm = 0;                    // R, eq. 6
  double motor_inertia_kgm2 = 0;                // J: rotor, gears, shaft and wheel
  double friction_torque_Nm = 0;                // tau_f: constant (Coulomb) friction
  double supply_V = 0;                          // battery voltage at full duty
  double supply_min_V = 0;                      // the battery's lowest; 0: supply_V
  double pwm_hz = 0;                            // motor PWM frequency
  double gravity_m_s2 = kStandardGravity_m_s2;  // g
  // J_w: the wheel's own part of J (wheel.inertia_kgm2); < 0: a uniform disc,
  // m r^2 / 2. The drive's part is J - J_w (inertia_split).
  double wheel_inertia_kgm2 = -1;
  // The default stays the paper's for now (docs/theory.md, "Where the
  // drive's inertia turns"): `--model` and simulation.mechanics choose.
  BalanceMechanics mechanics = BalanceMechanics::kPaper;
};

// J split into what turns with the wheel and what turns with the drive
// (relative to the body). With BalanceMechanics::kPaper the drive's share is
// 0 and the wheel's the whole of J.
struct InertiaSplit {
  double wheel_kgm2 = 0;         // J_w, per wheel
  double drive_kgm2 = 0;         // J_d = J - J_w, per wheel
  bool wheel_from_file = false;  // J_w given (wheel.inertia_kgm2), not the disc's m r^2 / 2
};

// "drive-on-body" or "paper" (the names of `--model` and simulation.mechanics).
const char* to_string(BalanceMechanics m);
// The mechanics of that name; throws boram::Error for another.
BalanceMechanics balance_mechanics_of(const std::string& name);

// The battery's lowest supply: supply_min_V, or supply_V when that is 0.
inline double lowest_supply_V(const RobotParams& p) {
  return p.supply_min_V > 0 ? p.supply_min_V : p.supply_V;
}

// The supply the balancing firmware's saturation and drive inverse assume,
// the geometric middle of the battery's range, sqrt(V_min V)
// (formats/params.hpp controller_supply_V, docs/balancing.md "The supply the
// firmware assumes").
inline double assumed_supply_V(const RobotParams& p) {
  return std::sqrt(lowest_supply_V(p) * p.supply_V);
}

// The wheel's own inertia J_w: wheel.inertia_kgm2 when given (>= 0), else a
// uniform disc of the wheel's mass and radius, m r^2 / 2.
double wheel_own_inertia_kgm2(const RobotParams& p);

// Throws boram::Error when a given J_w is negative or exceeds J; the disc's
// m r^2 / 2 is capped at J (the drive then has none).
InertiaSplit inertia_split(const RobotParams& p);

}  // namespace boram
