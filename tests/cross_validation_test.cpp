// Cross-validation of the motor-and-drive fit (workflow/cross_validation.hpp)
// on runs of the simulated hardware: the H-bridge model predicts the steps it
// was not fitted on; the paper's ideal drive does not.
#include "workflow/cross_validation.hpp"

#include <gtest/gtest.h>

#include <cstdio>

#include "core/error.hpp"
#include "hardware_runs.hpp"

namespace boram {
namespace cross_validation_test {

using test::bundled_hardware;
using test::Hardware;
using test::hardware_run;
using test::paper_schedule;

WheelMechanics mechanics_of(const Hardware& hw) {
  return {hw.robot.motor_inertia_kgm2, hw.robot.friction_torque_Nm, 0};
}

TEST(CrossValidation, SplitsAtTheBrakedRestNearestTheMiddle) {
  Hardware hw = bundled_hardware();
  MotorRun run = hardware_run(hw, paper_schedule(), 31370, 3);
  // Duty changes at 1, 4, 8, 11, 15, 18, 22, 25 s; the wheel is at rest at
  // 1, 8, 15 and 22 s (after a rest); the run's middle is at 14.5 s.
  const std::optional<std::size_t> split = workflow::rest_split_row(run);
  ASSERT_TRUE(split.has_value());
  EXPECT_NEAR(run.t_s[*split], 15.0, 1e-9);
  // One step: nothing to split at with motion on both sides.
  MotorRun one = hardware_run(hw, {{0, 0.5}, {0.6, 2.0}, {0, 2.0}}, 31370, 4);
  EXPECT_FALSE(workflow::rest_split_row(one).has_value());
  EXPECT_THROW(workflow::cross_validate({one}, mechanics_of(hw)), Error);
  // No rest: a duty change while the wheel turns is not a split.
  MotorRun moving = hardware_run(hw, {{0.6, 2.0}, {0.9, 2.0}, {-0.7, 2.0}}, 31370, 5);
  EXPECT_FALSE(workflow::rest_split_row(moving).has_value());
}

struct Folded {
  double fit_percent;
  workflow::CrossValidation cv;
};

Folded cross_validated(const std::vector<MotorRun>& runs, const WheelMechanics& mech,
                       DriveStructure s) {
  workflow::CrossValidationOptions o;
  o.motor.structures = {s};
  workflow::CrossValidation cv = workflow::cross_validate(runs, mech, o);
  for (const auto& f : cv.folds) {
    std::printf("%s: fitted on %s, K %.4f R %.1f, held out %s: fit %.2f %%\n",
                to_string(f.structure).c_str(), f.fitted_on.c_str(), f.K_Nm_per_A, f.R_ohm,
                f.held_out.c_str(), f.comparison.fit_percent);
  }
  return {cv.pooled.fit_percent, cv};
}

// The plant's own motor and drive, simulated under the run's duties and
// compared as the folds are: the best any model can do on this run (the
// speed estimator's quantisation noise floor).
double true_model_fit_percent(const Hardware& hw, const MotorRun& run) {
  WheelModel m;
  m.motor = {hw.robot.torque_constant_Nm_per_A, hw.robot.resistance_ohm};
  m.drive.decay = hw.sim.drive.slow_decay ? DecayMode::kSlow : DecayMode::kFast;
  m.drive.driver_drop_V = hw.sim.drive.driver_drop_V;
  m.drive.diode_drop_V = hw.sim.drive.diode_drop_V;
  m.drive.inductance_H = hw.sim.drive.inductance_H;
  m.inertia_kgm2 = hw.robot.motor_inertia_kgm2;
  m.friction_torque_Nm = hw.robot.friction_torque_Nm;
  m.supply_V = run.supply_V;
  const WheelTrace tr = simulate_run(m, run, false);
  std::vector<double> measured(run.angle_rad.size());
  for (std::size_t i = 0; i < measured.size(); ++i) {
    measured[i] = run.angle_rad[i] - run.angle_rad.front();
  }
  const int h = workflow::validation_half_window_rows(0.002);
  return compare_speeds(centred_speed(run.t_s, measured, h),
                        centred_speed(run.t_s, tr.angle_rad, h))
      .fit_percent;
}

// With the bundled 128-count encoder the 20 ms speed estimate is quantised to
// 2.45 rad/s, and even the plant's own model fits only 73-81 %: the folds
// must come near that floor. With a 2048-count encoder the floor is near
// 99 % and the held-out steps show what the drive model is worth.
TEST(CrossValidation, TheHBridgeModelPredictsTheHeldOutStepsAndTheIdealDriveDoesNot) {
  for (int cpr : {128, 2048}) {
    Hardware hw = bundled_hardware();
    hw.sim.sensors.encoder_cpr = cpr;
    const WheelMechanics mech = mechanics_of(hw);
    for (double hz : {3921.0, 31370.0}) {
      const std::vector<MotorRun> runs = {hardware_run(hw, paper_schedule(), hz, 7)};
      const double floor = true_model_fit_percent(hw, runs[0]);
      const Folded bridge = cross_validated(runs, mech, DriveStructure::kSlowDecay);
      const Folded ideal = cross_validated(runs, mech, DriveStructure::kIdeal);
      std::printf("%d counts/rev, %g Hz: true model %.2f %%, h-bridge %.2f %%, ideal %.2f %%\n",
                  cpr, hz, floor, bridge.fit_percent, ideal.fit_percent);
      EXPECT_EQ(bridge.cv.method, "2-fold over steps");
      ASSERT_EQ(bridge.cv.folds.size(), 2u);
      ASSERT_EQ(bridge.cv.split_time_s.size(), 1u);
      EXPECT_NEAR(bridge.cv.split_time_s[0], 15.0, 1e-9);
      // The pooled fit is the two folds' residuals over their deviations.
      double res = 0, dev = 0;
      for (const auto& f : bridge.cv.folds) {
        res += f.comparison.sum_sq_residual;
        dev += f.comparison.sum_sq_deviation;
      }
      EXPECT_NEAR(bridge.fit_percent, 100 * (1 - std::sqrt(res / dev)), 1e-9);
      EXPECT_LT(ideal.fit_percent, bridge.fit_percent - 5) << cpr << " " << hz;
      // At both frequencies, a fold fitted on two steps predicts the other
      // two near the floor. (At 3921 Hz, before the fit's start also began
      // from the largest step's own K and R, the folds ended in a wrong basin
      // of the inductance: 43 % against a floor of 96 %.)
      EXPECT_GE(bridge.fit_percent, floor - 3) << cpr << " " << hz;
      if (cpr == 2048) {
        EXPECT_GE(bridge.fit_percent, 95) << hz;
      }
    }
  }
}

TEST(CrossValidation, HeldOutLogsAreJudgedWhole) {
  Hardware hw = bundled_hardware();
  hw.sim.sensors.encoder_cpr = 2048;  // above the quantisation floor (see above)
  const WheelMechanics mech = mechanics_of(hw);
  const std::vector<MotorRun> runs = {hardware_run(hw, paper_schedule(), 31370, 8)};
  // Both directions, no full rests: what the validation experiment does.
  MotorRun held = hardware_run(
      hw, {{0.45, 1.6}, {0.8, 0.9}, {0, 0.15}, {0.6, 0.7}, {-0.6, 2.3}, {-0.35, 0.7}, {0, 1.0}},
      31370, 9);
  held.source = "held-out run";
  workflow::CrossValidationOptions o;
  o.motor.structures = {DriveStructure::kSlowDecay};
  o.held_out = {held};
  const workflow::CrossValidation cv = workflow::cross_validate(runs, mech, o);
  EXPECT_EQ(cv.method, "held-out logs");
  ASSERT_EQ(cv.folds.size(), 1u);
  ASSERT_EQ(cv.folds[0].parts.size(), 1u);
  EXPECT_EQ(cv.folds[0].held_out, "held-out run");
  EXPECT_EQ(
      cv.pooled.samples,
      held.t_s.size() - 2 * static_cast<std::size_t>(workflow::validation_half_window_rows(0.002)));
  std::printf("held-out run: %.2f %%\n", cv.pooled.fit_percent);
  EXPECT_GE(cv.pooled.fit_percent, 95);
  EXPECT_GE(cv.pooled.fit_percent, true_model_fit_percent(hw, held) - 3);
}

}  // namespace cross_validation_test
}  // namespace boram
