// The BoRam paper's robot (its Tables 2, 3 and 8) as RobotParams, for tests
// that need it in code rather than from datasets/boram-paper/robot.toml.
#pragma once

#include "core/drop_weight.hpp"
#include "core/plant.hpp"
#include "core/robot.hpp"

namespace boram::testing {

inline RobotParams paper_robot() {
  RobotParams p;
  p.body_mass_kg = 0.462;  // Table 8: 0.418 kg body with electronics + 0.044 kg battery
  p.body_inertia_kgm2 = 0.002;
  p.body_cg_distance_m = 0.06;
  p.wheel_mass_kg = 0.0295;
  p.wheel_radius_m = 0.041;
  p.torque_constant_Nm_per_A = 0.4199;  // Table 3: 31.37 kHz, 33.3 %
  p.resistance_ohm = 119.1;
  p.motor_inertia_kgm2 = 0.00053;  // Table 2
  p.friction_torque_Nm = 0.0019;
  p.supply_V = 9;
  p.pwm_hz = 31370;
  p.gravity_m_s2 = 9.81;
  return p;
}

// The paper's drop-weight rig on the simulated plant: `mass_kg` on the
// 0.0293 m rim of the right wheel, the string leaving it after 0.5 m.
inline Apparatus paper_drop_weight_rig(double mass_kg = kPaperRigLoadMass_kg) {
  Apparatus a;
  a.kind = ApparatusKind::kDropWeight;
  a.load_mass_kg = mass_kg;
  a.pulley_radius_m = kPaperRigPulleyRadius_m;
  a.drop_m = 0.5;
  a.wheel = 1;
  return a;
}

}  // namespace boram::testing
