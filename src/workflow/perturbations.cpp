#include "workflow/perturbations.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <functional>

#include "core/constants.hpp"
#include "core/error.hpp"
#include "formats/kalman_params.hpp"
#include "workflow/drive_inverse.hpp"
#include "workflow/header_sensors.hpp"
#include "workflow/parallel.hpp"

namespace boram::workflow {
namespace {

constexpr double kDeg = kPi / 180;

// The jobs on up to `threads` workers.
void run_parallel(const std::vector<std::function<void()>>& jobs, unsigned threads) {
  workflow::run_parallel(jobs.size(), threads, [&](std::size_t k) { jobs[k](); });
}

// The plant's K or R (and each wheel's own) scaled by `factor`.
void scale_motor(PerturbationKind kind, double factor, RobotParams& plant, SimulationParams& sim) {
  const bool K = kind == PerturbationKind::kTorqueConstant;
  (K ? plant.torque_constant_Nm_per_A : plant.resistance_ohm) *= factor;
  for (WheelDifference& w : sim.wheel) {
    std::optional<double>& v = K ? w.torque_constant_Nm_per_A : w.resistance_ohm;
    if (v) *v *= factor;
  }
}

}  // namespace

const char* key_of(PerturbationKind kind) {
  switch (kind) {
    case PerturbationKind::kCgOffset:
      return "cg_offset_rad";
    case PerturbationKind::kImuTilt:
      return "imu_tilt_rad";
    case PerturbationKind::kSlope:
      return "slope_rad";
    case PerturbationKind::kBacklash:
      return "backlash_rad";
    case PerturbationKind::kSupply:
      return "supply_V";
    case PerturbationKind::kTorqueConstant:
      return "K_scale";
    case PerturbationKind::kResistance:
      return "R_scale";
    case PerturbationKind::kLatency:
      return "extra_latency_s";
  }
  return "";
}

std::string describe(const Perturbation& p) {
  switch (p.kind) {
    case PerturbationKind::kCgOffset:
      return fmt::format("CG offset {:+.3g} deg", p.value / kDeg);
    case PerturbationKind::kImuTilt:
      return fmt::format("IMU tilt {:+.3g} deg", p.value / kDeg);
    case PerturbationKind::kSlope:
      return fmt::format("slope {:+.3g} deg", p.value / kDeg);
    case PerturbationKind::kBacklash:
      return fmt::format("backlash {:.3g} deg", p.value / kDeg);
    case PerturbationKind::kSupply:
      return fmt::format("supply {:.3g} V", p.value);
    case PerturbationKind::kTorqueConstant:
      return fmt::format("K x {:.3g}", p.value);
    case PerturbationKind::kResistance:
      return fmt::format("R x {:.3g}", p.value);
    case PerturbationKind::kLatency:
      return fmt::format("latency +{:.3g} ms", p.value * 1e3);
  }
  return "";
}

std::vector<Perturbation> standard_perturbations(double supply_min_V, bool drive_inertia) {
  using K = PerturbationKind;
  std::vector<Perturbation> out = {{K::kCgOffset, kDeg}, {K::kCgOffset, -kDeg}, {K::kImuTilt, kDeg},
                                   {K::kImuTilt, -kDeg}, {K::kSlope, kDeg},     {K::kSlope, -kDeg}};
  if (drive_inertia) out.push_back({K::kBacklash, kDeg});
  const std::vector<Perturbation> rest = {{K::kSupply, supply_min_V}, {K::kTorqueConstant, 0.9},
                                          {K::kTorqueConstant, 1.1},  {K::kResistance, 0.9},
                                          {K::kResistance, 1.1},      {K::kLatency, 0.02}};
  out.insert(out.end(), rest.begin(), rest.end());
  return out;
}

void apply(const Perturbation& p, RobotParams& plant, SimulationParams& sim,
           ClosedLoopOptions& options) {
  switch (p.kind) {
    case PerturbationKind::kCgOffset:
      // From the start and for good, on top of the scenario's own CG step.
      options.cg_offset_rad += p.value;
      break;
    case PerturbationKind::kImuTilt:
      sim.sensors.imu_tilt_rad = p.value;
      break;
    case PerturbationKind::kSlope:
      options.slope_rad = p.value;
      break;
    case PerturbationKind::kBacklash:
      sim.backlash_rad = p.value;
      break;
    case PerturbationKind::kSupply:
      plant.supply_V = p.value;
      break;
    case PerturbationKind::kTorqueConstant:
    case PerturbationKind::kResistance:
      scale_motor(p.kind, p.value, plant, sim);
      break;
    case PerturbationKind::kLatency:
      options.actuation_delay_s += p.value;
      break;
  }
}

std::vector<PerturbationRange> perturbation_ranges(double supply_V, double supply_min_V,
                                                   bool drive_inertia) {
  using K = PerturbationKind;
  std::vector<PerturbationRange> out = {
      {K::kCgOffset, -kDeg, kDeg}, {K::kImuTilt, -kDeg, kDeg}, {K::kSlope, -kDeg, kDeg}};
  if (drive_inertia) out.push_back({K::kBacklash, 0, kDeg});
  out.push_back({K::kSupply, supply_min_V, supply_V});
  out.push_back({K::kLatency, 0, 0.02});
  return out;
}

Scenario standing_scenario(double duration_s) {
  Scenario s;
  s.duration_s = duration_s;
  s.x_step_m = 0;
  s.impulse_rad_s = 0;
  s.theta_step_rad = 0;
  return s;
}

void use_firmware_step(ClosedLoopSetup& setup, const BalanceDesign& design, const ParamSet& params,
                       bool mpu6050) {
  std::vector<std::string> ignored;  // `gains` says what the header defaults
  const HeaderSensors sensors = header_sensors(params, ignored);
  const HeaderDrive drive = header_drive(params);
  FirmwareImu imu;
  imu.accel_sensitivity_V_per_g = sensors.accel_sensitivity_V_per_g;
  imu.accel_zero_V = sensors.accel_zero_V;
  imu.gyro_sensitivity_V_per_deg_s = sensors.gyro_sensitivity_V_per_deg_s;
  imu.gyro_null_V = sensors.gyro_null_V;
  imu.mpu6050 = mpu6050;
  ClosedLoopOptions::Firmware f;
  f.gains = firmware_gains(design, kalman_tuning(params), "");
  // --gain-scale detunes the firmware's gains as it does the exact loop's.
  const auto scale = static_cast<float>(setup.options.gain_scale);
  for (float& k : f.gains.k) k *= scale;
  f.gains.nbar *= scale;
  f.gains.k_integral *= scale;
  f.gains.k_u *= scale;
  f.config = firmware_config(design.ts_s, sensors.encoder_cpr, setup.design_robot.wheel_radius_m,
                             assumed_supply_V(setup.design_robot), imu);
  for (std::size_t w = 0; w < 2; ++w) f.drive[w] = firmware_drive_inverse(drive.wheel_inverse[w]);
  setup.options.firmware = f;
  setup.options.actuation_delay_s =
      std::max(setup.options.actuation_delay_s, kFirmwareSampleToActuation_s);
}

PerturbationReport check_perturbations(const BalanceDesign& design, const ClosedLoopSetup& setup,
                                       const std::vector<Perturbation>& perturbations,
                                       const Scenario& scenario, double standing_s,
                                       std::size_t seeds, unsigned threads) {
  if (seeds == 0) throw Error("the perturbation check needs at least one noise seed");
  PerturbationReport report;
  report.standing_s = standing_s;
  report.seeds = seeds;
  report.standing.resize(perturbations.size());
  for (std::size_t i = 0; i < perturbations.size(); ++i) {
    report.standing[i].name = describe(perturbations[i]);
    report.standing[i].key = key_of(perturbations[i].kind);
    report.standing[i].value = perturbations[i].value;
  }
  report.scenario.name = "none";
  // One result per (case, seed); case perturbations.size() is the scenario.
  struct Run {
    bool stayed_up = true;
    double fall_s = 0, max_theta = 0, saturation = 0;
  };
  const std::size_t cases = perturbations.size() + 1;
  std::vector<Run> runs(cases * seeds);
  std::vector<std::function<void()>> jobs;
  for (std::size_t c = 0; c < cases; ++c) {
    for (std::size_t k = 0; k < seeds; ++k) {
      jobs.push_back([&, c, k] {
        RobotParams plant = setup.plant_robot;
        SimulationParams sim = setup.sim;
        ClosedLoopOptions options = setup.options;
        options.noise_seed = k + 1;
        Scenario s = scenario;
        if (c < perturbations.size()) {
          s = standing_scenario(standing_s);
          apply(perturbations[c], plant, sim, options);
        }
        const ClosedLoopResult r = closed_loop_outcome(design, plant, sim, s, options);
        runs[c * seeds + k] = {r.stayed_up, r.fall_time_s, r.max_abs_theta_rad,
                               r.saturation_fraction};
      });
    }
  }
  run_parallel(jobs, threads);
  for (std::size_t c = 0; c < cases; ++c) {
    PerturbationOutcome& o = c < perturbations.size() ? report.standing[c] : report.scenario;
    for (std::size_t k = 0; k < seeds; ++k) {
      const Run& r = runs[c * seeds + k];
      ++o.runs;
      o.stayed_up += r.stayed_up ? 1 : 0;
      o.worst_max_abs_theta_rad = std::max(o.worst_max_abs_theta_rad, r.max_theta);
      o.max_saturation_fraction = std::max(o.max_saturation_fraction, r.saturation);
      if (!r.stayed_up && !(r.fall_s >= o.first_fall_s)) o.first_fall_s = r.fall_s;
    }
  }
  return report;
}

namespace {

// Bisection between a value the loop survives (`good`) and one it does not
// (`bad`), to `tolerance` (relative when `geometric`), or `bad` itself when it
// survives that too (the search's bound).
double bisect(const std::function<bool(double)>& survives, double good, double bad,
              double tolerance, bool geometric) {
  if (survives(bad)) return bad;
  for (int i = 0; i < 60; ++i) {
    const bool done =
        geometric ? std::abs(std::log(bad / good)) < tolerance : std::abs(bad - good) < tolerance;
    if (done) break;
    const double mid = geometric ? std::sqrt(good * bad) : 0.5 * (good + bad);
    (survives(mid) ? good : bad) = mid;
  }
  return good;
}

}  // namespace

NonlinearMargins nonlinear_margins(const BalanceDesign& design, const ClosedLoopSetup& setup,
                                   const Scenario& scenario, double standing_s, unsigned threads) {
  NonlinearMargins out;
  out.standing_s = standing_s;
  const Scenario standing = standing_scenario(standing_s);
  // survives(scenario, perturbation): the loop's run with it.
  auto survives = [&](const Scenario& base, const Perturbation& p) {
    RobotParams plant = setup.plant_robot;
    SimulationParams sim = setup.sim;
    ClosedLoopOptions options = setup.options;
    apply(p, plant, sim, options);
    return closed_loop_outcome(design, plant, sim, base, options).stayed_up;
  };
  const ClosedLoopResult nominal =
      closed_loop_outcome(design, setup.plant_robot, setup.sim, scenario, setup.options);
  out.scenario_saturation_fraction = nominal.saturation_fraction;
  using K = PerturbationKind;
  std::vector<std::function<void()>> jobs;
  for (int which = 0; which < 2; ++which) {
    const Scenario& base = which == 0 ? standing : scenario;
    SurvivedRange& range = which == 0 ? out.standing : out.scenario;
    range.stands = which == 0 ? survives(base, {K::kLatency, 0}) : nominal.stayed_up;
    if (!range.stands) continue;
    const Scenario* base_ptr = &base;
    auto search = [&](K kind, double good, double bad, double tol, bool geometric, double* result) {
      jobs.push_back([&survives, base_ptr, kind, good, bad, tol, geometric, result] {
        *result = bisect(
            [&](double v) {
              return survives(*base_ptr, {kind, v});
            },
            good, bad, tol, geometric);
      });
    };
    search(K::kLatency, 0, 0.5, 1e-3, false, &range.extra_latency_s);
    search(K::kTorqueConstant, 1, 1.0 / 20, 0.01, true, &range.K_scale_low);
    search(K::kTorqueConstant, 1, 20, 0.01, true, &range.K_scale_high);
    search(K::kResistance, 1, 1.0 / 20, 0.01, true, &range.R_scale_low);
    search(K::kResistance, 1, 20, 0.01, true, &range.R_scale_high);
  }
  run_parallel(jobs, threads);
  return out;
}

}  // namespace boram::workflow
