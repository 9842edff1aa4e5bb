// What a real robot has that the design model does not: the plant's IMU
// mounting tilt, the floor's slope and the accelerometers' output filter
// against closed forms; the host loop's latency past the sample period; the
// firmware's own control step in the loop; each perturbation's effect; and the
// nonlinear latency margin against the linear delay margin of core/margins.
#include "workflow/perturbations.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "cli_runner.hpp"
#include "core/balance_model.hpp"
#include "core/closed_loop.hpp"
#include "core/constants.hpp"
#include "core/plant.hpp"
#include "formats/params.hpp"
#include "paper_robot.hpp"

namespace boram {
namespace perturbations_test {

RobotParams paper() { return testing::paper_robot(); }

Apparatus balance() {
  Apparatus a;
  a.kind = ApparatusKind::kBalance;
  return a;
}

// Eq. 21 on the counts: the angle the accelerometers read.
double accel_angle(const SensorReading& s, const SensorModel& m) {
  const double ax = (s.accel_x + 0.5) / 1024 * m.adc_reference_V - m.accel_zero_V;
  const double ay = (s.accel_y + 0.5) / 1024 * m.adc_reference_V - m.accel_zero_V;
  return std::atan2(ax, -ay);
}

TEST(PlantImu, TheMountingTiltAddsToTheAccelerometersAngle) {
  for (double tilt : {0.0, 0.0175, -0.05}) {
    SimulationParams sim;
    sim.sensors.imu_tilt_rad = tilt;
    sim.sensors.accel_sensitivity_V_per_g = 2.0;  // finer counts for the check
    Plant plant(paper(), sim, balance());
    PlantState s;
    s.theta_rad = 0.1;
    plant.set_state(s);
    plant.impose_motion(s, 0, 0);  // held still
    const SensorReading r = plant.sense();
    // One count of 2 V/g is 2.4 mrad.
    EXPECT_NEAR(accel_angle(r, sim.sensors), 0.1 + tilt, 3e-3) << tilt;
  }
}

TEST(PlantImu, TheAccelerometersFilterIsFirstOrder) {
  // Two robots falling from the same tilt, one with a 20 Hz output filter:
  // the filter leaves the dynamics alone, and its reading is the other's
  // specific force through y += (u - y) (1 - e^(-2 pi f dt)), step by step.
  SimulationParams raw, filtered;
  raw.step_s = filtered.step_s = 1e-4;
  filtered.sensors.accel_bandwidth_hz = 20;
  Plant a(paper(), raw, balance()), b(paper(), filtered, balance());
  PlantState s;
  s.theta_rad = 0.05;
  a.set_state(s);
  b.set_state(s);
  double y = a.sense().accel_x_g;
  EXPECT_EQ(b.sense().accel_x_g, y);  // settled at the start
  const double k = std::exp(-2 * kPi * 20 * 1e-4);
  double worst = 0, moved = 0;
  for (int i = 0; i < 3000; ++i) {
    a.step(1e-4, DriveInput::duties(0, 0));
    b.step(1e-4, DriveInput::duties(0, 0));
    const double u = a.sense().accel_x_g;
    y = u + (y - u) * k;
    ASSERT_EQ(a.state().theta_rad, b.state().theta_rad);
    worst = std::max(worst, std::abs(b.sense().accel_x_g - y));
    moved = std::max(moved, std::abs(u - b.sense().accel_x_g));
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_GT(moved, 1e-3);  // the filter lags a falling robot's reading
}

TEST(PlantSlope, TheSlopesPotentialIsInTheEnergyLedger) {
  // Frictionless, the motors unplugged: the robot on a 3 degree slope rolls
  // and tips, and its kinetic plus potential energy (the slope's included)
  // stays.
  RobotParams p = paper();
  p.friction_torque_Nm = 0;
  SimulationParams sim;
  Plant plant(p, sim, balance());
  plant.set_slope(3 * kPi / 180);
  PlantState s;
  s.theta_rad = 0.02;
  plant.set_state(s);
  const double e0 = plant.mechanical_energy_J();
  for (int i = 0; i < 50; ++i) plant.step(0.01, DriveInput::disconnected());
  EXPECT_GT(std::abs(plant.state().x_m), 1e-3);  // it moved
  EXPECT_NEAR(plant.mechanical_energy_J(), e0, 1e-7 * std::abs(e0) + 1e-9);
}

TEST(PlantSlope, UprightAndStillTheSlopePullsTheRobotDownhill) {
  // At rest and upright on the slope, wheels free (motors unplugged): the
  // first instant's accelerations solve the mechanics' 2x2 system with the
  // rolling weight's pull (M + 2m) g sin(slope) alone.
  const RobotParams p = paper();
  const double slope = 0.05;
  const BalanceMassTerms k = balance_mass_terms(p);
  const BalanceAccel a = balance_accelerations(p, 0, 0, 0, 0, slope);
  const double a12 = k.body_moment_kg_m * std::cos(slope) - k.drive_coupling_kg_m;
  const double f = -k.rolling_weight_N * std::sin(slope);
  const double det = k.mass_x_kg * k.tilt_inertia_kgm2 - a12 * a12;
  EXPECT_NEAR(a.x_ddot_m_s2, f * k.tilt_inertia_kgm2 / det, 1e-12);
  EXPECT_NEAR(a.theta_ddot_rad_s2, -a12 * f / det, 1e-12);
  EXPECT_LT(a.x_ddot_m_s2, 0);  // downhill
}

ClosedLoopOptions firmware_options(const BalanceDesign& d, const RobotParams& p,
                                   double r_angle_rad2 = 3) {
  ClosedLoopOptions o;
  ClosedLoopOptions::Firmware f;
  KalmanTuning kalman;
  kalman.r_angle_rad2 = r_angle_rad2;
  f.gains = firmware_gains(d, kalman, "");
  f.config = firmware_config(d.ts_s, 128, p.wheel_radius_m, p.supply_V, FirmwareImu{});
  DriveInverse ideal;
  ideal.forward.duty_per_volt = ideal.backward.duty_per_volt = 1 / p.supply_V;
  ideal.threshold_V = 0.5 / 255 * p.supply_V;
  f.drive = {firmware_drive_inverse(ideal), firmware_drive_inverse(ideal)};
  o.firmware = f;
  o.actuation_delay_s = kFirmwareSampleToActuation_s;
  return o;
}

TEST(FirmwareStep, BalancesLikeTheExactLoopAndUsesItsSensors) {
  // The firmware's step estimates what the exact loop is given: on a quiet
  // plant both stand, and the firmware's stays near the exact loop's tilt.
  const RobotParams p = paper();
  const BalanceDesign d = design_balance_controller(p, 0.02, LqrWeights{});
  Scenario s;
  s.theta_step_rad = 0.03;  // well inside the envelope
  const ClosedLoopResult exact = closed_loop_outcome(d, p, SimulationParams{}, s);
  const ClosedLoopResult firmware =
      closed_loop_outcome(d, p, SimulationParams{}, s, firmware_options(d, p));
  ASSERT_TRUE(exact.stayed_up);
  ASSERT_TRUE(firmware.stayed_up);
  // Its estimate lags and its accelerometers see the wheels' acceleration
  // as tilt (the drive's reaction turns the body, docs/balancing.md): it
  // leans further than the exact loop, but within twice as far.
  EXPECT_GT(firmware.max_abs_theta_rad, exact.max_abs_theta_rad);
  EXPECT_LT(firmware.max_abs_theta_rad, 2 * exact.max_abs_theta_rad);
  // A dead IMU (the reference channel off its 2.5 V): the firmware faults
  // and never drives the motors, so the robot falls.
  SimulationParams dead;
  dead.sensors.adc_reference_V = 10;  // every channel reads half of what it should
  EXPECT_FALSE(closed_loop_outcome(d, p, dead, s, firmware_options(d, p)).stayed_up);
}

TEST(ClosedLoopLatency, ACommandPastThePeriodTakesEffectLate) {
  // 30 ms, longer than the 20 ms period: the plant sees each command 30 ms
  // after its sample, the earlier ones until then. With the body tilted at
  // the start, the wheels do not move until the first command lands.
  RobotParams p = paper();
  p.friction_torque_Nm = 0;
  const BalanceDesign d = design_balance_controller(p, 0.02, LqrWeights{});
  Scenario s;
  s.duration_s = 0.2;
  s.initial_theta_rad = 0.02;
  s.x_step_m = 0;
  s.impulse_rad_s = 0;
  s.theta_step_rad = 0;
  ClosedLoopOptions o;
  o.actuation_delay_s = 0.03;
  const ClosedLoopResult late = simulate_closed_loop(d, p, SimulationParams{}, s, o);
  ClosedLoopOptions held = o;
  held.gain_scale = 1e-9;  // no command at all, for comparison
  const ClosedLoopResult none = simulate_closed_loop(d, p, SimulationParams{}, s, held);
  for (std::size_t i = 0; i < late.trace.size(); ++i) {
    if (late.trace[i].t_s <= 0.03 + 1e-9) {
      EXPECT_EQ(late.trace[i].x_m, none.trace[i].x_m) << late.trace[i].t_s;
    }
  }
  const TraceRow& after = late.trace.back();
  EXPECT_GT(std::abs(after.x_m - none.trace.back().x_m), 1e-4);
  EXPECT_THROW(closed_loop_outcome(d, p, SimulationParams{}, s,
                                   [] {
                                     ClosedLoopOptions bad;
                                     bad.actuation_delay_s = 1.5;
                                     return bad;
                                   }()),
               Error);
}

TEST(Perturbations, EachOneChangesWhatItNames) {
  using workflow::Perturbation;
  using workflow::PerturbationKind;
  EXPECT_EQ(workflow::standard_perturbations(8.4, false).size(), 12u);  // no backlash
  // The supply at the battery's lowest (drive.supply_min_V).
  const std::vector<Perturbation> all = workflow::standard_perturbations(8.4, true);
  EXPECT_EQ(all.size(), 13u);
  for (const Perturbation& q : all) {
    RobotParams plant = paper();
    SimulationParams sim;
    sim.wheel[0].torque_constant_Nm_per_A = 0.5;
    ClosedLoopOptions o;
    workflow::apply(q, plant, sim, o);
    switch (q.kind) {
      case PerturbationKind::kCgOffset:
        EXPECT_EQ(o.cg_offset_rad, q.value);
        break;
      case PerturbationKind::kImuTilt:
        EXPECT_EQ(sim.sensors.imu_tilt_rad, q.value);
        break;
      case PerturbationKind::kSlope:
        EXPECT_EQ(o.slope_rad, q.value);
        break;
      case PerturbationKind::kBacklash:
        EXPECT_EQ(sim.backlash_rad, q.value);
        break;
      case PerturbationKind::kSupply:
        EXPECT_NEAR(plant.supply_V, 8.4, 1e-12);
        break;
      case PerturbationKind::kTorqueConstant:
        EXPECT_NEAR(plant.torque_constant_Nm_per_A, 0.4199 * q.value, 1e-15);
        EXPECT_NEAR(*sim.wheel[0].torque_constant_Nm_per_A, 0.5 * q.value, 1e-15);
        break;
      case PerturbationKind::kResistance:
        EXPECT_NEAR(plant.resistance_ohm, 119.1 * q.value, 1e-12);
        break;
      case PerturbationKind::kLatency:
        EXPECT_EQ(o.actuation_delay_s, 0.02);
        break;
    }
    EXPECT_FALSE(workflow::describe(q).empty());
  }
}

TEST(Perturbations, TheCheckCountsEachSeedAndIsRepeatable) {
  const RobotParams p = paper();
  const BalanceDesign d = design_balance_controller(p, 0.02, LqrWeights{});
  workflow::ClosedLoopSetup setup;
  setup.design_robot = setup.plant_robot = p;
  setup.sim.sensors.gyro_noise_V = 0.005;
  setup.sim.sensors.accel_noise_V = 0.005;
  setup.options = firmware_options(d, p);
  const std::vector<workflow::Perturbation> list = {
      {workflow::PerturbationKind::kLatency, 0.02},
      {workflow::PerturbationKind::kCgOffset, 0.45}};  // 26 degrees: nothing stands that
  Scenario gentle;
  gentle.theta_step_rad = 0.02;
  const workflow::PerturbationReport a =
      workflow::check_perturbations(d, setup, list, gentle, 3, 3, 2);
  const workflow::PerturbationReport b =
      workflow::check_perturbations(d, setup, list, gentle, 3, 3, 1);
  ASSERT_EQ(a.standing.size(), 2u);
  EXPECT_EQ(a.standing[0].runs, 3u);
  EXPECT_EQ(a.standing[0].stayed_up, 3u);
  EXPECT_EQ(a.standing[1].stayed_up, 0u);
  EXPECT_TRUE(std::isfinite(a.standing[1].first_fall_s));
  EXPECT_EQ(a.scenario.stayed_up, 3u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(a.standing[i].worst_max_abs_theta_rad, b.standing[i].worst_max_abs_theta_rad);
  }
}

// `--robustness N --perturbed`: each sample draws the perturbations within
// their ranges, on a stream of its own (the values' draws are those without),
// the same for any number of threads; the paper-mechanics design on the
// drive-on-body plant stands fewer of them than unperturbed.
TEST(RobustnessPerturbed, EachSampleDrawsWhatARealRobotHasWithinItsRanges) {
  RobotParams design_robot = paper();
  const BalanceDesign d = design_balance_controller(design_robot, 0.02, LqrWeights{});
  workflow::ClosedLoopSetup setup;
  setup.design_robot = design_robot;
  setup.plant_robot = design_robot;
  setup.plant_robot.mechanics = BalanceMechanics::kDriveOnBody;
  setup.sim.sensors.gyro_noise_V = setup.sim.sensors.accel_noise_V = 0.005;
  setup.options = firmware_options(d, design_robot, 0.3);  // the paper's filter
  const ParamSet none = ParamSet::load({testing::source_path("datasets/boram-paper/robot.toml")});
  Scenario s = workflow::standing_scenario(4);
  const RobustnessResult a = workflow::sample_robustness(d, setup, none, s, 12, 7, 2, true);
  const RobustnessResult b = workflow::sample_robustness(d, setup, none, s, 12, 7, 1, true);
  ASSERT_EQ(a.perturbation_keys.size(), 6u);  // with backlash: the plant's drives have inertia
  ASSERT_EQ(a.samples.size(), 12u);
  for (std::size_t k = 0; k < a.samples.size(); ++k) {
    ASSERT_EQ(a.samples[k].perturbations.size(), 6u);
    for (std::size_t i = 0; i < 6; ++i) {
      EXPECT_GE(a.samples[k].perturbations[i], a.perturbation_low[i]);
      EXPECT_LE(a.samples[k].perturbations[i], a.perturbation_high[i]);
      EXPECT_EQ(a.samples[k].perturbations[i], b.samples[k].perturbations[i]);
    }
    EXPECT_EQ(a.samples[k].stayed_up, b.samples[k].stayed_up);
  }
  // Unperturbed the design stands still on the plant; perturbed, not always.
  EXPECT_TRUE(closed_loop_outcome(d, setup.plant_robot, setup.sim, s, setup.options).stayed_up);
  EXPECT_LT(a.stayed_up, a.samples.size());
  // Nothing to draw without --perturbed: refused, as before.
  EXPECT_THROW(workflow::sample_robustness(d, setup, none, s, 4, 7, 1, false), Error);
}

TEST(NonlinearMargins, TheLatencyMarginMeetsTheLinearDelayMargin) {
  // A quiet, frictionless, finely counted plant with a supply that never
  // saturates, nudged upright: the loop is linear until it falls, so the
  // extra latency it survives brackets the linear delay margin of the loop
  // broken at the plant input (core/margins: the phase margin over the
  // crossover, for full-state feedback with x_dot exact). The loop that runs
  // differs from that model in two ways: it takes x_dot by differences of the
  // encoder's x (half a period of lag) and its delay acts on a held input
  // rather than as a pure phase lag; it measured 80 ms against 71. (With the
  // 9 V supply an oscillation past the margin grows into saturation and can
  // go on without a fall: the nonlinear margin is what the robot survives,
  // not where it is stable.)
  RobotParams p = paper();
  p.friction_torque_Nm = 0;
  p.supply_V = 1000;
  const BalanceDesign d = design_balance_controller(p, 0.02, LqrWeights{});
  workflow::ClosedLoopSetup setup;
  setup.design_robot = setup.plant_robot = p;
  setup.sim.sensors.encoder_cpr = 100000000;
  Scenario s = workflow::standing_scenario(20);
  s.initial_theta_rad = 0.05;
  const workflow::NonlinearMargins m = workflow::nonlinear_margins(d, setup, s, 20, 2);
  ASSERT_TRUE(m.scenario.stands);
  EXPECT_GT(m.scenario.extra_latency_s, 0.9 * d.margins.delay_margin_s);
  EXPECT_LT(m.scenario.extra_latency_s, 1.25 * d.margins.delay_margin_s);
  EXPECT_LT(m.scenario.K_scale_low, 1);
  EXPECT_GT(m.scenario.K_scale_high, 1);
  EXPECT_LT(m.scenario.R_scale_low, 1);
  EXPECT_GT(m.scenario.R_scale_high, 1);
}

}  // namespace perturbations_test
}  // namespace boram

namespace boram {
namespace perturbations_cli_test {

// `simulate --perturbations --nonlinear-margins --json`: one object with both
// blocks, every perturbation of the standard list once, counts within the
// seeds; the exit code stays the scenario run's.
TEST(PerturbationsCli, SimulateReportsEachPerturbationAndTheMargins) {
  auto r = testing::run_boram({"simulate", testing::source_path("datasets/boram-paper/robot.toml"),
                               "--lqi", "--perturbations", "--seeds", "2", "--standing-s", "2",
                               "--nonlinear-margins", "--json"});
  ASSERT_TRUE(r.exit_code == 0 || r.exit_code == 1) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["firmware_step"].get<bool>());
  EXPECT_EQ(j["stayed_up"].get<bool>(), r.exit_code == 0);
  const nlohmann::json& p = j["perturbations"];
  EXPECT_EQ(p["seeds"], 2);
  EXPECT_EQ(p["standing_s"], 2.0);
  ASSERT_EQ(p["standing"].size(), 12u);  // the paper's mechanics: no drive to play in a gap
  for (const nlohmann::json& o : p["standing"]) {
    EXPECT_EQ(o["runs"], 2) << o;
    EXPECT_LE(o["stayed_up"].get<int>(), 2) << o;
    EXPECT_FALSE(o["key"].get<std::string>().empty()) << o;
  }
  EXPECT_EQ(p["scenario"]["runs"], 2);
  const nlohmann::json& m = j["nonlinear_margins"];
  ASSERT_TRUE(m["standing"]["stands"].get<bool>()) << m;
  EXPECT_GT(m["standing"]["extra_latency_s"].get<double>(), 0.0);
  EXPECT_LT(m["standing"]["K_scale_low"].get<double>(), 1.0);
  EXPECT_GT(m["standing"]["K_scale_high"].get<double>(), 1.0);
  EXPECT_GE(m["scenario_saturation_fraction"].get<double>(), 0.0);
  // The robustness draw with the perturbations: each sample's, and their ranges
  // (the paper's mechanics: no backlash); --perturbed alone is a usage error.
  auto rob =
      testing::run_boram({"simulate", testing::source_path("datasets/boram-paper/robot.toml"),
                          "--lqi", "--robustness", "4", "--perturbed", "--json"});
  ASSERT_TRUE(rob.exit_code == 0 || rob.exit_code == 1) << rob.err;
  const nlohmann::json rj = nlohmann::json::parse(rob.out)["robustness"];
  EXPECT_TRUE(rj["perturbed"].get<bool>());
  EXPECT_EQ(rj["perturbations"].size(), 5u);
  EXPECT_EQ(rj["worst"]["perturbations"].size(), 5u);
  auto alone = testing::run_boram(
      {"simulate", testing::source_path("datasets/boram-paper/robot.toml"), "--perturbed"});
  EXPECT_EQ(alone.exit_code, 2) << alone.err;
  // gains has the margins (and refuses a stray --scenario).
  auto g = testing::run_boram({"gains", testing::source_path("datasets/boram-paper/robot.toml"),
                               "--nonlinear-margins", "--standing-s", "2", "--json"});
  ASSERT_EQ(g.exit_code, 0) << g.err;
  EXPECT_TRUE(nlohmann::json::parse(g.out).contains("nonlinear_margins"));
  auto stray =
      testing::run_boram({"gains", testing::source_path("datasets/boram-paper/robot.toml"),
                          "--scenario", testing::source_path("datasets/boram-paper/robot.toml")});
  EXPECT_EQ(stray.exit_code, 2) << stray.err;
}

}  // namespace perturbations_cli_test
}  // namespace boram
