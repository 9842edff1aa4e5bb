// The inverse of the drive model (core/drive_model.hpp): the duty that makes
// the L293D deliver a commanded mean voltage, in the form the balancing
// firmware applies (docs/drive-model.md, "The inverse in the firmware").
// Pure computation.
//
// The controller (eq. 26, section 8.2) commands the motor's terminal voltage
// v. The paper maps it to duty = v / supply_V. In continuous conduction the
// drive of core/drive_model.cpp is affine in duty instead: its mean current
// is (duty V_on - (1 - duty) V_off - e) / R, so the mean terminal voltage
// e + R i_mean is
//   v_mean(duty) = duty (V_on + V_off) - V_off            (duty > 0)
// with V_on = supply_V - V_drop and, while the enable pin is low,
// V_off = V_diode + V_drop / 2 (slow decay) or supply_V + 2 V_diode (fast
// decay); a negative duty is its mirror image. Its inverse is
//   duty = sign(v) (offset_duty + |v| duty_per_volt),
//   offset_duty = V_off / (V_on + V_off),  duty_per_volt = 1 / (V_on + V_off),
// the dead-band compensation and the gain. A drive without inductance
// carries no current while the enable pin is low (the current cannot
// continue through the diodes), so v_mean = duty V_on + (1 - duty) e: its
// inverse at rest (e = 0) is offset 0, gain 1 / V_on. The paper's ideal drive
// is offset 0, gain 1 / supply_V.
#pragma once

#include "core/drive_model.hpp"

namespace boram {

// One direction's law.
struct DriveInverseDirection {
  double offset_duty = 0;    // the duty at v -> 0+ (dead-band compensation)
  double duty_per_volt = 0;  // the gain [1/V]
};

struct DriveInverse {
  DriveInverseDirection forward, backward;  // v > 0, v < 0
  // Below this |v| the duty is 0 (the brake): half of one duty step
  // (`duty_step`) at the forward gain, where the paper's law v / supply_V
  // rounds to zero too.
  double threshold_V = 0;
  // The affine law is exact in continuous conduction (h-bridge structures
  // with inductance) or at rest (no inductance: `exact_at_rest_only`).
  bool exact_at_rest_only = false;
};

// The inverse of `drive` at `supply_V`. `duty_step`: the firmware's PWM
// resolution (1/255 for the ATmega168's 8-bit Timer0). Throws boram::Error
// when the drive cannot deliver any voltage (V_on <= 0) or supply_V <= 0.
DriveInverse drive_inverse(const HBridge& drive, double supply_V, double duty_step = 1.0 / 255);

// The firmware's law (src/onboard/boram_balance.c bb_drive_duty): the signed
// duty in [-1, 1] for the commanded voltage v_V; 0 when |v_V| <= threshold_V.
double drive_inverse_duty(const DriveInverse& inverse, double v_V);

}  // namespace boram
