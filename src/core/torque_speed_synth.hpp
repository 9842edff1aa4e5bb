// Exact closed-form responses of the ideal actuator of the BoRam paper, for
// tests and benchmarks: torque-speed steps (eq. 26 with J w_dot = tau - tau_f)
// and a drop-weight run (eqs. 23-25). Pure computation: the caller turns the
// traces into logs.
//
// The ideal actuator: J_eff w_dot = (K/R) v - (K^2/R) w - tau_f sgn(w) + tau_g
// with v = duty * supply_V, J_eff = J + m r_p^2 and tau_g = s_g m g r_p while a
// weight m hangs on a string round a pulley of radius r_p (s_g = +1 when the
// weight pulls the wheel in the positive encoder direction). At duty 0 the
// motor sees v = 0 and brakes (or coasts: IdealMotor::brake_at_zero_duty).
// Between steps the wheel is held at rest once it has stopped (the weight
// does not unwind it); a step whose rest is too short starts while the wheel
// still turns. The drop-weight run has the bridge off (eqs. 23-25).
#pragma once

#include <cstdint>
#include <vector>

namespace boram {

struct IdealMotor {
  double torque_constant_Nm_per_A = 0;  // K
  double resistance_ohm = 0;            // R
  double inertia_kgm2 = 0;              // J
  double friction_torque_Nm = 0;        // tau_f
  double load_mass_kg = 0;              // m (0: no hanging load)
  double pulley_radius_m = 0;           // r_p
  double load_torque_sign = -1;         // s_g: -1 when positive duty lifts the weight
  double gravity_m_s2 = 9.81;
  // At duty 0 the motor sees v = 0 (docs/firmware.md: exactly duty *
  // supply_V), so the back-emf brakes it with -(K^2/R) w. False: the bridge
  // is off and the motor coasts against friction alone.
  bool brake_at_zero_duty = true;
};

struct SynthStep {
  double duty = 0;    // signed, [-1, 1]
  double step_s = 0;  // time at that duty
  double rest_s = 0;  // time at duty 0 after it
  IdealMotor motor;   // the motor during this step (a test may vary it per step)
};

struct SynthTrace {
  std::vector<double> t_s;
  std::vector<double> duty;          // applied during [t_i, t_i+1)
  std::vector<double> angle_rad;     // exact wheel angle at t_i
  std::vector<std::int64_t> counts;  // floor(angle / (2 pi / cpr))
};

// Samples every `sample_period_s` from t = 0: `lead_s` of rest, then each step
// and its rest in order. The wheel starts at `angle0_rad`.
SynthTrace synthesize_torque_speed(const std::vector<SynthStep>& steps, double supply_V,
                                   double sample_period_s, int encoder_cpr, double lead_s,
                                   double angle0_rad = 0);

// Drop-weight run (eqs. 23-25): at rest until `release_s`, then the weight
// accelerates the wheel in direction `direction` (+1/-1) with
// a1 = (m g r_p - tau_f) / (J + m r_p^2) until it has fallen `drop_m`
// (the string leaves the rim), then a2 = -tau_f / J until the wheel stops.
struct IdealDropWeightTimes {
  double accel_rad_s2 = 0;  // a1 (positive: magnitude)
  double decel_rad_s2 = 0;  // a2 (negative)
  double detach_time_s = 0;
  double stop_time_s = 0;
};
SynthTrace synthesize_drop_weight(const IdealMotor& motor, double drop_m, double release_s,
                                  double duration_s, double sample_period_s, int encoder_cpr,
                                  double direction = 1, double angle0_rad = 0,
                                  IdealDropWeightTimes* truth = nullptr);

// The ideal step response from rest (closed form): speed and angle gained a
// time `t` after the step starts, for a constant drive torque D = (K/R) v +
// tau_g. Zero if |D| <= tau_f (the wheel does not start).
struct SpinUp {
  double final_speed_rad_s = 0;  // w_inf = (D - sgn(D) tau_f) / (K^2/R)
  double time_constant_s = 0;    // T = J_eff / (K^2/R)
};
SpinUp ideal_spin_up(const IdealMotor& motor, double voltage_V);

}  // namespace boram
