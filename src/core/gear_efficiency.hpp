// The gear's efficiency eta from a lift (docs/drop-weight.md, "Lifting the
// weight: the gear's efficiency"): the motor winds up a known weight at a
// steady speed, against the same duty's unloaded speed. Pure computation.
//
// The gear passes eta of the torque T_r the rotor side puts in while the
// motor drives. With the weight m on the rim r_p, rising at a steady w_lift:
//   eta Q_r(w_lift) = m g r_p,   unloaded at the same duty: Q_r(w_0) = 0,
// Q_r the rotor side's net torque, linear in w with slope -K^2/R, so
//   D_f = eta K^2/R = m g r_p / (w_0 - w_lift)        (absolute: m g r_p known)
// `fit motor`, given the drop weight's J' = J_w + J_r / eta, fits the
// unloaded steps' time constant (J_r + J_w / eta) R / K^2, so its damping is
//   D_app = (K^2/R) eta J' / J_d,   J_d = J_w + eta J_r = J_w + eta^2 (J' - J_w)
// and D_f / D_app = J_d / J' gives eta^2 = (J' D_f / D_app - J_w) / (J' - J_w).
// fit motor's rows hold braked rests too, in which the wheel drives the rotor
// (J_r + eta J_w per unit of rotor torque, not J_r + J_w / eta): its D_app
// lies between the driven and the braked values, D_drive (1 + u (rho - 1)),
// rho = (J_r + J_w / eta) / (J_r + eta J_w), u unknown in [0, 1]: taken as
// 0.5 +- 1/sqrt(12) (uniform), so eta solves a fixed point.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace boram {

// A straight line through the angle over the settled part of a step,
// [begin + settle_fraction (end - begin), end]: the speed, its standard
// deviation (the line's own, and the encoder's quantisation: two endpoints
// anywhere within a count, q / (sqrt(6) T)), and how much faster the second
// half of the window turned than the first (with that difference's
// standard deviation): a wheel still accelerating is not steady.
struct SteadySpeed {
  double begin_s = 0, end_s = 0;
  std::size_t samples = 0;
  double speed_rad_s = 0, speed_rad_s_stddev = 0;
  double drift_rad_s = 0, drift_rad_s_stddev = 0;
  double rmse_counts = 0;  // the angle's residuals from the line
  bool steady = false;     // |drift| within 4 of its sigma, and turning
};
SteadySpeed steady_speed(const std::vector<double>& t_s, const std::vector<double>& angle_rad,
                         double step_begin_s, double step_end_s, double resolution_rad,
                         double settle_fraction = 0.4);

struct GearInputs {
  double load_mass_kg = 0, pulley_radius_m = 0, gravity_m_s2 = 9.81;
  double unloaded_speed_rad_s = 0, unloaded_speed_rad_s_stddev = 0;  // w_0
  double lift_speed_rad_s = 0, lift_speed_rad_s_stddev = 0;          // w_lift
  // The drop weight's wheel-side equivalents J' and tau_f'.
  double equivalent_inertia_kgm2 = 0, equivalent_inertia_kgm2_stddev = 0;
  double equivalent_friction_Nm = 0, equivalent_friction_Nm_stddev = 0;
  double wheel_inertia_kgm2 = 0;  // J_w, the wheel's own (from its mass and radius)
  // fit motor's, given J': K^2/R and the torque per volt, and the back-emf K.
  double apparent_damping_Nm_s_per_rad = 0, apparent_damping_Nm_s_per_rad_stddev = 0;
  double apparent_torque_per_volt_Nm_per_V = 0, apparent_torque_per_volt_Nm_per_V_stddev = 0;
  double K_Nm_per_A = 0, K_Nm_per_A_stddev = 0;
};

struct Estimate {
  double value = 0, stddev = 0;
};

struct GearFit {
  Estimate forward_damping;         // D_f = eta K^2/R from the lift alone
  Estimate eta_raw;                 // the solution, which may exceed 1 within its error
  double eta = 0;                   // min(eta_raw, 1): what the values below use
  double eta_interval[2] = {0, 0};  // eta_raw -+ 2 sigma, clipped to (0, 1]
  bool eta_clipped = false;         // eta_raw > 1: reported as 1
  // The lossless plant's values (what the simulator's motor.* keys mean).
  Estimate rotor_inertia_kgm2;        // J_r = eta (J' - J_w)
  Estimate inertia_kgm2;              // J = J_w + J_r
  Estimate friction_torque_Nm;        // tau_f = eta tau_f'
  Estimate damping_Nm_s_per_rad;      // K^2/R = D_f / eta
  Estimate resistance_ohm;            // R = K^2 / (K^2/R)
  Estimate torque_per_volt_Nm_per_V;  // fit motor's, times J_d / (eta J')
  // What the motor driving the wheel sees (the balance model's equivalents);
  // forward_damping above is its K^2/R.
  Estimate forward_inertia_kgm2;              // J_d = J_w + eta J_r
  Estimate forward_friction_torque_Nm;        // eta tau_f
  Estimate forward_torque_per_volt_Nm_per_V;  // eta times the torque per volt
  // The two equations with the solution put back, relative: D_app's
  // prediction (K^2/R) eta J' / J_d against fit motor's, and the lift's
  // steady balance eta (K^2/R) (w_0 - w_lift) against m g r_p.
  double damping_residual = 0, lift_residual = 0;
  // rho: the driven over the braked time constant's inertia, at the solution.
  double drive_brake_ratio = 1;
};

// The values for a gear of a given efficiency eta, from the inputs' drop
// weight (J', tau_f'), fit motor's K^2/R and torque per volt and K (the
// lift's fields are not used), with fit motor's braked rows the uniform mix
// solve_gear takes (u = 0.5). The same equations as solve_gear's, run
// forward from eta instead of solved for it: at eta = 1 every value is the
// lossless one fit motor reports (J', tau_f', K^2/R, K^2 / (K^2/R)).
struct GearValues {
  double eta = 1;
  double rotor_inertia_kgm2 = 0, inertia_kgm2 = 0, friction_torque_Nm = 0;
  double damping_Nm_s_per_rad = 0, resistance_ohm = 0, torque_per_volt_Nm_per_V = 0;
  double forward_inertia_kgm2 = 0, forward_friction_torque_Nm = 0;
  double forward_damping_Nm_s_per_rad = 0, forward_torque_per_volt_Nm_per_V = 0;
};
GearValues gear_values_at(const GearInputs& in, double eta);

// Where the data do not fix eta (no lift): each value's smallest and largest
// over eta in [eta_min, 1], the central values (the inputs' own standard
// deviations come on top). Throws boram::Error for eta_min outside (0, 1] or
// inputs gear_values_at cannot use (J' not above J_w, a damping or K not
// positive).
// The smallest efficiency taken when none is measured or given
// (motor.gear_efficiency_min): a spur stage of moulded plastic passes about
// 0.85-0.95 of its torque, and a small gear motor has three to five of them
// with their bearings, so a train below one half would be a damaged one.
inline constexpr double kDefaultGearEfficiencyMin = 0.5;

struct GearValueRange {
  double eta_min = 0;
  GearValues low, high;
};
GearValueRange gear_value_range(const GearInputs& in, double eta_min);

// Throws boram::Error when the inputs are not physical (the lift as fast as
// or faster than the unloaded wheel, J' not above J_w) or give no eta in
// (0, 1] within 3 sigma.
GearFit solve_gear(const GearInputs& in);

}  // namespace boram
