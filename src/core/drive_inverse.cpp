#include "core/drive_inverse.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace boram {

DriveInverse drive_inverse(const HBridge& d, double supply_V, double duty_step) {
  if (!(supply_V > 0)) throw Error("the drive's supply voltage must be positive");
  if (!(duty_step > 0 && duty_step < 1)) throw Error("the duty step must be in (0, 1)");
  // Each direction's law from its own drop (HBridge::drop_asymmetry_V).
  auto law_for = [&](double direction, bool& at_rest_only) {
    DriveInverseDirection law;
    if (d.ideal) {
      law.duty_per_volt = 1 / supply_V;  // the paper's v = duty * supply_V (section 6.2)
      return law;
    }
    const double drop = hbridge_drop_V(d, direction);
    const double v_on = supply_V - drop;
    if (!(v_on > 0)) {
      throw Error("the driver's drop is not below the supply: the drive delivers no voltage");
    }
    if (d.decay == DecayMode::kShortBrake) {
      // A MOSFET bridge: on-time and short brake alike, v_mean = duty V_on
      // at every speed, the current free to reverse (no dead zone).
      law.duty_per_volt = 1 / v_on;
      return law;
    }
    if (d.inductance_H > 0) {
      // Continuous conduction (core/drive_model.cpp, the CCM mean current):
      // v_mean = duty (V_on + V_off) - V_off, inverted.
      const double v_off =
          d.decay == DecayMode::kSlow ? d.diode_drop_V + drop / 2 : supply_V + 2 * d.diode_drop_V;
      law.offset_duty = v_off / (v_on + v_off);
      law.duty_per_volt = 1 / (v_on + v_off);
    } else {
      // No inductance: no current while the enable pin is low, so at rest
      // v_mean = duty V_on.
      law.duty_per_volt = 1 / v_on;
      at_rest_only = true;
    }
    return law;
  };
  bool at_rest_only = false;
  DriveInverse out;
  out.forward = law_for(1, at_rest_only);
  out.backward = law_for(-1, at_rest_only);
  const DriveInverseDirection& law = out.forward;
  out.threshold_V = 0.5 * duty_step / law.duty_per_volt;
  out.exact_at_rest_only = at_rest_only;
  return out;
}

double drive_inverse_duty(const DriveInverse& inv, double v_V) {
  if (!(std::abs(v_V) > inv.threshold_V)) return 0;
  const DriveInverseDirection& law = v_V > 0 ? inv.forward : inv.backward;
  const double magnitude = std::min(law.offset_duty + std::abs(v_V) * law.duty_per_volt, 1.0);
  return v_V > 0 ? magnitude : -magnitude;
}

}  // namespace boram
