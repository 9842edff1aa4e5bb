// Section "motor-model": K, R and the drive identified on simulated hardware
// whose truth is known (core/plant.hpp, every PWM period stepped), by the
// paper's method (eq. 26 per curve, v = duty * supply_V, the reference curve)
// and by `boram fit motor` (core/motor_model_fit.hpp), with each model then
// judged on a held-out validation run. docs/benchmarks.md.
#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "bench.hpp"
#include "core/drive_model.hpp"
#include "core/drop_weight.hpp"
#include "core/drop_weight_synth.hpp"
#include "core/error.hpp"
#include "core/motor_model_fit.hpp"
#include "core/plant.hpp"
#include "core/torque_speed.hpp"
#include "core/validation.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"

namespace boram::bench {
namespace {

struct Config {
  std::string name;
  RobotParams robot;
  SimulationParams sim;
};

using Schedule = std::vector<std::pair<double, double>>;  // (duty, seconds)

MotorRun bench_run(const Config& c, const Schedule& schedule, double pwm_hz, std::uint64_t seed,
                   std::size_t wheel = 1) {
  Plant plant(c.robot, c.sim, Apparatus{}, seed);
  MotorRun run;
  run.source = c.name;
  run.pwm_hz = pwm_hz;
  run.supply_V = c.robot.supply_V;
  run.encoder_resolution_rad = 2 * kPi / c.sim.sensors.encoder_cpr;
  const double dt = 0.002;
  double t = 0;
  for (const auto& [duty, seconds] : schedule) {
    const long rows = std::lround(seconds / dt);
    for (long k = 0; k < rows; ++k) {
      SensorReading s = plant.sense();
      run.t_s.push_back(t);
      run.duty.push_back(duty);
      run.angle_rad.push_back(static_cast<double>(s.encoder_counts[wheel]) *
                              run.encoder_resolution_rad);
      DriveInput in = DriveInput::duties(duty, duty);
      in.pwm_hz = pwm_hz;
      plant.step(dt, in);
      t += dt;
    }
  }
  return run;
}

Schedule paper_schedule() {
  Schedule s = {{0, 1.0}};
  for (double d : {0.333, 0.556, 0.778, 1.0}) {
    s.push_back({d, 3.0});
    s.push_back({0, 4.0});
  }
  return s;
}

// Both directions, varied lengths, no full rests (experiments/validation.toml).
Schedule validation_schedule() {
  return {{0, 0.5},     {0.45, 1.6}, {-0.6, 0.9}, {0.8, 2.3},  {0.3, 0.7},
          {-0.35, 1.9}, {1.0, 1.1},  {-0.9, 2.7}, {0.55, 1.2}, {0, 1.0}};
}

WheelModel truth_model(const Config& c) {
  WheelModel w;
  w.motor = {c.robot.torque_constant_Nm_per_A, c.robot.resistance_ohm};
  w.drive.decay = c.sim.drive.slow_decay ? DecayMode::kSlow : DecayMode::kFast;
  w.drive.driver_drop_V = c.sim.drive.driver_drop_V;
  w.drive.diode_drop_V = c.sim.drive.diode_drop_V;
  w.drive.inductance_H = c.sim.drive.inductance_H;
  w.inertia_kgm2 = c.robot.motor_inertia_kgm2;
  w.friction_torque_Nm = c.robot.friction_torque_Nm;
  w.viscous_friction_Nm_s_per_rad = c.sim.drive.viscous_friction_Nm_s_per_rad;
  w.supply_V = c.robot.supply_V;
  return w;
}

double validation_fit(const WheelModel& w, const MotorRun& v) {
  WheelTrace p = simulate_run(w, v, false);
  std::vector<double> meas(v.angle_rad.size());
  for (std::size_t i = 0; i < meas.size(); ++i) meas[i] = v.angle_rad[i] - v.angle_rad.front();
  return compare_speeds(centred_speed(v.t_s, meas, 25), centred_speed(v.t_s, p.angle_rad, 25))
      .fit_percent;
}

double pct(double value, double truth) { return 100 * (value - truth) / truth; }

std::vector<Config> configs() {
  ParamSet p =
      ParamSet::load({std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/sim-hardware.toml"});
  Config bundled{"bundled (slow, 1.0 V)", robot_params(p), simulation_params(p)};
  bundled.sim.sensors.sample_jitter_s = 0;
  std::vector<Config> out = {bundled};
  Config strong = bundled;
  strong.name = "strong motor, slow, 1.4 V";
  strong.robot.torque_constant_Nm_per_A = 0.6;
  strong.robot.resistance_ohm = 60;
  strong.sim.drive.driver_drop_V = 1.4;
  strong.sim.drive.inductance_H = 0.005;
  out.push_back(strong);
  Config fast = bundled;
  fast.name = "high R, fast decay, 1.0 V";
  fast.robot.torque_constant_Nm_per_A = 1.2;
  fast.robot.resistance_ohm = 400;
  fast.sim.drive.slow_decay = false;
  fast.sim.drive.inductance_H = 0.02;
  out.push_back(fast);
  Config mosfet = bundled;
  mosfet.name = "small drop 0.2 V, viscous";
  mosfet.sim.drive.driver_drop_V = 0.2;
  mosfet.sim.drive.diode_drop_V = 0.5;
  mosfet.sim.drive.viscous_friction_Nm_s_per_rad = 2e-5;
  out.push_back(mosfet);
  return out;
}

// J, tau_f (and b) from a drop-weight run on each drive's plant: 0.059 kg on
// the 0.0293 m rim dropped 0.5 m, 128 counts at 500 Hz. Once with the motor
// leads unplugged, as docs/drop-weight.md asks above the clamp speed, once
// with them on the idle driver, whose clamp diodes brake the wheel above
// K w = supply + 2 diode drops.
void drop_weight_table(const std::vector<Config>& all) {
  fmt::print(
      "\nDrop-weight on the same plants (0.059 kg, 0.0293 m rim, 0.5 m drop, 128 CPR, 500 Hz):\n"
      "{:<28} {:<14} | {:>7} {:>8} {:>11} {:>16} {:>8}\n{:<28} {:<14} | {:>7} {:>8} {:>11} {:>16} "
      "{:>8}\n",
      "hardware", "motor leads", "J", "tau_f", "b", "friction", "braking", "", "", "[%]", "[%]",
      "[N m s/rad]", "chosen", "warned");
  for (const Config& c : all) {
    for (bool unplugged : {true, false}) {
      Apparatus a;
      a.kind = ApparatusKind::kDropWeight;
      a.load_mass_kg = 0.059;
      a.pulley_radius_m = 0.0293;
      a.drop_m = 0.5;
      a.wheel = 1;
      SimulationParams sim = c.sim;
      sim.sensors.encoder_cpr = 128;
      const DriveInput drive = unplugged ? DriveInput::disconnected() : DriveInput::coasting();
      const SyntheticEncoder enc = plant_drop_weight_encoder(c.robot, sim, a, drive, 1.0, 12, 500);
      std::string row;
      try {
        const DropWeightFit f =
            fit_drop_weight({enc.t_s, enc.counts, 128}, {a.load_mass_kg, a.pulley_radius_m, 9.81});
        row = fmt::format("{:>+7.2f} {:>+8.2f} {:>11.2g} {:>16} {:>8}",
                          pct(f.inertia_kgm2, c.robot.motor_inertia_kgm2),
                          pct(f.friction_torque_Nm, c.robot.friction_torque_Nm),
                          f.viscous_friction_Nm_s_per_rad, drop_weight_friction_name(f.friction),
                          f.braking.detected ? "yes" : "no");
      } catch (const Error& e) {
        row = std::string("refused: ") + e.what();
      }
      fmt::print("{:<28} {:<14} | {}\n", c.name, unplugged ? "unplugged" : "on the driver", row);
    }
  }
  fmt::print("(true b: 0 but on the viscous plant, {:.2g} N m s/rad)\n",
             all.back().sim.drive.viscous_friction_Nm_s_per_rad);
}

void run(const Options& options) {
  std::vector<Config> all = configs();
  if (options.quick) all.resize(1);
  fmt::print(
      "Simulated hardware (every PWM period stepped, 128 CPR, 500 Hz); J, tau_f and b given "
      "true.\nThe paper's run (4 steps of 3 s, braked rests) fitted; a held-out validation run "
      "(both directions, no rests) predicted open loop.\n\n");
  fmt::print(
      "{:<28} {:>6} | {:>8} {:>8} | {:>8} {:>8} {:>7} {:>7} {:>6} {:>7} | {:>7} {:>7} {:>7} "
      "| {:>6}\n",
      "hardware", "PWM", "paper K", "paper R", "K", "R", "tq/V", "K2/R", "dband", "corr", "fit pap",
      "fit bor", "floor", "time");
  fmt::print(
      "{:<28} {:>6} | {:>8} {:>8} | {:>8} {:>8} {:>7} {:>7} {:>6} {:>7} | {:>7} {:>7} {:>7} "
      "| {:>6}\n",
      "", "[Hz]", "[%]", "[%]", "[%]", "[%]", "[%]", "[%]", "[V]", "", "[%]", "[%]", "[%]", "[s]");
  for (const Config& c : all) {
    for (double hz : {31370.0, 3921.0}) {
      const WheelModel truth = truth_model(c);
      MotorRun fit_run = bench_run(c, paper_schedule(), hz, options.seed);
      MotorRun val_run = bench_run(c, validation_schedule(), hz, options.seed + 1);
      Mechanics mech;
      mech.inertia_kgm2 = truth.inertia_kgm2;
      mech.friction_torque_Nm = truth.friction_torque_Nm;
      std::string paper_K = "-", paper_R = "-", paper_fit = "-";
      try {
        TorqueSpeedRun ts;
        ts.source = c.name;
        ts.t_s = fit_run.t_s;
        ts.angle_rad = fit_run.angle_rad;
        ts.duty = fit_run.duty;
        ts.supply_V = fit_run.supply_V;
        ts.encoder_resolution_rad = fit_run.encoder_resolution_rad;
        ts.pwm_hz = hz;
        TorqueSpeedFit f = fit_torque_speed(ts, mech);
        const TorqueSpeedCurve& r = f.curves[reference_curve(f.curves)];
        paper_K = fmt::format("{:+.1f}", pct(r.K_Nm_per_A, truth.motor.K_Nm_per_A));
        paper_R = fmt::format("{:+.1f}", pct(r.R_ohm, truth.motor.R_ohm));
        WheelModel pm = truth;
        pm.drive = HBridge{};
        pm.drive.ideal = true;
        pm.motor = {r.K_Nm_per_A, r.R_ohm};
        paper_fit = fmt::format("{:.1f}", validation_fit(pm, val_run));
      } catch (const Error&) {
        paper_K = paper_R = "refused";
      }
      WheelMechanics wm{truth.inertia_kgm2, truth.friction_torque_Nm,
                        truth.viscous_friction_Nm_s_per_rad};
      const auto t0 = std::chrono::steady_clock::now();
      std::string row;
      try {
        MotorModelFit f = fit_motor_model({fit_run}, wm);
        const double secs =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const StructureFit& b = f.candidates[f.chosen];
        const Identifiability& id = f.identifiability;
        const double dead_true = hbridge_dead_band_duty(
            truth.motor, truth.drive, hz, truth.supply_V, truth.friction_torque_Nm, 1);
        const double dead_V = (f.dead_band_duty[0] - dead_true) * truth.supply_V;
        row = fmt::format(
            "{:>+8.1f} {:>+8.1f} {:>+7.2f} {:>+7.2f} {:>+6.3f} {:>7.3f} | {:>7} {:>7.1f} {:>7.1f} "
            "| "
            "{:>6.1f}",
            pct(b.model.motor.K_Nm_per_A, truth.motor.K_Nm_per_A),
            pct(b.model.motor.R_ohm, truth.motor.R_ohm),
            pct(id.torque_per_volt_Nm_per_V, stall_torque_per_volt_Nm_per_V(truth, hz)),
            pct(id.damping_Nm_s_per_rad,
                truth.motor.K_Nm_per_A * truth.motor.K_Nm_per_A / truth.motor.R_ohm),
            dead_V, id.K_R_correlation, paper_fit, validation_fit(b.model, val_run),
            validation_fit(truth, val_run), secs);
        row += "  " + to_string(b.structure);
      } catch (const Error& e) {
        row = std::string("fit refused: ") + e.what();
      }
      fmt::print("{:<28} {:>6.0f} | {:>8} {:>8} | {}\n", c.name, hz, paper_K, paper_R, row);
    }
  }
  fmt::print(
      "\nK, R: error of the reference curve (paper) and of the chosen drive model (boram); tq/V: "
      "stall torque per commanded volt; K2/R: damping; dband: dead band error x supply; corr: "
      "K-R correlation; fit: validation fit % of wheel speed (paper's K, R with v = duty x "
      "supply; boram's model; the true model: the floor of quantisation and averaging).\n");
}

// Two motors that differ (docs/drive-model.md, "Two wheels"): each
// configuration's right wheel gets K -10 %, R +9 % and 0.3 V more drop. The
// same run's two encoder columns are fitted as `fit motor --wheel both`
// does: the left over every structure, the right with the left's structure.
void two_wheel_table(const std::vector<Config>& all, std::uint64_t seed) {
  fmt::print(
      "\nTwo wheels: the right motor K -10 %, R +9 %, drop +0.3 V; the paper's run at 31370 Hz, "
      "both encoders.\n\n{:<28} | {:>8} {:>8} | {:>8} {:>8} | {:>9} {:>9} | {:>9} {:>9}\n",
      "hardware", "L tq/V", "L K2/R", "R tq/V", "R K2/R", "tq/V mis", "true", "K2/R mis", "true");
  fmt::print("{:<28} | {:>8} {:>8} | {:>8} {:>8} | {:>9} {:>9} | {:>9} {:>9}\n", "", "[%]", "[%]",
             "[%]", "[%]", "[%]", "[%]", "[%]", "[%]");
  const double hz = 31370;
  for (Config c : all) {
    c.sim.wheel[1].torque_constant_Nm_per_A = 0.9 * c.robot.torque_constant_Nm_per_A;
    c.sim.wheel[1].resistance_ohm = 1.09 * c.robot.resistance_ohm;
    c.sim.wheel[1].driver_drop_V = c.sim.drive.driver_drop_V + 0.3;
    std::array<WheelModel, 2> truth = {truth_model(c), truth_model(c)};
    truth[1].motor = {*c.sim.wheel[1].torque_constant_Nm_per_A, *c.sim.wheel[1].resistance_ohm};
    truth[1].drive.driver_drop_V = *c.sim.wheel[1].driver_drop_V;
    WheelMechanics wm{truth[0].inertia_kgm2, truth[0].friction_torque_Nm,
                      truth[0].viscous_friction_Nm_s_per_rad};
    std::array<double, 2> tpv{}, damping{}, tpv_true{}, damping_true{};
    try {
      std::optional<DriveStructure> chosen;
      for (std::size_t w = 0; w < 2; ++w) {
        MotorModelOptions o;
        if (chosen) o.structures = {*chosen};
        MotorModelFit f = fit_motor_model({bench_run(c, paper_schedule(), hz, seed, w)}, wm, o);
        chosen = f.candidates[f.chosen].structure;
        tpv[w] = f.identifiability.torque_per_volt_Nm_per_V;
        damping[w] = f.identifiability.damping_Nm_s_per_rad;
        tpv_true[w] = stall_torque_per_volt_Nm_per_V(truth[w], hz);
        damping_true[w] =
            truth[w].motor.K_Nm_per_A * truth[w].motor.K_Nm_per_A / truth[w].motor.R_ohm;
      }
    } catch (const Error& e) {
      fmt::print("{:<28} | fit refused: {}\n", c.name, e.what());
      continue;
    }
    fmt::print(
        "{:<28} | {:>+8.2f} {:>+8.2f} | {:>+8.2f} {:>+8.2f} | {:>+9.2f} {:>+9.2f} | {:>+9.2f} "
        "{:>+9.2f}\n",
        c.name, pct(tpv[0], tpv_true[0]), pct(damping[0], damping_true[0]),
        pct(tpv[1], tpv_true[1]), pct(damping[1], damping_true[1]), 100 * (tpv[1] / tpv[0] - 1),
        100 * (tpv_true[1] / tpv_true[0] - 1), 100 * (damping[1] / damping[0] - 1),
        100 * (damping_true[1] / damping_true[0] - 1));
  }
  fmt::print(
      "\nL, R: each wheel's torque per commanded volt (tq/V) and damping (K2/R) against its own "
      "truth; mis: the mismatch right / left - 1, measured and true.\n");
}

// Torque-speed steps in each direction (each duty forward, then backward,
// from rest, braked between): what a drop per direction needs.
Schedule two_way_schedule() {
  Schedule s = {{0, 1.0}};
  for (double d : {0.333, 0.556, 0.778, 1.0}) {
    for (double sign : {1.0, -1.0}) {
      s.push_back({sign * d, 2.0});
      s.push_back({0, 2.0});
    }
  }
  return s;
}

// Each direction's drop (docs/drive-model.md, "Each direction"): the
// section's plants with the forward pair of outputs dropping more or less
// than the backward, and the bundled one with equal drops, fitted on a run
// that turns both ways; the per-direction candidate against the chosen
// structure with equal drops.
void per_direction_table(std::vector<Config> all, std::uint64_t seed) {
  const double asymmetry[] = {0.4, -0.3, 0.3, 0.15};
  for (std::size_t i = 0; i < all.size(); ++i) {
    all[i].sim.drive.drop_asymmetry_V = asymmetry[i % 4];
    all[i].name += fmt::format(", {:+.2f} V", asymmetry[i % 4]);
  }
  Config same = all.front();
  same.sim.drive.drop_asymmetry_V = 0;
  same.name = "bundled, equal drops";
  all.push_back(same);
  const double hz = 31370;
  fmt::print(
      "\nEach direction's drop: a run of every duty forward and backward (2 s steps, 2 s braked "
      "rests) at 31370 Hz.\n\n{:<36} | {:>5} {:>8} | {:>7} {:>7} {:>7} {:>7} | {:>7} {:>7} "
      "| {:>6} {:>6} {:>6} | {:>6}\n",
      "hardware (forward - backward drop)", "per d", "dBIC", "tq/V f", "tq/V b", "dband f",
      "dband b", "eq tq b", "eq db b", "fit", "eq fit", "floor", "time");
  fmt::print(
      "{:<36} | {:>5} {:>8} | {:>7} {:>7} {:>7} {:>7} | {:>7} {:>7} | {:>6} {:>6} {:>6} | {:>6}\n",
      "", "", "", "[%]", "[%]", "[V]", "[V]", "[%]", "[V]", "[%]", "[%]", "[%]", "[s]");
  for (const Config& c : all) {
    const WheelModel truth = [&] {
      WheelModel w = truth_model(c);
      w.drive.drop_asymmetry_V = c.sim.drive.drop_asymmetry_V;
      return w;
    }();
    const MotorRun run = bench_run(c, two_way_schedule(), hz, seed);
    const MotorRun held = bench_run(c, validation_schedule(), hz, seed + 1);
    const WheelMechanics wm{truth.inertia_kgm2, truth.friction_torque_Nm,
                            truth.viscous_friction_Nm_s_per_rad};
    const auto t0 = std::chrono::steady_clock::now();
    try {
      const MotorModelFit f = fit_motor_model({run}, wm);
      const double secs =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const StructureFit& best = f.candidates[f.chosen];
      // The same structure with equal drops.
      const StructureFit* equal = nullptr;
      const StructureFit* split = nullptr;
      for (const StructureFit& k : f.candidates) {
        if (!k.converged || k.structure != best.structure) continue;
        (k.per_direction ? split : equal) = &k;
      }
      if (equal == nullptr || split == nullptr) {
        fmt::print("{:<36} | the per-direction candidate did not converge\n", c.name);
        continue;
      }
      auto dead_V = [&](const WheelModel& m, double sign) {
        return (hbridge_dead_band_duty(m.motor, m.drive, hz, m.supply_V, m.friction_torque_Nm,
                                       sign) -
                hbridge_dead_band_duty(truth.motor, truth.drive, hz, truth.supply_V,
                                       truth.friction_torque_Nm, sign)) *
               truth.supply_V;
      };
      const Identifiability& id = f.identifiability;
      fmt::print(
          "{:<36} | {:>5} {:>8.1f} | {:>+7.2f} {:>+7.2f} {:>+7.3f} {:>+7.3f} | {:>+7.2f} {:>+7.3f} "
          "| "
          "{:>6.1f} {:>6.1f} {:>6.1f} | {:>6.1f}\n",
          c.name, best.per_direction ? "yes" : "no", equal->bic - split->bic,
          pct(id.torque_per_volt_Nm_per_V, stall_torque_per_volt_Nm_per_V(truth, hz, 1)),
          pct(id.torque_per_volt_backward_Nm_per_V, stall_torque_per_volt_Nm_per_V(truth, hz, -1)),
          dead_V(best.model, 1), dead_V(best.model, -1),
          pct(stall_torque_per_volt_Nm_per_V(equal->model, hz, -1),
              stall_torque_per_volt_Nm_per_V(truth, hz, -1)),
          dead_V(equal->model, -1), validation_fit(best.model, held),
          validation_fit(equal->model, held), validation_fit(truth, held), secs);
    } catch (const Error& e) {
      fmt::print("{:<36} | fit refused: {}\n", c.name, e.what());
    }
  }
  fmt::print(
      "\nper d: the BIC chose the drop per direction; dBIC: the equal-drop fit's BIC minus the "
      "per-direction one's (> 0 favours per direction); tq/V, dband: the chosen model's stall "
      "torque per volt and dead band, forward and backward, against the truth; eq: the same "
      "structure with equal drops, backward; fit: validation fit % of wheel speed on a held-out "
      "run (both directions), chosen and equal-drop models, and the true model's (the floor of "
      "quantisation and averaging).\n");
}

SectionRegistration per_direction_registration(
    "per-direction",
    "each direction's drive (the forward and backward pairs of outputs dropping differently) "
    "from a run that turns both ways, on the motor-model section's plants",
    [](const Options& options) {
      std::vector<Config> all = configs();
      if (options.quick) all.resize(1);
      per_direction_table(all, options.seed);
    });

SectionRegistration two_wheel_registration(
    "two-wheels",
    "each wheel's own motor and drive from one run's two encoders, and their mismatch, on the "
    "motor-model section's plants with a weaker right motor",
    [](const Options& options) {
      std::vector<Config> all = configs();
      if (options.quick) all.resize(1);
      two_wheel_table(all, options.seed);
    });

SectionRegistration registration("motor-model",
                                 "K, R and the drive on simulated hardware: the paper's method "
                                 "against boram fit motor, with held-out validation",
                                 run);
SectionRegistration drop_weight_registration(
    "drive-drop-weight",
    "J, tau_f and b from drop-weight runs on the motor-model section's plants, leads unplugged "
    "and on the driver",
    [](const Options& options) {
      std::vector<Config> all = configs();
      if (options.quick) all.resize(1);
      drop_weight_table(all);
    });

}  // namespace
}  // namespace boram::bench
