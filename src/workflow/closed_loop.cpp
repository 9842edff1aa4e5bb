#include "workflow/closed_loop.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "core/error.hpp"
#include "formats/simulation_params.hpp"
#include "workflow/drive_inverse.hpp"
#include "workflow/parallel.hpp"
#include "workflow/perturbations.hpp"

namespace boram::workflow {
namespace {

// A plant value and where it lives in RobotParams.
struct ValueSlot {
  const char* key;
  double RobotParams::*field;
};
constexpr ValueSlot kSlots[] = {
    {"body.mass_kg", &RobotParams::body_mass_kg},
    {"body.inertia_kgm2", &RobotParams::body_inertia_kgm2},
    {"body.cg_distance_m", &RobotParams::body_cg_distance_m},
    {"wheel.mass_kg", &RobotParams::wheel_mass_kg},
    {"wheel.radius_m", &RobotParams::wheel_radius_m},
    {"motor.torque_constant_Nm_per_A", &RobotParams::torque_constant_Nm_per_A},
    {"motor.resistance_ohm", &RobotParams::resistance_ohm},
    {"motor.inertia_kgm2", &RobotParams::motor_inertia_kgm2},
    {"motor.friction_torque_Nm", &RobotParams::friction_torque_Nm},
    {"drive.supply_V", &RobotParams::supply_V},
};
constexpr const char* kViscousKey = "motor.viscous_friction_Nm_s_per_rad";

}  // namespace

void apply_values(const std::vector<UncertainValue>& values, const std::vector<double>& x,
                  RobotParams& robot, SimulationParams& sim) {
  for (std::size_t i = 0; i < values.size(); ++i) {
    const std::string& key = values[i].key;
    const double factor = x[i] / values[i].nominal;
    if (key == kViscousKey) {
      sim.drive.viscous_friction_Nm_s_per_rad = x[i];
      continue;
    }
    for (const ValueSlot& slot : kSlots) {
      if (key == slot.key) robot.*slot.field = x[i];
    }
    for (WheelDifference& w : sim.wheel) {
      if (key == "motor.torque_constant_Nm_per_A" && w.torque_constant_Nm_per_A) {
        *w.torque_constant_Nm_per_A *= factor;
      }
      if (key == "motor.resistance_ohm" && w.resistance_ohm) *w.resistance_ohm *= factor;
    }
  }
}

ClosedLoopSetup closed_loop_setup(const ParamSet& params, const ParamSet& plant_set) {
  ClosedLoopSetup s;
  s.design_robot = robot_params(params);
  s.plant_robot = robot_params(plant_set);
  s.sim = simulation_params(plant_set);
  // The drive: with [drive_model] the plant's motors see the averaged L293D
  // (unless [simulation] switches every PWM period), and the controller's
  // voltage goes through the inverse the firmware's header carries.
  s.plant_drive = s.sim.drive.switching ? "switching" : "ideal";
  if (plant_set.has("drive_model.structure") && !s.sim.drive.switching) {
    const HeaderDrive drive = header_drive(plant_set);
    if (!drive.drive.ideal) {
      s.sim.drive.averaged_hbridge = true;
      s.sim.drive.hbridge = drive.drive;
      s.plant_drive = "averaged " + drive.structure;
    }
  }
  // Each wheel's own motor and drops when the plant's files have both
  // ([drive_model.left] and [drive_model.right]); [simulation.left] and
  // [simulation.right] of a simulated robot's file come first.
  const std::array<WheelDifference, 2> identified = identified_wheel_differences(plant_set);
  for (std::size_t w = 0; w < 2; ++w) {
    WheelDifference& d = s.sim.wheel[w];
    if (!d.torque_constant_Nm_per_A)
      d.torque_constant_Nm_per_A = identified[w].torque_constant_Nm_per_A;
    if (!d.resistance_ohm) d.resistance_ohm = identified[w].resistance_ohm;
    if (!d.driver_drop_V) d.driver_drop_V = identified[w].driver_drop_V;
    if (!d.diode_drop_V) d.diode_drop_V = identified[w].diode_drop_V;
    if (!d.drop_asymmetry_V) d.drop_asymmetry_V = identified[w].drop_asymmetry_V;
  }
  if (params.has("drive_model.structure")) {
    s.options.drive_inverse = header_drive(params).wheel_inverse;
  }
  return s;
}

std::vector<UncertainValue> uncertain_values(const ParamSet& plant_set) {
  std::vector<UncertainValue> out;
  auto add = [&](const std::string& key) {
    const std::optional<double> sd = plant_set.optional_number(key + "_stddev");
    const std::optional<double> v = plant_set.optional_number(key);
    if (sd && v && *sd > 0 && *v > 0) out.push_back({key, *v, *sd});
  };
  for (const ValueSlot& slot : kSlots) add(slot.key);
  add(kViscousKey);
  return out;
}

std::vector<std::vector<double>> draw_values(const std::vector<UncertainValue>& values,
                                             double K_R_correlation, std::size_t count,
                                             std::uint64_t seed) {
  std::size_t iK = values.size(), iR = values.size();
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (values[i].key == "motor.torque_constant_Nm_per_A") iK = i;
    if (values[i].key == "motor.resistance_ohm") iR = i;
  }
  const double rho = std::clamp(K_R_correlation, -0.999, 0.999);
  // Normal deviates, K and R's correlated: z_R = rho z_K + sqrt(1 - rho^2) z.
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0, 1);
  std::vector<std::vector<double>> out(count);
  for (std::vector<double>& x : out) {
    std::vector<double> z(values.size());
    for (double& v : z) v = normal(rng);
    if (iK < z.size() && iR < z.size()) z[iR] = rho * z[iK] + std::sqrt(1 - rho * rho) * z[iR];
    x.resize(z.size());
    for (std::size_t i = 0; i < z.size(); ++i) {
      x[i] = values[i].nominal + values[i].stddev * z[i];
      while (!(x[i] > 0)) x[i] = values[i].nominal + values[i].stddev * normal(rng);
    }
  }
  return out;
}

RobustnessResult sample_robustness(const BalanceDesign& design, const ClosedLoopSetup& setup,
                                   const ParamSet& plant_set, const Scenario& scenario,
                                   std::size_t count, std::uint64_t seed, unsigned threads,
                                   bool perturbed) {
  RobustnessResult r;
  r.values = uncertain_values(plant_set);
  if (r.values.empty() && !perturbed) {
    throw Error(fmt::format(
        "{}: no value has a standard deviation to sample (the fits write motor.*_stddev; "
        "a hand-written tolerance is a key like body.cg_distance_m_stddev)",
        plant_set.files()));
  }
  r.K_R_correlation = std::clamp(
      plant_set.optional_number("provenance.motor.K_R_correlation").value_or(0.0), -0.999, 0.999);
  const std::vector<std::vector<double>> draws =
      draw_values(r.values, r.K_R_correlation, count, seed);
  r.samples.resize(count);
  for (std::size_t k = 0; k < count; ++k) r.samples[k].values = draws[k];
  std::vector<PerturbationRange> ranges;
  if (perturbed) {
    ranges = perturbation_ranges(setup.design_robot.supply_V, lowest_supply_V(setup.design_robot),
                                 inertia_split(setup.plant_robot).drive_kgm2 > 0);
    for (const PerturbationRange& q : ranges) {
      r.perturbation_keys.push_back(key_of(q.kind));
      r.perturbation_low.push_back(q.low);
      r.perturbation_high.push_back(q.high);
    }
    // A stream of their own, so that the values' draws stay those without.
    std::mt19937_64 rng(seed ^ 0x5deece66dULL);
    std::uniform_real_distribution<double> unit(0, 1);
    for (RobustnessSample& sample : r.samples) {
      for (const PerturbationRange& q : ranges) {
        sample.perturbations.push_back(q.low + (q.high - q.low) * unit(rng));
      }
    }
  }
  // The runs, on `threads` workers taking the next sample in turn.
  run_parallel(count, threads, [&](std::size_t k) {
    RobotParams robot = setup.plant_robot;
    SimulationParams sim = setup.sim;
    ClosedLoopOptions options = setup.options;
    apply_values(r.values, r.samples[k].values, robot, sim);
    for (std::size_t i = 0; i < ranges.size(); ++i) {
      apply({ranges[i].kind, r.samples[k].perturbations[i]}, robot, sim, options);
    }
    const ClosedLoopResult run = closed_loop_outcome(design, robot, sim, scenario, options);
    r.samples[k].stayed_up = run.stayed_up;
    r.samples[k].fall_time_s = run.fall_time_s;
    r.samples[k].max_abs_theta_rad = run.max_abs_theta_rad;
  });
  for (std::size_t k = 0; k < count; ++k) {
    const RobustnessSample& s = r.samples[k];
    const RobustnessSample& w = r.samples[r.worst];
    r.stayed_up += s.stayed_up ? 1 : 0;
    const bool worse = (!s.stayed_up && (w.stayed_up || s.fall_time_s < w.fall_time_s)) ||
                       (s.stayed_up && w.stayed_up && s.max_abs_theta_rad > w.max_abs_theta_rad);
    if (worse) r.worst = k;
  }
  return r;
}

}  // namespace boram::workflow
