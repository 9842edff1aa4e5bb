// The drive model (core/drive_model.hpp) against the switching simulation it
// averages (core/plant.hpp, every PWM period stepped), and the motor-and-drive
// fit (core/motor_model_fit.hpp) on runs of the simulated hardware, whose
// truth is known.
#include "core/drive_model.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "core/motor_model_fit.hpp"
#include "core/plant.hpp"
#include "core/validation.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "hardware_runs.hpp"

namespace boram {
namespace drive_model_test {

using test::bundled_hardware;
using test::Hardware;
using test::hardware_run;
using test::paper_schedule;

HBridge bridge_of(const DriveModel& d) {
  HBridge b;
  b.decay = d.slow_decay ? DecayMode::kSlow : DecayMode::kFast;
  b.driver_drop_V = d.driver_drop_V;
  b.diode_drop_V = d.diode_drop_V;
  b.inductance_H = d.inductance_H;
  b.drop_asymmetry_V = d.drop_asymmetry_V;
  return b;
}

TEST(DriveModel, MeanCurrentIsTheSwitchingSimulationsPeriodicSteadyState) {
  Hardware hw = bundled_hardware();
  const MotorElectrical m{hw.robot.torque_constant_Nm_per_A, hw.robot.resistance_ohm};
  for (bool slow : {true, false}) {
    for (double L : {0.015, 0.002, 0.0}) {
      DriveModel d = hw.sim.drive;
      d.slow_decay = slow;
      d.inductance_H = L;
      // The forward pair of outputs dropping 0.4 V more than the backward.
      if (L == 0.002) d.drop_asymmetry_V = 0.4;
      for (double hz : {3921.0, 31370.0}) {
        for (double duty : {0.1, 0.333, 0.556, 0.9, 1.0, -0.4}) {
          for (double w : {-6.0, 0.0, 2.0, 5.0, 8.0}) {
            const double truth = switching_mean_torque_Nm(hw.robot, d, duty, hz, w, 3000);
            const double model =
                m.K_Nm_per_A * hbridge_mean_current_A(m, bridge_of(d), duty, hz, hw.robot.supply_V,
                                                      m.K_Nm_per_A * w);
            EXPECT_NEAR(model, truth, 1e-7 + 1e-6 * std::abs(truth))
                << "slow " << slow << " L " << L << " hz " << hz << " duty " << duty << " w " << w;
          }
        }
      }
    }
  }
}

// The L293D's brake as its outputs are (DriveModel::sink_diode_brake): the
// switching simulation's brake (each inductor current stepped) against the
// average model's dead zone, brake_drop_V = V_F + half the drop (1.2 V on
// the bundled hardware), and against the closed form
// i = -sgn(e) max(|e| - 1.2 V, 0) / R, at speeds inside and outside it.
TEST(DriveModel, TheL293dsBrakeStopsBelowItsSinkAndDiodeDrop) {
  Hardware hw = bundled_hardware();
  const MotorElectrical m{hw.robot.torque_constant_Nm_per_A, hw.robot.resistance_ohm};
  DriveModel d = hw.sim.drive;
  d.sink_diode_brake = true;
  HBridge b = bridge_of(d);
  b.brake_drop_V = d.diode_drop_V + d.driver_drop_V / 2;
  ASSERT_NEAR(b.brake_drop_V, 1.2, 1e-12);
  for (double w : {-8.0, -1.0, 0.0, 0.9, 1.3, 3.0, 8.0}) {
    const double e = m.K_Nm_per_A * w;
    const double closed =
        -m.K_Nm_per_A * (e > 0 ? 1 : -1) * std::max(std::abs(e) - 1.2, 0.0) / m.R_ohm;
    const double model =
        m.K_Nm_per_A * hbridge_mean_current_A(m, b, 0, 31370, hw.robot.supply_V, e);
    const double truth = switching_mean_torque_Nm(hw.robot, d, 0, 31370, w, 3000);
    EXPECT_NEAR(model, closed, 1e-12) << w;
    EXPECT_NEAR(truth, closed, 1e-9) << w;
    if (std::abs(e) < 1.2) {
      EXPECT_EQ(truth, 0) << w;
    }
  }
  // The short brake of the paper and the TB6612FNG: -e / R.
  d.sink_diode_brake = false;
  EXPECT_NEAR(switching_mean_torque_Nm(hw.robot, d, 0, 31370, 1.0, 3000),
              -m.K_Nm_per_A * m.K_Nm_per_A / m.R_ohm, 1e-9);
}

// The quantisation floor of a wheel at constant speed: the centred
// difference over T = 2 h dt counts n or n + 1 edges, n + 1 with the
// probability f = frac(w T / q), so its error has the RMS
// (q / T) sqrt(f (1 - f)) whatever the encoder's phase.
TEST(Validation, TheQuantisationFloorOfAConstantSpeedIsTheClosedForm) {
  const double q = 2 * kPi / 128, dt = 0.002;
  const int h = 25;
  const double T = 2 * h * dt;
  for (double f : {0.5, 0.25, 0.1}) {
    const double w = (7 + f) * q / T + 1e-9;
    std::vector<double> t, a;
    for (int i = 0; i < 20000; ++i) {
      t.push_back(i * dt);
      a.push_back(0.3 * q + w * i * dt);
    }
    const QuantisationFloor floor = quantisation_floor(t, a, q, h);
    EXPECT_NEAR(floor.rmse_rad_s, q / T * std::sqrt(f * (1 - f)), 0.01 * q / T) << f;
    EXPECT_LT(floor.rmse_spread_rad_s, 0.02 * floor.rmse_rad_s) << f;
  }
}

TEST(DriveModel, TheIdealDriveIsEq26) {
  const MotorElectrical m{0.42, 119.1};
  HBridge ideal;
  ideal.ideal = true;
  for (double duty : {-1.0, -0.3, 0.0, 0.5, 1.0}) {
    for (double w : {-4.0, 0.0, 7.0}) {
      const double tau =
          m.K_Nm_per_A * hbridge_mean_current_A(m, ideal, duty, 31370, 9, m.K_Nm_per_A * w);
      EXPECT_NEAR(tau, 0.42 / 119.1 * duty * 9 - 0.42 * 0.42 / 119.1 * w, 1e-12);
    }
  }
}

TEST(DriveModel, TheDeadBandIsWhereTheStallTorqueMeetsFriction) {
  Hardware hw = bundled_hardware();
  const MotorElectrical m{hw.robot.torque_constant_Nm_per_A, hw.robot.resistance_ohm};
  const HBridge b = bridge_of(hw.sim.drive);
  const double tau_f = hw.robot.friction_torque_Nm;
  for (double s : {1.0, -1.0}) {
    const double d0 = hbridge_dead_band_duty(m, b, 31370, hw.robot.supply_V, tau_f, s);
    ASSERT_GT(d0, 0);
    ASSERT_LT(d0, 1);
    const double at = s * m.K_Nm_per_A * hbridge_mean_current_A(m, b, s * d0, 31370, 9, 0);
    EXPECT_NEAR(at, tau_f, 1e-9);
  }
}

// The steady speed: eq. 26's closed form on the ideal drive; on the bundled
// L293D, the root put back into the torque balance, zero inside the dead
// band, and the speed a long simulated run settles at.
TEST(DriveModel, SteadySpeedBalancesTheTorques) {
  WheelModel ideal;
  ideal.motor = {0.42, 119.1};
  ideal.drive.ideal = true;
  ideal.inertia_kgm2 = 0.00053;
  ideal.friction_torque_Nm = 0.002;
  ideal.viscous_friction_Nm_s_per_rad = 1e-4;
  ideal.supply_V = 9;
  const double K = 0.42, R = 119.1;
  for (double duty : {-1.0, -0.5, 0.3, 1.0}) {
    // K (d V - K w) / R = tau_f sgn(w) + b w
    const double s = duty > 0 ? 1 : -1;
    const double want = (K * duty * 9 / R - s * 0.002) / (K * K / R + 1e-4);
    EXPECT_NEAR(steady_speed_rad_s(ideal, duty, 31370), want, 1e-9 * std::abs(want)) << duty;
  }
  EXPECT_EQ(steady_speed_rad_s(ideal, 0.0, 31370), 0.0);
  EXPECT_EQ(steady_speed_rad_s(ideal, 0.05, 31370), 0.0);  // below the dead band

  Hardware hw = bundled_hardware();
  WheelModel w;
  w.motor = {hw.robot.torque_constant_Nm_per_A, hw.robot.resistance_ohm};
  w.drive = bridge_of(hw.sim.drive);
  w.inertia_kgm2 = hw.robot.motor_inertia_kgm2;
  w.friction_torque_Nm = hw.robot.friction_torque_Nm;
  w.supply_V = hw.robot.supply_V;
  for (double pwm : {3921.0, 31370.0}) {
    const double d0 =
        hbridge_dead_band_duty(w.motor, w.drive, pwm, w.supply_V, w.friction_torque_Nm, 1);
    EXPECT_EQ(steady_speed_rad_s(w, 0.98 * d0, pwm), 0.0) << pwm;
    for (double duty : {-1.0, -0.6, 0.4, 0.8}) {
      const double speed = steady_speed_rad_s(w, duty, pwm);
      ASSERT_NE(speed, 0.0) << duty;
      EXPECT_EQ(speed > 0, duty > 0);
      const double torque =
          w.motor.K_Nm_per_A * hbridge_mean_current_A(w.motor, w.drive, duty, pwm, w.supply_V,
                                                      w.motor.K_Nm_per_A * speed);
      EXPECT_NEAR(torque, (speed > 0 ? 1 : -1) * w.friction_torque_Nm, 1e-9) << duty << " " << pwm;
      // A 6 s run from rest settles there.
      std::vector<double> t, d, f;
      for (int i = 0; i <= 3000; ++i) {
        t.push_back(0.002 * i);
        d.push_back(duty);
        f.push_back(pwm);
      }
      const WheelTrace tr = simulate_wheel(w, t, d, f, ZeroDuty::kBrake);
      EXPECT_NEAR(tr.rate_rad_s.back(), speed, 1e-4 * std::abs(speed)) << duty << " " << pwm;
    }
  }
}

// Steady segments: the late slope of each long constant-duty stretch.
TEST(DriveModel, SteadySegmentsAreTheLateSlopeOfEachLongStep) {
  MotorRun run;
  run.pwm_hz = 3921;
  double angle = 0;
  // 2 s at duty 0.5 settling to 3 rad/s, 0.4 s at 0.8 (too short), 1.5 s
  // braked, 1.2 s at -1 settling to -6 rad/s.
  auto add = [&](double duty, double length_s, double final_rad_s) {
    const int n = static_cast<int>(length_s / 0.002 + 0.5);
    for (int i = 0; i < n; ++i) {
      const double t = (run.t_s.empty() ? 0 : run.t_s.back() + 0.002);
      run.t_s.push_back(t);
      run.angle_rad.push_back(angle);
      run.duty.push_back(duty);
      const double tau = 0.1;
      angle += 0.002 * final_rad_s * (1 - std::exp(-(i * 0.002) / tau));
    }
  };
  add(0.5, 2.0, 3.0);
  add(0.8, 0.4, 5.0);
  add(0.0, 1.5, 0.0);
  add(-1.0, 1.2, -6.0);
  const auto segs = steady_segments(run);
  ASSERT_EQ(segs.size(), 2u);
  EXPECT_EQ(segs[0].duty, 0.5);
  EXPECT_NEAR(segs[0].speed_rad_s, 3.0, 1e-4);
  EXPECT_EQ(segs[1].duty, -1.0);
  EXPECT_NEAR(segs[1].speed_rad_s, -6.0, 5e-3);
  EXPECT_EQ(segs[1].pwm_hz, 3921);
}

TEST(DriveModel, TheWheelSimulationMatchesTheClosedFormSpinUp) {
  // Ideal drive: J w_dot = (K/R) v - (K^2/R) w - tau_f from rest has
  // w(t) = w_inf (1 - e^(-t/T)), theta(t) = w_inf (t - T (1 - e^(-t/T))).
  WheelModel w;
  w.motor = {0.9454, 229.2};
  w.drive.ideal = true;
  w.inertia_kgm2 = 0.00053;
  w.friction_torque_Nm = 0.0019;
  w.supply_V = 9;
  std::vector<double> t, duty, pwm;
  for (int i = 0; i <= 1500; ++i) {
    t.push_back(0.002 * i);
    duty.push_back(0.5);
    pwm.push_back(31370);
  }
  WheelTrace tr = simulate_wheel(w, t, duty, pwm, ZeroDuty::kBrake);
  const double b = 0.9454 * 0.9454 / 229.2;
  const double w_inf = (0.9454 / 229.2 * 4.5 - 0.0019) / b, T = 0.00053 / b;
  for (std::size_t i = 0; i < t.size(); i += 50) {
    const double expect = w_inf * (t[i] - T * (1 - std::exp(-t[i] / T)));
    EXPECT_NEAR(tr.angle_rad[i], expect, 1e-6 * (1 + std::abs(expect))) << t[i];
    EXPECT_NEAR(tr.rate_rad_s[i], w_inf * (1 - std::exp(-t[i] / T)), 1e-6) << t[i];
  }
}

WheelModel truth_of(const Hardware& hw) {
  WheelModel w;
  w.motor = {hw.robot.torque_constant_Nm_per_A, hw.robot.resistance_ohm};
  w.drive = bridge_of(hw.sim.drive);
  w.inertia_kgm2 = hw.robot.motor_inertia_kgm2;
  w.friction_torque_Nm = hw.robot.friction_torque_Nm;
  w.supply_V = hw.robot.supply_V;
  return w;
}

double stall_torque_per_volt(const WheelModel& w, double hz) {
  const double K = w.motor.K_Nm_per_A;
  return K *
         (hbridge_mean_current_A(w.motor, w.drive, 1.0, hz, w.supply_V, 0) -
          hbridge_mean_current_A(w.motor, w.drive, 0.5, hz, w.supply_V, 0)) /
         (0.5 * w.supply_V);
}

const FittedValue& value_of(const StructureFit& f, const std::string& name) {
  for (const FittedValue& v : f.values) {
    if (v.name == name) return v;
  }
  throw std::runtime_error("no value " + name);
}

// The bundled hardware model (slow decay, 1 V drop, 0.7 V diodes, 15 mH) on
// the paper's run at 31.37 kHz: the drive structure is found, and the two
// combinations the controller needs come out within 2 % (docs/benchmarks.md:
// -1.3 % on both, a bias the statistical standard deviations do not cover).
// Encoder runs alone cannot split K and R (the drive's scaling symmetry): the
// fit says so, and reports the equivalent drop-free motor, K = K_true
// supply / (supply - drop). With K measured (0.5 %), K, R and the drive's
// voltages come out.
TEST(MotorModelFit, FindsTheDriveAndTheControlCombinationsAndNeedsAMeasuredKForKAndR) {
  Hardware hw = bundled_hardware();
  hw.sim.sensors.sample_jitter_s = 0;
  MotorRun run = hardware_run(hw, paper_schedule(), 31370, 3);
  WheelMechanics mech{hw.robot.motor_inertia_kgm2, hw.robot.friction_torque_Nm, 0};
  const WheelModel truth = truth_of(hw);
  const double K = truth.motor.K_Nm_per_A, R = truth.motor.R_ohm;

  MotorModelFit fit = fit_motor_model({run}, mech);
  const StructureFit& best = fit.candidates[fit.chosen];
  EXPECT_EQ(best.structure, DriveStructure::kSlowDecay);
  EXPECT_LT(best.rmse_counts, 0.6);                                // the quantisation alone: 0.29
  EXPECT_GT(fit.candidates[0].rmse_counts, 5 * best.rmse_counts);  // the paper's ideal drive
  const Identifiability& id = fit.identifiability;
  EXPECT_NEAR(id.damping_Nm_s_per_rad / (K * K / R), 1, 0.02);
  EXPECT_NEAR(id.torque_per_volt_Nm_per_V / stall_torque_per_volt(truth, 31370), 1, 0.02);
  EXPECT_TRUE(id.K_and_R_rest_on_structure);
  EXPECT_TRUE(best.drop_held);
  EXPECT_NEAR(value_of(best, "K_Nm_per_A").value, K * 9 / 8, 0.02 * K);
  const double dead_true =
      hbridge_dead_band_duty(truth.motor, truth.drive, 31370, 9, truth.friction_torque_Nm, 1);
  EXPECT_NEAR(fit.dead_band_duty[0] * 9, dead_true * 9, 0.1);  // within 0.1 V
  // The paper's run turns the wheel forward only: no per-direction
  // candidate, and the fit says that the backward values are assumed.
  for (const StructureFit& f : fit.candidates) EXPECT_FALSE(f.per_direction);
  ASSERT_EQ(fit.warnings.size(), 1u);
  EXPECT_NE(fit.warnings[0].find("turns the wheel forward"), std::string::npos) << fit.warnings[0];
  EXPECT_NE(fit.warnings[0].find("negative duties"), std::string::npos);

  MotorModelOptions pinned;
  pinned.measured_K_Nm_per_A = K * 1.002;
  pinned.measured_K_Nm_per_A_stddev = 0.005 * K;
  MotorModelFit with_K = fit_motor_model({run}, mech, pinned);
  const StructureFit& b = with_K.candidates[with_K.chosen];
  EXPECT_EQ(b.structure, DriveStructure::kSlowDecay);
  EXPECT_FALSE(with_K.identifiability.K_and_R_rest_on_structure);
  EXPECT_NEAR(value_of(b, "K_Nm_per_A").value, K, 0.01 * K);
  EXPECT_NEAR(value_of(b, "R_ohm").value, R, 0.03 * R);
  EXPECT_NEAR(value_of(b, "driver_drop_V").value, hw.sim.drive.driver_drop_V, 0.1);
  EXPECT_NEAR(value_of(b, "diode_drop_V").value, hw.sim.drive.diode_drop_V, 0.1);
  EXPECT_NEAR(value_of(b, "inductance_H").value, hw.sim.drive.inductance_H,
              0.1 * hw.sim.drive.inductance_H);
  // The move along the symmetry leaves every residual as it was.
  EXPECT_DOUBLE_EQ(b.rss, best.rss);
}

// The fit's wheel speed against the encoder's on a held-out run (both
// directions, varied steps, no full rests), as docs/benchmarks.md scores it.
double validation_fit_percent(const WheelModel& w, const MotorRun& v) {
  const WheelTrace p = simulate_run(w, v, false);
  std::vector<double> measured(v.angle_rad.size());
  for (std::size_t i = 0; i < measured.size(); ++i) {
    measured[i] = v.angle_rad[i] - v.angle_rad.front();
  }
  return compare_speeds(centred_speed(v.t_s, measured, 25), centred_speed(v.t_s, p.angle_rad, 25))
      .fit_percent;
}

// Against the simulator's truth: the structure, the two control
// combinations within 2 %, the dead band within 0.1 V, and a held-out run
// predicted as well as the true model predicts it (the quantisation floor).
void expect_the_drive_is_found(const Hardware& hw, double hz, DriveStructure structure) {
  MotorRun run = hardware_run(hw, paper_schedule(), hz, 11);
  MotorRun held = hardware_run(hw,
                               {{0, 0.5},
                                {0.45, 1.6},
                                {-0.6, 0.9},
                                {0.8, 2.3},
                                {0.3, 0.7},
                                {-0.35, 1.9},
                                {1.0, 1.1},
                                {-0.9, 2.7},
                                {0.55, 1.2},
                                {0, 1.0}},
                               hz, 12);
  WheelMechanics mech{hw.robot.motor_inertia_kgm2, hw.robot.friction_torque_Nm, 0};
  const WheelModel truth = truth_of(hw);
  const double K = truth.motor.K_Nm_per_A, R = truth.motor.R_ohm;
  const MotorModelFit fit = fit_motor_model({run}, mech);
  const StructureFit& best = fit.candidates[fit.chosen];
  const Identifiability& id = fit.identifiability;
  const double tq = id.torque_per_volt_Nm_per_V / stall_torque_per_volt(truth, hz) - 1;
  const double damping = id.damping_Nm_s_per_rad / (K * K / R) - 1;
  const double dead_true = hbridge_dead_band_duty(truth.motor, truth.drive, hz, truth.supply_V,
                                                  truth.friction_torque_Nm, 1);
  const double dead_V = (fit.dead_band_duty[0] - dead_true) * truth.supply_V;
  const double floor = validation_fit_percent(truth, held);
  const double fitted = validation_fit_percent(best.model, held);
  std::printf(
      "%s at %g Hz: %s, tq/V %+.2f %%, K2/R %+.2f %%, dead band %+.3f V, validation %.2f %% "
      "(floor %.2f %%)\n",
      run.source.c_str(), hz, to_string(best.structure).c_str(), 100 * tq, 100 * damping, dead_V,
      fitted, floor);
  EXPECT_EQ(best.structure, structure);
  EXPECT_LT(std::abs(tq), 0.02);
  EXPECT_LT(std::abs(damping), 0.02);
  EXPECT_LT(std::abs(dead_V), 0.1);
  EXPECT_GE(fitted, floor - 0.5);
}

// A strong motor (K 0.6 N m/A, R 60 ohm) behind a 1.4 V drop at 3.92 kHz:
// the ideal drive's fit runs off to R below 1 ohm (the wheel at each
// duty's speed at once), and a start from it alone ended in a wrong basin
// (R -99 %, validation 69 % against a floor of 98 %). The start from the
// largest step's own K and R finds the drive.
TEST(MotorModelFit, FindsAStrongMotorBehindALargeDropInDiscontinuousConduction) {
  Hardware hw = bundled_hardware();
  hw.sim.sensors.sample_jitter_s = 0;
  hw.robot.torque_constant_Nm_per_A = 0.6;
  hw.robot.resistance_ohm = 60;
  hw.sim.drive.driver_drop_V = 1.4;
  hw.sim.drive.inductance_H = 0.005;
  expect_the_drive_is_found(hw, 3921, DriveStructure::kSlowDecay);
}

// A high-resistance motor (K 1.2, R 400 ohm, 20 mH) with fast decay at
// 31.37 kHz, whose 33 % step never moves: the fast-decay fit from the
// average model alone did not converge (its average voltage is negative at
// small duties, and R ran off to a few ohm), so slow decay was chosen with
// the torque per volt -53 %.
TEST(MotorModelFit, FindsFastDecayOnAHighResistanceMotorWhoseSmallStepNeverMoves) {
  Hardware hw = bundled_hardware();
  hw.sim.sensors.sample_jitter_s = 0;
  hw.robot.torque_constant_Nm_per_A = 1.2;
  hw.robot.resistance_ohm = 400;
  hw.sim.drive.slow_decay = false;
  hw.sim.drive.inductance_H = 0.02;
  expect_the_drive_is_found(hw, 31370, DriveStructure::kFastDecay);
}

// The L293D's brake as its outputs are (simulation.brake = "sink-diode"): the
// braking current flows into one output's sink transistor and out through
// the other's lower clamp diode, and stops below 1.2 V of back-emf (the 0.7 V
// diode and half the 1 V drop). With only the short brake to choose from, the
// braked rests cannot be explained, and with K measured the H-bridges need a
// negative drop: the ideal drive was kept, R wrong by 99 % (the issue's
// finding). With the brake's dead zone as a candidate, it is chosen, the
// control combinations come within 2 %, and with K measured R within 3 % and
// the dead zone within 0.15 V of the truth; a held-out run with braked rests
// is predicted as well as the true model predicts it.
TEST(MotorModelFit, FindsTheL293dsBrakeDeadZone) {
  Hardware hw = bundled_hardware();
  hw.sim.sensors.sample_jitter_s = 0;
  hw.sim.drive.sink_diode_brake = true;
  const double hz = 31370;
  const MotorRun run = hardware_run(hw, paper_schedule(), hz, 7);
  const MotorRun held = hardware_run(
      hw, {{0, 0.5}, {0.45, 1.6}, {0, 1.2}, {-0.8, 1.5}, {0, 1.5}, {1.0, 1.1}, {0, 2.0}}, hz, 8);
  const WheelMechanics mech{hw.robot.motor_inertia_kgm2, hw.robot.friction_torque_Nm, 0};
  WheelModel truth = truth_of(hw);
  truth.drive.brake_drop_V = hw.sim.drive.diode_drop_V + hw.sim.drive.driver_drop_V / 2;
  const double K = truth.motor.K_Nm_per_A, R = truth.motor.R_ohm;
  MotorModelOptions pinned;
  pinned.measured_K_Nm_per_A = K * 1.002;
  pinned.measured_K_Nm_per_A_stddev = 0.005 * K;

  MotorModelOptions short_only = pinned;
  short_only.brake_dead_zone = false;
  const MotorModelFit before = fit_motor_model({run}, mech, short_only);
  const StructureFit& old = before.candidates[before.chosen];
  std::printf("short brake only: %s, R %+.1f %%, %.2f counts RMS\n", label(old).c_str(),
              100 * (value_of(old, "R_ohm").value / R - 1), old.rmse_counts);

  const MotorModelFit fit = fit_motor_model({run}, mech, pinned);
  const StructureFit& best = fit.candidates[fit.chosen];
  const Identifiability& id = fit.identifiability;
  const double floor = validation_fit_percent(truth, held);
  const double fitted = validation_fit_percent(best.model, held);
  std::printf(
      "with the brake's dead zone: %s, K %+.2f %%, R %+.2f %%, brake %.3f +- %.3f V, tq/V %+.2f "
      "%%, K2/R %+.2f %%, %.2f counts RMS, validation %.2f %% (floor %.2f %%)\n",
      label(best).c_str(), 100 * (value_of(best, "K_Nm_per_A").value / K - 1),
      100 * (value_of(best, "R_ohm").value / R - 1), value_of(best, "brake_drop_V").value,
      value_of(best, "brake_drop_V").stddev,
      100 * (id.torque_per_volt_Nm_per_V / stall_torque_per_volt(truth, hz) - 1),
      100 * (id.damping_Nm_s_per_rad / (K * K / R) - 1), best.rmse_counts, fitted, floor);
  EXPECT_TRUE(best.brake_dead_zone) << label(best);
  EXPECT_EQ(best.structure, DriveStructure::kSlowDecay);
  EXPECT_NEAR(value_of(best, "R_ohm").value / R, 1, 0.03);
  EXPECT_NEAR(value_of(best, "brake_drop_V").value, truth.drive.brake_drop_V, 0.15);
  EXPECT_NEAR(id.torque_per_volt_Nm_per_V / stall_torque_per_volt(truth, hz), 1, 0.02);
  EXPECT_NEAR(id.damping_Nm_s_per_rad / (K * K / R), 1, 0.02);
  EXPECT_LT(best.rmse_counts, 0.6);
  EXPECT_GE(fitted, floor - 0.5);
  EXPECT_GT(old.rmse_counts, 2 * best.rmse_counts);

  // On the short brake the dead zone is fitted, comes out below any diode
  // (0.063 V on the slow decay, which the BIC alone would take), and is
  // refused.
  hw.sim.drive.sink_diode_brake = false;
  const MotorModelFit plain = fit_motor_model({hardware_run(hw, paper_schedule(), hz, 7)}, mech);
  const StructureFit& p = plain.candidates[plain.chosen];
  bool tried = false;
  std::string labels;
  for (const StructureFit& f : plain.candidates) {
    tried = tried || f.brake_dead_zone;
    labels += label(f) + (f.converged ? "" : " (" + f.message + ")") + "; ";
  }
  EXPECT_TRUE(tried) << labels;
  for (const StructureFit& f : plain.candidates) {
    if (!f.converged) continue;
    std::printf("short-brake hardware: %s: BIC %.1f, %.3f counts RMS%s\n", label(f).c_str(), f.bic,
                f.rmse_counts,
                f.brake_dead_zone
                    ? fmt::format(", brake {:.4f} +- {:.4f} V", value_of(f, "brake_drop_V").value,
                                  value_of(f, "brake_drop_V").stddev)
                          .c_str()
                    : "");
  }
  EXPECT_FALSE(p.brake_dead_zone) << label(p);
}

// Torque-speed steps in both directions (each duty forward, then backward,
// from rest, braked between; the wheel's time constant J R / K^2 is 0.14 s):
// the per-direction candidate is fitted beside the others.
std::vector<std::pair<double, double>> two_way_schedule() {
  std::vector<std::pair<double, double>> s = {{0, 0.5}};
  for (double d : {0.333, 0.667, 1.0}) {
    for (double sign : {1.0, -1.0}) {
      s.push_back({sign * d, 1.5});
      s.push_back({0, 1.5});
    }
  }
  return s;
}

// The bundled hardware with the forward pair of outputs dropping 0.4 V more
// than the backward (1.2 V and 0.8 V): the BIC takes the drop per direction,
// each direction's torque per volt comes out within 2 % and its dead band
// within 0.1 V of the truth, and with K measured the asymmetry itself within
// 0.1 V. On the symmetric hardware the same runs leave the extra parameter
// out, and each direction's values agree. The structure is the one the other
// tests find (slow decay): what is tested here is the drop per direction.
TEST(MotorModelFit, FindsEachDirectionsDropWhenTheRunsTurnBothWays) {
  Hardware hw = bundled_hardware();
  hw.sim.sensors.sample_jitter_s = 0;
  hw.sim.drive.drop_asymmetry_V = 0.4;
  const double hz = 31370;
  MotorRun run = hardware_run(hw, two_way_schedule(), hz, 5);
  WheelMechanics mech{hw.robot.motor_inertia_kgm2, hw.robot.friction_torque_Nm, 0};
  const WheelModel truth = truth_of(hw);
  auto torque_per_volt = [&](const WheelModel& w, double direction) {
    const double K = w.motor.K_Nm_per_A;
    return direction * K *
           (hbridge_mean_current_A(w.motor, w.drive, direction, hz, w.supply_V, 0) -
            hbridge_mean_current_A(w.motor, w.drive, 0.5 * direction, hz, w.supply_V, 0)) /
           (0.5 * w.supply_V);
  };
  MotorModelOptions slow;
  slow.structures = {DriveStructure::kSlowDecay};
  const MotorModelFit fit = fit_motor_model({run}, mech, slow);
  const StructureFit& best = fit.candidates[fit.chosen];
  EXPECT_TRUE(best.per_direction) << label(best);
  EXPECT_EQ(best.structure, DriveStructure::kSlowDecay);
  const Identifiability& id = fit.identifiability;
  EXPECT_NEAR(id.torque_per_volt_Nm_per_V / torque_per_volt(truth, 1), 1, 0.02);
  EXPECT_NEAR(id.torque_per_volt_backward_Nm_per_V / torque_per_volt(truth, -1), 1, 0.02);
  for (std::size_t k = 0; k < 2; ++k) {
    const double sign = k == 0 ? 1 : -1;
    const double dead_true = hbridge_dead_band_duty(truth.motor, truth.drive, hz, truth.supply_V,
                                                    truth.friction_torque_Nm, sign);
    EXPECT_NEAR(fit.dead_band_duty[k] * truth.supply_V, dead_true * truth.supply_V, 0.1) << k;
  }
  // The backward direction is the stronger one.
  EXPECT_GT(id.torque_per_volt_backward_Nm_per_V, id.torque_per_volt_Nm_per_V);
  double symmetric_bic = 0;
  for (const StructureFit& f : fit.candidates) {
    if (f.converged && f.structure == best.structure && !f.per_direction) symmetric_bic = f.bic;
  }
  std::printf(
      "asymmetric drive: %s, BIC %.1f against %.1f with equal drops; tq/V %+.2f %% forward, "
      "%+.2f %% backward\n",
      label(best).c_str(), best.bic, symmetric_bic,
      100 * (id.torque_per_volt_Nm_per_V / torque_per_volt(truth, 1) - 1),
      100 * (id.torque_per_volt_backward_Nm_per_V / torque_per_volt(truth, -1) - 1));
  EXPECT_TRUE(fit.warnings.empty());

  MotorModelOptions pinned = slow;
  pinned.measured_K_Nm_per_A = truth.motor.K_Nm_per_A;
  pinned.measured_K_Nm_per_A_stddev = 0.005 * truth.motor.K_Nm_per_A;
  const MotorModelFit with_K = fit_motor_model({run}, mech, pinned);
  const StructureFit& b = with_K.candidates[with_K.chosen];
  ASSERT_TRUE(b.per_direction);
  std::printf("with K measured: asymmetry %.3f +- %.3f V, drops %.3f V forward, %.3f V backward\n",
              value_of(b, "driver_drop_asymmetry_V").value,
              value_of(b, "driver_drop_asymmetry_V").stddev, hbridge_drop_V(b.model.drive, 1),
              hbridge_drop_V(b.model.drive, -1));
  EXPECT_NEAR(value_of(b, "driver_drop_asymmetry_V").value, 0.4, 0.1);
  EXPECT_NEAR(hbridge_drop_V(b.model.drive, 1), 1.2, 0.15);
  EXPECT_NEAR(hbridge_drop_V(b.model.drive, -1), 0.8, 0.15);

  hw.sim.drive.drop_asymmetry_V = 0;
  const MotorModelFit same =
      fit_motor_model({hardware_run(hw, two_way_schedule(), hz, 5)}, mech, slow);
  const StructureFit& s = same.candidates[same.chosen];
  std::printf("symmetric drive: %s, per-direction BIC %.1f against %.1f, asymmetry %.3f V\n",
              label(s).c_str(), same.candidates.back().bic, s.bic,
              value_of(same.candidates.back(), "driver_drop_asymmetry_V").value);
  EXPECT_FALSE(s.per_direction);
  EXPECT_TRUE(same.candidates.back().per_direction);  // fitted, and left out
  EXPECT_DOUBLE_EQ(same.dead_band_duty[0], same.dead_band_duty[1]);
}

// The symmetry itself: (K, R, L, drive voltages) -> (c K, c^2 R, c^2 L, c V)
// gives the same torque at every duty and speed (docs/drive-model.md).
TEST(DriveModel, TheScalingSymmetryLeavesTheTorqueUnchanged) {
  Hardware hw = bundled_hardware();
  const WheelModel a = truth_of(hw);
  const double c = 9.0 / 8.0;  // the equivalent drop-free motor: V_on = c (9 - 1) = 9
  WheelModel b = a;
  b.motor = {c * a.motor.K_Nm_per_A, c * c * a.motor.R_ohm};
  b.drive.driver_drop_V = 0;
  b.drive.diode_drop_V = c * (a.drive.diode_drop_V + a.drive.driver_drop_V / 2);
  b.drive.inductance_H = c * c * a.drive.inductance_H;
  for (double hz : {3921.0, 31370.0}) {
    for (double duty : {0.2, 0.5, 0.9, -0.7}) {
      for (double w : {-3.0, 0.0, 2.5, 6.0}) {
        const double ta = a.motor.K_Nm_per_A * hbridge_mean_current_A(a.motor, a.drive, duty, hz, 9,
                                                                      a.motor.K_Nm_per_A * w);
        const double tb = b.motor.K_Nm_per_A * hbridge_mean_current_A(b.motor, b.drive, duty, hz, 9,
                                                                      b.motor.K_Nm_per_A * w);
        EXPECT_NEAR(ta, tb, 1e-12 + 1e-9 * std::abs(ta)) << hz << " " << duty << " " << w;
      }
    }
  }
}

}  // namespace drive_model_test
}  // namespace boram
