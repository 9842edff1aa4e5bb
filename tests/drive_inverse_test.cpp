// The drive's inverse (src/core/drive_inverse.hpp) against the forward model
// (core/drive_model.hpp): the duty it gives, put back into the drive, delivers
// the commanded voltage in continuous conduction; the firmware's C law
// (bb_drive_duty) is the same law; the closed loop with the averaged
// H-bridge and the inverse is the paper's ideal loop again.
#include "core/drive_inverse.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <utility>
#include <vector>

#include "cli_runner.hpp"
#include "core/closed_loop.hpp"
#include "core/error.hpp"
#include "core/firmware_gains.hpp"
#include "formats/gains_header.hpp"
#include "formats/params.hpp"
#include "onboard/boram_balance.h"
#include "workflow/drive_inverse.hpp"

namespace boram {
namespace drive_inverse_test {

constexpr double kSupply = 9, kPwm = 31370;

HBridge bridge(DecayMode decay, double L_H) {
  HBridge d;
  d.decay = decay;
  d.driver_drop_V = 1.2;
  d.diode_drop_V = 0.7;
  d.inductance_H = L_H;
  return d;
}

TEST(DriveInverse, ClosedFormConstantsOfEachDecayMode) {
  // Slow decay: V_on = 7.8, V_off = 0.7 + 0.6 = 1.3; fast: V_off = 9 + 1.4 = 10.4.
  const DriveInverse slow = drive_inverse(bridge(DecayMode::kSlow, 1e-2), kSupply);
  EXPECT_NEAR(slow.forward.offset_duty, 1.3 / 9.1, 1e-15);
  EXPECT_NEAR(slow.forward.duty_per_volt, 1 / 9.1, 1e-15);
  const DriveInverse fast = drive_inverse(bridge(DecayMode::kFast, 1e-2), kSupply);
  EXPECT_NEAR(fast.backward.offset_duty, 10.4 / 18.2, 1e-15);
  EXPECT_NEAR(fast.backward.duty_per_volt, 1 / 18.2, 1e-15);
  HBridge ideal;
  ideal.ideal = true;
  const DriveInverse id = drive_inverse(ideal, kSupply);
  EXPECT_EQ(id.forward.offset_duty, 0);
  EXPECT_DOUBLE_EQ(id.forward.duty_per_volt, 1 / kSupply);
  EXPECT_DOUBLE_EQ(id.threshold_V, 0.5 / 255 * kSupply);  // where v / supply rounds to 0
  HBridge dead = bridge(DecayMode::kSlow, 0);
  dead.driver_drop_V = 9.5;
  EXPECT_THROW(drive_inverse(dead, kSupply), Error);
}

// The solution put back into its equation: the forward model's mean voltage
// at the inverse's duty is the commanded voltage, wherever the current does
// not stop within a period (the motor's time constant L/R = 1 ms against a
// 32 us period, and a current of at least 10 mA: continuous conduction).
TEST(DriveInverse, ForwardModelDeliversTheCommandedVoltageInContinuousConduction) {
  const MotorElectrical motor{0.4, 10};
  int checked = 0;
  // Equal drops, and the forward pair of outputs dropping 0.5 V more than the
  // backward pair (1.45 V and 0.95 V): each direction's law is its own.
  for (const auto& [decay, asymmetry] :
       std::vector<std::pair<DecayMode, double>>{{DecayMode::kSlow, 0.0},
                                                 {DecayMode::kFast, 0.0},
                                                 {DecayMode::kSlow, 0.5},
                                                 {DecayMode::kFast, 0.5}}) {
    HBridge d = bridge(decay, 1e-2);
    d.drop_asymmetry_V = asymmetry;
    const DriveInverse inv = drive_inverse(d, kSupply);
    if (asymmetry != 0) {
      EXPECT_GT(inv.forward.duty_per_volt, inv.backward.duty_per_volt);  // the weaker direction
    }
    for (double v : {-6.0, -2.5, -0.4, 0.3, 1.0, 3.0, 6.5}) {
      for (double e : {-3.0, -1.0, 0.0, 0.8, 2.0}) {
        if (std::abs(v - e) < 0.1) continue;  // |i| >= 10 mA
        const double duty = drive_inverse_duty(inv, v);
        if (std::abs(duty) >= 1) continue;  // beyond the drive's reach
        // The current's sign must be the voltage's for the affine law.
        if ((v - e) * v < 0) continue;
        EXPECT_NEAR(hbridge_mean_voltage_V(motor, d, duty, kPwm, kSupply, e), v, 1e-9)
            << to_string(decay) << " asymmetry " << asymmetry << " v " << v << " e " << e;
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 60);
}

// No inductance (the resistive-drop structure): exact at rest.
TEST(DriveInverse, WithoutInductanceExactAtRest) {
  const MotorElectrical motor{0.4, 10};
  HBridge d = bridge(DecayMode::kSlow, 0);
  d.diode_drop_V = 0;
  const DriveInverse inv = drive_inverse(d, kSupply);
  EXPECT_TRUE(inv.exact_at_rest_only);
  for (double v : {-7.0, -1.0, 0.2, 4.0}) {
    EXPECT_NEAR(hbridge_mean_voltage_V(motor, d, drive_inverse_duty(inv, v), kPwm, kSupply, 0), v,
                1e-12);
  }
}

// Discontinuous conduction: the bundled hardware model's motor (R 229 ohm,
// L 15 mH: tau 65 us against the 32 us period; datasets/boram-paper/sim-hardware.toml). The current
// stops within the off-time at small currents, the terminals then see the back-emf, not -V_off, and
// the drive delivers more than commanded. What the docs state: at rest within 0.1 V of the command
// from 1.5 V up, and at most 0.2 V (0.16 measured) over it at any command; the error vanishes once
// the conduction is continuous.
TEST(DriveInverse, HowFarInDiscontinuousConduction) {
  const MotorElectrical motor{0.945, 229};
  HBridge d = bridge(DecayMode::kSlow, 0.015);
  d.driver_drop_V = 1.0;
  const DriveInverse inv = drive_inverse(d, kSupply);
  double worst = 0;
  for (double v = 0.05; v < 7.5; v += 0.05) {
    const double got =
        hbridge_mean_voltage_V(motor, d, drive_inverse_duty(inv, v), kPwm, kSupply, 0);
    EXPECT_GE(got, v - 1e-9) << v;  // never less: the off-time clamp is the most negative
    worst = std::max(worst, got - v);
    if (v >= 1.5) {
      EXPECT_LT(got - v, 0.1) << v;
    }
  }
  EXPECT_LT(worst, 0.2);   // measured 0.161 V
  EXPECT_GT(worst, 0.05);  // DCM is really there at small commands
}

TEST(DriveInverse, FirmwareLawIsTheCoreLaw) {
  for (DecayMode decay : {DecayMode::kSlow, DecayMode::kFast}) {
    const DriveInverse inv = drive_inverse(bridge(decay, 1e-2), kSupply);
    // The firmware's floats, as the host loop's firmware step gets them.
    const struct bb_drive_inverse c = firmware_drive_inverse(inv);
    int exact = 0, n = 0;
    for (double v = -10; v <= 10; v += 0.0137) {
      const double want = 255 * drive_inverse_duty(inv, v);
      const int got = bb_drive_duty(&c, static_cast<float>(v), 255);
      EXPECT_LE(std::abs(got - want), 0.5 + 1e-4) << v;  // nearest count (float vs double)
      exact += got == static_cast<int>(std::lround(want));
      ++n;
    }
    EXPECT_GE(exact, n - 3);
  }
  struct bb_drive_inverse c = {{0.1f, 0.1f}, {0.1f, 0.1f}, 0.01f, 1};
  EXPECT_EQ(bb_drive_duty(&c, NAN, 255), 0);
  EXPECT_EQ(bb_drive_duty(&c, 0.005f, 255), 0);
  EXPECT_EQ(bb_drive_duty(&c, 100.0f, 255), 255);
  EXPECT_EQ(bb_drive_duty(&c, -100.0f, 255), -255);
}

// A motor wired the other way round (polarity -1) gets, for the robot's v,
// the duty its own laws give for -v: the backward law for a forward v.
TEST(DriveInverse, AReversedMotorTakesTheOtherDirectionsLawForTheRobotsVoltage) {
  const struct bb_drive_inverse as_wired = {{0.05f, 0.12f}, {0.1f, 0.2f}, 0.3f, 1};
  struct bb_drive_inverse reversed = as_wired;
  reversed.polarity = -1;
  for (float v = -9.0f; v <= 9.0f; v += 0.0173f) {
    EXPECT_EQ(bb_drive_duty(&reversed, v, 255), bb_drive_duty(&as_wired, -v, 255)) << v;
  }
  // 2 V forward on the reversed motor: its backward law, a negative duty,
  // -(0.12 + 2 x 0.2) x 255 = -132.6, nearest count -133.
  EXPECT_EQ(bb_drive_duty(&reversed, 2.0f, 255), -133);
  // As wired: the forward law, (0.05 + 2 x 0.1) x 255 = 63.75, so 64.
  EXPECT_EQ(bb_drive_duty(&as_wired, 2.0f, 255), 64);
}

// The ideal drive's inverse is the firmware's old law, duty = v / supply
// rounded to the nearest count, so a header without [drive_model] changes
// nothing on the robot.
TEST(DriveInverse, IdealDriveIsThePapersLaw) {
  HBridge ideal;
  ideal.ideal = true;
  const DriveInverse inv = drive_inverse(ideal, kSupply);
  const struct bb_drive_inverse c = {{0.0f, 0.0f},
                                     {static_cast<float>(inv.forward.duty_per_volt),
                                      static_cast<float>(inv.backward.duty_per_volt)},
                                     static_cast<float>(inv.threshold_V),
                                     1};
  for (float v = -9.0f; v <= 9.0f; v += 0.0031f) {
    const float duty = v / 9.0f * 255.0f;
    const int old_law = static_cast<int16_t>(duty >= 0 ? duty + 0.5f : duty - 0.5f);
    EXPECT_LE(std::abs(bb_drive_duty(&c, v, 255) - old_law), 0) << v;
  }
}

// The largest |x - x_ideal| over the rows both traces have (a fallen run's
// trace is shorter).
double max_x_error(const ClosedLoopResult& run, const ClosedLoopResult& ideal) {
  double err = 0;
  for (std::size_t i = 0; i < ideal.trace.size() && i < run.trace.size(); ++i) {
    err = std::max(err, std::abs(run.trace[i].x_m - ideal.trace[i].x_m));
  }
  return err;
}

// Small steps, pushes and a knock, well inside the supply: the loops below
// stay linear enough to compare with the ideal one.
Scenario small_scenario() {
  Scenario s;
  s.duration_s = 6;
  s.x_step_m = 0.05;
  s.impulse_rad_s = 0.05;
  s.theta_step_rad = 0.02;
  return s;
}

// The averaged H-bridge plant under the inverse is the ideal plant under
// v / supply, in continuous conduction (a large inductance): the inverse
// undoes the drive. Without the inverse the same plant balances differently.
TEST(DriveInverse, ClosedLoopWithTheInverseIsTheIdealLoop) {
  const RobotParams p =
      robot_params(ParamSet::load({testing::source_path("datasets/boram-paper/robot.toml")}));
  const BalanceDesign design = design_balance_controller(p, 0.02, LqrWeights{});
  const Scenario s = small_scenario();
  const ClosedLoopResult ideal = simulate_closed_loop(design, p, SimulationParams{}, s);
  SimulationParams sim;
  sim.drive.averaged_hbridge = true;
  sim.drive.hbridge = bridge(DecayMode::kSlow, 20.0);  // tau = L/R = 0.17 s >> 32 us
  ClosedLoopOptions with;
  const DriveInverse law = drive_inverse(sim.drive.hbridge, p.supply_V);
  with.drive_inverse = std::array<DriveInverse, 2>{law, law};
  const ClosedLoopResult inverted = simulate_closed_loop(design, p, sim, s, with);
  const ClosedLoopResult plain = simulate_closed_loop(design, p, sim, s);
  ASSERT_TRUE(ideal.stayed_up);
  ASSERT_TRUE(inverted.stayed_up);
  ASSERT_EQ(ideal.trace.size(), inverted.trace.size());
  const double with_err = max_x_error(inverted, ideal), plain_err = max_x_error(plain, ideal);
  EXPECT_LT(with_err, 2e-3);
  EXPECT_GT(plain_err, 5 * with_err);
}

// Two unequal motors (docs/drive-model.md, "Two wheels"): the right one has
// K x 0.9 and R x 0.81 (the same damping K^2/R, 11 % more torque per volt)
// on a channel that drops 1.5 V where the left drops 1.0 V. Each wheel's own
// law from [drive_model.left] and [drive_model.right] (workflow::header_drive,
// as `boram gains` writes it) makes both push as the design model's motor: the
// loop is the ideal loop again. The common law on the same plant is not.
TEST(DriveInverse, EachWheelsOwnLawMakesTwoUnequalMotorsTheModelsMotor) {
  const std::string robot_file = testing::source_path("datasets/boram-paper/robot.toml");
  const RobotParams p = robot_params(ParamSet::load({robot_file}));
  const BalanceDesign design = design_balance_controller(p, 0.02, LqrWeights{});
  const Scenario s = small_scenario();
  const ClosedLoopResult ideal = simulate_closed_loop(design, p, SimulationParams{}, s);
  testing::TempDir dir;
  const std::string id = dir.file("id.toml");
  const double K = p.torque_constant_Nm_per_A, R = p.resistance_ohm;
  testing::write_text(
      // The inverse at the plant's own supply (drive.supply_min_V = the 9 V):
      // exact, so the loop is the ideal loop.
      id,
      fmt::format(
          "format = \"boram-params/1\"\n[drive]\nsupply_min_V = 9.0\n[drive_model]\nstructure = "
          "\"h-bridge-slow-decay\"\ndriver_drop_V = 1.0\ndiode_drop_V = 0.7\n"
          "inductance_H = 0.5\n[drive_model.left]\ntorque_constant_Nm_per_A = {}\n"
          "resistance_ohm = {}\ndriver_drop_V = 1.0\n[drive_model.right]\n"
          "torque_constant_Nm_per_A = {}\nresistance_ohm = {}\ndriver_drop_V = 1.5\n",
          K, R, 0.9 * K, 0.81 * R));
  const ParamSet set = ParamSet::load({robot_file, id});
  const HeaderDrive drive = workflow::header_drive(set);
  ASSERT_TRUE(drive.per_wheel);
  EXPECT_DOUBLE_EQ(drive.gain_scale[0], 1.0);
  EXPECT_NEAR(drive.gain_scale[1], 0.9, 1e-12);  // (K/R) / (0.9 K / 0.81 R)
  SimulationParams sim;
  sim.drive.averaged_hbridge = true;
  sim.drive.hbridge = drive.drive;  // L/R = 4 ms >> 32 us: continuous conduction
  sim.wheel = workflow::identified_wheel_differences(set);
  ASSERT_TRUE(sim.wheel[1].driver_drop_V.has_value());
  ClosedLoopOptions own, common;
  own.drive_inverse = drive.wheel_inverse;
  common.drive_inverse = std::array<DriveInverse, 2>{drive.inverse, drive.inverse};
  const ClosedLoopResult with_own = simulate_closed_loop(design, p, sim, s, own);
  const ClosedLoopResult with_common = simulate_closed_loop(design, p, sim, s, common);
  ASSERT_TRUE(ideal.stayed_up);
  ASSERT_TRUE(with_own.stayed_up);
  ASSERT_EQ(ideal.trace.size(), with_own.trace.size());
  const double own_err = max_x_error(with_own, ideal);
  const double common_err = max_x_error(with_common, ideal);
  EXPECT_LT(own_err, 2e-3);
  EXPECT_GT(common_err, 5 * own_err);
}

}  // namespace drive_inverse_test
}  // namespace boram
