#include "core/plant.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/balance_mechanics.hpp"
#include "core/error.hpp"

namespace boram {
namespace {

// State packing: [x, theta, x_dot, theta_dot, phi_l, phi_r, phi_dot_l,
// phi_dot_r, motor work, friction work, drive angle, drive rate] (the drive's
// only with backlash: both sides' drives turn alike).
enum : std::size_t { kX, kTh, kXd, kThd, kPhi0, kPhi1, kPhid0, kPhid1, kWm, kWf, kDrv, kDrvd };

// The gear contact's stiffness per side, k = J_d (2 pi f)^2: the drive alone
// on a rigid wheel would ring at f = 200 Hz (a stiff Lego gear mesh).
constexpr double kContactHz = 200;
// The longest RK4 step against the contact's fastest mode, |lambda| h. That
// mode, the drives against the wheels and the body, is faster than the drive
// alone (415 Hz for the paper's robot upright, |lambda| h = 0.26 at the
// default 1e-4 s): with backlash the steps are cut to 0.15 (5.8e-5 s there),
// where RK4's own damping of the contact's ringing, (|lambda| h)^6 / 72 of
// its energy per step, is 1.6e-7.
constexpr double kContactStepRadians = 0.15;

void require(bool ok, const std::string& what, double value) {
  if (!ok) {
    std::ostringstream why;
    why << what << " = " << value;
    throw Error(why.str());
  }
}

double sign(double v) { return v > 0 ? 1.0 : (v < 0 ? -1.0 : 0.0); }

// i(t) = i_inf + (i0 - i_inf) e^(-t/tau); returns the integral of i over h.
double exponential_charge(double i0, double i_inf, double tau, double h) {
  return i_inf * h - (i0 - i_inf) * tau * std::expm1(-h / tau);
}

}  // namespace

std::array<bool, 2> quadrature_channels(std::int64_t count) {
  std::int64_t phase = ((count % 4) + 4) % 4;
  static constexpr std::array<std::array<bool, 2>, 4> kGray = {
      {{false, false}, {true, false}, {true, true}, {false, true}}};
  return kGray[static_cast<std::size_t>(phase)];
}

BalanceAccel balance_accelerations(const RobotParams& p, double theta_rad, double theta_dot_rad_s,
                                   double wheel_torque_sum_Nm, double cg_offset_rad,
                                   double slope_rad) {
  BalanceAccel out;
  balance_accelerations(balance_mass_terms(p), theta_rad + cg_offset_rad, theta_dot_rad_s,
                        wheel_torque_sum_Nm, slope_rad, out.x_ddot_m_s2, out.theta_ddot_rad_s2);
  return out;
}

double swing_drive_inertia_kgm2(const RobotParams& p) {
  // The swing is measured physics: the drives turn against the body whatever
  // mechanics a design model assumes.
  RobotParams physical = p;
  physical.mechanics = BalanceMechanics::kDriveOnBody;
  return 2 * inertia_split(physical).drive_kgm2;
}

double swing_inertia_kgm2(const RobotParams& p) {
  return p.body_inertia_kgm2 + p.body_mass_kg * p.body_cg_distance_m * p.body_cg_distance_m +
         swing_drive_inertia_kgm2(p);
}

double average_motor_torque_Nm(const RobotParams& p, double v, double w_enc_rad_s) {
  const double K = p.torque_constant_Nm_per_A, R = p.resistance_ohm;
  return (K / R) * v - (K * K / R) * w_enc_rad_s;
}

double advance_motor_current(double& i_A, double h_s, Connection c, double v_source_V, double e_V,
                             double R_ohm, double L_H, double clamp_V) {
  if (h_s <= 0) return i_A;
  const double tau = L_H / R_ohm;
  if (c == Connection::kSource) {
    const double i_inf = (v_source_V - e_V) / R_ohm;
    if (tau <= 0) {
      i_A = i_inf;
      return i_inf;
    }
    const double q = exponential_charge(i_A, i_inf, tau, h_s);
    i_A = i_inf + (i_A - i_inf) * std::exp(-h_s / tau);
    return q / h_s;
  }
  if (c == Connection::kRecirculate) {
    // Slow decay: the current keeps flowing through one output and a clamp
    // diode against clamp_V, stops at zero and does not reverse.
    if (i_A == 0) return 0;
    const double dir = sign(i_A);
    const double i_inf = (-dir * clamp_V - e_V) / R_ohm;
    if (dir * i_inf >= 0) {
      const double q = tau > 0 ? exponential_charge(i_A, i_inf, tau, h_s) : i_inf * h_s;
      i_A = tau > 0 ? i_inf + (i_A - i_inf) * std::exp(-h_s / tau) : i_inf;
      return q / h_s;
    }
    if (tau <= 0) {
      i_A = 0;
      return 0;
    }
    const double t_z = std::min(tau * std::log((i_A - i_inf) / (-i_inf)), h_s);
    const double q = exponential_charge(i_A, i_inf, tau, t_z);
    i_A = t_z < h_s ? 0 : i_inf + (i_A - i_inf) * std::exp(-h_s / tau);
    return q / h_s;
  }
  // Open: the diodes conduct in the direction of the current (or, from zero,
  // when the back-emf exceeds the clamp); the terminal voltage is then
  // -sign(i) clamp_V.
  double dir = sign(i_A);
  if (dir == 0) {
    if (std::abs(e_V) <= clamp_V) return 0;  // open circuit: no current
    dir = -sign(e_V);                        // generator driving current through the diodes
  }
  const double i_inf = (-dir * clamp_V - e_V) / R_ohm;
  if (tau <= 0) {
    i_A = dir * i_inf > 0 ? i_inf : 0;
    return i_A;
  }
  if (dir * i_inf >= 0) {  // never reaches zero
    const double q = exponential_charge(i_A, i_inf, tau, h_s);
    i_A = i_inf + (i_A - i_inf) * std::exp(-h_s / tau);
    return q / h_s;
  }
  // Decays through zero at t_z, then stays at zero.
  const double t_z = tau * std::log((i_A - i_inf) / (-i_inf));
  if (t_z >= h_s) {
    const double q = exponential_charge(i_A, i_inf, tau, h_s);
    i_A = i_inf + (i_A - i_inf) * std::exp(-h_s / tau);
    return q / h_s;
  }
  const double q = exponential_charge(i_A, i_inf, tau, t_z);
  i_A = 0;
  return q / h_s;
}

namespace {

// The connection and source voltage of one motor at PWM phase `on`.
struct Drive {
  Connection connection;
  double v_source;
  double clamp_V;  // advance_motor_current's, for kOpen and kRecirculate
  // The current flows through the battery: out of it while a pair of
  // outputs drives (kSource, duty != 0), back into it through two clamp
  // diodes (kOpen against supply_V + 2 diode drops).
  bool via_supply = false;
};

// The drop of the outputs that conduct for `duty`'s direction.
double drop_for(const DriveModel& d, double duty) {
  return d.driver_drop_V + sign(duty) * d.drop_asymmetry_V / 2;
}

// The brake's dead zone (DriveModel::sink_diode_brake): one clamp diode and
// one output's sink saturation, half the two outputs' drop.
double brake_clamp_V(const DriveModel& d) { return d.diode_drop_V + d.driver_drop_V / 2; }

bool diode_brake(const DriveModel& d) { return d.sink_diode_brake && d.chip == BridgeChip::kL293d; }

// The voltage an open or recirculating path clamps at (clamp_V): fast decay
// through two clamp diodes into the supply; slow decay through one
// conducting output (of `duty`'s direction) and one clamp diode; the L293D's
// brake through a sink transistor and a clamp diode, from zero current too
// (Connection::kOpen: the back-emf drives current once it exceeds the clamp).
Drive drive_of(const MotorCommand& m, bool on, double supply_V, const DriveModel& d) {
  const double open_clamp = supply_V + 2 * d.diode_drop_V;
  if (m.coast) return {Connection::kOpen, 0, open_clamp, true};
  if (m.duty == 0) {  // brake: both outputs low
    if (diode_brake(d)) return {Connection::kOpen, 0, brake_clamp_V(d)};
    return {Connection::kSource, 0, 0};
  }
  // TB6612: PWM low is the short brake, like the zero duty.
  if (!on && d.chip == BridgeChip::kTb6612) return {Connection::kSource, 0, 0};
  if (!on && d.slow_decay) {
    return {Connection::kRecirculate, 0, d.diode_drop_V + drop_for(d, m.duty) / 2};
  }
  if (!on) return {Connection::kOpen, 0, open_clamp, true};
  return {Connection::kSource, sign(m.duty) * std::max(supply_V - drop_for(d, m.duty), 0.0), 0,
          true};
}

// The resistance in the current's path: the motor's, plus the MOSFETs' while
// two of them conduct (the diodes' paths are the drop alone). With
// driver_drop_ohm, the driving pair of outputs' (in series: the drop
// driver_drop_V + driver_drop_ohm |i|, against the current either way), half
// of it where one output conducts (recirculation, the sink-diode brake); the
// short brake stays the paper's ideal short. With battery_resistance_ohm,
// the motor's own share of the battery's drop (the supply's sag by this
// motor's current, exact in every stretch; the other motor's share is in
// the supply voltage drive_of was given).
double path_ohm(const Drive& drv, double motor_ohm, const DriveModel& d) {
  double ohm = drv.connection == Connection::kSource ? motor_ohm + d.on_resistance_ohm : motor_ohm;
  if (d.driver_drop_ohm > 0) {
    if (drv.connection == Connection::kSource && drv.via_supply) ohm += d.driver_drop_ohm;
    if (drv.connection == Connection::kRecirculate ||
        (drv.connection == Connection::kOpen && !drv.via_supply)) {
      ohm += d.driver_drop_ohm / 2;
    }
  }
  if (d.battery_resistance_ohm > 0 && drv.via_supply) ohm += d.battery_resistance_ohm;
  return ohm;
}

// The mean current the battery delivers for a motor whose mean current over
// a stretch was `mean_A` (negative: returned into the supply).
double battery_current_A(const Drive& drv, double duty, double mean_A) {
  if (!drv.via_supply) return 0;
  if (drv.connection == Connection::kSource) return sign(duty) * mean_A;
  return -std::abs(mean_A);  // through the clamp diodes into the supply
}

double duty_limit(const RobotParams& p, const DriveModel& d) {
  if (d.voltage_limit_V > 0) return std::min(1.0, d.voltage_limit_V / p.supply_V);
  return 1.0;
}

}  // namespace

double switching_mean_torque_Nm(const RobotParams& p, const DriveModel& d, double duty,
                                double pwm_hz, double w_enc_rad_s, int periods) {
  const double K = p.torque_constant_Nm_per_A, R = p.resistance_ohm;
  const double T = 1 / pwm_hz, e = K * w_enc_rad_s;
  MotorCommand m;
  m.duty = std::clamp(duty, -duty_limit(p, d), duty_limit(p, d));
  const double t_on = std::abs(m.duty) * T;
  double i = 0, mean = 0;
  for (int k = 0; k < periods; ++k) {
    Drive on = drive_of(m, true, p.supply_V, d), off = drive_of(m, false, p.supply_V, d);
    double q = advance_motor_current(i, t_on, on.connection, on.v_source, e, path_ohm(on, R, d),
                                     d.inductance_H, on.clamp_V) *
               t_on;
    q += advance_motor_current(i, T - t_on, off.connection, off.v_source, e, path_ohm(off, R, d),
                               d.inductance_H, off.clamp_V) *
         (T - t_on);
    mean = q / T;
  }
  return K * mean;
}

Plant::Plant(const RobotParams& robot, const SimulationParams& sim, const Apparatus& apparatus,
             std::uint64_t seed)
    : robot_(robot), sim_(sim), apparatus_(apparatus), rng_(seed) {
  if (apparatus.kind == ApparatusKind::kBalance) mass_terms_ = balance_mass_terms(robot);
  require(robot.motor_inertia_kgm2 > 0, "actuator inertia J [kg m^2] must be positive",
          robot.motor_inertia_kgm2);
  require(robot.resistance_ohm > 0, "resistance R [ohm] must be positive", robot.resistance_ohm);
  require(robot.torque_constant_Nm_per_A > 0, "torque constant K [N m/A] must be positive",
          robot.torque_constant_Nm_per_A);
  require(robot.supply_V > 0, "supply voltage [V] must be positive", robot.supply_V);
  require(robot.friction_torque_Nm >= 0, "friction torque [N m] must not be negative",
          robot.friction_torque_Nm);
  require(sim.step_s > 0 && sim.step_s <= 0.01, "simulation.step_s [s] must be in (0, 0.01]",
          sim.step_s);
  require(sim.drive.inductance_H >= 0, "simulation.inductance_H must not be negative",
          sim.drive.inductance_H);
  require(sim.drive.friction_smoothing_rad_s > 0,
          "simulation.friction_smoothing_rad_s must be positive",
          sim.drive.friction_smoothing_rad_s);
  require(sim.sensors.encoder_cpr > 0, "simulation.encoder_cpr must be positive",
          sim.sensors.encoder_cpr);
  if (apparatus.kind == ApparatusKind::kBalance || apparatus.kind == ApparatusKind::kSwing) {
    require(robot.body_mass_kg > 0, "body mass M [kg] must be positive", robot.body_mass_kg);
    require(robot.body_inertia_kgm2 > 0, "body inertia I [kg m^2] must be positive",
            robot.body_inertia_kgm2);
    require(robot.wheel_radius_m > 0, "wheel radius r [m] must be positive", robot.wheel_radius_m);
  }
  if (apparatus.kind == ApparatusKind::kSwing) {
    require(robot.body_cg_distance_m > 0, "body centre-of-gravity distance l [m] must be positive",
            robot.body_cg_distance_m);
  }
  if (apparatus.kind == ApparatusKind::kDropWeight) {
    require(apparatus.load_mass_kg > 0, "drop-weight load mass [kg] must be positive",
            apparatus.load_mass_kg);
    require(apparatus.pulley_radius_m > 0, "drop-weight pulley radius [m] must be positive",
            apparatus.pulley_radius_m);
    require(apparatus.drop_m > 0, "drop-weight drop [m] must be positive", apparatus.drop_m);
    require(apparatus.pull_drag_N >= 0 &&
                apparatus.pull_drag_N < apparatus.load_mass_kg * robot.gravity_m_s2,
            "drop-weight pull drag [N] must be in [0, the weight)", apparatus.pull_drag_N);
    require(apparatus.wheel == 0 || apparatus.wheel == 1, "drop-weight wheel must be 0 or 1",
            apparatus.wheel);
    require(apparatus.load_sign == 1 || apparatus.load_sign == -1,
            "drop-weight load sign must be 1 or -1", apparatus.load_sign);
  }
  require(sim.sensors.emf_divider_gain >= 0 && sim.sensors.emf_divider_gain < 1,
          "the back-emf divider gain must be in [0, 1)", sim.sensors.emf_divider_gain);
  require(sim.sensors.emf_wheel == 0 || sim.sensors.emf_wheel == 1,
          "the back-emf wheel must be 0 or 1", sim.sensors.emf_wheel);
  require(sim.sensors.emf_filter_tau_s >= 0, "simulation.emf_filter_tau_s must be >= 0",
          sim.sensors.emf_filter_tau_s);
  for (std::size_t i = 0; i < 2; ++i) {
    const WheelDifference& w = sim.wheel[i];
    const char* name = i == 0 ? "left" : "right";
    RobotParams& rp = wheel_robot_[i];
    DriveModel& dm = wheel_drive_[i];
    rp = robot;
    dm = sim.drive;
    if (w.torque_constant_Nm_per_A) rp.torque_constant_Nm_per_A = *w.torque_constant_Nm_per_A;
    if (w.resistance_ohm) rp.resistance_ohm = *w.resistance_ohm;
    if (w.driver_drop_V) dm.driver_drop_V = dm.hbridge.driver_drop_V = *w.driver_drop_V;
    if (w.diode_drop_V) dm.diode_drop_V = dm.hbridge.diode_drop_V = *w.diode_drop_V;
    if (w.drop_asymmetry_V) {
      dm.drop_asymmetry_V = dm.hbridge.drop_asymmetry_V = *w.drop_asymmetry_V;
    }
    require(rp.torque_constant_Nm_per_A > 0,
            fmt::format("the {} wheel's torque constant K [N m/A] must be positive", name),
            rp.torque_constant_Nm_per_A);
    require(rp.resistance_ohm > 0,
            fmt::format("the {} wheel's resistance R [ohm] must be positive", name),
            rp.resistance_ohm);
    require(dm.driver_drop_V >= 0 && dm.diode_drop_V >= 0,
            fmt::format("the {} wheel's driver and diode drops [V] must not be negative", name),
            std::min(dm.driver_drop_V, dm.diode_drop_V));
    // An identified model's equivalent drop-free drive (docs/drive-model.md)
    // holds the mean of the two directions' drops at zero, so one of them is
    // below zero there: only the simulated hardware must be physical.
    require(dm.averaged_hbridge || dm.driver_drop_V - std::abs(dm.drop_asymmetry_V) / 2 >= 0,
            fmt::format("the {} wheel's driver drop in each direction, driver_drop_V +- "
                        "driver_drop_asymmetry_V / 2 [V], must not be negative",
                        name),
            dm.driver_drop_V - std::abs(dm.drop_asymmetry_V) / 2);
  }
  require(std::isfinite(sim.backlash_rad) && sim.backlash_rad >= 0 && sim.backlash_rad < 0.2,
          "simulation.backlash_rad [rad] must be in [0, 0.2)", sim.backlash_rad);
  require(std::isfinite(sim.backlash_damping_ratio) && sim.backlash_damping_ratio >= 0,
          "simulation.backlash_damping_ratio must be finite and >= 0", sim.backlash_damping_ratio);
  const DriveModel& dm = sim.drive;
  require(std::isfinite(dm.battery_resistance_ohm) && dm.battery_resistance_ohm >= 0,
          "simulation.battery_resistance_ohm [ohm] must be finite and >= 0",
          dm.battery_resistance_ohm);
  require(std::isfinite(dm.driver_drop_ohm) && dm.driver_drop_ohm >= 0,
          "simulation.driver_drop_ohm [ohm] must be finite and >= 0", dm.driver_drop_ohm);
  require(std::isfinite(dm.breakaway_friction_ratio) && dm.breakaway_friction_ratio >= 1,
          "simulation.breakaway_friction_ratio must be finite and >= 1 (1: no breakaway)",
          dm.breakaway_friction_ratio);
  require(std::isfinite(dm.stribeck_speed_rad_s) && dm.stribeck_speed_rad_s > 0,
          "simulation.stribeck_speed_rad_s [rad/s] must be finite and positive",
          dm.stribeck_speed_rad_s);
  require(std::isfinite(sim.gear_efficiency) && sim.gear_efficiency > 0 && sim.gear_efficiency <= 1,
          "simulation.gear_efficiency must be in (0, 1]", sim.gear_efficiency);
  supply_losses_ = dm.battery_resistance_ohm > 0 || dm.driver_drop_ohm > 0;
  if (supply_losses_ && dm.averaged_hbridge) {
    throw Error(
        "simulation.battery_resistance_ohm and simulation.driver_drop_ohm are not modelled with "
        "the averaged H-bridge of an identified [drive_model]: set simulation.pwm_switching = "
        "true, or leave them out");
  }
  gear_losses_ = sim.gear_efficiency < 1;
  if (gear_losses_) {
    if (apparatus.kind == ApparatusKind::kBalance || apparatus.kind == ApparatusKind::kSwing) {
      throw Error(fmt::format(
          "simulation.gear_efficiency = {} is modelled on the bench only (clamped body, drop "
          "weight), not on the {} apparatus: leave it out (or at 1) there",
          sim.gear_efficiency, apparatus.kind == ApparatusKind::kBalance ? "balance" : "swing"));
    }
    // The physical split, whatever mechanics a design model assumes (as the
    // swing's): J_w turns with the wheel, J - J_w is the rotor side.
    RobotParams physical = robot;
    physical.mechanics = BalanceMechanics::kDriveOnBody;
    const InertiaSplit split = inertia_split(physical);
    wheel_side_inertia_kgm2_ = split.wheel_kgm2;
    rotor_inertia_kgm2_ = split.drive_kgm2;
  }
  max_step_s_ = sim.step_s;
  backlash_ = apparatus.kind == ApparatusKind::kBalance && sim.backlash_rad > 0;
  if (backlash_) {
    // The drive J_d = J - J_w becomes its own body; the wheels and the body
    // keep the mechanics without it (J_w alone turning with the wheel).
    const double J_d = inertia_split(robot).drive_kgm2;
    require(J_d > 0,
            "simulation.backlash_rad needs a drive with inertia, J - J_w > 0 (the paper's "
            "mechanics, or wheel.inertia_kgm2 = J, has none) [kg m^2]",
            J_d);
    RobotParams wheels_only = robot;
    wheels_only.mechanics = BalanceMechanics::kDriveOnBody;
    wheels_only.motor_inertia_kgm2 = wheels_only.wheel_inertia_kgm2 =
        inertia_split(robot).wheel_kgm2;
    wheel_terms_ = balance_mass_terms(wheels_only);
    drive_inertia_kgm2_ = J_d;
    const double omega_d = 2 * kPi * kContactHz;
    contact_stiffness_Nm_per_rad_ = J_d * omega_d * omega_d;
    contact_damping_Nm_s_per_rad_ =
        2 * sim.backlash_damping_ratio * std::sqrt(contact_stiffness_Nm_per_rad_ * J_d);
    half_gap_rad_ = sim.backlash_rad / 2;
    // The contact's mode: the gap's coordinate delta = phi_w - phi_d has the
    // inverse inertia mu = 1 / (2 J_d) + g' M^-1 g (M the wheels' and body's
    // mass matrix, g = (1/r, -1): phi_w = x/r - theta), largest upright
    // (cos = 1), against the stiffness 2k and damping 2c of both sides.
    const BalanceMassTerms& w = wheel_terms_;
    const double r = w.wheel_radius_m, a12 = w.body_moment_kg_m;
    const double det = w.mass_x_kg * w.tilt_inertia_kgm2 - a12 * a12;
    const double mu =
        1 / (2 * J_d) + (w.tilt_inertia_kgm2 / (r * r) + 2 * a12 / r + w.mass_x_kg) / det;
    const double omega = std::sqrt(2 * contact_stiffness_Nm_per_rad_ * mu);
    const double zeta = contact_damping_Nm_s_per_rad_ * mu / omega;
    const double fastest = omega * std::max(1.0, zeta + std::sqrt(std::max(zeta * zeta - 1, 0.0)));
    max_step_s_ = std::min(sim.step_s, kContactStepRadians / fastest);
  }
  gyro_bias_ = sim.sensors.gyro_bias_rad_s;
  input_ = DriveInput::coasting();
  update_derived();
  emf_filtered_V_ = emf_divider_V();
  accel_filtered_ = imu_specific_force(x_ddot_, theta_ddot_);
}

double Plant::emf_divider_V() const {
  // Lead B on ground, lead A through R1 to A5, A5 through R2 to the bias: with
  // no current in the motor (leads off the driver, the divider's ~30 uA
  // neglected), lead A sits at e = K w_enc and A5 at the divider's point,
  //   V = V_bias R1/(R1+R2) + e R2/(R1+R2) = V_bias (1 - g) + g e.
  const SensorModel& sm = sim_.sensors;
  const std::size_t w = static_cast<std::size_t>(sm.emf_wheel);
  const double e = wheel_robot_[w].torque_constant_Nm_per_A * motor_rate(w);
  return sm.emf_bias_V * (1 - sm.emf_divider_gain) + sm.emf_divider_gain * e;
}

Plant::Vec Plant::pack() const {
  const PlantState& s = state_;
  return {s.x_m,          s.theta_rad,       s.x_dot_m_s,           s.theta_dot_rad_s,
          s.wheel_rad[0], s.wheel_rad[1],    s.wheel_rate_rad_s[0], s.wheel_rate_rad_s[1],
          s.motor_work_J, s.friction_work_J, s.drive_rad[0],        s.drive_rate_rad_s[0]};
}

void Plant::unpack(const Vec& v) {
  PlantState& s = state_;
  s.x_m = v[kX];
  s.theta_rad = v[kTh];
  s.x_dot_m_s = v[kXd];
  s.theta_dot_rad_s = v[kThd];
  s.wheel_rad = {v[kPhi0], v[kPhi1]};
  s.wheel_rate_rad_s = {v[kPhid0], v[kPhid1]};
  s.motor_work_J = v[kWm];
  s.friction_work_J = v[kWf];
  if (backlash_) {
    s.drive_rad = {v[kDrv], v[kDrv]};
    s.drive_rate_rad_s = {v[kDrvd], v[kDrvd]};
  } else {
    sync_drive();
  }
}

void Plant::sync_drive() {
  if (backlash_) return;
  state_.drive_rad = state_.wheel_rad;
  state_.drive_rate_rad_s = state_.wheel_rate_rad_s;
}

double Plant::contact_margin(const Vec& s, int side) const {
  // The teeth meet once the wheel is half the gap h from the drive either
  // way: per side, a spring k on the penetration dz = delta - h side and a
  // damper c push the wheel back towards the drive (and the drive on). They
  // can only push (the damper never holds the teeth together): in contact
  // while both side dz and side (k dz + c delta_rate) are positive.
  const double w_wheel = s[kXd] / robot_.wheel_radius_m - (s[kThd] + body_rate_disturbance_);
  const double delta = s[kPhi0] - s[kDrv], delta_rate = w_wheel - s[kDrvd];
  const double dz = side * delta - half_gap_rad_;
  const double push =
      dz + side * contact_damping_Nm_s_per_rad_ / contact_stiffness_Nm_per_rad_ * delta_rate;
  return std::min(dz, push);
}

int Plant::contact_mode(const Vec& s) const {
  if (contact_margin(s, 1) > 0) return 1;
  if (contact_margin(s, -1) > 0) return -1;
  return 0;
}

double Plant::contact_torque(int contact, double delta, double delta_rate) const {
  if (contact == 0) return 0;
  const double dz = delta - half_gap_rad_ * contact;
  return -2 * (contact_stiffness_Nm_per_rad_ * dz + contact_damping_Nm_s_per_rad_ * delta_rate);
}

Plant::Vec Plant::rk4_state(const Vec& s0, double h, const std::array<double, 2>* fixed,
                            int contact) const {
  auto axpy = [](const Vec& a, double k, const Vec& b) {
    Vec out;
    for (std::size_t i = 0; i < a.size(); ++i) out[i] = a[i] + k * b[i];
    return out;
  };
  const Vec k1 = derivative(s0, fixed, contact);
  const Vec k2 = derivative(axpy(s0, h / 2, k1), fixed, contact);
  const Vec k3 = derivative(axpy(s0, h / 2, k2), fixed, contact);
  const Vec k4 = derivative(axpy(s0, h, k3), fixed, contact);
  Vec s1;
  for (std::size_t i = 0; i < s0.size(); ++i) {
    s1[i] = s0[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
  }
  return s1;
}

Plant::Vec Plant::rk4_contacts(const Vec& s0, double h, const std::array<double, 2>* fixed,
                               int depth) const {
  // The contact's mode held over the step (its force smooth, extended past
  // where the teeth meet or part), so that RK4 keeps its order.
  const int before = contact_mode(s0);
  const Vec s1 = rk4_state(s0, h, fixed, before);
  if (contact_mode(s1) == before || depth >= 8) return s1;
  // The teeth meet or part within the step (the force's kink, and with
  // damping its jump where they meet). Find the instant (regula falsi,
  // Illinois, on the margin that changes sign), step to just past it and go
  // on from there in the new mode.
  auto after = [&](const Vec& s) {  // >= 0 once the contact has changed
    if (before != 0) return -contact_margin(s, before);
    return std::max(contact_margin(s, 1), contact_margin(s, -1));
  };
  auto changed = [&](const Vec& s) { return contact_mode(s) != before; };
  double lo = 0, hi = h, g_lo = after(s0), g_hi = after(s1);
  Vec s_hi = s1;
  int kept = 0;  // which end the last two trials kept (Illinois)
  for (int it = 0; it < 100 && hi - lo > 1e-9 * h; ++it) {
    double t = g_hi > g_lo ? lo + (hi - lo) * (-g_lo) / (g_hi - g_lo) : 0.5 * (lo + hi);
    if (!(t > lo && t < hi)) t = 0.5 * (lo + hi);
    const Vec s_t = rk4_state(s0, t, fixed, before);
    const double g = after(s_t);
    if (changed(s_t)) {
      hi = t, g_hi = g, s_hi = s_t;
      if (kept == 1) g_lo /= 2;
      kept = 1;
    } else {
      lo = t, g_lo = g;
      if (kept == -1) g_hi /= 2;
      kept = -1;
    }
  }
  if (h - hi <= 0) return s_hi;
  return rk4_contacts(s_hi, h - hi, fixed, depth + 1);
}

double Plant::motor_torque_average(int wheel, double w_enc) const {
  const std::size_t w = static_cast<std::size_t>(wheel);
  const MotorCommand& m = input_.motor[w];
  const RobotParams& rp = wheel_robot_[w];
  const DriveModel& dm = wheel_drive_[w];
  if (m.disconnected) return 0;
  const double K = rp.torque_constant_Nm_per_A;
  if (m.coast) {
    // Open: no current (eq. 1 with i = 0) unless the back-emf drives it
    // through the clamp diodes into the supply.
    const double e = K * w_enc;
    const double clamp = rp.supply_V + 2 * dm.diode_drop_V;
    return std::abs(e) > clamp ? -K * sign(e) * (std::abs(e) - clamp) / rp.resistance_ohm : 0;
  }
  const double limit = duty_limit(rp, dm);
  const double duty = std::clamp(m.duty, -limit, limit);
  if (duty == 0 && !dm.averaged_hbridge && diode_brake(dm)) {
    // The L293D's brake: no current until the back-emf passes the clamp.
    const double e = K * w_enc;
    return -K * sign(e) * std::max(std::abs(e) - brake_clamp_V(dm), 0.0) / rp.resistance_ohm;
  }
  if (dm.averaged_hbridge) {
    const MotorElectrical motor{K, rp.resistance_ohm};
    const double hz = input_.pwm_hz > 0 ? input_.pwm_hz : rp.pwm_hz;
    return K * hbridge_mean_current_A(motor, dm.hbridge, duty, hz, rp.supply_V,
                                      K * w_enc);  // eq. 1 with the drive's mean current
  }
  const double v = sign(duty) * std::abs(duty) * std::max(rp.supply_V - drop_for(dm, duty), 0.0);
  if (dm.on_resistance_ohm > 0) {
    // A MOSFET bridge: two switches in series in the on-time and in the short
    // brake of the off-time alike, so eq. 26 with R + R_on.
    RobotParams with_switches = rp;
    with_switches.resistance_ohm += dm.on_resistance_ohm;
    return average_motor_torque_Nm(with_switches, v, w_enc);
  }
  return average_motor_torque_Nm(rp, v, w_enc);  // eq. 26
}

std::array<double, 2> Plant::motor_torques_average(const std::array<double, 2>& w_enc) const {
  if (!supply_losses_)
    return {motor_torque_average(0, w_enc[0]), motor_torque_average(1, w_enc[1])};
  // The average model (eq. 26's continuous conduction, zero volts off) with
  // the battery and the driver's resistance. Motor k is on the supply, with
  // polarity p_k, for the fraction f_k of each period from its start (the
  // two enables' PWM on one timer, aligned, as the switching model has
  // them): f = |duty| while driving, 1 for a coasting motor whose clamp
  // diodes conduct (p = -sign(e)). The battery delivers J(t) = sum_j p_j i_j
  // [t < f_j T] and the drivers see E - R_b J(t), so motor k's mean terminal
  // voltage is
  //   f_k p_k (E + o_k) - f_k r_d i_k - R_b p_k sum_j p_j min(f_k, f_j) i_j
  // (o = -drop driving, +2 diode drops coasting; r_d driving only), and eq. 6
  // for both motors is a 2x2 linear system. A coasting motor's regime (its
  // diodes on or off) is found by iterating.
  const double R_b = sim_.drive.battery_resistance_ohm;
  std::array<double, 2> current{}, f{}, p{}, offset{}, series{}, e{};
  std::array<bool, 2> on_supply{}, coasting{};
  for (std::size_t k = 0; k < 2; ++k) {
    const MotorCommand& m = input_.motor[k];
    const RobotParams& rp = wheel_robot_[k];
    const DriveModel& dm = wheel_drive_[k];
    const double K = rp.torque_constant_Nm_per_A;
    e[k] = K * w_enc[k];
    const double limit = duty_limit(rp, dm);
    const double duty = std::clamp(m.duty, -limit, limit);
    if (m.disconnected) continue;
    if (m.coast) {
      coasting[k] = true;
      on_supply[k] = std::abs(e[k]) > rp.supply_V + 2 * dm.diode_drop_V;
      f[k] = 1;
      p[k] = sign(e[k]);  // the terminal at sign(e) (V_s + 2 V_d), i = -|i| sign(e)
      offset[k] = 2 * dm.diode_drop_V;
      series[k] = rp.resistance_ohm;
      continue;
    }
    if (duty == 0) {  // brake: off the supply
      if (diode_brake(dm)) {
        current[k] = -sign(e[k]) * std::max(std::abs(e[k]) - brake_clamp_V(dm), 0.0) /
                     (rp.resistance_ohm + dm.driver_drop_ohm / 2);
      } else {
        current[k] = -e[k] / (rp.resistance_ohm + dm.on_resistance_ohm);
      }
      continue;
    }
    on_supply[k] = true;
    f[k] = std::abs(duty);
    p[k] = sign(duty);
    offset[k] = -std::min(drop_for(dm, duty), rp.supply_V);  // E - drop >= 0 as in eq. 26's
    series[k] = rp.resistance_ohm + dm.on_resistance_ohm + f[k] * dm.driver_drop_ohm;
  }
  for (int pass = 0; pass < 4; ++pass) {
    // A x = b over the motors on the supply; the others' currents are known.
    double A[2][2] = {{1, 0}, {0, 1}}, b[2] = {0, 0};
    for (std::size_t k = 0; k < 2; ++k) {
      if (!on_supply[k]) {
        b[k] = coasting[k] ? 0.0 : current[k];
        continue;
      }
      const double E = wheel_robot_[k].supply_V;
      A[k][k] = series[k] + R_b * f[k];
      const std::size_t j = 1 - k;
      A[k][j] = on_supply[j] ? R_b * p[k] * p[j] * std::min(f[k], f[j]) : 0.0;
      b[k] = f[k] * p[k] * (E + offset[k]) - e[k];
    }
    const double det = A[0][0] * A[1][1] - A[0][1] * A[1][0];
    const std::array<double, 2> x = {(b[0] * A[1][1] - A[0][1] * b[1]) / det,
                                     (A[0][0] * b[1] - A[1][0] * b[0]) / det};
    // A coasting motor's diodes conduct while its current flows against its
    // back-emf (p i < 0: into the supply), and start once the back-emf
    // exceeds the supply the drivers see now plus two diode drops.
    double J = 0;
    for (std::size_t k = 0; k < 2; ++k) {
      if (on_supply[k]) J += p[k] * f[k] * x[k];
    }
    bool changed = false;
    for (std::size_t k = 0; k < 2; ++k) {
      if (!coasting[k]) continue;
      const double clamp = wheel_robot_[k].supply_V - R_b * J + offset[k];
      const bool conducts = on_supply[k] ? p[k] * x[k] < 0 : std::abs(e[k]) > clamp;
      if (conducts != on_supply[k]) {
        on_supply[k] = conducts;
        changed = true;
      }
    }
    current = x;
    for (std::size_t k = 0; k < 2; ++k) {
      if (coasting[k] && !on_supply[k]) current[k] = 0;
    }
    if (!changed) break;
  }
  return {wheel_robot_[0].torque_constant_Nm_per_A * current[0],
          wheel_robot_[1].torque_constant_Nm_per_A * current[1]};
}

double Plant::weight_drop(const Vec& s) const {
  return apparatus_.load_sign * apparatus_.pulley_radius_m *
         (s[kPhi0 + static_cast<std::size_t>(apparatus_.wheel)] - release_angle_rad_);
}

Plant::Vec Plant::derivative(const Vec& s, const std::array<double, 2>* fixed, int contact) const {
  Vec d{};
  const double tau_f = robot_.friction_torque_Nm, b = sim_.drive.viscous_friction_Nm_s_per_rad;
  const double ws = sim_.drive.friction_smoothing_rad_s;
  std::array<double, 2> w_enc{};
  const bool balance = apparatus_.kind == ApparatusKind::kBalance;
  const bool swing = apparatus_.kind == ApparatusKind::kSwing;
  const double theta_rate = s[kThd] + body_rate_disturbance_;
  for (std::size_t i = 0; i < 2; ++i) {
    // The rate each motor (and its friction) turns at: the drive's.
    w_enc[i] =
        balance ? s[kXd] / robot_.wheel_radius_m - theta_rate : (swing ? -s[kThd] : s[kPhid0 + i]);
    if (backlash_) w_enc[i] = s[kDrvd];
  }
  std::array<double, 2> tau_m{}, tau_fr{};
  if (fixed) {
    tau_m = *fixed;
  } else if (supply_losses_) {
    tau_m = motor_torques_average(w_enc);
  } else {
    for (std::size_t i = 0; i < 2; ++i) {
      tau_m[i] = motor_torque_average(static_cast<int>(i), w_enc[i]);
    }
  }
  const double ratio = sim_.drive.breakaway_friction_ratio;
  for (std::size_t i = 0; i < 2; ++i) {
    // Coulomb friction tau_f, smoothed over +-ws, plus viscous friction;
    // raised to ratio tau_f towards standstill (Stribeck).
    double coulomb = tau_f;
    if (ratio != 1) {
      const double u = w_enc[i] / sim_.drive.stribeck_speed_rad_s;
      coulomb = tau_f * (1 + (ratio - 1) * std::exp(-u * u));
    }
    tau_fr[i] = -coulomb * std::tanh(w_enc[i] / ws) - b * w_enc[i];
  }
  d[kWm] = tau_m[0] * w_enc[0] + tau_m[1] * w_enc[1];
  d[kWf] = tau_fr[0] * w_enc[0] + tau_fr[1] * w_enc[1];
  if (balance && backlash_) {
    // The drives between the body and the wheels: the motors (and their
    // friction) turn them, they turn the wheels through the gear contact.
    const double T_m = tau_m[0] + tau_m[1] + tau_fr[0] + tau_fr[1];
    const double w_wheel = s[kXd] / robot_.wheel_radius_m - theta_rate;
    const double delta = s[kPhi0] - s[kDrv], delta_rate = w_wheel - s[kDrvd];
    const int mode = contact == kContactOfState ? contact_mode(s) : contact;
    const double T_c = contact_torque(mode, delta, delta_rate);
    d[kX] = s[kXd];
    d[kTh] = theta_rate;
    balance_accelerations(wheel_terms_, s[kTh] + cg_offset_rad_, s[kThd], T_c, slope_rad_, d[kXd],
                          d[kThd]);
    d[kPhi0] = d[kPhi1] = w_wheel;
    d[kDrv] = s[kDrvd];
    d[kDrvd] = (T_m - T_c) / (2 * drive_inertia_kgm2_);
    // What the contact does beyond its springs' potential (k dz^2 for both
    // sides, mechanical_energy_J) is lost, with the friction's work: the
    // dampers' 2 c delta_rate^2 while the teeth push, and the potential of a
    // penetration they have let go of (the damper would have pulled).
    if (mode != 0) {
      d[kWf] -= 2 * contact_damping_Nm_s_per_rad_ * delta_rate * delta_rate;
    } else if (std::abs(delta) > half_gap_rad_ && contact_mode(s) == 0) {
      const double dz = delta - half_gap_rad_ * sign(delta);
      d[kWf] += 2 * contact_stiffness_Nm_per_rad_ * dz * delta_rate;
    }
    return d;
  }
  if (balance) {
    const double T = tau_m[0] + tau_m[1] + tau_fr[0] + tau_fr[1];
    d[kX] = s[kXd];
    d[kTh] = theta_rate;
    balance_accelerations(mass_terms_, s[kTh] + cg_offset_rad_, s[kThd], T, slope_rad_, d[kXd],
                          d[kThd]);
    d[kPhi0] = d[kPhi1] = s[kXd] / robot_.wheel_radius_m - theta_rate;
    return d;
  }
  if (swing) {
    if (!state_.weight_released) return d;  // held still by hand
    // The pendulum about the held axle: the balance model's eq. 11 with the
    // axle still (x_dd = 0), the drives' inertia added, and the wheels'
    // reaction: the body receives -T where the wheels receive T.
    const double T = tau_m[0] + tau_m[1] + tau_fr[0] + tau_fr[1];
    const double M = robot_.body_mass_kg, l = robot_.body_cg_distance_m;
    d[kTh] = s[kThd];
    d[kThd] = (-T + M * robot_.gravity_m_s2 * l * std::sin(s[kTh])) / swing_inertia_kgm2(robot_);
    d[kPhi0] = d[kPhi1] = -s[kThd];
    return d;
  }
  for (std::size_t i = 0; i < 2; ++i) {
    double inertia = robot_.motor_inertia_kgm2, load = 0;
    const bool weight_wheel = apparatus_.kind == ApparatusKind::kDropWeight &&
                              static_cast<std::size_t>(apparatus_.wheel) == i;
    if (weight_wheel && !state_.weight_detached) {
      if (!state_.weight_released) continue;  // held by hand: the wheel stays still
      // Eqs. 23-24: the string's tension, m_w (g - r_p w_dot), on the rim.
      const double mw = apparatus_.load_mass_kg, rp = apparatus_.pulley_radius_m;
      inertia += mw * rp * rp;
      load = apparatus_.load_sign * mw * robot_.gravity_m_s2 * rp;
      if (apparatus_.pull_drag_N != 0) {
        const double drag = -apparatus_.pull_drag_N * rp * std::tanh(s[kPhid0 + i] / ws);
        load += drag;
        d[kWf] += drag * s[kPhid0 + i];
      }
    }
    d[kPhi0 + i] = s[kPhid0 + i];
    if (gear_losses_) {
      // The rotor side (J_r = J - J_w: the motor's torque and friction, Q_r)
      // and the wheel side (J_w' = J_w and the weight, its pull Q_w), rigid
      // at one rate w, the gear passing T_w = eta' T_r of the torque T_r the
      // rotor side puts in: eta' = eta while the rotor side drives (T_r w >
      // 0), 1 / eta while the wheel side does, smoothed over w_s as the
      // friction is: eta' = eta^(sign(T_r) tanh(w / w_s)). From
      // J_r a = Q_r - T_r and J_w' a = eta' T_r + Q_w:
      //   T_r = (J_w' Q_r - J_r Q_w) / (eta' J_r + J_w'),
      //   a   = (eta' Q_r + Q_w) / (eta' J_r + J_w').
      const double J_r = rotor_inertia_kgm2_, J_w = inertia - rotor_inertia_kgm2_;
      const double Q_r = tau_m[i] + tau_fr[i], Q_w = load, w = s[kPhid0 + i];
      const double N = J_w * Q_r - J_r * Q_w;
      const double eta = std::pow(sim_.gear_efficiency, sign(N) * std::tanh(w / ws));
      const double T_r = N / (eta * J_r + J_w);
      d[kPhid0 + i] = (eta * Q_r + Q_w) / (eta * J_r + J_w);
      d[kWf] -= (1 - eta) * T_r * w;  // the gear's loss, (T_r - T_w) w >= 0
      continue;
    }
    d[kPhid0 + i] = (tau_m[i] + tau_fr[i] + load) / inertia;
  }
  return d;
}

void Plant::rk4(double h, const std::array<double, 2>* fixed, bool locate_detach) {
  if (backlash_) {  // the balance apparatus: no weight to detach
    unpack(rk4_contacts(pack(), h, fixed, 0));
    return;
  }
  auto axpy = [](const Vec& a, double k, const Vec& b) {
    Vec out;
    for (std::size_t i = 0; i < a.size(); ++i) out[i] = a[i] + k * b[i];
    return out;
  };
  const Vec s0 = pack();
  const Vec k1 = derivative(s0, fixed);
  const Vec k2 = derivative(axpy(s0, h / 2, k1), fixed);
  const Vec k3 = derivative(axpy(s0, h / 2, k2), fixed);
  const Vec k4 = derivative(axpy(s0, h, k3), fixed);
  Vec s1;
  for (std::size_t i = 0; i < s0.size(); ++i) {
    s1[i] = s0[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
  }
  const bool weight_falling = apparatus_.kind == ApparatusKind::kDropWeight &&
                              state_.weight_released && !state_.weight_detached;
  if (locate_detach && weight_falling && weight_drop(s1) >= apparatus_.drop_m) {
    // The string leaves the rim within this step: find when (constant
    // acceleration over the step), take the step to then, and go on without it.
    const std::size_t w = static_cast<std::size_t>(apparatus_.wheel);
    const double y0 = weight_drop(s0), v0 = apparatus_.pulley_radius_m * s0[kPhid0 + w];
    const double a = apparatus_.pulley_radius_m * k1[kPhid0 + w];
    const double gap = apparatus_.drop_m - y0;
    double t = h;
    if (std::abs(a) > 0) {
      t = (-v0 + std::sqrt(std::max(v0 * v0 + 2 * a * gap, 0.0))) / a;
    } else if (v0 > 0) {
      t = gap / v0;
    }
    t = std::clamp(t, 0.0, h);
    if (t > 0) rk4(t, fixed, false);
    state_.weight_detached = true;
    state_.weight_drop_m = apparatus_.drop_m;
    state_.detach_time_s = state_.t_s + t;
    if (h - t > 0) rk4(h - t, fixed, false);
    return;
  }
  unpack(s1);
  if (weight_falling) state_.weight_drop_m = weight_drop(s1);
}

void Plant::update_derived() {
  const bool balance = apparatus_.kind == ApparatusKind::kBalance;
  Vec s = pack();
  Vec d = derivative(s, sim_.drive.switching ? &last_torque_ : nullptr);
  if (balance) {
    const double w = s[kXd] / robot_.wheel_radius_m - s[kThd] - body_rate_disturbance_;
    state_.wheel_rate_rad_s = {w, w};
    x_ddot_ = d[kXd];
    theta_ddot_ = d[kThd];
  } else if (apparatus_.kind == ApparatusKind::kSwing) {
    state_.wheel_rate_rad_s = {-s[kThd], -s[kThd]};
    x_ddot_ = 0;
    theta_ddot_ = d[kThd];
  } else {
    x_ddot_ = theta_ddot_ = 0;
  }
  sync_drive();
}

void Plant::step(double dt_s, const DriveInput& input) {
  if (!(dt_s >= 0) || !std::isfinite(dt_s)) {
    throw Error("simulation step dt_s = " + std::to_string(dt_s) + " must be >= 0 and finite");
  }
  input_ = input;
  const DriveModel& dm = sim_.drive;
  const double pwm_hz = input.pwm_hz > 0 ? input.pwm_hz : robot_.pwm_hz;
  const double T = 1 / pwm_hz;
  const double limit = duty_limit(robot_, dm);
  const double t_end = state_.t_s + dt_s;
  while (!fallen_ && state_.t_s < t_end - 1e-12) {
    double h = std::min(max_step_s_, t_end - state_.t_s);
    if (dm.switching) {
      pwm_phase_s_ = std::fmod(pwm_phase_s_, T);
      // On during [0, duty T) of each period; cut the step at the next edge.
      std::array<double, 2> t_on{};
      double edge = T - pwm_phase_s_;
      for (std::size_t i = 0; i < 2; ++i) {
        t_on[i] = std::min(std::abs(input.motor[i].duty), limit) * T;
        if (pwm_phase_s_ < t_on[i]) edge = std::min(edge, t_on[i] - pwm_phase_s_);
      }
      h = std::min(h, edge);
      std::array<double, 2> torque{};
      // With the battery's resistance each motor's own share of the sag is
      // in its path (path_ohm, exact); the other's is its mean battery
      // current over this stretch, found by iterating the stretch from the
      // same start (Jacobi; converges as (R_b / R)^n).
      const double R_b = dm.battery_resistance_ohm;
      const std::array<double, 2> start = state_.current_A;
      std::array<double, 2> battery{};
      for (int pass = 0; pass < (R_b > 0 ? 50 : 1); ++pass) {
        std::array<double, 2> drawn{};
        state_.current_A = start;
        for (std::size_t i = 0; i < 2; ++i) {
          const bool on = pwm_phase_s_ < t_on[i];
          MotorCommand m = input.motor[i];
          m.duty = std::clamp(m.duty, -limit, limit);
          if (m.disconnected) {
            state_.current_A[i] = torque[i] = 0;
            continue;
          }
          const RobotParams& rp = wheel_robot_[i];
          const DriveModel& wd = wheel_drive_[i];
          const double K = rp.torque_constant_Nm_per_A;
          const double supply = R_b > 0 ? rp.supply_V - R_b * battery[1 - i] : rp.supply_V;
          Drive drv = drive_of(m, on, supply, wd);
          const double e = K * motor_rate(i);
          const double mean = advance_motor_current(
              state_.current_A[i], h, drv.connection, drv.v_source, e,
              path_ohm(drv, rp.resistance_ohm, wd), wd.inductance_H, drv.clamp_V);
          torque[i] = K * mean;  // eq. 1
          drawn[i] = battery_current_A(drv, m.duty, mean);
        }
        const double change =
            std::max(std::abs(drawn[0] - battery[0]), std::abs(drawn[1] - battery[1]));
        battery = drawn;
        if (change <= 1e-12 + 1e-12 * (std::abs(drawn[0]) + std::abs(drawn[1]))) break;
      }
      rk4(h, &torque);
      last_torque_ = torque;
      pwm_phase_s_ += h;
      if (pwm_phase_s_ >= T - 1e-15) pwm_phase_s_ = 0;
    } else {
      rk4(h, nullptr);
    }
    state_.t_s += h;
    if (sim_.sensors.emf_divider_gain > 0) {
      // The capacitor charged through R1 || R2 towards the divider's voltage
      // (held at its end-of-step value: h << tau).
      const double target = emf_divider_V(), tau = sim_.sensors.emf_filter_tau_s;
      emf_filtered_V_ = tau > 0 ? target + (emf_filtered_V_ - target) * std::exp(-h / tau) : target;
    }
    if (sim_.sensors.accel_bandwidth_hz > 0) {
      // The accelerometers' single-pole output filter (the ADXL203's C_x, C_y)
      // driven by the specific force at the end of the step.
      // On the bench (and under impose_motion) the accelerations are the
      // ones set; balancing and swinging, the dynamics' now.
      std::array<double, 2> in = imu_specific_force(x_ddot_, theta_ddot_);
      const bool balance = apparatus_.kind == ApparatusKind::kBalance;
      if (balance || (apparatus_.kind == ApparatusKind::kSwing && state_.weight_released)) {
        const Vec d = derivative(pack(), dm.switching ? &last_torque_ : nullptr);
        in = imu_specific_force(balance ? d[kXd] : 0, d[kThd]);
      }
      const double a = std::exp(-2 * kPi * sim_.sensors.accel_bandwidth_hz * h);
      for (std::size_t i = 0; i < 2; ++i)
        accel_filtered_[i] = in[i] + (accel_filtered_[i] - in[i]) * a;
    }
    if (apparatus_.kind == ApparatusKind::kBalance) {
      const double w = state_.x_dot_m_s / robot_.wheel_radius_m - state_.theta_dot_rad_s -
                       body_rate_disturbance_;
      state_.wheel_rate_rad_s = {w, w};
      sync_drive();
      if (std::abs(state_.theta_rad) >= kPi / 2) fallen_ = true;
    }
    // Gyro bias random walk.
    if (sim_.sensors.gyro_bias_drift_rad_s_per_sqrt_s > 0) {
      std::normal_distribution<double> n(0, 1);
      gyro_bias_ += sim_.sensors.gyro_bias_drift_rad_s_per_sqrt_s * std::sqrt(h) * n(rng_);
    }
  }
  const std::array<double, 2> average_torque =
      fallen_ || dm.switching || !supply_losses_
          ? std::array<double, 2>{}
          : motor_torques_average({motor_rate(0), motor_rate(1)});
  for (std::size_t i = 0; i < 2; ++i) {
    if (fallen_) {
      state_.current_A[i] = 0;
    } else if (!dm.switching) {  // eq. 6 at the end of the step
      const double tau = supply_losses_ ? average_torque[i]
                                        : motor_torque_average(static_cast<int>(i), motor_rate(i));
      state_.current_A[i] = tau / wheel_robot_[i].torque_constant_Nm_per_A;
    }  // with switching, current_A is the inductor's current (a state)
  }
  state_.t_s = t_end;  // no drift from summing sub-steps
  update_derived();
}

void Plant::set_state(const PlantState& s) {
  state_ = s;
  if (apparatus_.kind == ApparatusKind::kBalance) {
    const double phi = s.x_m / robot_.wheel_radius_m - s.theta_rad;
    state_.wheel_rad = {phi, phi};
    if (backlash_) {
      // The drive starts at the gap's centre, turning with the wheel.
      const double w =
          s.x_dot_m_s / robot_.wheel_radius_m - s.theta_dot_rad_s - body_rate_disturbance_;
      state_.drive_rad = {phi, phi};
      state_.drive_rate_rad_s = {w, w};
    }
  }
  if (apparatus_.kind == ApparatusKind::kSwing) state_.wheel_rad = {-s.theta_rad, -s.theta_rad};
  fallen_ = apparatus_.kind == ApparatusKind::kBalance && std::abs(s.theta_rad) >= kPi / 2;
  update_derived();
  accel_filtered_ = imu_specific_force(x_ddot_, theta_ddot_);  // settled
}

void Plant::impose_motion(const PlantState& s, double x_ddot_m_s2, double theta_ddot_rad_s2) {
  set_state(s);
  if (apparatus_.kind == ApparatusKind::kBalance) {
    const double w = s.x_dot_m_s / robot_.wheel_radius_m - s.theta_dot_rad_s;
    state_.wheel_rate_rad_s = {w, w};
    if (backlash_) state_.drive_rate_rad_s = {w, w};
  }
  sync_drive();
  x_ddot_ = x_ddot_m_s2;
  theta_ddot_ = theta_ddot_rad_s2;
  accel_filtered_ = imu_specific_force(x_ddot_, theta_ddot_);
}

void Plant::reset_encoders() { encoder_zero_rad_ = state_.wheel_rad; }

void Plant::release_weight() {
  if (state_.weight_released) return;
  if (apparatus_.kind == ApparatusKind::kSwing) {
    state_.weight_released = true;
    state_.release_time_s = state_.t_s;
    update_derived();
    return;
  }
  if (apparatus_.kind != ApparatusKind::kDropWeight) return;
  state_.weight_released = true;
  state_.release_time_s = state_.t_s;
  release_angle_rad_ = state_.wheel_rad[static_cast<std::size_t>(apparatus_.wheel)];
}

double Plant::mechanical_energy_J() const {
  const RobotParams& p = robot_;
  const PlantState& s = state_;
  if (backlash_) {
    // The wheels and body, the drives (2 J_d / 2) and the contact's springs
    // (2 k / 2) while the teeth touch.
    const double w_d = s.drive_rate_rad_s[0], delta = s.wheel_rad[0] - s.drive_rad[0];
    const double dz = std::abs(delta) > half_gap_rad_ ? delta - half_gap_rad_ * sign(delta) : 0.0;
    return balance_energy_J(wheel_terms_, s.x_m, s.theta_rad + cg_offset_rad_, s.x_dot_m_s,
                            s.theta_dot_rad_s, slope_rad_) +
           drive_inertia_kgm2_ * w_d * w_d + contact_stiffness_Nm_per_rad_ * dz * dz;
  }
  if (apparatus_.kind == ApparatusKind::kBalance) {
    return balance_energy_J(mass_terms_, s.x_m, s.theta_rad + cg_offset_rad_, s.x_dot_m_s,
                            s.theta_dot_rad_s, slope_rad_);
  }
  if (apparatus_.kind == ApparatusKind::kSwing) {
    return 0.5 * swing_inertia_kgm2(p) * s.theta_dot_rad_s * s.theta_dot_rad_s +
           p.body_mass_kg * p.gravity_m_s2 * p.body_cg_distance_m * std::cos(s.theta_rad);
  }
  double e = 0;
  for (std::size_t i = 0; i < 2; ++i) {
    e += 0.5 * p.motor_inertia_kgm2 * s.wheel_rate_rad_s[i] * s.wheel_rate_rad_s[i];
  }
  if (apparatus_.kind == ApparatusKind::kDropWeight && !s.weight_detached) {
    const double v =
        apparatus_.pulley_radius_m * s.wheel_rate_rad_s[static_cast<std::size_t>(apparatus_.wheel)];
    e += 0.5 * apparatus_.load_mass_kg * v * v -
         apparatus_.load_mass_kg * p.gravity_m_s2 * s.weight_drop_m;
  }
  return e;
}

std::array<double, 2> Plant::imu_specific_force(double x_ddot, double theta_ddot) const {
  const SensorModel& sm = sim_.sensors;
  // Specific force at the IMU (height h on the body axis), in the IMU's axes,
  // oriented so that eq. 21, theta = atan2(ax, -ay), holds at rest.
  const double th = state_.theta_rad, thd = state_.theta_dot_rad_s + body_rate_disturbance_;
  const double h = sm.imu_height_m >= 0 ? sm.imu_height_m : robot_.body_cg_distance_m;
  const double g = robot_.gravity_m_s2;
  const double c = std::cos(th), s = std::sin(th);
  // The axle accelerates along the floor (slope_rad_ from the horizontal).
  const double ax_in = x_ddot * std::cos(slope_rad_) + h * c * theta_ddot - h * s * thd * thd;
  const double ay_in = x_ddot * std::sin(slope_rad_) - h * s * theta_ddot - h * c * thd * thd +
                       g;  // + g: specific force
  // The IMU's axes: the body's, turned by its mounting error imu_tilt_rad.
  const double ci = std::cos(th + sm.imu_tilt_rad), si = std::sin(th + sm.imu_tilt_rad);
  return {-ax_in * ci + ay_in * si, -ax_in * si - ay_in * ci};
}

SensorReading Plant::sense() {
  const SensorModel& sm = sim_.sensors;
  SensorReading out;
  out.t_s = state_.t_s;
  for (std::size_t i = 0; i < 2; ++i) {
    // Quadrature decoding: one count per edge, CPR edges per wheel turn.
    const double counts = (state_.wheel_rad[i] - encoder_zero_rad_[i]) * sm.encoder_cpr / (2 * kPi);
    out.encoder_counts[i] = static_cast<std::int64_t>(std::floor(counts + sm.encoder_phase)) -
                            static_cast<std::int64_t>(std::floor(sm.encoder_phase));
  }
  // Specific force at the IMU (height h on the body axis), in the IMU's axes,
  // oriented so that eq. 21, theta = atan2(ax, -ay), holds at rest.
  const double thd = state_.theta_dot_rad_s + body_rate_disturbance_;
  const double g = robot_.gravity_m_s2;
  // The accelerometers' output filter (accel_bandwidth_hz), or their input now.
  const std::array<double, 2> f =
      sm.accel_bandwidth_hz > 0 ? accel_filtered_ : imu_specific_force(x_ddot_, theta_ddot_);
  const double ax = f[0], ay = f[1];
  std::normal_distribution<double> n(0, 1);
  auto adc = [&](double volts) {
    const double code = std::floor(volts / sm.adc_reference_V * 1024);
    return static_cast<int>(std::clamp(code, 0.0, 1023.0));
  };
  const double ax_noise = sm.accel_noise_V > 0 ? sm.accel_noise_V * n(rng_) : 0;
  const double ay_noise = sm.accel_noise_V > 0 ? sm.accel_noise_V * n(rng_) : 0;
  const double gyro_noise = sm.gyro_noise_V > 0 ? sm.gyro_noise_V * n(rng_) : 0;
  out.accel_x = adc(sm.accel_zero_V + sm.accel_sensitivity_V_per_g * ax / g + ax_noise);
  out.accel_y = adc(sm.accel_zero_V + sm.accel_sensitivity_V_per_g * ay / g + ay_noise);
  out.gyro =
      adc(sm.gyro_null_V + sm.gyro_sensitivity_V_per_rad_s * (thd + gyro_bias_) + gyro_noise);
  out.reference = adc(2.5);
  if (sm.emf_divider_gain > 0) {
    const double emf_noise = sm.emf_noise_V > 0 ? sm.emf_noise_V * n(rng_) : 0;
    out.emf_adc = adc(emf_filtered_V_ + emf_noise);
  }
  out.gyro_bias_rad_s = gyro_bias_;
  out.accel_x_g = ax / g;
  out.accel_y_g = ay / g;
  out.body_rate_rad_s = thd;
  return out;
}

}  // namespace boram
