// Section "coverage": do the error bars cover the error? The documented
// identification (docs/usage.md; scripts/run-paper.sh steps 1, 2 and 5) on
// simulated hardware whose truth is known, over many seeds of each drive
// configuration: fit drop-weight (J, tau_f), fit back-emf (K, with the
// divider gain's tolerance), then fit motor over the paper's torque-speed run
// with that J, tau_f and K. For each quantity, the fraction of seeds whose
// error lies within 2 of its reported standard deviations (95 % for a
// Gaussian error and a right sigma), the mean error and its spread.
// docs/benchmarks.md, "Error bars that cover the error".
#include <fmt/format.h>

#include <array>
#include <cmath>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "bench.hpp"
#include "core/back_emf.hpp"
#include "core/drive_model.hpp"
#include "core/drop_weight.hpp"
#include "core/error.hpp"
#include "core/gear_efficiency.hpp"
#include "core/motor_model_fit.hpp"
#include "core/plant.hpp"
#include "core/robot.hpp"
#include "core/synth.hpp"
#include "formats/experiment.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "workflow/parallel.hpp"

namespace boram::bench {
namespace {

// The divider of docs/drop-weight.md (910k / 91k) and the tolerance the main
// job states for it (scripts/run-paper.sh step 2).
constexpr double kDividerGain = 91.0 / 1001.0;
constexpr double kDividerGainStddev = 0.00045;

struct Config {
  std::string name;
  RobotParams robot;
  SimulationParams sim;
  double pwm_hz = 31370;
  // Also the lift (experiments/lift.toml) and fit gear: J, tau_f, R, K^2/R
  // and the torque per volt are then fit gear's corrected values, and eta
  // is a seventh quantity (docs/drop-weight.md, "Lifting the weight").
  bool lift = false;
};

std::string source(const std::string& rel) { return std::string(BORAM_SOURCE_DIR) + "/" + rel; }

std::vector<Config> configs() {
  const ParamSet p = ParamSet::load({source("datasets/boram-paper/robot.toml"),
                                     source("datasets/boram-paper/sim-hardware.toml")});
  Config bundled{"bundled: slow decay, 1.0 V, 128 CPR", robot_params(p), simulation_params(p)};
  bundled.sim.sensors.sample_jitter_s = 0;
  std::vector<Config> out = {bundled};
  Config low = bundled;
  low.name = "bundled at 3.92 kHz";
  low.pwm_hz = 3921;
  out.push_back(low);
  Config fast = bundled;
  // Fast decay: what the paper's enable-pin PWM does by the L293D's
  // function table (docs/drive-model.md).
  fast.name = "bundled with fast decay";
  fast.sim.drive.slow_decay = false;
  out.push_back(fast);
  Config fine = bundled;
  fine.name = "bundled, 360 CPR";
  fine.sim.sensors.encoder_cpr = 360;
  out.push_back(fine);
  Config brake = bundled;
  brake.name = "L293D brake (sink + diode)";
  brake.sim.drive.sink_diode_brake = true;
  out.push_back(brake);
  Config tb = bundled;
  tb.name = "TB6612FNG (short brake, 0.5 ohm)";
  tb.sim.drive.chip = BridgeChip::kTb6612;
  tb.sim.drive.slow_decay = true;
  tb.sim.drive.on_resistance_ohm = 0.5;
  tb.sim.drive.driver_drop_V = 0;
  out.push_back(tb);
  // What real parts add (docs/simulation.md, "Supply, driver and gear
  // losses"), one at a time on the bundled hardware.
  Config battery = bundled;
  battery.name = "battery 1.7 ohm";
  battery.sim.drive.battery_resistance_ohm = 1.7;
  out.push_back(battery);
  Config driver = bundled;
  driver.name = "driver drop + 2.7 ohm x i";
  driver.sim.drive.driver_drop_ohm = 2.7;
  out.push_back(driver);
  Config breakaway = bundled;
  breakaway.name = "breakaway 1.5 tau_f";
  breakaway.sim.drive.breakaway_friction_ratio = 1.5;
  breakaway.sim.drive.stribeck_speed_rad_s = 0.05;
  out.push_back(breakaway);
  Config gear = bundled;
  gear.name = "gear efficiency 0.85";
  gear.sim.gear_efficiency = 0.85;
  out.push_back(gear);
  Config gear_lift = gear;
  gear_lift.name = "gear efficiency 0.85 + lift, fit gear";
  gear_lift.lift = true;
  out.push_back(gear_lift);
  Config gear_lift_07 = gear_lift;
  gear_lift_07.name = "gear efficiency 0.7 + lift, fit gear";
  gear_lift_07.sim.gear_efficiency = 0.7;
  out.push_back(gear_lift_07);
  Config lossless_lift = bundled;
  lossless_lift.name = "bundled (lossless) + lift, fit gear";
  lossless_lift.lift = true;
  out.push_back(lossless_lift);
  return out;
}

// The true wheel model of a configuration, as boram fit motor describes it.
WheelModel truth_of(const Config& c) {
  WheelModel w;
  w.motor = {c.robot.torque_constant_Nm_per_A, c.robot.resistance_ohm};
  const DriveModel& d = c.sim.drive;
  if (d.chip == BridgeChip::kTb6612) {
    w.drive.decay = DecayMode::kShortBrake;
    w.drive.on_resistance_ohm = d.on_resistance_ohm;
  } else {
    w.drive.decay = d.slow_decay ? DecayMode::kSlow : DecayMode::kFast;
    w.drive.driver_drop_V = d.driver_drop_V;
    w.drive.diode_drop_V = d.diode_drop_V;
    w.drive.inductance_H = d.inductance_H;
    if (d.sink_diode_brake) w.drive.brake_drop_V = d.diode_drop_V + d.driver_drop_V / 2;
  }
  w.inertia_kgm2 = c.robot.motor_inertia_kgm2;
  w.friction_torque_Nm = c.robot.friction_torque_Nm;
  w.supply_V = c.robot.supply_V;
  return w;
}

enum Quantity { kJ, kTauF, kK, kR, kDamping, kTorquePerVolt, kEta, kQuantities };
constexpr const char* kNames[kQuantities] = {"J", "tau_f", "K", "R", "K^2/R", "tq/V", "eta"};

// One seed's estimates and standard deviations, relative to the truth.
struct Outcome {
  bool ok = false;
  std::string failure;
  std::array<double, kQuantities> error{}, sigma{};  // (estimate - truth) / truth, sigma / truth
  // Without a lift: whether the truth lies in fit motor's interval over eta
  // in [kDefaultGearEfficiencyMin, 1], widened by 2 sigma at each end.
  std::array<bool, kQuantities> in_range{};
};

Outcome one_seed(const Config& c, std::uint64_t seed) {
  Outcome o;
  const WheelModel truth = truth_of(c);
  std::array<double, kQuantities> value{}, sd{}, real{};
  real[kJ] = truth.inertia_kgm2;
  real[kTauF] = truth.friction_torque_Nm;
  real[kK] = truth.motor.K_Nm_per_A;
  real[kR] = truth.motor.R_ohm;
  real[kDamping] = truth.motor.K_Nm_per_A * truth.motor.K_Nm_per_A /
                   (truth.motor.R_ohm + truth.drive.on_resistance_ohm);
  real[kTorquePerVolt] = stall_torque_per_volt_Nm_per_V(truth, c.pwm_hz);
  real[kEta] = c.sim.gear_efficiency;
  // The seed draws what differs between two runs of one robot: where in a
  // count each run's encoder starts (the quantisation is a deterministic
  // function of it) and the divider's real gain; the noise generators of the
  // plant take the seed too.
  std::mt19937_64 rng(seed * 7919 + 17);
  std::uniform_real_distribution<double> phase(0, 1);
  auto sim_at_a_phase = [&] {
    SimulationParams s = c.sim;
    s.sensors.encoder_phase = phase(rng);
    return s;
  };
  try {
    // 1. Drop-weight, the leads unplugged.
    ExperimentSpec drop = read_experiment(source("experiments/drop-weight.toml")).spec;
    const SynthRun d = synthesize(c.robot, sim_at_a_phase(), drop, 3 * seed);
    EncoderTrace trace{{}, {}, c.sim.sensors.encoder_cpr};
    for (const SynthRow& r : d.rows) {
      trace.t_s.push_back(r.t_s);
      trace.counts.push_back(r.enc_right);
    }
    const DropWeightFit dw =
        fit_drop_weight(trace, {drop.load_mass_kg, drop.pulley_radius_m, 9.81});
    value[kJ] = dw.inertia_kgm2;
    sd[kJ] = dw.inertia_kgm2_stddev;
    value[kTauF] = dw.friction_torque_Nm;
    sd[kTauF] = dw.friction_torque_Nm_stddev;
    // 2. The back-emf: the divider's real gain drawn within its tolerance,
    // the fit given the nominal one and that tolerance.
    ExperimentSpec emf = read_experiment(source("experiments/drop-weight-emf.toml")).spec;
    emf.emf_divider_gain = kDividerGain + kDividerGainStddev * std::normal_distribution<>()(rng);
    const SynthRun e = synthesize(c.robot, sim_at_a_phase(), emf, 3 * seed + 1);
    BackEmfData data;
    for (const SynthRow& r : e.rows) {
      data.t_s.push_back(r.t_s);
      data.counts.push_back(r.enc_right);
      data.adc.push_back(r.emf_adc);
    }
    data.encoder_cpr = c.sim.sensors.encoder_cpr;
    data.divider_gain = kDividerGain;
    data.divider_gain_stddev = kDividerGainStddev;
    const BackEmfFit k = fit_back_emf(data);
    // 3. The motor over the paper's torque-speed run at this frequency.
    ExperimentSpec ts = read_experiment(source("experiments/torque-speed-31370.toml")).spec;
    ts.pwm_hz = c.pwm_hz;
    const SynthRun t = synthesize(c.robot, sim_at_a_phase(), ts, 3 * seed + 2);
    MotorRun run;
    run.source = c.name;
    run.pwm_hz = c.pwm_hz;
    run.supply_V = c.robot.supply_V;
    run.encoder_resolution_rad = 2 * kPi / c.sim.sensors.encoder_cpr;
    for (const SynthRow& r : t.rows) {
      run.t_s.push_back(r.t_s);
      run.angle_rad.push_back(static_cast<double>(r.enc_right) * run.encoder_resolution_rad);
      run.duty.push_back(r.duty_right);
    }
    MotorModelOptions options;
    options.measured_K_Nm_per_A = k.K_Nm_per_A;
    options.measured_K_Nm_per_A_stddev = k.K_Nm_per_A_stddev;
    if (c.sim.drive.chip == BridgeChip::kTb6612) {
      options.structures = {DriveStructure::kShortBrake};
      options.driver_on_resistance_ohm = c.sim.drive.on_resistance_ohm;
    }
    const MotorModelFit f = fit_motor_model(
        {run}, {dw.inertia_kgm2, dw.friction_torque_Nm, dw.viscous_friction_Nm_s_per_rad}, options);
    const StructureFit& best = f.candidates[f.chosen];
    for (const FittedValue& v : best.values) {
      if (v.name == "K_Nm_per_A") value[kK] = v.value, sd[kK] = v.stddev;
      if (v.name == "R_ohm") value[kR] = v.value, sd[kR] = v.stddev;
    }
    const Identifiability& id = f.identifiability;
    value[kDamping] = id.damping_Nm_s_per_rad;
    sd[kDamping] = id.damping_Nm_s_per_rad_stddev;
    value[kTorquePerVolt] = id.torque_per_volt_Nm_per_V;
    sd[kTorquePerVolt] = id.torque_per_volt_Nm_per_V_stddev;
    if (!c.lift) {
      // What fit motor says without a lift: each value's interval over the
      // efficiencies the data leave open (workflow::read_for_gear).
      GearInputs in;
      in.equivalent_inertia_kgm2 = dw.inertia_kgm2;
      in.equivalent_friction_Nm = dw.friction_torque_Nm;
      in.wheel_inertia_kgm2 = wheel_own_inertia_kgm2(c.robot);
      in.apparent_damping_Nm_s_per_rad = id.damping_Nm_s_per_rad;
      in.apparent_torque_per_volt_Nm_per_V = id.torque_per_volt_Nm_per_V;
      in.K_Nm_per_A = value[kK];
      const GearValueRange g = gear_value_range(in, kDefaultGearEfficiencyMin);
      const std::array<std::pair<double, double>, kQuantities> span = {
          {{g.low.inertia_kgm2, g.high.inertia_kgm2},
           {g.low.friction_torque_Nm, g.high.friction_torque_Nm},
           {value[kK], value[kK]},
           {g.low.resistance_ohm, g.high.resistance_ohm},
           {g.low.damping_Nm_s_per_rad, g.high.damping_Nm_s_per_rad},
           {g.low.torque_per_volt_Nm_per_V, g.high.torque_per_volt_Nm_per_V},
           {1, 1}}};
      for (int q = 0; q < kEta; ++q) {
        const double rel = value[q] > 0 ? sd[q] / value[q] : 0;
        o.in_range[q] =
            real[q] >= span[q].first * (1 - 2 * rel) && real[q] <= span[q].second * (1 + 2 * rel);
      }
    }
    if (c.lift) {
      // 4. The lift, its steady speed against the unloaded 100 % step's.
      ExperimentSpec ls = read_experiment(source("experiments/lift.toml")).spec;
      ls.pwm_hz = c.pwm_hz;
      const SynthRun l = synthesize(c.robot, sim_at_a_phase(), ls, 3 * seed + 3);
      const double q = run.encoder_resolution_rad;
      std::vector<double> lt, la;
      for (const SynthRow& r : l.rows) {
        lt.push_back(r.t_s);
        la.push_back(static_cast<double>(ls.drop_wheel == 0 ? r.enc_left : r.enc_right) * q);
      }
      const SynthTorqueStep& lstep = l.truth.steps.front();
      const SteadySpeed lift = steady_speed(lt, la, lstep.start_s, lstep.end_s, q);
      SteadySpeed free;
      for (const SynthTorqueStep& st : t.truth.steps) {
        if (st.duty == lstep.duty)
          free = steady_speed(run.t_s, run.angle_rad, st.start_s, st.end_s, q);
      }
      if (!lift.steady || !free.steady) throw Error("the lift or its reference did not settle");
      GearInputs in;
      in.load_mass_kg = ls.load_mass_kg;
      in.pulley_radius_m = ls.pulley_radius_m;
      in.gravity_m_s2 = c.robot.gravity_m_s2;
      in.unloaded_speed_rad_s = free.speed_rad_s;
      in.unloaded_speed_rad_s_stddev = free.speed_rad_s_stddev;
      in.lift_speed_rad_s = lift.speed_rad_s;
      in.lift_speed_rad_s_stddev = lift.speed_rad_s_stddev;
      in.equivalent_inertia_kgm2 = dw.inertia_kgm2;
      in.equivalent_inertia_kgm2_stddev = dw.inertia_kgm2_stddev;
      in.equivalent_friction_Nm = dw.friction_torque_Nm;
      in.equivalent_friction_Nm_stddev = dw.friction_torque_Nm_stddev;
      in.wheel_inertia_kgm2 = wheel_own_inertia_kgm2(c.robot);
      in.apparent_damping_Nm_s_per_rad = id.damping_Nm_s_per_rad;
      in.apparent_damping_Nm_s_per_rad_stddev = id.damping_Nm_s_per_rad_stddev;
      in.apparent_torque_per_volt_Nm_per_V = id.torque_per_volt_Nm_per_V;
      in.apparent_torque_per_volt_Nm_per_V_stddev = id.torque_per_volt_Nm_per_V_stddev;
      in.K_Nm_per_A = k.K_Nm_per_A;
      in.K_Nm_per_A_stddev = k.K_Nm_per_A_stddev;
      const GearFit g = solve_gear(in);
      value[kEta] = g.eta;
      sd[kEta] = g.eta_raw.stddev;
      value[kJ] = g.inertia_kgm2.value;
      sd[kJ] = g.inertia_kgm2.stddev;
      value[kTauF] = g.friction_torque_Nm.value;
      sd[kTauF] = g.friction_torque_Nm.stddev;
      value[kR] = g.resistance_ohm.value;
      sd[kR] = g.resistance_ohm.stddev;
      value[kDamping] = g.damping_Nm_s_per_rad.value;
      sd[kDamping] = g.damping_Nm_s_per_rad.stddev;
      value[kTorquePerVolt] = g.torque_per_volt_Nm_per_V.value;
      sd[kTorquePerVolt] = g.torque_per_volt_Nm_per_V.stddev;
    }
  } catch (const Error& ex) {
    o.failure = ex.what();
    return o;
  }
  if (!c.lift) value[kEta] = real[kEta];  // not estimated
  for (int q = 0; q < kQuantities; ++q) {
    o.error[q] = (value[q] - real[q]) / real[q];
    o.sigma[q] = sd[q] / real[q];
  }
  o.ok = true;
  return o;
}

void run(const Options& options) {
  std::vector<Config> all = configs();
  const int seeds = options.quick ? 4 : options.runs;
  if (options.quick) all.resize(2);
  fmt::print(
      "The documented identification (fit drop-weight, fit back-emf with the divider gain drawn "
      "within +-{:.2g}, fit motor with that J, tau_f and K) on simulated hardware, each run's "
      "encoder starting at a random phase, {} seeds per configuration.\ncover: the share of seeds "
      "whose error is within 2 reported sigma (0.95 "
      "for a right sigma); mean, sd: the error's mean and spread over the seeds; sigma: the mean "
      "reported sigma; interval (without a lift): the share whose truth lies in fit motor's "
      "interval over a gear efficiency in [{}, 1], widened by 2 sigma. All in % of the truth.\n\n",
      kDividerGainStddev, seeds, kDefaultGearEfficiencyMin);
  const unsigned threads = std::max(1u, std::min(2u, std::thread::hardware_concurrency()));
  for (const Config& c : all) {
    std::vector<Outcome> out(static_cast<std::size_t>(seeds));
    const double t0 = cpu_seconds();
    workflow::run_parallel(out.size(), threads,
                           [&](std::size_t i) { out[i] = one_seed(c, options.seed + i); });
    const double cpu = cpu_seconds() - t0;
    int ok = 0;
    std::string failure;
    for (const Outcome& o : out) {
      ok += o.ok;
      if (!o.ok && failure.empty()) failure = o.failure;
    }
    fmt::print("{} ({} Hz): {} of {} seeds fitted, {:.0f} s CPU{}\n", c.name, c.pwm_hz, ok, seeds,
               cpu, failure.empty() ? "" : "; first refusal: " + failure);
    fmt::print("  {:<7} {:>6} {:>9} {:>8} {:>9} {:>9}\n", "", "cover", "mean", "sd", "sigma",
               c.lift ? "" : "interval");
    for (int q = 0; q < kQuantities; ++q) {
      if (q == kEta && !c.lift) continue;
      Stats err, sig;
      int covered = 0, in_range = 0;
      for (const Outcome& o : out) {
        if (!o.ok) continue;
        err.add(100 * o.error[q]);
        sig.add(100 * o.sigma[q]);
        covered += std::abs(o.error[q]) <= 2 * o.sigma[q];
        in_range += o.in_range[q];
      }
      const std::string interval =
          c.lift ? "" : fmt::format("{:.2f}", ok > 0 ? static_cast<double>(in_range) / ok : NAN);
      fmt::print("  {:<7} {:>6.2f} {:>+9.3f} {:>8.3f} {:>9.3f} {:>9}\n", kNames[q],
                 ok > 0 ? static_cast<double>(covered) / ok : NAN, err.mean(), err.sd(), sig.mean(),
                 interval);
    }
  }
}

SectionRegistration registration(
    "coverage",
    "whether the reported standard deviations of J, tau_f, K, R, K^2/R and the torque per volt "
    "cover their errors, over seeds of thirteen drive configurations (three with the lift and "
    "fit gear, which add eta)",
    run);

}  // namespace
}  // namespace boram::bench
