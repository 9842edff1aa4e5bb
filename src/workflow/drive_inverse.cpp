#include "workflow/drive_inverse.hpp"

#include <fmt/format.h>

#include "core/error.hpp"
#include "workflow/motor_model.hpp"

namespace boram::workflow {

HeaderDrive header_drive(const ParamSet& params) {
  const double supply_V = controller_supply_V(params);
  const std::optional<std::string> structure = params.optional_string("drive_model.structure");
  if (!structure) return ideal_header_drive(supply_V);
  HeaderDrive d;
  d.structure = *structure;
  d.from_files = true;
  const WheelModel common = wheel_model(params);
  d.drive = common.drive;
  try {
    d.inverse = drive_inverse(d.drive, supply_V);
  } catch (const Error& e) {
    throw e.within(params.where("drive_model.driver_drop_V"));
  }
  d.wheel_inverse = {d.inverse, d.inverse};
  if (!has_per_wheel_drive(params)) return d;
  // Each wheel's own law, its gain scaled to the design model's torque per
  // volt: at rest the wheel's torque is (K_w / R_w) v_w (eq. 26), so the
  // voltage that gives the model's (K / R) v is v_w = v (K / R) / (K_w / R_w).
  d.per_wheel = true;
  const double model_torque_per_volt = common.motor.K_Nm_per_A / common.motor.R_ohm;
  for (std::size_t w = 0; w < 2; ++w) {
    const std::string name = w == 0 ? "left" : "right";
    const WheelModel own = wheel_model(params, name);
    DriveInverse inv;
    try {
      inv = drive_inverse(own.drive, supply_V);
    } catch (const Error& e) {
      throw e.within(params.where("drive_model." + name + ".driver_drop_V"));
    }
    d.gain_scale[w] = model_torque_per_volt / (own.motor.K_Nm_per_A / own.motor.R_ohm);
    inv.forward.duty_per_volt *= d.gain_scale[w];
    inv.backward.duty_per_volt *= d.gain_scale[w];
    inv.threshold_V = d.inverse.threshold_V;  // one threshold for both wheels
    d.wheel_inverse[w] = inv;
  }
  return d;
}

std::array<WheelDifference, 2> identified_wheel_differences(const ParamSet& params) {
  std::array<WheelDifference, 2> out{};
  if (!has_per_wheel_drive(params)) return out;
  for (std::size_t w = 0; w < 2; ++w) {
    const std::string prefix = w == 0 ? "drive_model.left." : "drive_model.right.";
    out[w].torque_constant_Nm_per_A = params.optional_number(prefix + "torque_constant_Nm_per_A");
    out[w].resistance_ohm = params.optional_number(prefix + "resistance_ohm");
    out[w].driver_drop_V = params.optional_number(prefix + "driver_drop_V");
    out[w].diode_drop_V = params.optional_number(prefix + "diode_drop_V");
    out[w].drop_asymmetry_V = params.optional_number(prefix + "driver_drop_asymmetry_V");
  }
  return out;
}

}  // namespace boram::workflow
