// Checks across experiments (core/cross_checks.hpp), judged against the
// simulated plant's truth: two drop-weight weights on the bundled hardware
// agree; a drag on the string, which eqs. 23-25 do not have and which is the
// same for either weight, makes them disagree by what the closed form says.
#include "core/cross_checks.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "core/drop_weight.hpp"
#include "core/drop_weight_synth.hpp"
#include "core/plant.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "paper_robot.hpp"

namespace boram {
namespace {

struct Hardware {
  RobotParams robot;
  SimulationParams sim;
};

Hardware bundled_hardware() {
  const ParamSet p =
      ParamSet::load({std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/sim-hardware.toml"});
  return {robot_params(p), simulation_params(p)};
}

// One drop-weight run of the paper's rig (0.0293 m rim, 0.5 m drop, leads
// unplugged) with `mass_kg` and a drag of `drag_N` on the string, fitted.
DropWeightRunFit run(const Hardware& h, double mass_kg, double drag_N) {
  Apparatus a = testing::paper_drop_weight_rig(mass_kg);
  a.pull_drag_N = drag_N;
  const SyntheticEncoder enc =
      plant_drop_weight_encoder(h.robot, h.sim, a, DriveInput::disconnected(), 1.0, 15, 500);
  const DropWeightFit fit = fit_drop_weight({enc.t_s, enc.counts, h.sim.sensors.encoder_cpr},
                                            {mass_kg, a.pulley_radius_m, h.robot.gravity_m_s2});
  return {mass_kg == 0.059 ? "light.csv" : "heavy.csv", mass_kg, fit, "right"};
}

TEST(CrossChecks, TheDifferenceIsInStandardDeviationsOfTheDifference) {
  DropWeightRunFit a{"a.csv", 0.059, {}, ""}, b{"b.csv", 0.118, {}, ""};
  a.fit.inertia_kgm2 = 1.0;
  a.fit.inertia_kgm2_stddev = 0.03;
  b.fit.inertia_kgm2 = 0.8;  // the lighter weight's the larger, as a drag on the string makes it
  b.fit.inertia_kgm2_stddev = 0.04;
  a.fit.friction_torque_Nm = b.fit.friction_torque_Nm = 0.002;
  a.fit.friction_torque_Nm_stddev = b.fit.friction_torque_Nm_stddev = 1e-5;
  const std::vector<CrossCheck> c = drop_weight_mass_checks({a, b});
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[0].quantity, "J");
  EXPECT_NEAR(c[0].difference_sigmas, 0.2 / 0.05, 1e-12);  // 0.03 and 0.04 in quadrature
  EXPECT_FALSE(c[0].agrees);
  EXPECT_NE(c[0].message.find("Here the lighter weight's J is the larger"), std::string::npos);
  EXPECT_EQ(c[1].quantity, "tau_f");
  EXPECT_EQ(c[1].difference_sigmas, 0);
  EXPECT_TRUE(c[1].agrees);
  EXPECT_TRUE(drop_weight_mass_checks({a}).empty());
  // Runs on two wheels are two drives: each is checked against its own
  // wheel's first run only.
  DropWeightRunFit left = a, right = b;
  left.wheel = "left";
  right.wheel = "right";
  EXPECT_TRUE(drop_weight_mass_checks({left, right}).empty());
  EXPECT_EQ(drop_weight_mass_checks({left, right, left}).size(), 2u);
  EXPECT_NE(drop_weight_mass_checks({right, left, right})[0].first_run.find("right wheel"),
            std::string::npos);
  // A value without an error bar never agrees: nothing says it should.
  a.fit.friction_torque_Nm_stddev = b.fit.friction_torque_Nm_stddev = 0;
  EXPECT_FALSE(drop_weight_mass_checks({a, b})[1].agrees);
}

TEST(CrossChecks, TwoWeightsAgreeOnTheBundledHardwareAndADragOnTheStringIsFound) {
  const Hardware h = bundled_hardware();
  const std::vector<CrossCheck> clean =
      drop_weight_mass_checks({run(h, 0.059, 0), run(h, 0.118, 0)});
  ASSERT_EQ(clean.size(), 2u);
  for (const CrossCheck& c : clean) {
    std::printf("no drag: %s %.4g vs %.4g, %.2f sigma\n", c.quantity.c_str(), c.first, c.second,
                c.difference_sigmas);
    EXPECT_TRUE(c.agrees) << c.message;
  }

  // 0.01 N, 1.7 % of the light weight's pull. In the pull eq. 23 then reads
  // a1 (J + m_w r_p^2) = m_w g r_p - F r_p - tau_f, while the coast after the
  // detach (a2 = -tau_f / J) has no drag; the fit, taking F = 0, finds
  // J + F r_p / (a1 + |a2|): 1.9 % high for 0.059 kg, 1.0 % for 0.118 kg.
  const double drag_N = 0.01;
  const DropWeightRunFit light = run(h, 0.059, drag_N), heavy = run(h, 0.118, drag_N);
  const double J = h.robot.motor_inertia_kgm2;
  for (const DropWeightRunFit* r : {&light, &heavy}) {
    const double expected = J + drag_N * 0.0293 / (r->fit.accel_rad_s2 - r->fit.decel_rad_s2);
    std::printf("drag %.3g N, %.3g kg: J %+.3f %% (closed form %+.3f %%)\n", drag_N,
                r->load_mass_kg, 100 * (r->fit.inertia_kgm2 / J - 1), 100 * (expected / J - 1));
    EXPECT_NEAR(r->fit.inertia_kgm2, expected, 0.1 * (expected - J));
  }
  const std::vector<CrossCheck> dragged = drop_weight_mass_checks({light, heavy});
  ASSERT_EQ(dragged.size(), 2u);
  for (const CrossCheck& c : dragged) {
    std::printf("drag: %s %.4g vs %.4g, %.1f sigma\n", c.quantity.c_str(), c.first, c.second,
                c.difference_sigmas);
    EXPECT_FALSE(c.agrees);
    EXPECT_NE(c.message.find("a drag on the string"), std::string::npos) << c.message;
    EXPECT_NE(c.message.find("Here the lighter weight's"), std::string::npos) << c.message;
  }
}

}  // namespace
}  // namespace boram
