// The simulated robot (src/core/plant.hpp) against closed forms, the linear
// model of eqs. 18-20, energy balance and its own convergence.
#include "core/plant.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "core/balance_model.hpp"
#include "core/error.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "paper_robot.hpp"

namespace boram {
namespace plant_test {

// The paper's robot (Tables 2, 3, 8).
RobotParams paper() {
  RobotParams p;
  p.body_mass_kg = 0.462;
  p.body_inertia_kgm2 = 0.002;
  p.body_cg_distance_m = 0.06;
  p.wheel_mass_kg = 0.0295;
  p.wheel_radius_m = 0.041;
  p.torque_constant_Nm_per_A = 0.4199;
  p.resistance_ohm = 119.1;
  p.motor_inertia_kgm2 = 0.00053;
  p.friction_torque_Nm = 0.0019;
  p.supply_V = 9;
  p.pwm_hz = 31370;
  return p;
}

Apparatus clamped() { return Apparatus{}; }

Apparatus balance() {
  Apparatus a;
  a.kind = ApparatusKind::kBalance;
  return a;
}

Apparatus drop_weight() { return testing::paper_drop_weight_rig(); }

// Eqs. 23-25: the weight falls with constant angular acceleration
// a1 = (m g r_p - tau_f) / (J + m r_p^2), the string leaves after drop_m, then
// the wheel decelerates at a2 = -tau_f / J until it stops.
TEST(Plant, DropWeightFollowsTheClosedForm) {
  const RobotParams p = paper();
  const Apparatus a = drop_weight();
  Plant plant(p, SimulationParams{}, a);
  plant.step(0.5, DriveInput::disconnected());
  EXPECT_EQ(plant.state().wheel_rad[1], 0);  // held until released
  plant.release_weight();
  const double mw = a.load_mass_kg, rp = a.pulley_radius_m, g = p.gravity_m_s2;
  const double a1 = (mw * g * rp - p.friction_torque_Nm) / (p.motor_inertia_kgm2 + mw * rp * rp);
  const double a2 = -p.friction_torque_Nm / p.motor_inertia_kgm2;
  const double t_detach = std::sqrt(2 * a.drop_m / (rp * a1));
  // The Coulomb friction is smoothed over +-w_s (tanh): while the wheel is
  // slower than a few w_s it brakes less, which gains it at most
  // dw = (tau_f / J_eff) w_s ln 2 / a1 for the rest of the fall.
  const double ws = SimulationParams{}.drive.friction_smoothing_rad_s;
  const double dw =
      p.friction_torque_Nm / (p.motor_inertia_kgm2 + mw * rp * rp) * ws * std::log(2.0) / a1;
  for (double t : {0.25, 0.5, 1.0}) {
    plant.step(t - (plant.state().t_s - 0.5), DriveInput::disconnected());
    EXPECT_NEAR(plant.state().wheel_rad[1], 0.5 * a1 * t * t, dw * t + 1e-9) << t;
    EXPECT_NEAR(plant.state().wheel_rate_rad_s[1], a1 * t, dw + 1e-9) << t;
    EXPECT_NEAR(plant.state().weight_drop_m, 0.5 * rp * a1 * t * t, rp * dw * t + 1e-9);
    EXPECT_GT(plant.state().wheel_rate_rad_s[1], a1 * t);  // the bound is not vacuous
  }
  plant.step(t_detach + 2 - (plant.state().t_s - 0.5), DriveInput::disconnected());
  EXPECT_TRUE(plant.state().weight_detached);
  EXPECT_NEAR(plant.state().detach_time_s, 0.5 + t_detach, dw / a1 + 1e-9);
  const double w_detach = a1 * t_detach;
  EXPECT_NEAR(plant.state().wheel_rate_rad_s[1], w_detach + a2 * 2, 2 * dw + 1e-6);
  // The other wheel never moved; then the wheel stops and stays stopped.
  EXPECT_EQ(plant.state().wheel_rad[0], 0);
  plant.step(-w_detach / a2, DriveInput::disconnected());
  EXPECT_LT(std::abs(plant.state().wheel_rate_rad_s[1]), 0.01);
  const double rest_angle = plant.state().wheel_rad[1];
  plant.step(2, DriveInput::disconnected());
  EXPECT_NEAR(plant.state().wheel_rad[1], rest_angle, 0.01);
  EXPECT_NEAR(rest_angle, 0.5 * a1 * t_detach * t_detach - w_detach * w_detach / (2 * a2), 0.01);
}

// Without friction the open (coasting) wheel keeps its speed; with viscous
// friction b it decays as w0 exp(-b t / J).
TEST(Plant, FrictionlessCoastAndViscousDecay) {
  RobotParams p = paper();
  p.friction_torque_Nm = 0;
  Plant plant(p, SimulationParams{}, clamped());
  PlantState s;
  s.wheel_rate_rad_s = {10, -4};
  plant.set_state(s);
  plant.step(3, DriveInput::disconnected());
  EXPECT_NEAR(plant.state().wheel_rad[0], 30, 1e-9);
  EXPECT_NEAR(plant.state().wheel_rad[1], -12, 1e-9);
  EXPECT_DOUBLE_EQ(plant.state().wheel_rate_rad_s[0], 10);

  SimulationParams sim;
  sim.drive.viscous_friction_Nm_s_per_rad = 2e-4;
  Plant viscous(p, sim, clamped());
  viscous.set_state(s);
  viscous.step(3, DriveInput::disconnected());
  const double k = 2e-4 / p.motor_inertia_kgm2;
  EXPECT_NEAR(viscous.state().wheel_rate_rad_s[0], 10 * std::exp(-k * 3), 1e-9);
  EXPECT_NEAR(viscous.state().wheel_rad[0], 10 / k * (1 - std::exp(-k * 3)), 1e-8);
}

// Eq. 26 on a free wheel: J w' = K (v - K w) / R - tau_f, so
// w(t) = w_inf (1 - exp(-t / tau_m)), w_inf = (K v / R - tau_f) R / K^2,
// tau_m = J R / K^2.
TEST(Plant, MotorStepResponse) {
  const RobotParams p = paper();
  Plant plant(p, SimulationParams{}, clamped());
  const double duty = 0.556, v = duty * p.supply_V;
  const double K = p.torque_constant_Nm_per_A, R = p.resistance_ohm, J = p.motor_inertia_kgm2;
  const double w_inf = (K * v / R - p.friction_torque_Nm) * R / (K * K), tau_m = J * R / (K * K);
  double t = 0;
  for (double dt : {0.05, 0.2, 0.5, 1.0}) {
    plant.step(dt, DriveInput::duties(duty, duty));
    t += dt;
    const double w = w_inf * (1 - std::exp(-t / tau_m));
    const double phi = w_inf * (t - tau_m * (1 - std::exp(-t / tau_m)));
    EXPECT_NEAR(plant.state().wheel_rate_rad_s[0], w, 1e-5 * w_inf) << t;
    EXPECT_NEAR(plant.state().wheel_rad[0], phi, 1e-5 * w_inf * tau_m) << t;
    // Eq. 6: i = (v - K w) / R.
    EXPECT_NEAR(plant.state().current_A[0], (v - K * plant.state().wheel_rate_rad_s[0]) / R, 1e-12);
  }
}

// Each wheel its own motor and driver channel (SimulationParams::wheel): the
// right wheel's K, R and driver drop differ, and each wheel follows eq. 26's
// step response with its own constants (the closed form of the test above).
TEST(Plant, EachWheelFollowsItsOwnMotorAndDrop) {
  const RobotParams p = paper();
  SimulationParams sim;
  sim.drive.driver_drop_V = 1.0;
  sim.wheel[1].torque_constant_Nm_per_A = 0.8 * p.torque_constant_Nm_per_A;
  sim.wheel[1].resistance_ohm = 1.2 * p.resistance_ohm;
  sim.wheel[1].driver_drop_V = 1.4;
  Plant plant(p, sim, clamped());
  const double duty = 0.778, J = p.motor_inertia_kgm2;
  const double K[2] = {p.torque_constant_Nm_per_A, 0.8 * p.torque_constant_Nm_per_A};
  const double R[2] = {p.resistance_ohm, 1.2 * p.resistance_ohm};
  const double drop[2] = {1.0, 1.4};
  double t = 0;
  for (double dt : {0.1, 0.4, 1.5}) {
    plant.step(dt, DriveInput::duties(duty, duty));
    t += dt;
    for (std::size_t i = 0; i < 2; ++i) {
      const double v = duty * (p.supply_V - drop[i]);
      const double w_inf = (K[i] * v / R[i] - p.friction_torque_Nm) * R[i] / (K[i] * K[i]);
      const double tau_m = J * R[i] / (K[i] * K[i]);
      const double w = w_inf * (1 - std::exp(-t / tau_m));
      EXPECT_NEAR(plant.state().wheel_rate_rad_s[i], w, 1e-5 * w_inf) << i << " at " << t;
      EXPECT_NEAR(plant.state().current_A[i], (v - K[i] * plant.state().wheel_rate_rad_s[i]) / R[i],
                  1e-12);
    }
  }
  // The two wheels do differ (so that one constant set for both would fail).
  EXPECT_GT(std::abs(plant.state().wheel_rate_rad_s[1] - plant.state().wheel_rate_rad_s[0]),
            0.05 * plant.state().wheel_rate_rad_s[0]);

  // Switching every PWM period: each wheel's mean torque is its own motor's
  // periodic steady state (switching_mean_torque_Nm with its constants).
  RobotParams flywheel = p;
  flywheel.motor_inertia_kgm2 = 10;
  flywheel.friction_torque_Nm = 0;
  SimulationParams sw = sim;
  sw.drive.switching = true;
  sw.drive.inductance_H = 0.01;
  sw.wheel[1].diode_drop_V = 0.9;
  Plant spinning(flywheel, sw, clamped());
  PlantState s;
  s.wheel_rate_rad_s = {4, 4};
  spinning.set_state(s);
  DriveInput in = DriveInput::duties(0.556, 0.556);
  in.pwm_hz = 3921;
  spinning.step(0.05, in);
  const std::array<double, 2> w0 = spinning.state().wheel_rate_rad_s;
  const double t0 = spinning.state().t_s;
  spinning.step(0.2, in);
  for (std::size_t i = 0; i < 2; ++i) {
    RobotParams own = flywheel;
    own.torque_constant_Nm_per_A = K[i];
    own.resistance_ohm = R[i];
    DriveModel d = sw.drive;
    d.driver_drop_V = drop[i];
    if (i == 1) d.diode_drop_V = 0.9;
    const double torque =
        (spinning.state().wheel_rate_rad_s[i] - w0[i]) / (spinning.state().t_s - t0) * 10;
    const double expected = switching_mean_torque_Nm(own, d, 0.556, 3921, w0[i]);
    EXPECT_NEAR(torque, expected, 1e-3 * std::abs(expected)) << i;
  }

  SimulationParams bad;
  bad.wheel[0].resistance_ohm = -5;
  EXPECT_THROW(Plant(p, bad, clamped()), Error);
}

// The balancing robot with the motors braked (v = 0) and no friction: the
// mechanical energy changes only by the motors' work, which is the resistive
// loss -R i^2 (eq. 6 with v = 0); with the motors open it is conserved.
TEST(Plant, EnergyBalanceUnforcedFrictionless) {
  RobotParams p = paper();
  p.friction_torque_Nm = 0;
  for (bool coast : {true, false}) {
    Plant plant(p, SimulationParams{}, balance());
    PlantState s;
    s.theta_rad = 0.3;
    s.x_dot_m_s = 0.2;
    plant.set_state(s);
    const double e0 = plant.mechanical_energy_J();
    DriveInput in = DriveInput::duties(0, 0);
    in.motor[0].coast = in.motor[1].coast = coast;
    for (int k = 0; k < 30; ++k) {
      plant.step(0.01, in);
      const double e = plant.mechanical_energy_J();
      EXPECT_NEAR(e - e0, plant.state().motor_work_J, 1e-9 * std::abs(e0)) << k;
    }
    EXPECT_EQ(plant.state().friction_work_J, 0);
    if (coast) {
      EXPECT_EQ(plant.state().motor_work_J, 0);
    } else {
      EXPECT_LT(plant.state().motor_work_J, -1e-4);  // the shorted motors dissipate
    }
    EXPECT_GT(std::abs(plant.state().theta_rad), 0.5);  // it really moved
  }
}

// The swing test's apparatus (docs/swing.md): held by the axle with the
// wheels clamped, the body hanging below it. Until release_weight() the body
// stays where it was put, whatever the time; then, with no friction and the
// motors coasting (their back-emf far below the clamp) or unplugged, it is a
// free pendulum of inertia swing_inertia_kgm2 about the axle and its energy
// 1/2 I_axle th_d^2 + M g l cos(theta) is conserved through many swings; the
// encoders count -(theta - theta_0) cpr / 2 pi.
TEST(Plant, SwingIsHeldUntilReleasedThenConservesEnergy) {
  RobotParams p = paper();
  p.friction_torque_Nm = 0;
  Apparatus a;
  a.kind = ApparatusKind::kSwing;
  const double deflection = 0.8;
  for (const DriveInput& in : {DriveInput::coasting(), DriveInput::disconnected()}) {
    Plant plant(p, SimulationParams{}, a);
    PlantState s;
    s.theta_rad = kPi + deflection;
    plant.set_state(s);
    plant.reset_encoders();
    const double e0 = plant.mechanical_energy_J();
    EXPECT_NEAR(e0, -p.body_mass_kg * p.gravity_m_s2 * p.body_cg_distance_m * std::cos(deflection),
                1e-12);
    for (int k = 0; k < 10; ++k) plant.step(0.1, in);
    EXPECT_NEAR(plant.state().t_s, 1.0, 1e-9);
    EXPECT_EQ(plant.state().theta_rad, kPi + deflection);
    EXPECT_EQ(plant.state().theta_dot_rad_s, 0);
    EXPECT_EQ(plant.sense().encoder_counts[0], 0);
    EXPECT_EQ(plant.sense().encoder_counts[1], 0);
    EXPECT_FALSE(plant.state().weight_released);
    plant.release_weight();
    EXPECT_TRUE(plant.state().weight_released);
    EXPECT_NEAR(plant.state().release_time_s, 1.0, 1e-9);
    const double cpr = SimulationParams{}.sensors.encoder_cpr;
    double lowest = plant.state().theta_rad, highest = lowest;
    bool first = true;
    for (int k = 0; k < 500; ++k) {  // 5 s: about six swings
      plant.step(0.01, in);
      const PlantState& now = plant.state();
      if (first) {
        EXPECT_LT(now.theta_dot_rad_s, 0);  // towards pi
        first = false;
      }
      lowest = std::min(lowest, now.theta_rad);
      highest = std::max(highest, now.theta_rad);
      EXPECT_NEAR(plant.mechanical_energy_J(), e0, 1e-9 * std::abs(e0)) << k;
      const double expected = -(now.theta_rad - (kPi + deflection)) * cpr / (2 * kPi);
      for (int w = 0; w < 2; ++w) {
        EXPECT_LE(std::abs(static_cast<double>(plant.sense().encoder_counts[w]) - expected),
                  0.5 + 1e-9)
            << k;
      }
    }
    EXPECT_EQ(plant.state().motor_work_J, 0);
    EXPECT_EQ(plant.state().friction_work_J, 0);
    // It swung to the other side and back.
    EXPECT_NEAR(lowest, kPi - deflection, 2e-3);  // sampled every 10 ms
    EXPECT_NEAR(highest, kPi + deflection, 1e-6);
  }
}

// With friction (tau_f on each wheel's bearing, turning against the body),
// the mechanical energy falls by exactly the friction's work.
TEST(Plant, SwingLosesTheFrictionsWork) {
  RobotParams p = paper();
  Apparatus a;
  a.kind = ApparatusKind::kSwing;
  Plant plant(p, SimulationParams{}, a);
  PlantState s;
  s.theta_rad = kPi + 0.5;
  plant.set_state(s);
  plant.release_weight();
  const double e0 = plant.mechanical_energy_J();
  for (int k = 0; k < 300; ++k) {
    plant.step(0.01, DriveInput::disconnected());
    EXPECT_NEAR(plant.mechanical_energy_J() - e0, plant.state().friction_work_J,
                1e-9 * std::abs(e0))
        << k;
  }
  EXPECT_LT(plant.state().friction_work_J, -1e-3);
}

// Linearised at the upright rest state, the nonlinear accelerations with the
// average motor (eq. 26, both motors) are eq. 20's A and B.
TEST(Plant, AgreesWithTheLinearModelAtSmallAngles) {
  const RobotParams p = paper();
  const BalanceModel lin = balance_model(p);
  auto accel = [&p](const Eigen::Vector4d& s, double v) {
    const double w_enc = s(2) / p.wheel_radius_m - s(3);  // eq. 22
    const double T = 2 * average_motor_torque_Nm(p, v, w_enc);
    const BalanceAccel a = balance_accelerations(p, s(1), s(3), T);
    return Eigen::Vector2d(a.x_ddot_m_s2, a.theta_ddot_rad_s2);
  };
  const double h = 1e-6;
  for (int j = 0; j < 4; ++j) {
    Eigen::Vector4d dp = Eigen::Vector4d::Zero(), dm = Eigen::Vector4d::Zero();
    dp(j) = h;
    dm(j) = -h;
    const Eigen::Vector2d col = (accel(dp, 0) - accel(dm, 0)) / (2 * h);
    for (int i = 0; i < 2; ++i) {
      EXPECT_NEAR(col(i), lin.A(2 + i, j), 1e-6 * (1 + std::abs(lin.A(2 + i, j))))
          << "A(" << 2 + i << "," << j << ")";
    }
  }
  const Eigen::Vector2d b =
      (accel(Eigen::Vector4d::Zero(), h) - accel(Eigen::Vector4d::Zero(), -h)) / (2 * h);
  EXPECT_NEAR(b(0), lin.B(2), 1e-6 * std::abs(lin.B(2)));
  EXPECT_NEAR(b(1), lin.B(3), 1e-6 * std::abs(lin.B(3)));
  // At 1 mrad the difference is second order; at 0.3 rad it is not.
  const Eigen::Vector4d small(0, 1e-3, 1e-3, 1e-3);
  const Eigen::Vector2d nl = accel(small, 0.01);
  const Eigen::Vector4d li = lin.A * small + lin.B * 0.01;
  EXPECT_NEAR(nl(0), li(2), 1e-5 * std::abs(li(2)));
  EXPECT_NEAR(nl(1), li(3), 1e-5 * std::abs(li(3)));
  const Eigen::Vector4d large(0, 0.3, 0, 0);
  EXPECT_GT(std::abs(accel(large, 0)(1) - (lin.A * large)(3)), 0.01 * std::abs((lin.A * large)(3)));
}

// The fixed-step RK4 converges at fourth order on the nonlinear robot.
TEST(Plant, ConvergesWithStepSize) {
  RobotParams p = paper();
  p.friction_torque_Nm = 0;  // the smoothed friction is stiff near zero speed
  auto run = [&p](double step) {
    SimulationParams sim;
    sim.step_s = step;
    Plant plant(p, sim, balance());
    PlantState s;
    s.theta_rad = 0.05;
    plant.set_state(s);
    plant.step(0.5, DriveInput::duties(0.3, 0.3));
    return plant.state();
  };
  const PlantState ref = run(2.5e-5);
  std::vector<double> err;
  for (double step : {4e-3, 2e-3, 1e-3}) {
    const PlantState s = run(step);
    err.push_back(std::abs(s.theta_rad - ref.theta_rad) + std::abs(s.x_m - ref.x_m));
  }
  EXPECT_GT(std::abs(ref.theta_rad), 0.2);  // far from linear
  for (std::size_t i = 0; i + 1 < err.size(); ++i) {
    const double ratio = err[i] / err[i + 1];
    EXPECT_GT(ratio, 12) << i;  // 16 for fourth order
    EXPECT_LT(ratio, 20) << i;
  }
  EXPECT_LT(err.back(), 1e-6);
}

// Quadrature decoding: one count per edge, exact at the edges.
TEST(Plant, EncoderQuantisationExactToTheCount) {
  RobotParams p = paper();
  p.friction_torque_Nm = 0;
  SimulationParams sim;
  sim.sensors.encoder_cpr = 128;
  Plant plant(p, sim, clamped());
  const double count = 2 * kPi / 128;
  for (int k : {0, 1, 7, 127, 128, 1000, -1, -2, -129}) {
    PlantState s;
    s.wheel_rad = {(k + 0.49) * count, (k + 0.51) * count};
    plant.set_state(s);
    const SensorReading r = plant.sense();
    EXPECT_EQ(r.encoder_counts[0], k) << k;
    EXPECT_EQ(r.encoder_counts[1], k + 1) << k;
  }
  // The wheel turning at a known speed: counts = round(w t CPR / 2 pi).
  PlantState s;
  s.wheel_rate_rad_s = {3.0, -3.0};
  plant.set_state(s);
  for (int i = 1; i <= 20; ++i) {
    plant.step(0.05, DriveInput::disconnected());
    const double u = 3.0 * 0.05 * i / count;
    const SensorReading r = plant.sense();
    EXPECT_EQ(r.encoder_counts[0], static_cast<std::int64_t>(std::floor(u + 0.5)));
    EXPECT_EQ(r.encoder_counts[1], static_cast<std::int64_t>(std::floor(-u + 0.5)));
  }
  EXPECT_EQ(quadrature_channels(0), (std::array<bool, 2>{false, false}));
  EXPECT_EQ(quadrature_channels(1), (std::array<bool, 2>{true, false}));
  EXPECT_EQ(quadrature_channels(2), (std::array<bool, 2>{true, true}));
  EXPECT_EQ(quadrature_channels(3), (std::array<bool, 2>{false, true}));
  EXPECT_EQ(quadrature_channels(-1), quadrature_channels(3));
}

// ADXL203 (1 V/g, 2.5 V zero) and ADXRS300 (5 mV/(deg/s), 2.5 V null) on a
// 5 V 10-bit ADC; eq. 21 gives the tilt back from the two accelerometers.
TEST(Plant, ImuCountsAtRest) {
  const RobotParams p = paper();
  Plant plant(p, SimulationParams{}, balance());
  for (double theta : {0.0, 0.5, -0.3}) {
    PlantState s;
    s.theta_rad = theta;
    plant.impose_motion(s, 0, 0);
    const SensorReading r = plant.sense();
    const int ax = static_cast<int>(std::floor((2.5 + std::sin(theta)) / 5 * 1024));
    const int ay = static_cast<int>(std::floor((2.5 - std::cos(theta)) / 5 * 1024));
    EXPECT_EQ(r.accel_x, ax) << theta;
    EXPECT_EQ(r.accel_y, ay) << theta;
    EXPECT_EQ(r.gyro, 512);
    EXPECT_EQ(r.reference, 512);
    EXPECT_NEAR(std::atan2(r.accel_x - 512 + 0.5, -(r.accel_y - 512 + 0.5)), theta, 0.01);
  }
  PlantState spin;
  spin.theta_dot_rad_s = 1.0;  // 57.3 deg/s * 5 mV = 0.2865 V
  plant.impose_motion(spin, 0, 0);
  EXPECT_EQ(plant.sense().gyro, static_cast<int>(std::floor((2.5 + 0.005 * 180 / kPi) / 5 * 1024)));
}

TEST(Plant, FallenRobotStaysDown) {
  const RobotParams p = paper();
  Plant plant(p, SimulationParams{}, balance());
  PlantState s;
  s.theta_rad = 0.2;
  plant.set_state(s);
  plant.step(3, DriveInput::disconnected());
  EXPECT_TRUE(plant.fallen());
  EXPECT_NEAR(std::abs(plant.state().theta_rad), kPi / 2, 0.05);
  EXPECT_DOUBLE_EQ(plant.state().t_s, 3);
}

TEST(Plant, RejectsUnusableParameters) {
  RobotParams p = paper();
  p.resistance_ohm = 0;
  EXPECT_THROW(Plant(p, SimulationParams{}, clamped()), Error);
  SimulationParams sim;
  sim.step_s = 0;
  EXPECT_THROW(Plant(paper(), sim, clamped()), Error);
  Apparatus a = drop_weight();
  a.drop_m = 0;
  EXPECT_THROW(Plant(paper(), SimulationParams{}, a), Error);
}

// The motor current over one stretch of a PWM period: exact exponentials.
TEST(MotorCurrent, ClosedForms) {
  const double R = 100, L = 0.01, tau = L / R;
  double i = 0;
  // Source: i -> (v - e)/R with time constant L/R.
  double mean = advance_motor_current(i, tau, Connection::kSource, 9, 1, R, L, 10.4);
  EXPECT_NEAR(i, 0.08 * (1 - std::exp(-1.0)), 1e-12);
  EXPECT_NEAR(mean, 0.08 * std::exp(-1.0), 1e-12);  // (1/tau) int_0^tau 0.08 (1 - e^-t/tau)
  // Open, fast decay: i falls against -(clamp + e) and stops at zero.
  i = 0.05;
  const double i_inf = (-10.4 - 1) / R;
  const double t_z = tau * std::log((0.05 - i_inf) / -i_inf);
  mean = advance_motor_current(i, 2 * t_z, Connection::kOpen, 0, 1, R, L, 10.4);
  EXPECT_EQ(i, 0);
  const double charge = i_inf * t_z + (0.05 - i_inf) * tau * (1 - std::exp(-t_z / tau));
  EXPECT_NEAR(mean, charge / (2 * t_z), 1e-12);
  // At zero it stays open: the back-emf is below the clamp.
  EXPECT_EQ(advance_motor_current(i, 1e-3, Connection::kOpen, 0, 5, R, L, 10.4), 0);
  EXPECT_EQ(i, 0);
  // Without inductance the current follows the connection at once.
  i = 0;
  EXPECT_DOUBLE_EQ(advance_motor_current(i, 1e-5, Connection::kSource, 9, 3, R, 0, 10.4), 0.06);
  EXPECT_EQ(advance_motor_current(i, 1e-5, Connection::kOpen, 0, 3, R, 0, 10.4), 0);
}

// Enable-pin PWM with no inductance: the current flows only while the
// enable is high, so the mean torque is duty * K (V - K w) / R (the slope
// scales with the duty); a large inductance with slow decay smooths the
// current into the average model K (duty V - K w) / R.
TEST(MotorCurrent, SwitchingLimits) {
  const RobotParams p = paper();
  const double K = p.torque_constant_Nm_per_A, R = p.resistance_ohm;
  DriveModel fast;
  fast.switching = true;
  for (double duty : {0.333, 0.778}) {
    for (double w : {0.0, 5.0}) {
      EXPECT_NEAR(switching_mean_torque_Nm(p, fast, duty, 3921, w), duty * K * (9 - K * w) / R,
                  1e-12);
    }
  }
  DriveModel slow;
  slow.switching = true;
  slow.slow_decay = true;
  slow.inductance_H = 1.0;  // L/R = 8 ms, 250 periods
  slow.diode_drop_V = 0;
  for (double w : {0.0, 3.0}) {
    EXPECT_NEAR(switching_mean_torque_Nm(p, slow, 0.556, 31370, w, 20000),
                K * (0.556 * 9 - K * w) / R, 1e-3 * K * 9 / R);
  }
}

double slope_spread(const RobotParams& p, const DriveModel& d, double pwm_hz) {
  std::vector<double> slopes;
  for (double duty : {0.333, 0.556, 0.778, 1.0}) {
    // Least-squares line through the torque-speed curve from stall to 80 %
    // of the speed where the torque falls to the friction.
    double w_top = 0;
    for (double w = 0; w < 40; w += 0.05) {
      if (switching_mean_torque_Nm(p, d, duty, pwm_hz, w, 100) > p.friction_torque_Nm) w_top = w;
    }
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    const int n = 12;
    for (int k = 0; k < n; ++k) {
      const double w = 0.8 * w_top * k / (n - 1);
      const double tq = switching_mean_torque_Nm(p, d, duty, pwm_hz, w, 100);
      sx += w;
      sy += tq;
      sxx += w * w;
      sxy += w * tq;
    }
    slopes.push_back((n * sxy - sx * sy) / (n * sxx - sx * sx));
  }
  double mean = 0, var = 0;
  for (double s : slopes) mean += s / 4;
  for (double s : slopes) var += (s - mean) * (s - mean) / 3;
  return std::sqrt(var) / std::abs(mean);
}

// The frequency effect of the paper's Figures 10/11, for the bundled
// dataset's hardware (datasets/boram-paper/sim-hardware.toml): with slow
// decay the slopes spread more at 3.92 kHz than at 31.37 kHz; with the fast
// decay of enable-pin PWM it is the other way round (docs/simulation.md).
TEST(MotorCurrent, PwmFrequencySpreadsTheSlopes) {
  RobotParams p = paper();
  p.torque_constant_Nm_per_A = 0.9454;
  p.resistance_ohm = 229.2;
  DriveModel d;
  d.switching = true;
  d.inductance_H = 0.015;
  d.driver_drop_V = 1.0;
  d.slow_decay = true;
  const double slow_low = slope_spread(p, d, 3921), slow_high = slope_spread(p, d, 31370);
  EXPECT_GT(slow_low, 0.35);
  EXPECT_LT(slow_high, 0.6 * slow_low);
  d.slow_decay = false;
  d.inductance_H = 0.003;
  EXPECT_GT(slope_spread(p, d, 31370), slope_spread(p, d, 3921));
}

// A whole torque-speed step with the switching model in the time domain
// agrees with the periodic-steady-state torque at the same speed.
TEST(MotorCurrent, TimeDomainMatchesPeriodicSteadyState) {
  RobotParams p = paper();
  p.motor_inertia_kgm2 = 10;  // a flywheel: the speed barely changes
  p.friction_torque_Nm = 0;
  SimulationParams sim;
  sim.drive.switching = true;
  sim.drive.inductance_H = 0.01;
  Plant plant(p, sim, clamped());
  PlantState s;
  s.wheel_rate_rad_s = {4, 4};
  plant.set_state(s);
  DriveInput in = DriveInput::duties(0.556, 0.556);
  in.pwm_hz = 3921;
  plant.step(0.05, in);  // settle into periodic steady state
  const double w0 = plant.state().wheel_rate_rad_s[0], t0 = plant.state().t_s;
  plant.step(0.2, in);
  const double torque = (plant.state().wheel_rate_rad_s[0] - w0) / (plant.state().t_s - t0) * 10;
  const double expected = switching_mean_torque_Nm(p, sim.drive, 0.556, 3921, w0);
  EXPECT_NEAR(torque, expected, 1e-3 * std::abs(expected));
}

}  // namespace plant_test
}  // namespace boram

namespace boram {
namespace plant_test {

// A coasting (enable low) motor carries no current until its back-emf
// exceeds supply_V + 2 diode drops; above, it charges the supply through the
// clamp diodes and brakes: i = (K w - (V + 2 V_d)) / R. Disconnected, never.
TEST(Plant, CoastingMotorBrakesOnlyAboveTheSupply) {
  RobotParams p = paper();
  p.friction_torque_Nm = 0;
  const double K = p.torque_constant_Nm_per_A, clamp = p.supply_V + 1.4;
  for (double w : {0.9 * clamp / K, 1.5 * clamp / K}) {
    for (bool switching : {false, true}) {
      SimulationParams sim;
      sim.drive.switching = switching;
      Plant coast(p, sim, clamped()), off(p, sim, clamped());
      PlantState s;
      s.wheel_rate_rad_s = {w, w};
      coast.set_state(s);
      off.set_state(s);
      coast.step(1e-4, DriveInput::coasting());
      off.step(1e-4, DriveInput::disconnected());
      const double decel = (w - coast.state().wheel_rate_rad_s[0]) / 1e-4;
      const double expected =
          std::max(K * w - clamp, 0.0) * K / p.resistance_ohm / p.motor_inertia_kgm2;
      EXPECT_NEAR(decel, expected, 1e-3 * expected + 1e-9) << w << " " << switching;
      EXPECT_EQ(off.state().wheel_rate_rad_s[0], w);
    }
  }
}

}  // namespace plant_test
}  // namespace boram

namespace boram {
namespace plant_test {

// Backlash (SimulationParams::backlash_rad, docs/simulation.md "Backlash"):
// the drives free within the gap, a stiff contact beyond it. It needs the
// drive's own inertia: the drive-on-body mechanics.
RobotParams drive_on_body() {
  RobotParams p = paper();
  p.mechanics = BalanceMechanics::kDriveOnBody;
  return p;
}

SimulationParams with_backlash(double gap_rad, double damping_ratio = 0.3) {
  SimulationParams sim;
  sim.backlash_rad = gap_rad;
  sim.backlash_damping_ratio = damping_ratio;
  return sim;
}

// The wheel relative to its drive, minus or plus half the gap where the
// teeth touch.
double gap_coordinate(const Plant& plant) {
  return plant.state().wheel_rad[0] - plant.state().drive_rad[0];
}

// Tipping from a small tilt with the motors open (coasting: their back-emf
// far below the clamp; or unplugged) and no friction: the body, the wheels,
// the free drives and the contact's springs exchange energy and conserve it
// through the teeth's impacts. With the contact's damping the energy falls by
// the ledger's friction work (the damper's), and by nothing else.
TEST(PlantBacklash, ConservesEnergyThroughTheGap) {
  RobotParams p = drive_on_body();
  p.friction_torque_Nm = 0;
  const double gap = kPi / 180;
  for (const DriveInput& in : {DriveInput::coasting(), DriveInput::disconnected()}) {
    Plant plant(p, with_backlash(gap, 0), balance());
    PlantState s;
    s.theta_rad = 0.05;
    plant.set_state(s);
    EXPECT_EQ(plant.state().drive_rad[0], plant.state().wheel_rad[0]);  // the gap's centre
    const double e0 = plant.mechanical_energy_J();
    double widest = 0, worst = 0;
    for (int k = 0; k < 60; ++k) {
      plant.step(0.01, in);
      worst = std::max(worst, std::abs(plant.mechanical_energy_J() - e0));
      widest = std::max(widest, std::abs(gap_coordinate(plant)));
    }
    EXPECT_LT(worst, 3e-8 * std::abs(e0));
    EXPECT_EQ(plant.state().motor_work_J, 0);
    EXPECT_EQ(plant.state().friction_work_J, 0);
    EXPECT_GT(std::abs(plant.state().theta_rad), 0.5);  // it really fell
    EXPECT_GT(widest, gap / 2);                         // and the teeth met
    EXPECT_NE(plant.state().drive_rate_rad_s[0], plant.state().wheel_rate_rad_s[0]);
  }
  Plant damped(p, with_backlash(gap, 0.3), balance());
  PlantState s;
  s.theta_rad = 0.05;
  damped.set_state(s);
  const double e0 = damped.mechanical_energy_J();
  for (int k = 0; k < 60; ++k) {
    damped.step(0.01, DriveInput::coasting());
    EXPECT_NEAR(damped.mechanical_energy_J() - e0, damped.state().friction_work_J,
                3e-8 * std::abs(e0))
        << k;
  }
  EXPECT_LT(damped.state().friction_work_J, -1e-6);  // the damper did take some
}

// A balancing-like run (a proportional-derivative law on the tilt, 1 kHz) with
// a gap of 1e-6 rad follows the robot without backlash (the drives rigid on
// the wheels, J_d in the mass matrix): the contact's compliance is all that
// differs. A gap of one degree does not.
TEST(PlantBacklash, TinyGapIsTheRigidDrive) {
  const RobotParams p = drive_on_body();
  auto run = [&p](const SimulationParams& sim) {
    Plant plant(p, sim, balance());
    PlantState s;
    s.theta_rad = 0.05;
    plant.set_state(s);
    std::vector<PlantState> out;
    for (int k = 0; k < 1000; ++k) {
      const PlantState& now = plant.state();
      const double duty = std::clamp(12.0 * now.theta_rad + 0.6 * now.theta_dot_rad_s, -1.0, 1.0);
      plant.step(1e-3, DriveInput::duties(duty, duty));
      out.push_back(plant.state());
    }
    return out;
  };
  const std::vector<PlantState> rigid = run(SimulationParams{});
  const std::vector<PlantState> tiny = run(with_backlash(1e-6));
  const std::vector<PlantState> degree = run(with_backlash(kPi / 180));
  double tilt = 0, travel = 0, tilt_degree = 0, moved = 0;
  for (std::size_t k = 0; k < rigid.size(); ++k) {
    tilt = std::max(tilt, std::abs(tiny[k].theta_rad - rigid[k].theta_rad));
    travel = std::max(travel, std::abs(tiny[k].x_m - rigid[k].x_m));
    tilt_degree = std::max(tilt_degree, std::abs(degree[k].theta_rad - rigid[k].theta_rad));
    moved = std::max(moved, std::abs(rigid[k].theta_rad - rigid[0].theta_rad));
    EXPECT_LT(std::abs(rigid[k].theta_rad), 0.3) << k;  // it does balance
  }
  std::printf("rigid vs 1e-6 rad gap: max |d theta| %.3g rad, max |d x| %.3g m; 1 deg: %.3g rad\n",
              tilt, travel, tilt_degree);
  EXPECT_GT(moved, 0.02);
  EXPECT_LT(tilt, 1e-5);    // 1.8e-6 rad measured
  EXPECT_LT(travel, 1e-5);  // 7.7e-7 m
  EXPECT_GT(tilt_degree, 10 * tilt);
}

// One degree of play and a torque reversal: the drive answers at once, the
// wheel coasts on until the drive has crossed the gap and meets the other
// flank. The crossing time from the open-gap equations, the drive's
// 2 J_d phi_dd = 2 T_m (eq. 26 at its own rate) and the wheels' and body's
// free motion (their mechanics without J_d, no torque), matches the plant's.
TEST(PlantBacklash, TorqueReversalCrossesTheGap) {
  RobotParams p = drive_on_body();
  p.friction_torque_Nm = 0;
  const double gap = kPi / 180, h = gap / 2;
  const SimulationParams sim = with_backlash(gap);
  Plant plant(p, sim, balance());
  plant.set_state(PlantState{});
  plant.step(0.06, DriveInput::duties(0.5, 0.5));
  ASSERT_LT(gap_coordinate(plant), -h);  // the drive pushes the wheel on
  const double t_reverse = plant.state().t_s;
  const double w_wheel_0 = plant.state().wheel_rate_rad_s[0];
  const double w_drive_0 = plant.state().drive_rate_rad_s[0];
  // Reversed: step by step until the teeth meet on the other flank.
  const DriveInput back = DriveInput::duties(-0.5, -0.5);
  PlantState opened, before_close, closed;
  bool open = false;
  for (int k = 0; k < 2000; ++k) {
    const PlantState prev = plant.state();
    plant.step(sim.step_s, back);
    const double delta = gap_coordinate(plant);
    if (!open && std::abs(delta) <= h) {
      open = true;
      opened = plant.state();
    }
    if (open && delta > h) {
      before_close = prev;
      closed = plant.state();
      break;
    }
  }
  ASSERT_TRUE(open);
  ASSERT_GT(closed.t_s, 0);
  // The compressed teeth let go at once (within a millisecond)...
  EXPECT_LT(opened.t_s - t_reverse, 1e-3);
  // ...and while the gap is open the wheel barely changes speed, the drive does.
  EXPECT_LT(std::abs(before_close.wheel_rate_rad_s[0] - w_wheel_0),
            0.2 * std::abs(before_close.drive_rate_rad_s[0] - w_drive_0));
  // The crossing at t_c interpolated between the two steps around it.
  auto crossing = [h](double t0, double d0, double t1, double d1) {
    return t0 + (h - d0) / (d1 - d0) * (t1 - t0);
  };
  const double t_closed =
      crossing(before_close.t_s, before_close.wheel_rad[0] - before_close.drive_rad[0], closed.t_s,
               closed.wheel_rad[0] - closed.drive_rad[0]);
  // The prediction, from the state when the gap opened.
  const double K = p.torque_constant_Nm_per_A, R = p.resistance_ohm, v = -0.5 * p.supply_V;
  const double J_d = p.motor_inertia_kgm2 - 0.5 * p.wheel_mass_kg * std::pow(p.wheel_radius_m, 2);
  const double tau = J_d * R / (K * K), w_inf = v / K;
  const double w0 = opened.drive_rate_rad_s[0];
  auto drive_angle = [&](double t) {
    return opened.drive_rad[0] + w_inf * t + (w0 - w_inf) * tau * (1 - std::exp(-t / tau));
  };
  RobotParams wheels_only = p;
  wheels_only.motor_inertia_kgm2 = wheels_only.wheel_inertia_kgm2 =
      0.5 * p.wheel_mass_kg * std::pow(p.wheel_radius_m, 2);
  std::array<double, 4> y = {opened.x_m, opened.theta_rad, opened.x_dot_m_s,
                             opened.theta_dot_rad_s};
  auto f = [&wheels_only](const std::array<double, 4>& q) {
    const BalanceAccel a = balance_accelerations(wheels_only, q[1], q[3], 0);
    return std::array<double, 4>{q[2], q[3], a.x_ddot_m_s2, a.theta_ddot_rad_s2};
  };
  const double dt = 1e-6, r = p.wheel_radius_m;
  const double phi_offset = opened.wheel_rad[0] - (opened.x_m / r - opened.theta_rad);
  double t = 0, prev_delta = opened.wheel_rad[0] - opened.drive_rad[0], t_predicted = -1;
  while (t < 0.2) {
    auto add = [](const std::array<double, 4>& a, double k, const std::array<double, 4>& b) {
      std::array<double, 4> out{};
      for (std::size_t i = 0; i < 4; ++i) out[i] = a[i] + k * b[i];
      return out;
    };
    const auto k1 = f(y), k2 = f(add(y, dt / 2, k1)), k3 = f(add(y, dt / 2, k2)),
               k4 = f(add(y, dt, k3));
    for (std::size_t i = 0; i < 4; ++i) y[i] += dt / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    t += dt;
    const double delta = y[0] / r - y[1] + phi_offset - drive_angle(t);
    if (delta > h) {
      t_predicted = opened.t_s + crossing(t - dt, prev_delta, t, delta);
      break;
    }
    prev_delta = delta;
  }
  ASSERT_GT(t_predicted, 0);
  std::printf("dead time %.4f s (opened after %.2g s); predicted close %.6f s, plant %.6f s\n",
              t_closed - t_reverse, opened.t_s - t_reverse, t_predicted, t_closed);
  EXPECT_GT(t_closed - t_reverse, 0.005);  // a real dead time: many steps
  EXPECT_NEAR(t_closed, t_predicted, 2 * sim.step_s);
  // Once the teeth meet, the reversed torque reaches the wheel.
  plant.step(0.005, back);
  EXPECT_LT(plant.state().wheel_rate_rad_s[0], closed.wheel_rate_rad_s[0] - 0.05);
}

// Values the plant cannot use are refused, naming the key.
TEST(PlantBacklash, RefusesBadValues) {
  auto message = [](const RobotParams& p, const SimulationParams& sim, const Apparatus& a) {
    try {
      Plant plant(p, sim, a);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  for (double bad : {-1e-3, 0.2, 0.5, std::nan(""), HUGE_VAL}) {
    const std::string why = message(drive_on_body(), with_backlash(bad), balance());
    EXPECT_NE(why.find("simulation.backlash_rad"), std::string::npos) << bad << ": " << why;
  }
  for (double bad : {-0.1, std::nan(""), HUGE_VAL}) {
    const std::string why = message(drive_on_body(), with_backlash(0.01, bad), balance());
    EXPECT_NE(why.find("simulation.backlash_damping_ratio"), std::string::npos) << bad;
  }
  // No drive to be free: the paper's mechanics, or the wheel holding all of J.
  RobotParams paper_model = drive_on_body();
  paper_model.mechanics = BalanceMechanics::kPaper;
  EXPECT_NE(message(paper_model, with_backlash(0.01), balance()).find("simulation.backlash_rad"),
            std::string::npos);
  RobotParams all_wheel = drive_on_body();
  all_wheel.wheel_inertia_kgm2 = all_wheel.motor_inertia_kgm2;
  EXPECT_NE(message(all_wheel, with_backlash(0.01), balance()).find("simulation.backlash_rad"),
            std::string::npos);
  EXPECT_EQ(message(paper_model, with_backlash(0), balance()), "");
  EXPECT_EQ(message(drive_on_body(), with_backlash(0.19), balance()), "");
  // The bench's apparatus ignore the play: the same motor step response.
  Plant plain(drive_on_body(), SimulationParams{}, clamped()),
      played(drive_on_body(), with_backlash(0.02), clamped());
  plain.step(0.3, DriveInput::duties(0.5, -0.3));
  played.step(0.3, DriveInput::duties(0.5, -0.3));
  EXPECT_EQ(played.state().wheel_rad, plain.state().wheel_rad);
  EXPECT_EQ(played.state().drive_rad, plain.state().wheel_rad);
}

// The keys of the [simulation] table.
TEST(PlantBacklash, ReadFromTheSimulationTable) {
  const std::string robot = R"(format = "boram-params/1"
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
  const ParamSet set =
      ParamSet::parse(robot + "backlash_rad = 0.0175\nbacklash_damping_ratio = 0.1\n", "hw.toml");
  EXPECT_TRUE(set.warnings().empty());
  const SimulationParams s = simulation_params(set);
  EXPECT_EQ(s.backlash_rad, 0.0175);
  EXPECT_EQ(s.backlash_damping_ratio, 0.1);
  const SimulationParams ideal = simulation_params(ParamSet::parse(robot, "hw.toml"));
  EXPECT_EQ(ideal.backlash_rad, 0);
  EXPECT_EQ(ideal.backlash_damping_ratio, 0.3);
  auto error = [&robot](const std::string& table) {
    try {
      simulation_params(ParamSet::parse(robot + table, "hw.toml"));
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error("backlash_rad = -0.01\n"),
            "hw.toml:18: key 'simulation.backlash_rad' = -0.01: must not be negative (an angle)");
  EXPECT_EQ(error("backlash_rad = 0.25\n"),
            "hw.toml:18: key 'simulation.backlash_rad' = 0.25: must be below 0.2 rad (a gear "
            "train's free play: Lego's is 1-2 degrees)");
  EXPECT_EQ(error("backlash_damping_ratio = -1\n"),
            "hw.toml:18: key 'simulation.backlash_damping_ratio' = -1: must not be negative (a "
            "damping ratio)");
}

}  // namespace plant_test
}  // namespace boram
