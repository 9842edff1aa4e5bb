// The drive between a commanded duty and the motor: an average-value model of
// the L293D H-bridge under enable-pin PWM, and the wheel it turns. Pure
// computation; docs/drive-model.md derives every equation.
//
// The BoRam paper takes the motor voltage as v = duty * supply_V (section
// 6.2) and fits eq. 26 to each duty's curve. A real L293D does not deliver
// that: each conducting output drops a volt or more, and while the enable pin
// is low the current either recirculates through one output and a clamp
// diode (slow decay) or returns to the supply through two clamp diodes (fast
// decay). With the motor's inductance L the current may also stop within a
// PWM period (discontinuous conduction), and then the terminals see the
// back-emf for the rest of it. This model is the exact periodic steady state
// of that circuit (eq. 5 with L, the piecewise-exponential current of
// core/plant.hpp's switching simulation), with the back-emf held constant over
// a period; its mean current gives the mean torque (eq. 1).
#pragma once

#include <string>
#include <vector>

namespace boram {

enum class DecayMode {
  kSlow,  // off-time: one output stays on, the current recirculates against diode + half the drop
  kFast,  // off-time: both outputs off, the current returns to the supply through two diodes
  // A MOSFET bridge's (the TB6612FNG's) PWM-low: both low-side switches on, the
  // motor short-circuited through on_resistance_ohm; the current may reverse.
  kShortBrake,
};
std::string to_string(DecayMode m);

// What the driver does to the voltage. The ideal drive of the paper is
// driver_drop_V = 0, inductance_H = 0 with... no decay path: v = duty * supply_V
// (see `ideal`).
struct HBridge {
  bool ideal = false;  // the paper's model: v = duty * supply_V, nothing else
  DecayMode decay = DecayMode::kSlow;
  double driver_drop_V = 0;   // source + sink saturation of the two conducting outputs
  double diode_drop_V = 0.7;  // each clamp diode
  double inductance_H = 0;    // the motor's armature inductance
  // Forward drop minus backward drop. Forward (duty > 0) conducts through one
  // output's source and the other's sink, backward through the other pair,
  // and no two output stages of an L293D are alike: the drop of each
  // direction is driver_drop_V +- drop_asymmetry_V / 2 (hbridge_drop_V).
  double drop_asymmetry_V = 0;
  // A MOSFET bridge: the two conducting switches' resistance (upper + lower;
  // the TB6612FNG's data sheet: 0.5 ohm typical) in series with the motor in
  // the on-time and in the short brake alike. 0 for the L293D, whose bipolar
  // outputs drop driver_drop_V instead.
  double on_resistance_ohm = 0;
  // The brake (duty 0: both outputs low). 0: a short through the motor's R
  // (a MOSFET bridge's two low-side switches; the paper's model). An L293D's
  // outputs are bipolar: the braking current flows into one output's sink
  // transistor and out of the other's lower clamp diode, so it stops once the
  // back-emf falls below V_CE(sat) + V_F, about 1.2 V (the data sheet's
  // V_OL and V_F): i = -sgn(e) max(|e| - brake_drop_V, 0) / R.
  double brake_drop_V = 0;
};

// The drop of the two outputs conducting in `direction` (> 0 forward, < 0
// backward): driver_drop_V + sign(direction) drop_asymmetry_V / 2.
double hbridge_drop_V(const HBridge& drive, double direction);

// The motor's electrical constants, referred to the wheel axle (eqs. 1-6).
struct MotorElectrical {
  double K_Nm_per_A = 0;  // torque constant = back-emf constant (eq. 4)
  double R_ohm = 0;       // armature resistance (eq. 6)
};

// Mean motor current [A] over a PWM period in periodic steady state, for a
// signed duty in [-1, 1] (sign: the direction pins; magnitude: the enable
// pin's on-fraction) and the back-emf e = K w_enc held constant. Duty 0 is the
// brake (both outputs low: v = 0). `coast`: the enable pin held low for the
// whole period.
double hbridge_mean_current_A(const MotorElectrical& motor, const HBridge& drive, double duty,
                              double pwm_hz, double supply_V, double back_emf_V,
                              bool coast = false);

// The mean voltage the motor's terminals see [V]: e + R * mean current (the
// inductor's mean voltage is zero in periodic steady state).
double hbridge_mean_voltage_V(const MotorElectrical& motor, const HBridge& drive, double duty,
                              double pwm_hz, double supply_V, double back_emf_V);

// The smallest |duty| that starts the wheel from rest against Coulomb
// friction tau_f (the dead band), in the direction `sign` (+1 or -1); 1.0 or
// more when even full duty does not.
double hbridge_dead_band_duty(const MotorElectrical& motor, const HBridge& drive, double pwm_hz,
                              double supply_V, double friction_torque_Nm, double sign = 1);

// One wheel on the bench (body clamped), turned by its motor through the
// drive, against Coulomb and viscous friction: the model that `boram fit
// motor` identifies and `boram validate` checks.
//   J w_dot = K i_mean(duty, K w) - tau_f sgn(w) - b w          (eqs. 1, 8, 26)
// A wheel at rest stays at rest while |K i_mean(duty, 0)| <= tau_f.
struct WheelModel {
  MotorElectrical motor;
  HBridge drive;
  double inertia_kgm2 = 0;                   // J
  double friction_torque_Nm = 0;             // tau_f
  double viscous_friction_Nm_s_per_rad = 0;  // b
  double supply_V = 0;
};

// The wheel's steady speed [rad/s] under a constant signed `duty` at
// `pwm_hz`: the root of K i_mean(duty, K w) = tau_f sgn(w) + b w (eqs. 1 and
// 26 with w_dot = 0), by bisection. 0 inside the dead band.
double steady_speed_rad_s(const WheelModel& model, double duty, double pwm_hz);

// The torque per commanded volt at stall in `direction` (> 0 forward): the
// stall torque's slope between half and full duty, d(tau)/d(duty supply_V)
// at w = 0 [N m/V], what the controller's gain rests on (`boram fit motor`'s
// torque_per_volt_Nm_per_V).
double stall_torque_per_volt_Nm_per_V(const WheelModel& model, double pwm_hz, double direction = 1);

// What the duty column's zeros mean: the brake (torque-speed and validation
// runs), an open driver (enable low), or leads unplugged (drop-weight runs).
enum class ZeroDuty { kBrake, kCoast, kDisconnected };

struct WheelTrace {
  std::vector<double> angle_rad;  // at each t_s, relative to the first
  std::vector<double> rate_rad_s;
};

// Simulates the wheel from rest at t_s[0] (or at `initial_rate_rad_s`), open
// loop, holding duty[i] over [t_s[i], t_s[i+1]) at `pwm_hz[i]`. RK4 with steps
// of at most `max_step_s`. When `reset_angle` is given (one flag per row),
// the simulated angle is set to `measured_angle_rad[i]` at each flagged row
// (the rate carries on): the fit's segment-wise output error.
WheelTrace simulate_wheel(const WheelModel& model, const std::vector<double>& t_s,
                          const std::vector<double>& duty, const std::vector<double>& pwm_hz,
                          ZeroDuty zero_duty, double max_step_s = 1e-3,
                          double initial_rate_rad_s = 0,
                          const std::vector<char>* reset_angle = nullptr,
                          const std::vector<double>* measured_angle_rad = nullptr);

}  // namespace boram
