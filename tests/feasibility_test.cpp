// The feasibility oracle (src/core/feasibility.hpp): its trajectories obey
// the plant's own equations (core/plant.hpp, re-integrated with a fine
// step), a shift past the closed-form stall limit is refused, more supply
// means a larger limit, and no controller beats it (the LQR's envelope on the
// same plant is below it).
#include "core/feasibility.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "cli_runner.hpp"
#include "core/error.hpp"
#include "formats/params.hpp"
#include "workflow/closed_loop.hpp"

namespace boram {
namespace feasibility_test {

using testing::source_path;

// The hardware behind the bundled logs: its true robot and drive.
workflow::ClosedLoopSetup hardware() {
  const ParamSet set = ParamSet::load({source_path("datasets/boram-paper/sim-hardware.toml")});
  return workflow::closed_loop_setup(set, set);
}

FeasibilityPlant hardware_plant() {
  const workflow::ClosedLoopSetup s = hardware();
  return feasibility_plant(s.plant_robot, s.sim);
}

// A CG shift alone from standing still (the envelope's contract), shorter.
Scenario cg_shift(double rad, double duration_s = 4) {
  Scenario s = envelope_scenario(EnvelopeKind::kCgShift, rad);
  s.duration_s = duration_s;
  return s;
}

TEST(Feasibility, TheHardwareDriveLosesTheL293dDrop) {
  const FeasibilityPlant p = hardware_plant();
  EXPECT_NEAR(p.max_forward_V, 8.0, 1e-12);  // 9 V supply, 1 V driver drop
  EXPECT_NEAR(p.max_backward_V, 8.0, 1e-12);
  EXPECT_DOUBLE_EQ(p.K_Nm_per_A[0], 0.9454);
  EXPECT_DOUBLE_EQ(p.R_ohm[1], 229.2);
}

// The oracle's equations are the plant's (balance_accelerations with eq. 26):
// the same accelerations at a few states.
TEST(Feasibility, EquationsAreThePlants) {
  const FeasibilityPlant p = hardware_plant();
  const double ws = 0.05;
  for (const std::array<double, 5>& c : std::vector<std::array<double, 5>>{
           {0, 0.1, 0.2, -0.3, 4.0}, {0.3, -0.4, -0.1, 1.0, -6.0}, {0, 0.02, 0.01, 0, 0}}) {
    const std::array<double, 4> z = {c[0], c[1], c[2], c[3]};
    const double cg = 0.05, u = c[4];
    const std::array<double, 4> d = feasibility_derivative(p, z, u, cg, 0, ws);
    const RobotParams& q = p.robot;
    const double w = z[2] / q.wheel_radius_m - z[3];
    const double T =
        2 * (average_motor_torque_Nm(q, u, w) - q.friction_torque_Nm * std::tanh(w / ws));
    const BalanceAccel a = balance_accelerations(q, z[1], z[3], T, cg);
    EXPECT_NEAR(d[2], a.x_ddot_m_s2, 1e-12);
    EXPECT_NEAR(d[3], a.theta_ddot_rad_s2, 1e-12);
    EXPECT_DOUBLE_EQ(d[0], z[2]);
    EXPECT_DOUBLE_EQ(d[1], z[3]);
  }
}

// A small shift is feasible, and the trajectory is a certificate: each
// interval, run in the plant itself (core/plant.hpp: its own RK4 with 0.1 ms
// steps, the average drive v = duty (supply - drop), the same friction
// smoothing) from the knot under the knot's input, lands on the next knot.
TEST(Feasibility, SmallShiftIsFeasibleAndThePlantConfirmsTheTrajectory) {
  const workflow::ClosedLoopSetup hw = hardware();
  const FeasibilityPlant p = feasibility_plant(hw.plant_robot, hw.sim);
  FeasibilityOptions o;
  const Scenario s = cg_shift(0.03);
  const FeasibilityResult r = solve_feasibility(p, s, {0, 0, 0, 0}, o);
  ASSERT_EQ(r.status, FeasibilityStatus::kFeasible) << r.reason;
  EXPECT_TRUE(r.converged);
  EXPECT_LE(r.max_defect, o.tolerance);
  EXPECT_NEAR(r.terminal_state[1], -0.03, o.terminal_theta_rad + 1e-12);  // the terminal box
  EXPECT_LE(std::abs(r.terminal_state[2]), o.terminal_x_dot_m_s + 1e-12);
  EXPECT_LE(r.max_abs_voltage_V, 8.0 + 1e-9);
  ASSERT_EQ(r.state.size(), r.input_V.size() + 1);

  SimulationParams sim;  // the average drive of the plant with the hardware's drop
  sim.drive.driver_drop_V = 1.0;
  sim.drive.friction_smoothing_rad_s = o.friction_smoothing_rad_s;
  sim.step_s = 1e-4;
  Apparatus a;
  a.kind = ApparatusKind::kBalance;
  double worst = 0;
  for (std::size_t i = 0; i < r.input_V.size(); ++i) {
    Plant plant(hw.plant_robot, sim, a);
    PlantState st;
    st.x_m = r.state[i][0];
    st.theta_rad = r.state[i][1];
    st.x_dot_m_s = r.state[i][2];
    st.theta_dot_rad_s = r.state[i][3];
    plant.set_state(st);
    plant.set_cg_offset(scenario_disturbance(s, r.t_s[i] + 1e-9).cg_offset_rad);
    const double duty = r.input_V[i] / (hw.plant_robot.supply_V - 1.0);
    plant.step(r.t_s[i + 1] - r.t_s[i], DriveInput::duties(duty, duty));
    const PlantState& e = plant.state();
    const std::array<double, 4> got = {e.x_m, e.theta_rad, e.x_dot_m_s, e.theta_dot_rad_s};
    for (std::size_t j = 0; j < 4; ++j)
      worst = std::max(worst, std::abs(got[j] - r.state[i + 1][j]));
  }
  EXPECT_LT(worst, 1e-5);
}

// Past the closed-form stall limit (core/feasibility.hpp: even at full
// voltage the motors cannot start the body back) the oracle finds nothing,
// and says so as "infeasible", never "feasible".
TEST(Feasibility, ShiftPastTheStallLimitIsInfeasible) {
  const FeasibilityPlant p = hardware_plant();
  const double stall = stall_cg_limit_rad(p);
  // By hand: stall torque 2 (K/R) 8 V - 2 tau_f, coupling
  // 1 + (M l cos psi - 2 J_d / r) / (r a11), the drives' J_d = J - m r^2 / 2
  // turning with the body in the drive-on-body mechanics, 0 in the paper's
  // (core/balance_mechanics.hpp).
  auto closed_form = [](const RobotParams& q, double psi) {
    const double rw = q.wheel_radius_m;
    const double a11 = q.body_mass_kg + 2 * q.wheel_mass_kg + 2 * q.motor_inertia_kgm2 / (rw * rw);
    const double Jd = q.mechanics == BalanceMechanics::kDriveOnBody
                          ? q.motor_inertia_kgm2 - 0.5 * q.wheel_mass_kg * rw * rw
                          : 0;
    const double torque = 2 * 0.9454 / 229.2 * 8 - 2 * q.friction_torque_Nm;
    return torque * (1 + (q.body_mass_kg * q.body_cg_distance_m * std::cos(psi) - 2 * Jd / rw) /
                             (rw * a11)) -
           q.body_mass_kg * q.gravity_m_s2 * q.body_cg_distance_m * std::sin(psi);
  };
  EXPECT_NEAR(closed_form(p.robot, stall), 0, 1e-9);
  EXPECT_GT(stall, 0.3);
  EXPECT_LT(stall, 0.4);
  // With the drives turning with the body the wheels' push rights the body
  // less: about 0.24 rad.
  FeasibilityPlant physical = p;
  physical.robot.mechanics = BalanceMechanics::kDriveOnBody;
  const double physical_stall = stall_cg_limit_rad(physical);
  EXPECT_NEAR(closed_form(physical.robot, physical_stall), 0, 1e-9);
  EXPECT_GT(physical_stall, 0.2);
  EXPECT_LT(physical_stall, 0.3);
  const FeasibilityResult r = solve_feasibility(p, cg_shift(1.2 * stall), {0, 0, 0, 0});
  EXPECT_EQ(r.status, FeasibilityStatus::kInfeasible) << r.reason;
  EXPECT_GT(r.max_defect, 1e-3);
}

// The evidence that a controller exists where the LQR falls: on the
// switching hardware plant (PWM periods, slow decay, inductance), the LQR
// designed from the true values falls after a 0.1 rad CG shift from
// standing still, while the oracle's trajectory, followed with feedback
// around it and the drive's inverse, stays up and comes to rest leaning
// back by the shift.
TEST(Feasibility, TheOraclesTrajectoryHoldsTheSwitchingPlantWhereTheLqrFalls) {
  const workflow::ClosedLoopSetup hw = hardware();
  ASSERT_TRUE(hw.sim.drive.switching);
  const Scenario s = envelope_scenario(EnvelopeKind::kCgShift, 0.1);
  const BalanceDesign lqr = design_balance_controller(hw.design_robot, 0.02, LqrWeights{});
  EXPECT_FALSE(closed_loop_outcome(lqr, hw.plant_robot, hw.sim, s, hw.options).stayed_up);
  const FeasibilityResult r =
      solve_feasibility(feasibility_plant(hw.plant_robot, hw.sim), s, {0, 0, 0, 0});
  ASSERT_EQ(r.status, FeasibilityStatus::kFeasible) << r.reason;
  const TrackingResult t =
      track_on_plant(r, s, hw.plant_robot, hw.sim, lqr,
                     drive_inverse(plant_hbridge(hw.sim), hw.plant_robot.supply_V));
  EXPECT_TRUE(t.stayed_up);
  EXPECT_TRUE(t.settled);
  EXPECT_NEAR(t.final_state[1], -0.1, 0.01);
  EXPECT_LT(t.max_abs_theta_rad, 0.2);
}

// The other disturbances: to the oracle a tilt knock by delta and a CG shift
// by delta are one problem (the dynamics see psi = theta + cg_offset only;
// x is free), so the two trajectories are the same, theta shifted by delta;
// a push (a body-rate pulse) is feasible at a size the LQR survives too
// (1.5 rad/s: the plant's own LQR survives 1.70, `simulate --envelope`).
TEST(Feasibility, TiltAndCgShiftAreOneProblemAndPushesWork) {
  const FeasibilityPlant p = hardware_plant();
  Scenario jump = envelope_scenario(EnvelopeKind::kTilt, 0.1);
  jump.theta_step_duration_s = 0;  // the knock as a jump of the angle
  const FeasibilityResult tilt = solve_feasibility(p, jump, {0, 0, 0, 0});
  const FeasibilityResult cg =
      solve_feasibility(p, envelope_scenario(EnvelopeKind::kCgShift, 0.1), {0, 0, 0, 0});
  ASSERT_EQ(tilt.status, FeasibilityStatus::kFeasible) << tilt.reason;
  ASSERT_EQ(cg.status, FeasibilityStatus::kFeasible) << cg.reason;
  EXPECT_DOUBLE_EQ(tilt.terminal_theta_target_rad, 0);
  EXPECT_DOUBLE_EQ(cg.terminal_theta_target_rad, -0.1);
  ASSERT_EQ(tilt.state.size(), cg.state.size());
  EXPECT_NEAR(tilt.state[0][1], 0.1, 1e-15);  // the knock is in the first knot
  double worst = 0;
  for (std::size_t i = 0; i < cg.state.size(); ++i) {
    worst = std::max(worst, std::abs(tilt.state[i][1] - (cg.state[i][1] + 0.1)));
  }
  EXPECT_LT(worst, 1e-6);
  // The knock taken over 50 ms (the scenario's default): a body-rate pulse.
  const Scenario pulse = envelope_scenario(EnvelopeKind::kTilt, 0.1);
  ASSERT_GT(pulse.theta_step_duration_s, 0);
  const FeasibilityResult knocked = solve_feasibility(p, pulse, {0, 0, 0, 0});
  EXPECT_EQ(knocked.status, FeasibilityStatus::kFeasible) << knocked.reason;
  EXPECT_DOUBLE_EQ(knocked.state[0][1], 0);  // not a jump
  EXPECT_GT(knocked.max_abs_theta_rad, 0.02);
  const FeasibilityResult push =
      solve_feasibility(p, envelope_scenario(EnvelopeKind::kPush, 1.5), {0, 0, 0, 0});
  EXPECT_EQ(push.status, FeasibilityStatus::kFeasible) << push.reason;
  EXPECT_GT(push.max_abs_theta_rad, 0.01);  // the pulse tips the body
}

// A run that cannot converge (one iteration allowed) is never "feasible",
// nor "infeasible": 0.25 rad is past what the LQR rollouts that start the
// solver survive, so only the solver could show it feasible.
TEST(Feasibility, NotConvergedIsNeverFeasible) {
  FeasibilityOptions o;
  o.max_iterations = 1;
  const FeasibilityResult r = solve_feasibility(hardware_plant(), cg_shift(0.25), {0, 0, 0, 0}, o);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.status, FeasibilityStatus::kUndetermined) << r.reason;
}

TEST(Feasibility, RefusesUnusableOptions) {
  FeasibilityOptions o;
  o.fall_threshold_rad = 2;
  EXPECT_THROW(solve_feasibility(hardware_plant(), cg_shift(0.1), {0, 0, 0, 0}, o), Error);
  o = {};
  o.interval_s = 0;
  EXPECT_THROW(solve_feasibility(hardware_plant(), cg_shift(0.1), {0, 0, 0, 0}, o), Error);
  EXPECT_THROW(solve_feasibility(hardware_plant(), cg_shift(0.1), {0, NAN, 0, 0}), Error);
  SimulationParams sim;
  sim.drive.driver_drop_V = 10;  // more than the 9 V supply
  EXPECT_THROW(feasibility_plant(hardware().plant_robot, sim), Error);
}

// More supply, more torque and speed: the physical limit grows.
TEST(Feasibility, PhysicalLimitGrowsWithTheSupply) {
  FeasibilityPlant p = hardware_plant();
  FeasibilityOptions o;
  o.horizon_s = 0;  // the envelope contract's 7 s
  const PhysicalLimit nominal = find_physical_limit(p, EnvelopeKind::kCgShift, o, 0.05);
  p.max_forward_V *= 1.5;
  p.max_backward_V *= 1.5;
  const PhysicalLimit more = find_physical_limit(p, EnvelopeKind::kCgShift, o, 0.05);
  EXPECT_GT(nominal.largest_feasible, 0.05);
  EXPECT_GT(more.largest_feasible, 1.2 * nominal.largest_feasible);
  EXPECT_LT(nominal.largest_feasible, stall_cg_limit_rad(hardware_plant()));
}

// No controller beats the physical limit: the LQR (designed from the true
// values) on the hardware's plant survives a smaller CG shift than the
// oracle's limit, and the oracle finds that shift feasible.
TEST(Feasibility, TheLqrsEnvelopeIsWithinThePhysicalLimit) {
  const workflow::ClosedLoopSetup hw = hardware();
  const BalanceDesign design = design_balance_controller(hw.design_robot, 0.02, LqrWeights{});
  SimulationParams sim = hw.sim;
  sim.drive.switching = false;  // the average drive (with the drop): a faster run
  double lo = 0, hi = 0.4;
  while (hi - lo > 0.005) {
    const double mid = 0.5 * (lo + hi);
    const bool up = closed_loop_outcome(design, hw.plant_robot, sim,
                                        envelope_scenario(EnvelopeKind::kCgShift, mid), hw.options)
                        .stayed_up;
    (up ? lo : hi) = mid;
  }
  ASSERT_GT(lo, 0.02);
  const FeasibilityPlant p = feasibility_plant(hw.plant_robot, sim);
  const PhysicalLimit limit = find_physical_limit(p, EnvelopeKind::kCgShift, {}, 0.05);
  EXPECT_GE(limit.largest_feasible, lo);
  EXPECT_EQ(
      solve_feasibility(p, envelope_scenario(EnvelopeKind::kCgShift, lo), {0, 0, 0, 0}).status,
      FeasibilityStatus::kFeasible);
}

}  // namespace feasibility_test
}  // namespace boram

namespace boram {
namespace feasibility_test {

using testing::run_boram;
using testing::TempDir;
using testing::write_text;

// The bundled hardware under gains designed from its own true values: the
// loop falls after the 0.1 rad CG step, the oracle finds a bounded input
// that survives it, so the controller is what failed.
TEST(FeasibilityCli, TheBundledHardwareFallsForWantOfAController) {
  const std::string hw = source_path("datasets/boram-paper/sim-hardware.toml");
  const auto r = run_boram({"simulate", hw, "--plant", hw, "--feasibility", "--json"});
  ASSERT_EQ(r.exit_code, 1) << r.err;  // it fell
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j["stayed_up"].get<bool>());
  const nlohmann::json& f = j["feasibility"];
  EXPECT_EQ(f["status"], "feasible") << f["reason"];
  EXPECT_LE(f["max_defect"].get<double>(), f["tolerance"].get<double>());
  EXPECT_LE(f["max_abs_voltage_V"].get<double>(), f["max_forward_V"].get<double>() + 1e-9);
  EXPECT_NEAR(f["terminal_state"]["theta_rad"].get<double>(), -0.1, 0.01 + 1e-12);
  EXPECT_TRUE(f["start_from_loop"].get<bool>());
  EXPECT_TRUE(f["tracked"]["stayed_up"].get<bool>());  // a controller exists on the plant itself
  EXPECT_GT(f["physical_cg_limit_rad"]["largest_feasible"].get<double>(), 0.1);
  EXPECT_EQ(j["verdict"]["culprit"], "controller");
  EXPECT_EQ(j["verdict"]["true_design_stayed_up"], false);
  EXPECT_TRUE(j["verdict"]["truth_known"].get<bool>());
}

// The paper's robot stays up: the verdict says so.
TEST(FeasibilityCli, AStandingLoopSurvives) {
  const auto r =
      run_boram({"simulate", source_path("datasets/boram-paper/robot.toml"), "--feasibility"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("Verdict: survived"), std::string::npos) << r.out;
}

// A theta step too near the end leaves the oracle no horizon: one error line.
TEST(FeasibilityCli, RefusesAScenarioWithNoHorizon) {
  TempDir dir;
  write_text(dir.file("late.toml"), "format = \"boram-scenario/1\"\ntheta_step_time_s = 9.95\n");
  const auto r = run_boram({"simulate", source_path("datasets/boram-paper/robot.toml"),
                            "--scenario", dir.file("late.toml"), "--feasibility"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err.rfind("error: --feasibility: ", 0), 0u) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(r.out.find("feasible"), std::string::npos) << r.out;
}

// The report says the same: the verdict box and the section.
TEST(FeasibilityCli, TheReportNamesWhatFailed) {
  TempDir dir;
  const std::string paper = source_path("datasets/boram-paper/robot.toml");
  const std::string hw = source_path("datasets/boram-paper/sim-hardware.toml");
  auto r = run_boram({"report", hw, "--feasibility", "--plant", hw, "-o", dir.file("r")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string page = testing::read_text(dir.file("r") + "/report.html");
  EXPECT_NE(page.find("id=\"feasibility\""), std::string::npos);
  EXPECT_NE(page.find("Which failed (on the plant): controller"), std::string::npos);
  EXPECT_NE(page.find("parameters (--plant)"), std::string::npos);
  // --plant means nothing without --feasibility: a usage error.
  r = run_boram({"report", paper, "--plant", hw, "-o", dir.file("s")});
  EXPECT_EQ(r.exit_code, 2) << r.err;
}

}  // namespace feasibility_test
}  // namespace boram
