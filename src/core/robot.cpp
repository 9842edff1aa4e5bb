#include "core/robot.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "core/error.hpp"

namespace boram {

const char* to_string(BalanceMechanics m) {
  return m == BalanceMechanics::kPaper ? "paper" : "drive-on-body";
}

BalanceMechanics balance_mechanics_of(const std::string& name) {
  if (name == "paper") return BalanceMechanics::kPaper;
  if (name == "drive-on-body") return BalanceMechanics::kDriveOnBody;
  throw Error(fmt::format("mechanics '{}': expected \"paper\" or \"drive-on-body\"", name));
}

double wheel_own_inertia_kgm2(const RobotParams& p) {
  return p.wheel_inertia_kgm2 >= 0 ? p.wheel_inertia_kgm2
                                   : 0.5 * p.wheel_mass_kg * p.wheel_radius_m * p.wheel_radius_m;
}

InertiaSplit inertia_split(const RobotParams& p) {
  InertiaSplit s;
  const double J = p.motor_inertia_kgm2;
  s.wheel_from_file = p.wheel_inertia_kgm2 >= 0;
  if (s.wheel_from_file && p.wheel_inertia_kgm2 > J) {
    throw Error(fmt::format(
        "the wheel's own inertia J_w = {:.6g} kg m^2 exceeds the actuator's whole J = {:.6g} "
        "kg m^2 (the drop-weight's J holds the wheel and the drive together)",
        p.wheel_inertia_kgm2, J));
  }
  if (p.mechanics == BalanceMechanics::kPaper) {
    s.wheel_kgm2 = J;
    return s;
  }
  // Given, or a uniform disc of the wheel's mass and radius (capped at J).
  s.wheel_kgm2 = s.wheel_from_file ? p.wheel_inertia_kgm2 : std::min(wheel_own_inertia_kgm2(p), J);
  s.drive_kgm2 = std::max(J - s.wheel_kgm2, 0.0);
  return s;
}

}  // namespace boram
