// The real parts' effects in the simulated plant (core/plant.hpp,
// docs/simulation.md "Supply, driver and gear losses"): the battery's
// internal resistance, the driver's drop rising with the current, breakaway
// (Stribeck) friction and the gear train's efficiency, each against a closed
// form, each neutral when off.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

#include "cli_runner.hpp"
#include "core/drive_model.hpp"
#include "core/drop_weight.hpp"
#include "core/drop_weight_synth.hpp"
#include "core/error.hpp"
#include "core/motor_model_fit.hpp"
#include "core/plant.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "hardware_runs.hpp"
#include "paper_robot.hpp"

namespace boram {
namespace plant_effects_test {

using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

// The paper's bench robot with a given motor (K, R at the wheel axle).
RobotParams bench_robot(double K, double R) {
  RobotParams r;
  r.body_mass_kg = 0.462;
  r.body_inertia_kgm2 = 0.002;
  r.body_cg_distance_m = 0.06;
  r.wheel_mass_kg = 0.0295;
  r.wheel_radius_m = 0.041;
  r.torque_constant_Nm_per_A = K;
  r.resistance_ohm = R;
  r.motor_inertia_kgm2 = 0.00053;
  r.friction_torque_Nm = 0.0019;
  r.supply_V = 9;
  r.pwm_hz = 31370;
  return r;
}

// A low-resistance motor on a wheel so heavy that it stays at stall over the
// run (its back-emf is still taken into account), without friction: the
// mean torque over a window is J dw / dt.
RobotParams stalled_robot() {
  RobotParams r = bench_robot(0.3, 5.0);
  r.motor_inertia_kgm2 = 1.0;
  r.friction_torque_Nm = 0;
  return r;
}

// Solves [a b; c d] x = (e, f).
std::array<double, 2> solve2(double a, double b, double c, double d, double e, double f) {
  const double det = a * d - b * c;
  return {(e * d - b * f) / det, (a * f - c * e) / det};
}

// The mean currents over [t1, t2] (whole PWM periods) from the wheels'
// accelerations, and the wheels' rates halfway.
struct MeanCurrents {
  std::array<double, 2> current_A{}, mid_rate_rad_s{};
};
MeanCurrents mean_currents(Plant& plant, const DriveInput& in, double t1, double t2) {
  plant.step(t1, in);
  const std::array<double, 2> w1 = plant.state().wheel_rate_rad_s;
  plant.step(t2 - t1, in);
  const std::array<double, 2> w2 = plant.state().wheel_rate_rad_s;
  MeanCurrents m;
  const double J = plant.robot().motor_inertia_kgm2, K = plant.robot().torque_constant_Nm_per_A;
  for (std::size_t k = 0; k < 2; ++k) {
    m.current_A[k] = J * (w2[k] - w1[k]) / (t2 - t1) / K;
    m.mid_rate_rad_s[k] = 0.5 * (w1[k] + w2[k]);
  }
  return m;
}

// ---------------------------------------------------------------- battery

// The average model (eq. 26, 0 V off-time) at stall: each motor on the
// battery in its on-time only, the two on-times aligned, so that
//   (R + R_b |D_k|) i_k + R_b s_k s_j min(|D_k|, |D_j|) i_j = D_k (E - V_drop) - K w_k;
// one motor at full duty is the voltage divider i = (E - V_drop) / (R + R_b).
TEST(PlantBattery, AverageModelAtStallIsTheDivider) {
  const RobotParams robot = stalled_robot();
  const double E = robot.supply_V, R = robot.resistance_ohm, K = robot.torque_constant_Nm_per_A;
  const double R_b = 1.5, drop = 1.0;
  SimulationParams sim;
  sim.drive.driver_drop_V = drop;
  sim.drive.battery_resistance_ohm = R_b;
  {
    Plant plant(robot, sim, Apparatus{});
    DriveInput in = DriveInput::duties(0, 1.0);
    in.motor[0].disconnected = true;
    plant.step(1e-3, in);
    const double w = plant.state().wheel_rate_rad_s[1];
    EXPECT_NEAR(plant.state().current_A[1], (E - drop - K * w) / (R + R_b), 1e-12);
    EXPECT_EQ(plant.state().current_A[0], 0);
  }
  for (const auto& [D1, D2] : {std::pair{0.8, 0.35}, std::pair{0.8, -0.5}, std::pair{1.0, 1.0}}) {
    Plant plant(robot, sim, Apparatus{});
    plant.step(1e-3, DriveInput::duties(D1, D2));
    const auto& s = plant.state();
    const double c = R_b * (D1 * D2 > 0 ? 1 : -1) * std::min(std::abs(D1), std::abs(D2));
    const auto i = solve2(R + R_b * std::abs(D1), c, c, R + R_b * std::abs(D2),
                          D1 * (E - drop) - K * s.wheel_rate_rad_s[0],
                          D2 * (E - drop) - K * s.wheel_rate_rad_s[1]);
    EXPECT_NEAR(s.current_A[0], i[0], 1e-12) << D1 << " " << D2;
    EXPECT_NEAR(s.current_A[1], i[1], 1e-12) << D1 << " " << D2;
  }
}

// Enable-pin PWM with fast decay: each motor's current comes out of the
// battery in the on-time and goes back into it through the clamp diodes in
// the off-time, so the battery sees s_k i_k (s = +1 on, -1 off) and, with
// L/R long against the period (continuous conduction, aligned on-times),
//   (R + R_b) i_k + R_b (1 - 2 |D_k - D_j|) i_j
//       = (2 D_k - 1) E - 2 (1 - D_k) V_diode - K w_k.
TEST(PlantBattery, FastDecayReturnsTheOffTimeCurrentIntoTheBattery) {
  const RobotParams robot = stalled_robot();
  const double E = robot.supply_V, R = robot.resistance_ohm, K = robot.torque_constant_Nm_per_A;
  const double R_b = 1.5, Vd = 0.7, D1 = 0.8, D2 = 0.65;
  SimulationParams sim;
  sim.drive.switching = true;
  sim.drive.inductance_H = 0.05;  // L/R = 10 ms, 313 periods
  sim.drive.diode_drop_V = Vd;
  sim.drive.battery_resistance_ohm = R_b;
  const double T = 1 / robot.pwm_hz;
  Plant plant(robot, sim, Apparatus{});
  const MeanCurrents m = mean_currents(plant, DriveInput::duties(D1, D2), 3137 * T, 2 * 3137 * T);
  const double c = R_b * (1 - 2 * std::abs(D1 - D2));
  const auto i =
      solve2(R + R_b, c, c, R + R_b, (2 * D1 - 1) * E - 2 * (1 - D1) * Vd - K * m.mid_rate_rad_s[0],
             (2 * D2 - 1) * E - 2 * (1 - D2) * Vd - K * m.mid_rate_rad_s[1]);
  std::printf("fast decay, R_b %.2g ohm: mean currents %.6f %.6f A, closed form %.6f %.6f A\n", R_b,
              m.current_A[0], m.current_A[1], i[0], i[1]);
  EXPECT_NEAR(m.current_A[0] / i[0], 1, 1e-3);
  EXPECT_NEAR(m.current_A[1] / i[1], 1, 1e-3);
  // A stiff supply would have given 20-25 % more.
  EXPECT_GT(((2 * D1 - 1) * E - 2 * (1 - D1) * Vd) / R / i[0], 1.2);

  // The TB6612FNG's short brake in the off-time: the battery in the on-time
  // only, the average model's closed form (with no on-resistance).
  SimulationParams tb = sim;
  tb.drive.chip = BridgeChip::kTb6612;
  tb.drive.slow_decay = true;
  tb.drive.on_resistance_ohm = 0;
  Plant p2(robot, tb, Apparatus{});
  const MeanCurrents n = mean_currents(p2, DriveInput::duties(D1, D2), 3137 * T, 2 * 3137 * T);
  const double c2 = R_b * std::min(D1, D2);
  const auto j = solve2(R + R_b * D1, c2, c2, R + R_b * D2, D1 * E - K * n.mid_rate_rad_s[0],
                        D2 * E - K * n.mid_rate_rad_s[1]);
  EXPECT_NEAR(n.current_A[0] / j[0], 1, 1e-3);
  EXPECT_NEAR(n.current_A[1] / j[1], 1, 1e-3);
}

// --------------------------------------------------------- driver's drop

// One motor at stall in periodic steady state, continuous conduction: the
// driving pair drops V_drop + r_d i, the recirculating output (slow decay)
// half of each, the clamp diodes (fast decay) their V_diode alone:
//   fast: i = ((2D - 1) E - D V_drop - 2 (1 - D) V_diode) / (R + D r_d)
//   slow: i = (D (E - V_drop) - (1 - D)(V_diode + V_drop / 2)) / (R + D r_d + (1 - D) r_d / 2)
TEST(PlantDriverDrop, RisesWithTheCurrentInEveryConductingPath) {
  const RobotParams robot = stalled_robot();
  const double E = robot.supply_V, R = robot.resistance_ohm, K = robot.torque_constant_Nm_per_A;
  DriveModel d;
  d.switching = true;
  d.inductance_H = 0.05;
  d.driver_drop_V = 1.2;
  d.diode_drop_V = 0.7;
  d.driver_drop_ohm = 1.5;
  const double D = 0.7, Vd = d.diode_drop_V, Vdr = d.driver_drop_V, r_d = d.driver_drop_ohm;
  const double fast = switching_mean_torque_Nm(robot, d, D, robot.pwm_hz, 0, 8000) / K;
  EXPECT_NEAR(fast / (((2 * D - 1) * E - D * Vdr - 2 * (1 - D) * Vd) / (R + D * r_d)), 1, 1e-4);
  d.slow_decay = true;
  const double slow = switching_mean_torque_Nm(robot, d, D, robot.pwm_hz, 0, 8000) / K;
  EXPECT_NEAR(
      slow / ((D * (E - Vdr) - (1 - D) * (Vd + Vdr / 2)) / (R + D * r_d + (1 - D) * r_d / 2)), 1,
      1e-4);
}

// The average model on a free wheel: the steady speed where the motor's
// torque meets tau_f, i = tau_f / K, so K w = D (E - V_drop) - (R + D r_d) tau_f / K;
// with the battery as well (both motors drawing): R + D r_d + 2 D R_b.
TEST(PlantDriverDrop, AverageModelSteadySpeed) {
  const RobotParams robot = bench_robot(0.3, 5.0);
  const double E = robot.supply_V, R = robot.resistance_ohm, K = robot.torque_constant_Nm_per_A;
  const double tau_f = robot.friction_torque_Nm, D = 0.6;
  for (double R_b : {0.0, 1.5}) {
    SimulationParams sim;
    sim.drive.driver_drop_V = 1.0;
    sim.drive.driver_drop_ohm = 1.5;
    sim.drive.battery_resistance_ohm = R_b;
    Plant plant(robot, sim, Apparatus{});
    plant.step(2.0, DriveInput::duties(D, D));
    const double w = (D * (E - 1.0) - (R + D * 1.5 + 2 * D * R_b) * tau_f / K) / K;
    EXPECT_NEAR(plant.state().wheel_rate_rad_s[0] / w, 1, 1e-9) << R_b;
    EXPECT_NEAR(plant.state().wheel_rate_rad_s[1] / w, 1, 1e-9) << R_b;
  }
}

// ------------------------------------------------------ breakaway friction

// The speed where the average model's motor torque (K/R)(D (E - V_drop) - K w)
// meets the Stribeck friction, by bisection above the Stribeck speed.
double stribeck_steady_speed(const RobotParams& p, double duty, double drop, double ratio,
                             double w_st) {
  const double K = p.torque_constant_Nm_per_A, R = p.resistance_ohm;
  auto net = [&](double w) {
    return (K / R) * (duty * (p.supply_V - drop) - K * w) -
           p.friction_torque_Nm * (1 + (ratio - 1) * std::exp(-(w / w_st) * (w / w_st)));
  };
  double lo = 2 * w_st, hi = duty * (p.supply_V - drop) / K;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (net(mid) > 0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// The bundled motor: the wheel starts only once the stall torque
// (K/R) D (E - V_drop) exceeds ratio tau_f, and then runs where the torque
// meets the (dynamic) friction.
TEST(PlantBreakaway, TheWheelStartsAtRatioTimesTauF) {
  const RobotParams robot = bench_robot(0.9454, 229.2);
  const double K = robot.torque_constant_Nm_per_A, R = robot.resistance_ohm;
  const double drop = 1.0, ratio = 1.5, w_st = 0.05;
  SimulationParams sim;
  sim.drive.driver_drop_V = drop;
  sim.drive.breakaway_friction_ratio = ratio;
  sim.drive.stribeck_speed_rad_s = w_st;
  const double breakaway = ratio * robot.friction_torque_Nm * R / (K * (robot.supply_V - drop));
  {
    Plant plant(robot, sim, Apparatus{});
    plant.step(3.0, DriveInput::duties(0.97 * breakaway, 0.97 * breakaway));
    EXPECT_LT(std::abs(plant.state().wheel_rad[0]), 0.02);  // creeps at w_s atanh(0.97)
    // Without the breakaway the same duty turns the wheel (its dead band
    // is 1 / ratio of it).
    SimulationParams coulomb = sim;
    coulomb.drive.breakaway_friction_ratio = 1;
    Plant p2(robot, coulomb, Apparatus{});
    p2.step(3.0, DriveInput::duties(0.97 * breakaway, 0.97 * breakaway));
    EXPECT_GT(p2.state().wheel_rad[0], 0.3);
  }
  Plant plant(robot, sim, Apparatus{});
  plant.step(4.0, DriveInput::duties(1.03 * breakaway, 1.03 * breakaway));
  const double w = stribeck_steady_speed(robot, 1.03 * breakaway, drop, ratio, w_st);
  std::printf("breakaway duty %.4f: runs at %.6f rad/s (closed form %.6f)\n", breakaway,
              plant.state().wheel_rate_rad_s[0], w);
  EXPECT_NEAR(plant.state().wheel_rate_rad_s[0] / w, 1, 1e-6);
}

// A spin-down with the leads unplugged: J dw/dt = -tau_f (1 + (ratio - 1)
// exp(-(w/w_st)^2)), so the time from w0 down to w1 is the integral of
// J / friction(w) dw over [w1, w0] (Simpson here).
TEST(PlantBreakaway, SpinDownTimeIsTheIntegralOfTheFriction) {
  const RobotParams robot = bench_robot(0.4199, 119.1);
  const double J = robot.motor_inertia_kgm2, tau_f = robot.friction_torque_Nm;
  const double ratio = 2.0, w_st = 0.3, w0 = 2.0, w1 = 0.01;
  SimulationParams sim;
  sim.drive.breakaway_friction_ratio = ratio;
  sim.drive.stribeck_speed_rad_s = w_st;
  const int n = 20000;
  double t = 0;
  for (int k = 0; k <= n; ++k) {
    const double w = w1 + (w0 - w1) * k / n;
    const double f = J / (tau_f * (1 + (ratio - 1) * std::exp(-(w / w_st) * (w / w_st))));
    t += f * (k == 0 || k == n ? 1 : (k % 2 ? 4 : 2));
  }
  t *= (w0 - w1) / n / 3;
  Plant plant(robot, sim, Apparatus{});
  PlantState s = plant.state();
  s.wheel_rate_rad_s = {w0, w0};
  plant.set_state(s);
  double now = 0, w_prev = w0;
  const double h = 1e-4;
  while (plant.state().wheel_rate_rad_s[0] > w1) {
    w_prev = plant.state().wheel_rate_rad_s[0];
    plant.step(h, DriveInput::disconnected());
    now += h;
  }
  const double w_now = plant.state().wheel_rate_rad_s[0];
  const double crossing = now - h * (w1 - w_now) / (w_prev - w_now);
  std::printf("stribeck spin-down %g -> %g rad/s: %.6f s (closed form %.6f s, Coulomb %.6f s)\n",
              w0, w1, crossing, t, J * (w0 - w1) / tau_f);
  EXPECT_NEAR(crossing / t, 1, 1e-5);
}

// ---------------------------------------------------------- gear efficiency

struct Split {
  double rotor, wheel;  // J_r = J - J_w, J_w = m r^2 / 2
};
Split split_of(const RobotParams& p) {
  const double J_w = 0.5 * p.wheel_mass_kg * p.wheel_radius_m * p.wheel_radius_m;
  return {p.motor_inertia_kgm2 - J_w, J_w};
}

Apparatus drop_weight_apparatus() { return testing::paper_drop_weight_rig(); }

// The weight drives the wheel, the wheel the rotor (power to the rotor side):
// J_r a = -tau_f - T_r, (J_w + m r_p^2) a = T_r / eta + m g r_p, so
//   a1 = (m g r_p - tau_f / eta) / (J_w + m r_p^2 + J_r / eta);
// after the string leaves, the wheel's inertia drives the rotor:
//   a2 = -tau_f / (J_r + eta J_w).
// The gear loses T_r - T_w = (J_r a1 + tau_f)(1 / eta - 1) while the weight
// pulls: the ledger's friction work, with tau_f's, and the change of
// mechanical energy is that work.
TEST(PlantGearEfficiency, DropWeightAccelerationsCarryEta) {
  const RobotParams robot = bench_robot(0.4199, 119.1);
  const Apparatus a = drop_weight_apparatus();
  const double eta = 0.85, g = robot.gravity_m_s2, tau_f = robot.friction_torque_Nm;
  const Split j = split_of(robot);
  const double mw = a.load_mass_kg, rp = a.pulley_radius_m;
  const double a1 = (mw * g * rp - tau_f / eta) / (j.wheel + mw * rp * rp + j.rotor / eta);
  const double a2 = -tau_f / (j.rotor + eta * j.wheel);
  SimulationParams sim;
  sim.gear_efficiency = eta;
  Plant plant(robot, sim, a);
  const double e0 = plant.mechanical_energy_J();
  plant.release_weight();
  plant.step(0.1, DriveInput::disconnected());
  const double w1 = plant.state().wheel_rate_rad_s[1];
  plant.step(0.2, DriveInput::disconnected());
  const double w2 = plant.state().wheel_rate_rad_s[1];
  EXPECT_NEAR((w2 - w1) / 0.2 / a1, 1, 1e-9);
  {
    const PlantState& s = plant.state();
    const double turned = s.wheel_rad[1];
    const double loss = (j.rotor * a1 + tau_f) * (1 / eta - 1) * turned;
    EXPECT_NEAR(s.friction_work_J / (-tau_f * turned - loss), 1, 1e-6);
    EXPECT_NEAR(plant.mechanical_energy_J() - e0, s.motor_work_J + s.friction_work_J,
                1e-8 * std::abs(s.friction_work_J));
  }
  plant.step(2.0, DriveInput::disconnected());
  ASSERT_TRUE(plant.state().weight_detached);
  const double w3 = plant.state().wheel_rate_rad_s[1];
  plant.step(0.5, DriveInput::disconnected());
  const double w4 = plant.state().wheel_rate_rad_s[1];
  ASSERT_GT(w4, 1);
  EXPECT_NEAR((w4 - w3) / 0.5 / a2, 1, 1e-9);
  std::printf("gear efficiency %.2f: a1 %.5f (eta 1: %.5f) a2 %.5f (%.5f) rad/s^2\n", eta, a1,
              (mw * g * rp - tau_f) / (robot.motor_inertia_kgm2 + mw * rp * rp), a2,
              -tau_f / robot.motor_inertia_kgm2);
}

// The motor drives the wheel: (J_r + J_w / eta) a = tau_motor - tau_f, a
// first-order rise with time constant (J_r + J_w / eta) R / K^2; unplugged,
// the wheel's inertia drives the rotor: (J_r + eta J_w) a = -tau_f.
TEST(PlantGearEfficiency, BenchSpinUpAndSpinDown) {
  const RobotParams robot = bench_robot(0.4199, 119.1);
  const double K = robot.torque_constant_Nm_per_A, R = robot.resistance_ohm;
  const double tau_f = robot.friction_torque_Nm, eta = 0.8, D = 0.5;
  const Split j = split_of(robot);
  SimulationParams sim;
  sim.gear_efficiency = eta;
  Plant plant(robot, sim, Apparatus{});
  const double tau = (j.rotor + j.wheel / eta) * R / (K * K);
  const double w_ss = (D * robot.supply_V - R * tau_f / K) / K;
  plant.step(tau, DriveInput::duties(D, D));
  EXPECT_NEAR(plant.state().wheel_rate_rad_s[0] / (w_ss * (1 - std::exp(-1.0))), 1, 1e-4);
  plant.step(20 * tau, DriveInput::duties(D, D));
  EXPECT_NEAR(plant.state().wheel_rate_rad_s[0] / w_ss, 1, 1e-6);  // no load: no loss
  const double w0 = plant.state().wheel_rate_rad_s[0];
  plant.step(0.1, DriveInput::disconnected());
  EXPECT_NEAR((w0 - plant.state().wheel_rate_rad_s[0]) / 0.1 / (tau_f / (j.rotor + eta * j.wheel)),
              1, 1e-9);
}

// So the fit of a drop-weight run (eqs. 23-25, eta = 1) finds the wheel-side
// equivalent J_w + J_r / eta and tau_f / eta.
TEST(PlantGearEfficiency, DropWeightFitFindsTheWheelSideEquivalent) {
  const RobotParams robot = bench_robot(0.4199, 119.1);
  const Apparatus a = drop_weight_apparatus();
  const double eta = 0.85;
  SimulationParams sim;
  sim.gear_efficiency = eta;
  sim.sensors.encoder_phase = 0.3;
  const SyntheticEncoder enc =
      plant_drop_weight_encoder(robot, sim, a, DriveInput::disconnected(), 1.0, 12, 500);
  const DropWeightFit fit =
      fit_drop_weight({enc.t_s, enc.counts, sim.sensors.encoder_cpr},
                      {a.load_mass_kg, a.pulley_radius_m, robot.gravity_m_s2});
  const Split j = split_of(robot);
  EXPECT_NEAR(fit.inertia_kgm2 / (j.wheel + j.rotor / eta), 1, 0.01);
  EXPECT_NEAR(fit.friction_torque_Nm / (robot.friction_torque_Nm / eta), 1, 0.01);
  EXPECT_GT(fit.inertia_kgm2 / robot.motor_inertia_kgm2, 1.15);
}

TEST(PlantGearEfficiency, BalanceAndSwingRefuseIt) {
  const RobotParams robot = bench_robot(0.4199, 119.1);
  SimulationParams sim;
  sim.gear_efficiency = 0.85;
  for (ApparatusKind kind : {ApparatusKind::kBalance, ApparatusKind::kSwing}) {
    Apparatus a;
    a.kind = kind;
    try {
      Plant plant(robot, sim, a);
      ADD_FAILURE() << "accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("simulation.gear_efficiency"), std::string::npos);
      EXPECT_NE(std::string(e.what()).find("bench only"), std::string::npos) << e.what();
    }
  }
  sim.gear_efficiency = 1;  // lossless: accepted everywhere
  Apparatus balance;
  balance.kind = ApparatusKind::kBalance;
  EXPECT_NO_THROW(Plant(robot, sim, balance));
  for (double bad : {0.0, 1.01, -0.5}) {
    sim.gear_efficiency = bad;
    EXPECT_THROW(Plant(robot, sim, Apparatus{}), Error) << bad;
  }
}

// ------------------------------------------------------------ neutral values

void expect_same_state(const PlantState& a, const PlantState& b, const char* what) {
  EXPECT_EQ(a.wheel_rad, b.wheel_rad) << what;
  EXPECT_EQ(a.wheel_rate_rad_s, b.wheel_rate_rad_s) << what;
  EXPECT_EQ(a.current_A, b.current_A) << what;
  EXPECT_EQ(a.x_m, b.x_m) << what;
  EXPECT_EQ(a.theta_rad, b.theta_rad) << what;
  EXPECT_EQ(a.motor_work_J, b.motor_work_J) << what;
  EXPECT_EQ(a.friction_work_J, b.friction_work_J) << what;
  EXPECT_EQ(a.weight_drop_m, b.weight_drop_m) << what;
}

// Each key at its "none" value leaves the plant bit for bit as without it
// (the bundled logs' tests check the absent keys against the files).
TEST(PlantEffectsOff, NeutralValuesAreBitIdentical) {
  const ParamSet set =
      ParamSet::load({std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/sim-hardware.toml"});
  const RobotParams robot = robot_params(set);
  const SimulationParams base = simulation_params(set);
  auto run = [&](const SimulationParams& sim, const Apparatus& a) {
    Plant plant(robot, sim, a, 7);
    plant.step(0.3, DriveInput::duties(0.6, -0.4));
    plant.release_weight();
    plant.step(0.3, DriveInput::duties(0, 0.8));
    plant.step(0.3, DriveInput::coasting());
    plant.step(0.3, DriveInput::disconnected());
    return plant.state();
  };
  Apparatus balance;
  balance.kind = ApparatusKind::kBalance;
  for (bool switching : {true, false}) {
    for (const Apparatus& a : {Apparatus{}, drop_weight_apparatus(), balance}) {
      SimulationParams sim = base;
      sim.drive.switching = switching;
      const PlantState reference = run(sim, a);
      SimulationParams neutral = sim;
      neutral.drive.battery_resistance_ohm = 0;
      neutral.drive.driver_drop_ohm = 0;
      neutral.drive.breakaway_friction_ratio = 1;
      neutral.drive.stribeck_speed_rad_s = 0.37;  // unused at ratio 1
      neutral.gear_efficiency = 1;
      expect_same_state(run(neutral, a), reference, switching ? "switching" : "average");
      // And each effect on changes the run.
      SimulationParams on = sim;
      on.drive.battery_resistance_ohm = 1.7;
      EXPECT_NE(run(on, a).wheel_rad, reference.wheel_rad);
    }
  }
}

// --------------------------------------------------------------- the files

const char* kPlantHead = R"(format = "boram-params/1"
[body]
mass_kg = 0.462
inertia_kgm2 = 0.002
cg_distance_m = 0.06
[wheel]
mass_kg = 0.0295
radius_m = 0.041
[motor]
torque_constant_Nm_per_A = 0.4199
resistance_ohm = 119.1
inertia_kgm2 = 0.00053
friction_torque_Nm = 0.0019
[drive]
supply_V = 9.0
pwm_hz = 31370
[simulation]
)";

const char* kEffects =
    "battery_resistance_ohm = 1.7\ndriver_drop_ohm = 2.7\nbreakaway_friction_ratio = 1.5\n"
    "stribeck_speed_rad_s = 0.05\ngear_efficiency = 0.85\n";

std::string simulation_error(const std::string& table) {
  try {
    simulation_params(ParamSet::parse(std::string(kPlantHead) + table, "hw.toml"));
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(PlantEffectsFiles, ReadsTheKeysAndRefusesBadValues) {
  const ParamSet set = ParamSet::parse(std::string(kPlantHead) + kEffects, "hw.toml");
  EXPECT_TRUE(set.warnings().empty());
  const SimulationParams s = simulation_params(set);
  EXPECT_EQ(s.drive.battery_resistance_ohm, 1.7);
  EXPECT_EQ(s.drive.driver_drop_ohm, 2.7);
  EXPECT_EQ(s.drive.breakaway_friction_ratio, 1.5);
  EXPECT_EQ(s.drive.stribeck_speed_rad_s, 0.05);
  EXPECT_EQ(s.gear_efficiency, 0.85);
  const SimulationParams none = simulation_params(ParamSet::parse(kPlantHead, "hw.toml"));
  EXPECT_EQ(none.drive.battery_resistance_ohm, 0);
  EXPECT_EQ(none.drive.driver_drop_ohm, 0);
  EXPECT_EQ(none.drive.breakaway_friction_ratio, 1);
  EXPECT_EQ(none.gear_efficiency, 1);
  EXPECT_EQ(simulation_error("breakaway_friction_ratio = 0.8\n"),
            "hw.toml:18: key 'simulation.breakaway_friction_ratio' = 0.8: must be at least 1 (the "
            "friction to start over the friction to keep turning; 1: none)");
  EXPECT_EQ(simulation_error("gear_efficiency = 1.2\n"),
            "hw.toml:18: key 'simulation.gear_efficiency' = 1.2: must be in (0, 1] (1: a "
            "lossless gear train)");
  EXPECT_NE(simulation_error("gear_efficiency = 0\n"), "");
  EXPECT_NE(simulation_error("battery_resistance_ohm = -1\n"), "");
  EXPECT_NE(simulation_error("driver_drop_ohm = -0.1\n"), "");
  EXPECT_NE(simulation_error("stribeck_speed_rad_s = 0\n"), "");
}

// `boram synth` reads the keys from the plant files, the run shows them, and
// the truth file names them (only when set: without them it is as before).
TEST(PlantEffectsFiles, SynthPassesThemThroughToTheTruthFile) {
  TempDir dir;
  write_text(dir.file("plain.toml"), kPlantHead);
  write_text(dir.file("lossy.toml"), std::string(kPlantHead) + kEffects);
  const std::string experiment = source_path("experiments/drop-weight.toml");
  for (const char* name : {"plain", "lossy"}) {
    auto r = run_boram({"synth", experiment, "--plant", dir.file(std::string(name) + ".toml"), "-o",
                        dir.file(std::string(name) + ".csv")});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  const std::string plain = read_text(dir.file("plain.truth.toml"));
  const std::string lossy = read_text(dir.file("lossy.truth.toml"));
  for (const char* line : {"battery_resistance_ohm = 1.7\n", "driver_drop_ohm = 2.7\n",
                           "breakaway_friction_ratio = 1.5\n", "stribeck_speed_rad_s = 0.05\n",
                           "gear_efficiency = 0.85\n"}) {
    EXPECT_NE(lossy.find(line), std::string::npos) << line;
    const std::string key = std::string(line).substr(0, std::string(line).find(' '));
    EXPECT_EQ(plain.find(key), std::string::npos) << key;
  }
  // The gear's loss changed the run: the weight took longer to fall.
  EXPECT_NE(read_text(dir.file("plain.csv")), read_text(dir.file("lossy.csv")));
  auto detach = [](const std::string& truth) {
    const std::size_t at = truth.find("detach_time_s = ");
    return std::stod(truth.substr(at + 16));
  };
  EXPECT_GT(detach(lossy), detach(plain) + 0.01);
}

// ------------------------------------------------- what the fits make of them

namespace {

HBridge bridge_of(const DriveModel& d) {
  HBridge b;
  b.decay = d.slow_decay ? DecayMode::kSlow : DecayMode::kFast;
  b.driver_drop_V = d.driver_drop_V;
  b.diode_drop_V = d.diode_drop_V;
  b.inductance_H = d.inductance_H;
  b.drop_asymmetry_V = d.drop_asymmetry_V;
  return b;
}

// The bundled motor and drive as the motor fit would find them on an ideal
// supply, gears and friction: drive_model_test.cpp's truth.
double true_torque_per_volt(const test::Hardware& hw, double hz) {
  const MotorElectrical m{hw.robot.torque_constant_Nm_per_A, hw.robot.resistance_ohm};
  const HBridge b = bridge_of(hw.sim.drive);
  const double V = hw.robot.supply_V;
  return m.K_Nm_per_A *
         (hbridge_mean_current_A(m, b, 1.0, hz, V, 0) -
          hbridge_mean_current_A(m, b, 0.5, hz, V, 0)) /
         (0.5 * V);
}

}  // namespace

// For the record (docs/simulation.md, "What the effects do to the fits"): the
// bundled hardware (datasets/boram-paper/sim-hardware.toml) with one effect
// at a typical value, through `fit drop-weight` (the paper's 0.059 kg on the
// 0.0293 m rim, leads unplugged) and `fit motor` (the paper's torque-speed
// schedule at 31.37 kHz), once with the true J and tau_f and once with the
// drop-weight's, as the workflow passes them on. Twelve fits, about four
// minutes: disabled; run it with boram_tests --gtest_also_run_disabled_tests
// --gtest_filter='PlantEffectsIdentification.*'.
TEST(PlantEffectsIdentification, DISABLED_ErrorsEachEffectCausesForTheRecord) {
  struct Effect {
    const char* name;
    void (*apply)(SimulationParams&);
  };
  const Effect effects[] = {
      {"none", [](SimulationParams&) {}},
      {"battery 1.7 ohm", [](SimulationParams& s) { s.drive.battery_resistance_ohm = 1.7; }},
      {"driver 2.7 ohm", [](SimulationParams& s) { s.drive.driver_drop_ohm = 2.7; }},
      {"breakaway 1.5, 0.05 rad/s",
       [](SimulationParams& s) {
         s.drive.breakaway_friction_ratio = 1.5;
         s.drive.stribeck_speed_rad_s = 0.05;
       }},
      {"gear efficiency 0.85", [](SimulationParams& s) { s.gear_efficiency = 0.85; }},
      {"all four",
       [](SimulationParams& s) {
         s.drive.battery_resistance_ohm = 1.7;
         s.drive.driver_drop_ohm = 2.7;
         s.drive.breakaway_friction_ratio = 1.5;
         s.drive.stribeck_speed_rad_s = 0.05;
         s.gear_efficiency = 0.85;
       }},
  };
  test::Hardware base = test::bundled_hardware();
  base.sim.sensors.sample_jitter_s = 0;
  const double J = base.robot.motor_inertia_kgm2, tau_f = base.robot.friction_torque_Nm;
  const double K = base.robot.torque_constant_Nm_per_A, R = base.robot.resistance_ohm;
  const double damping_true = K * K / R, tpv_true = true_torque_per_volt(base, 31370);
  std::printf(
      "\n| effect | drop-weight J | drop-weight tau_f | motor K^2/R (true J, tau_f) | motor "
      "torque/V (true J, tau_f) | motor K^2/R (drop-weight's) | motor torque/V (drop-weight's) "
      "| structure |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n");
  for (const Effect& e : effects) {
    test::Hardware hw = base;
    e.apply(hw.sim);
    const Apparatus a = drop_weight_apparatus();
    const SyntheticEncoder enc =
        plant_drop_weight_encoder(hw.robot, hw.sim, a, DriveInput::disconnected(), 1.0, 12, 500);
    const DropWeightFit dw =
        fit_drop_weight({enc.t_s, enc.counts, hw.sim.sensors.encoder_cpr},
                        {a.load_mass_kg, a.pulley_radius_m, hw.robot.gravity_m_s2});
    const MotorRun run = test::hardware_run(hw, test::paper_schedule(), 31370, 3);
    const MotorModelFit with_true = fit_motor_model({run}, WheelMechanics{J, tau_f, 0});
    const MotorModelFit with_dw =
        fit_motor_model({run}, WheelMechanics{dw.inertia_kgm2, dw.friction_torque_Nm, 0});
    auto pct = [](double value, double truth) { return 100 * (value / truth - 1); };
    std::printf("| %s | %+.2f %% | %+.2f %% | %+.2f %% | %+.2f %% | %+.2f %% | %+.2f %% | %s |\n",
                e.name, pct(dw.inertia_kgm2, J), pct(dw.friction_torque_Nm, tau_f),
                pct(with_true.identifiability.damping_Nm_s_per_rad, damping_true),
                pct(with_true.identifiability.torque_per_volt_Nm_per_V, tpv_true),
                pct(with_dw.identifiability.damping_Nm_s_per_rad, damping_true),
                pct(with_dw.identifiability.torque_per_volt_Nm_per_V, tpv_true),
                to_string(with_true.candidates[with_true.chosen].structure).c_str());
    if (std::string(e.name) == "none") {
      EXPECT_NEAR(dw.inertia_kgm2 / J, 1, 0.01);
      EXPECT_NEAR(with_true.identifiability.damping_Nm_s_per_rad / damping_true, 1, 0.02);
    }
    if (std::string(e.name) == "gear efficiency 0.85") {
      // The drop weight identifies the wheel-side equivalent exactly:
      // J_w + J_r / eta and tau_f / eta (PlantGearEfficiency's a1, a2).
      const Split j = split_of(hw.robot);
      EXPECT_NEAR(dw.inertia_kgm2 / (j.wheel + j.rotor / 0.85), 1, 0.01);
      EXPECT_NEAR(dw.friction_torque_Nm / (tau_f / 0.85), 1, 0.01);
    }
  }
}

}  // namespace plant_effects_test
}  // namespace boram
