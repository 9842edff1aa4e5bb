// The gear's efficiency from a lift (core/gear_efficiency.hpp, `boram fit
// gear`, docs/drop-weight.md "Lifting the weight: the gear's efficiency"):
// the closed form put back into its equations, the values run forward from a
// given eta and fit motor's intervals without one, the steady-speed windows, the
// whole bench identification on the simulated hardware at eta = 0.85, 0.7
// and 1 against the plant's truth, and the refusals.
#include "core/gear_efficiency.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_runner.hpp"
#include "core/constants.hpp"
#include "core/drive_model.hpp"
#include "core/error.hpp"
#include "formats/experiment.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"

namespace boram {
namespace gear_efficiency_test {

using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

// A plant's truth and the bench quantities it gives (the derivation of
// core/gear_efficiency.hpp, from the plant's equations).
struct Truth {
  double J_w = 2.48e-5, J_r = 5.05e-4, eta = 0.85, K = 0.9454, R = 229.2, tau_f = 0.0019;
  double m = 0.059, r_p = 0.0293, g = 9.81, w0 = 20;
};

GearInputs bench_inputs(const Truth& t) {
  const double D = t.K * t.K / t.R, e = t.eta;
  const double Jp = t.J_w + t.J_r / e, Jd = t.J_w + e * t.J_r;
  const double rho = (t.J_r + t.J_w / e) / (t.J_r + e * t.J_w), dilation = 1 + 0.5 * (rho - 1);
  GearInputs in;
  in.load_mass_kg = t.m;
  in.pulley_radius_m = t.r_p;
  in.gravity_m_s2 = t.g;
  in.unloaded_speed_rad_s = t.w0;
  // Steady lift: eta Q_r(w_lift) = m g r_p with Q_r(w) = (K^2/R) (w_0 - w).
  in.lift_speed_rad_s = t.w0 - t.m * t.g * t.r_p / (e * D);
  in.unloaded_speed_rad_s_stddev = in.lift_speed_rad_s_stddev = 0.01;
  in.equivalent_inertia_kgm2 = Jp;
  in.equivalent_inertia_kgm2_stddev = 1e-3 * Jp;
  in.equivalent_friction_Nm = t.tau_f / e;
  in.equivalent_friction_Nm_stddev = 1e-3 * t.tau_f;
  in.wheel_inertia_kgm2 = t.J_w;
  in.apparent_damping_Nm_s_per_rad = D * e * Jp / Jd * dilation;
  in.apparent_damping_Nm_s_per_rad_stddev = 0.005 * D;
  in.apparent_torque_per_volt_Nm_per_V = t.K / t.R * e * Jp / Jd * dilation;
  in.apparent_torque_per_volt_Nm_per_V_stddev = 0.005 * t.K / t.R;
  in.K_Nm_per_A = t.K;
  in.K_Nm_per_A_stddev = 0.003 * t.K;
  return in;
}

// The solution put back: every value the truth's, both equations balanced.
TEST(GearEfficiency, TheClosedFormSolvesItsEquations) {
  for (double eta : {0.5, 0.7, 0.85, 0.95, 1.0}) {
    Truth t;
    t.eta = eta;
    const GearFit f = solve_gear(bench_inputs(t));
    const double D = t.K * t.K / t.R;
    EXPECT_NEAR(f.eta, eta, 1e-9) << eta;
    EXPECT_FALSE(f.eta_clipped) << eta;
    EXPECT_NEAR(f.forward_damping.value / (eta * D), 1, 1e-9);
    EXPECT_NEAR(f.rotor_inertia_kgm2.value / t.J_r, 1, 1e-9);
    EXPECT_NEAR(f.inertia_kgm2.value / (t.J_w + t.J_r), 1, 1e-9);
    EXPECT_NEAR(f.friction_torque_Nm.value / t.tau_f, 1, 1e-9);
    EXPECT_NEAR(f.damping_Nm_s_per_rad.value / D, 1, 1e-9);
    EXPECT_NEAR(f.resistance_ohm.value / t.R, 1, 1e-9);
    EXPECT_NEAR(f.torque_per_volt_Nm_per_V.value / (t.K / t.R), 1, 1e-9);
    EXPECT_NEAR(f.forward_inertia_kgm2.value / (t.J_w + eta * t.J_r), 1, 1e-9);
    EXPECT_NEAR(f.forward_friction_torque_Nm.value / (eta * t.tau_f), 1, 1e-9);
    EXPECT_NEAR(f.forward_torque_per_volt_Nm_per_V.value / (eta * t.K / t.R), 1, 1e-9);
    EXPECT_NEAR(f.damping_residual, 0, 1e-12);
    EXPECT_NEAR(f.lift_residual, 0, 1e-12);
    // Back into the plant's steady lift: eta (K^2/R) (w_0 - w_lift) = m g r_p.
    const GearInputs in = bench_inputs(t);
    EXPECT_NEAR(
        f.eta * f.damping_Nm_s_per_rad.value * (in.unloaded_speed_rad_s - in.lift_speed_rad_s),
        t.m * t.g * t.r_p, 1e-12);
    // The error bars: eta's from each input, all positive and small.
    EXPECT_GT(f.eta_raw.stddev, 0);
    EXPECT_LT(f.eta_raw.stddev, 0.02);
    EXPECT_GT(f.inertia_kgm2.stddev, 0);
  }
}

// Measured faster than lossless (noise): eta reported as 1, with the interval.
TEST(GearEfficiency, AboveOneWithinItsErrorIsReportedAsOne) {
  Truth t;
  t.eta = 1;
  GearInputs in = bench_inputs(t);
  in.apparent_damping_Nm_s_per_rad *= 0.99;  // eta about 1.005
  const GearFit f = solve_gear(in);
  EXPECT_GT(f.eta_raw.value, 1);
  EXPECT_EQ(f.eta, 1);
  EXPECT_TRUE(f.eta_clipped);
  EXPECT_EQ(f.eta_interval[1], 1);
  EXPECT_LT(f.eta_interval[0], 1);
  EXPECT_NEAR(f.inertia_kgm2.value, in.equivalent_inertia_kgm2, 1e-15);  // J = J' at eta = 1
  // Far above 1: the inputs are not of one motor.
  in.apparent_damping_Nm_s_per_rad *= 0.8;
  EXPECT_THROW(solve_gear(in), Error);
  // The lift not slower than the unloaded wheel, and a lift that fell.
  in = bench_inputs(t);
  in.lift_speed_rad_s = in.unloaded_speed_rad_s;
  EXPECT_THROW(solve_gear(in), Error);
  in.lift_speed_rad_s = -1;
  EXPECT_THROW(solve_gear(in), Error);
}

// Run forward from the true efficiency, the bench's lossless values become
// the truth; at eta = 1 they stay the bench's.
TEST(GearEfficiency, ValuesAtTheTrueEfficiencyAreTheTruth) {
  for (double eta : {0.55, 0.7, 0.85, 1.0}) {
    Truth t;
    t.eta = eta;
    const GearInputs in = bench_inputs(t);
    const GearValues v = gear_values_at(in, eta);
    const double D = t.K * t.K / t.R;
    EXPECT_NEAR(v.inertia_kgm2 / (t.J_w + t.J_r), 1, 1e-12) << eta;
    EXPECT_NEAR(v.rotor_inertia_kgm2 / t.J_r, 1, 1e-12) << eta;
    EXPECT_NEAR(v.friction_torque_Nm / t.tau_f, 1, 1e-12) << eta;
    EXPECT_NEAR(v.damping_Nm_s_per_rad / D, 1, 1e-12) << eta;
    EXPECT_NEAR(v.resistance_ohm / t.R, 1, 1e-12) << eta;
    EXPECT_NEAR(v.torque_per_volt_Nm_per_V / (t.K / t.R), 1, 1e-12) << eta;
    EXPECT_NEAR(v.forward_damping_Nm_s_per_rad / (eta * D), 1, 1e-12) << eta;
    EXPECT_NEAR(v.forward_torque_per_volt_Nm_per_V / (eta * t.K / t.R), 1, 1e-12) << eta;
    const GearValues lossless = gear_values_at(in, 1.0);
    EXPECT_NEAR(lossless.inertia_kgm2 / in.equivalent_inertia_kgm2, 1, 1e-12);
    EXPECT_NEAR(lossless.friction_torque_Nm / in.equivalent_friction_Nm, 1, 1e-12);
    EXPECT_NEAR(lossless.damping_Nm_s_per_rad / in.apparent_damping_Nm_s_per_rad, 1, 1e-12);
    EXPECT_NEAR(lossless.torque_per_volt_Nm_per_V / in.apparent_torque_per_volt_Nm_per_V, 1, 1e-12);
  }
  Truth t;
  EXPECT_THROW(gear_values_at(bench_inputs(t), 0), Error);
  EXPECT_THROW(gear_values_at(bench_inputs(t), 1.01), Error);
}

// Without a lift: the interval over [eta_min, 1] holds every true value
// when the true eta is in that range, and misses them when it is not.
TEST(GearEfficiency, TheIntervalHoldsTheTruthWhenEtaIsInItsRange) {
  for (double eta : {0.4, 0.55, 0.85, 1.0}) {
    Truth t;
    t.eta = eta;
    const GearValueRange r = gear_value_range(bench_inputs(t), 0.5);
    EXPECT_EQ(r.eta_min, 0.5);
    auto in = [](double x, double lo, double hi) {
      return x >= lo * (1 - 1e-12) && x <= hi * (1 + 1e-12);
    };
    const double D = t.K * t.K / t.R;
    const bool J = in(t.J_w + t.J_r, r.low.inertia_kgm2, r.high.inertia_kgm2);
    const bool tau_f = in(t.tau_f, r.low.friction_torque_Nm, r.high.friction_torque_Nm);
    const bool R = in(t.R, r.low.resistance_ohm, r.high.resistance_ohm);
    const bool damping = in(D, r.low.damping_Nm_s_per_rad, r.high.damping_Nm_s_per_rad);
    const bool tpv = in(t.K / t.R, r.low.torque_per_volt_Nm_per_V, r.high.torque_per_volt_Nm_per_V);
    const bool inside = eta >= 0.5;
    EXPECT_EQ(J, inside) << eta;
    EXPECT_EQ(tau_f, inside) << eta;
    EXPECT_EQ(R, inside) << eta;
    EXPECT_EQ(damping, inside) << eta;
    EXPECT_EQ(tpv, inside) << eta;
    // The lossless values are one end of each interval.
    EXPECT_NEAR(r.high.inertia_kgm2, bench_inputs(t).equivalent_inertia_kgm2, 1e-15);
  }
  Truth t;
  EXPECT_THROW(gear_value_range(bench_inputs(t), 0), Error);
  EXPECT_THROW(gear_value_range(bench_inputs(t), 1.5), Error);
}

// An efficiency is in (0, 1]: the parameter files refuse another, naming
// the file, its line and the key.
TEST(GearEfficiency, TheFilesRefuseAnEfficiencyOutsideZeroToOne) {
  for (const char* key : {"gear_efficiency", "gear_efficiency_min"}) {
    for (const char* value : {"1.2", "0"}) {
      try {
        ParamSet::parse(fmt::format("format = \"boram-params/1\"\n[motor]\n{} = {}\n", key, value),
                        "eta.toml");
        ADD_FAILURE() << key << " = " << value << " was accepted";
      } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find(fmt::format("eta.toml:3: key 'motor.{}'", key)),
                  std::string::npos)
            << e.what();
        EXPECT_NE(std::string(e.what()).find("must be in (0, 1]"), std::string::npos) << e.what();
      }
    }
    EXPECT_NO_THROW(ParamSet::parse(
        fmt::format("format = \"boram-params/1\"\n[motor]\n{} = 1\n", key), "eta.toml"));
  }
}

// A quantised ramp is steady, with its speed within its sigma; the start of
// an exponential spin-up is not.
TEST(GearEfficiency, SteadySpeedSeesARampAndRefusesASpinUp) {
  const double q = 2 * kPi / 128, w = 2.86;
  std::vector<double> t, ramp, spin;
  for (int i = 0; i <= 1500; ++i) {
    const double s = i * 0.002;
    t.push_back(s);
    ramp.push_back(q * std::floor((0.37 * q + w * s) / q));
    spin.push_back(q * std::floor(w * (s - 0.5 * (1 - std::exp(-s / 0.5))) / q));
  }
  const SteadySpeed a = steady_speed(t, ramp, 0, 3.0, q);
  EXPECT_TRUE(a.steady);
  EXPECT_NEAR(a.speed_rad_s, w, 2 * a.speed_rad_s_stddev);
  EXPECT_LT(a.speed_rad_s_stddev, 0.02);
  EXPECT_LT(a.rmse_counts, 0.5);
  const SteadySpeed b = steady_speed(t, spin, 0, 1.0, q);
  EXPECT_FALSE(b.steady);
}

struct Measured {
  double eta, eta_sd, J, tau_f, damping, R, tpv;
  nlohmann::json motor_gear;  // fit motor's "gear", before the lift
};

// The bench identification on the simulated hardware (the documented
// steps: fit drop-weight, fit back-emf, fit motor, then fit gear over the
// lift), with simulation.gear_efficiency = eta.
Measured identify(double eta, const TempDir& dir) {
  const std::string plant = dir.file("plant.toml"), id = dir.file("identified.toml");
  // [simulation] is the file's last table.
  write_text(plant, read_text(source_path("datasets/boram-paper/sim-hardware.toml")) +
                        "gear_efficiency = " + std::to_string(eta) + "\n");
  const std::string robot = source_path("datasets/boram-paper/robot.toml");
  for (const char* e : {"drop-weight", "drop-weight-emf", "torque-speed-31370", "lift"}) {
    const auto s = run_boram({"synth", source_path(std::string("experiments/") + e + ".toml"),
                              "--plant", robot, plant, "-o", dir.file(std::string(e) + ".csv")});
    EXPECT_EQ(s.exit_code, 0) << s.err;
  }
  auto ok = [](const testing::RunResult& r) {
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return r;
  };
  ok(run_boram({"fit", "drop-weight", dir.file("drop-weight.csv"), "--write-params", id}));
  ok(run_boram({"fit", "back-emf", dir.file("drop-weight-emf.csv"), "--divider-gain-stddev",
                "0.00045", "--write-params", id}));
  // Before the lift, fit motor says that the gear's efficiency is not
  // measured, and gives each value's interval over eta in [0.5, 1].
  const auto motor = ok(run_boram({"fit", "motor", dir.file("torque-speed-31370.csv"), "--params",
                                   robot, id, "--json", "--write-params", id}));
  const nlohmann::json gear = nlohmann::json::parse(motor.out)["gear"];
  EXPECT_TRUE(gear["efficiency"].is_null()) << gear.dump();
  EXPECT_EQ(gear["efficiency_interval"], nlohmann::json::array({0.5, 1.0}));
  const auto r =
      ok(run_boram({"fit", "gear", dir.file("lift.csv"), dir.file("torque-speed-31370.csv"),
                    "--params", robot, id, "--json", "--write-params", id}));
  const nlohmann::json j = nlohmann::json::parse(r.out);
  // What --write-params wrote reads back as a parameter file, with the keys.
  const ParamSet written = ParamSet::load({id});
  EXPECT_EQ(written.number("motor.gear_efficiency"), j["gear_efficiency"].get<double>());
  EXPECT_TRUE(written.has("gear.inertia_kgm2"));
  EXPECT_TRUE(written.warnings().empty());
  Measured m{j["gear_efficiency"].get<double>(),
             j["gear_efficiency_stddev"].get<double>(),
             j["inertia_kgm2"]["value"].get<double>(),
             j["friction_torque_Nm"]["value"].get<double>(),
             j["damping_Nm_s_per_rad"]["value"].get<double>(),
             j["resistance_ohm"]["value"].get<double>(),
             j["torque_per_volt_Nm_per_V"]["value"].get<double>(),
             gear};
  return m;
}

void check_against_truth(double eta) {
  const auto start = std::chrono::steady_clock::now();
  TempDir dir;
  const Measured m = identify(eta, dir);
  const ParamSet p = ParamSet::load({source_path("datasets/boram-paper/robot.toml"),
                                     source_path("datasets/boram-paper/sim-hardware.toml")});
  const RobotParams robot = robot_params(p);
  const SimulationParams sim = simulation_params(p);
  WheelModel truth;
  truth.motor = {robot.torque_constant_Nm_per_A, robot.resistance_ohm};
  truth.drive.decay = sim.drive.slow_decay ? DecayMode::kSlow : DecayMode::kFast;
  truth.drive.driver_drop_V = sim.drive.driver_drop_V;
  truth.drive.diode_drop_V = sim.drive.diode_drop_V;
  truth.drive.inductance_H = sim.drive.inductance_H;
  truth.supply_V = robot.supply_V;
  const double J = robot.motor_inertia_kgm2, tau_f = robot.friction_torque_Nm;
  const double K = robot.torque_constant_Nm_per_A, R = robot.resistance_ohm;
  const double tpv = stall_torque_per_volt_Nm_per_V(truth, 31370);
  const double err[] = {m.J / J - 1, m.tau_f / tau_f - 1, m.damping / (K * K / R) - 1, m.R / R - 1,
                        m.tpv / tpv - 1};
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf(
      "eta %.2f: fitted %.4f +- %.4f (%+.2f sigma); J %+.2f %%, tau_f %+.2f %%, K^2/R %+.2f %%, "
      "R %+.2f %%, torque per volt %+.2f %% (%.1f s)\n",
      eta, m.eta, m.eta_sd, (m.eta - eta) / m.eta_sd, 100 * err[0], 100 * err[1], 100 * err[2],
      100 * err[3], 100 * err[4], seconds);
  // fit motor's intervals (central values) hold each truth, within the
  // 2 % this test allows the corrected values.
  const nlohmann::json& g = m.motor_gear;
  const std::pair<const char*, double> truths[] = {{"inertia_kgm2_interval", J},
                                                   {"friction_torque_Nm_interval", tau_f},
                                                   {"resistance_ohm_interval", R},
                                                   {"damping_Nm_s_per_rad_interval", K * K / R},
                                                   {"torque_per_volt_Nm_per_V_interval", tpv}};
  for (const auto& [key, value] : truths) {
    EXPECT_GE(value, 0.98 * g[key][0].get<double>()) << key << " " << g.dump();
    EXPECT_LE(value, 1.02 * g[key][1].get<double>()) << key << " " << g.dump();
  }
  if (eta == 0.7) {
    // With fit gear's efficiency in the files, fit motor reads its values
    // for it (one case: it is one more motor fit).
    const auto again = run_boram({"fit", "motor", dir.file("torque-speed-31370.csv"), "--params",
                                  source_path("datasets/boram-paper/robot.toml"),
                                  dir.file("identified.toml"), "--json"});
    ASSERT_EQ(again.exit_code, 0) << again.err;
    const nlohmann::json at = nlohmann::json::parse(again.out)["gear"];
    EXPECT_EQ(at["efficiency"].get<double>(), m.eta) << at.dump();
    EXPECT_NEAR(at["resistance_ohm"].get<double>() / R, 1, 0.02) << at.dump();
    EXPECT_NEAR(at["inertia_kgm2"].get<double>() / J, 1, 0.02) << at.dump();
    EXPECT_NEAR(at["torque_per_volt_Nm_per_V"].get<double>() / tpv, 1, 0.02) << at.dump();
  }
  EXPECT_LE(m.eta, 1);
  EXPECT_NEAR(m.eta, eta, 2 * m.eta_sd);
  EXPECT_LT(m.eta_sd, 0.01);
  for (double e : err) EXPECT_LT(std::abs(e), 0.02);
}

TEST(GearEfficiencyOnThePlant, RecoversEta085) { check_against_truth(0.85); }
TEST(GearEfficiencyOnThePlant, RecoversEta07) { check_against_truth(0.7); }
TEST(GearEfficiencyOnThePlant, RecoversALosslessGear) { check_against_truth(1.0); }

// One `error:` line naming the file and the metadata or the step, exit 1,
// nothing written: a lift log without its load, a weight too heavy to lift
// (it falls), a step too short to settle, and no unloaded step at the duty.
TEST(GearEfficiencyOnThePlant, RefusesWhatItCannotUse) {
  TempDir dir;
  const std::string robot = source_path("datasets/boram-paper/robot.toml");
  const std::string hardware = source_path("datasets/boram-paper/sim-hardware.toml");
  const std::string lift_toml = read_text(source_path("experiments/lift.toml"));
  auto synth = [&](const std::string& text, const std::string& name) {
    write_text(dir.file(name + ".toml"), text);
    const auto s = run_boram(
        {"synth", dir.file(name + ".toml"), "--plant", robot, hardware, "-o", dir.file(name)});
    EXPECT_EQ(s.exit_code, 0) << s.err;
    return dir.file(name);
  };
  auto replace = [](std::string s, const std::string& from, const std::string& to) {
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  const std::string lift = synth(lift_toml, "lift.csv");
  const std::string unloaded =
      synth(read_text(source_path("experiments/torque-speed-31370.toml")), "ts.csv");
  // Identified values as a file of them (the refusals come before they matter).
  const std::string id = dir.file("id.toml");
  write_text(id,
             "format = \"boram-params/1\"\n[motor]\ninertia_kgm2 = 0.00053\nfriction_torque_Nm = "
             "0.0019\nmeasured_torque_constant_Nm_per_A = 0.9454\n[drive_model]\n"
             "damping_Nm_s_per_rad = 0.0039\ntorque_per_volt_Nm_per_V = 0.0042\n");
  const std::string out = dir.file("out.toml");
  auto refused = [&](const std::vector<std::string>& args, const std::string& needle) {
    std::vector<std::string> all = {"fit", "gear"};
    all.insert(all.end(), args.begin(), args.end());
    for (const std::string& a :
         {std::string("--params"), robot, id, std::string("--write-params"), out}) {
      all.push_back(a);
    }
    const auto r = run_boram(all);
    EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
    EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(out));
  };
  // Accepted as it is (the values are the lossless truth's: eta about 1).
  {
    const auto r = run_boram({"fit", "gear", lift, unloaded, "--params", robot, id, "--json"});
    EXPECT_EQ(r.exit_code, 0) << r.err;
  }
  // The load's metadata taken out.
  std::string text = read_text(lift);
  write_text(dir.file("no-mass.csv"), replace(text, "# load_mass_kg = 0.059\n", ""));
  refused({dir.file("no-mass.csv"), unloaded}, "no-mass.csv: missing metadata 'load_mass_kg'");
  write_text(dir.file("no-wheel.csv"), replace(text, "# load_wheel = right\n", ""));
  refused({dir.file("no-wheel.csv"), unloaded}, "missing metadata 'load_wheel'");
  // A weight the motor cannot hold: it falls, turning the wheel backwards.
  const std::string heavy =
      synth(replace(lift_toml, "load_mass_kg = 0.059", "load_mass_kg = 0.2"), "heavy.csv");
  refused({heavy, unloaded}, "never reached a steady speed");
  refused({heavy, unloaded}, "the weight was not lifted");
  // A step too short to settle.
  const std::string brief = synth(replace(replace(lift_toml, "step_s = 3.0", "step_s = 0.3"),
                                          "duration_s = 3.0", "duration_s = 0.3"),
                                  "brief.csv");
  refused({brief, unloaded},
          "brief.csv (right wheel): the lift at duty 1 never reached a steady speed");
  // The reference run without a step at the lift's duty.
  refused({lift, lift}, "no unloaded torque-speed step at duty 1 on the right wheel");
  // fit motor has no hanging weight: it refuses the lifting wheel.
  {
    const auto r = run_boram({"fit", "motor", lift, "--wheel", "right", "--params", robot, id});
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_NE(r.err.find("lift.csv:12: load_wheel = right: the right wheel lifts a weight"),
              std::string::npos)
        << r.err;
  }
  // The report leaves the lift out of its motor fits and says where it goes.
  {
    const auto r = run_boram({"report", robot, lift, "-o", dir.file("report"), "--json"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const std::string missing = nlohmann::json::parse(r.out)["missing"].dump();
    EXPECT_NE(missing.find("lift.csv (lift log): a lift, which the motor fits leave out"),
              std::string::npos)
        << missing;
    EXPECT_NE(missing.find("Motor and drive: no torque-speed log among the inputs."),
              std::string::npos)
        << missing;
  }
  // The experiment file: the load's two keys together.
  EXPECT_THROW(parse_experiment(replace(lift_toml, "pulley_radius_m = 0.0293\n", ""), "l.toml"),
               Error);
}

}  // namespace gear_efficiency_test
}  // namespace boram
