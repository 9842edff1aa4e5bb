// boram simulate PARAMS... : the nonlinear robot (core/plant.hpp) under the
// discrete LQR that `boram gains` designs, through the BoRam paper's section
// 10 scenario or a scenario file.
#include <fmt/format.h>

#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/lqr_options.hpp"
#include "cli/paths.hpp"
#include "cli/perturbations_out.hpp"
#include "cli/plot_option.hpp"
#include "cli/ranges.hpp"
#include "cli/robustness_out.hpp"
#include "core/balance_model.hpp"
#include "core/closed_loop.hpp"
#include "core/envelope.hpp"
#include "core/error.hpp"
#include "formats/atomic_file.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "formats/trace_csv.hpp"
#include "present/figures.hpp"
#include "workflow/closed_loop.hpp"
#include "workflow/drive_inverse.hpp"
#include "workflow/feasibility.hpp"

namespace boram::cli {
namespace simulate_cmd {

struct SimulateOptions {
  std::vector<std::string> params;
  std::vector<std::string> plant;
  LqrOptions lqr;
  double gain_scale = 1;
  double plant_latency_s = 0;
  std::string scenario;
  std::string output;
  bool json = false;
  std::string plot;
  bool envelope = false;
  bool feasibility = false;
  RobustnessOptions robustness;
  PerturbationOptions perturb;
};

// A bound that the search's cap did not reach: JSON null for "none fell".
nlohmann::json bound_json(const EnvelopeBound& b) {
  return {{"largest_survived", b.largest_survived},
          {"smallest_fallen", std::isfinite(b.smallest_fallen) ? nlohmann::json(b.smallest_fallen)
                                                               : nlohmann::json(nullptr)},
          {"capped", b.capped}};
}

void print_bound(const char* name, const EnvelopeBound& b, const char* unit) {
  if (b.capped) {
    fmt::print("  {:<20} at least {:.4g} {} (the search's cap)\n", name, b.largest_survived, unit);
  } else {
    fmt::print("  {:<20} {:.4g} {} (falls at {:.4g})\n", name, b.largest_survived, unit,
               b.smallest_fallen);
  }
}

nlohmann::json state_json(const std::array<double, 4>& z) {
  return {{"x_m", z[0]}, {"theta_rad", z[1]}, {"x_dot_m_s", z[2]}, {"theta_dot_rad_s", z[3]}};
}

nlohmann::json optional_json(const std::optional<bool>& b) {
  return b ? nlohmann::json(*b) : nlohmann::json(nullptr);
}

// simulate --feasibility: the oracle's result and the verdict.
nlohmann::json feasibility_json(const workflow::FeasibilityVerdict& v,
                                const FeasibilityOptions& o) {
  const FeasibilityResult& r = v.oracle;
  nlohmann::json j = {{"status", to_string(r.status)},
                      {"reason", r.reason},
                      {"converged", r.converged},
                      {"max_defect", r.max_defect},
                      {"terminal_error", r.terminal_error},
                      {"tolerance", o.tolerance},
                      {"max_abs_theta_rad", r.max_abs_theta_rad},
                      {"max_abs_x_dot_m_s", r.max_abs_x_dot_m_s},
                      {"max_abs_voltage_V", r.max_abs_voltage_V},
                      {"max_forward_V", r.max_forward_V},
                      {"max_backward_V", r.max_backward_V},
                      {"start_s", r.start_s},
                      {"horizon_s", r.horizon_s},
                      {"interval_s", r.interval_s},
                      {"fall_threshold_rad", o.fall_threshold_rad},
                      {"friction_smoothing_rad_s", o.friction_smoothing_rad_s},
                      {"start_state", state_json(v.oracle_start)},
                      {"start_from_loop", v.start_from_loop},
                      {"terminal_state", state_json(r.terminal_state)},
                      {"terminal_theta_target_rad", r.terminal_theta_target_rad},
                      {"iterations", r.iterations},
                      {"starts", r.starts},
                      {"solve_time_s", r.solve_time_s},
                      {"stall_cg_limit_rad", v.stall_cg_limit_rad}};
  if (v.tracked) {
    j["tracked"] = {{"stayed_up", v.tracked->stayed_up},
                    {"settled", v.tracked->settled},
                    {"max_abs_theta_rad", v.tracked->max_abs_theta_rad},
                    {"max_abs_voltage_V", v.tracked->max_abs_voltage_V},
                    {"final_theta_error_rad", v.tracked->final_theta_error_rad},
                    {"final_state", state_json(v.tracked->final_state)}};
  }
  if (v.cg_limit) {
    const PhysicalLimit& l = *v.cg_limit;
    j["physical_cg_limit_rad"] = {
        {"largest_feasible", l.largest_feasible},
        {"smallest_not_feasible", std::isfinite(l.smallest_not_feasible)
                                      ? nlohmann::json(l.smallest_not_feasible)
                                      : nlohmann::json(nullptr)},
        {"upper_infeasible", l.upper_infeasible},
        {"capped", l.capped},
        {"solves", l.solves},
        {"solve_time_s", l.solve_time_s}};
  }
  return j;
}

void print_feasibility(const workflow::FeasibilityVerdict& v, const Envelope* envelope) {
  const FeasibilityResult& r = v.oracle;
  fmt::print(
      "\nFeasibility (the oracle: any input within [-{:.3g}, {:.3g}] V, from {} at {} s, "
      "{} s, knots every {} s):\n",
      r.max_backward_V, r.max_forward_V, v.start_from_loop ? "the loop's state" : "standing still",
      r.start_s, r.horizon_s, r.interval_s);
  fmt::print("  status               {}\n", to_string(r.status));
  fmt::print("  why                  {}\n", r.reason);
  fmt::print("  peak |theta|         {:.4f} rad, peak |x_dot| {:.4f} m/s, peak |u| {:.2f} V\n",
             r.max_abs_theta_rad, r.max_abs_x_dot_m_s, r.max_abs_voltage_V);
  fmt::print(
      "  defects              {:.3g} (terminal {:.3g}), {} iterations from {} starts, "
      "{:.2f} s\n",
      r.max_defect, r.terminal_error, r.iterations, r.starts, r.solve_time_s);
  if (v.tracked) {
    fmt::print(
        "  on the plant         {} ({}), the trajectory plus LQR feedback: peak |theta| "
        "{:.4f} rad, |v| asked {:.2f} V, final theta error {:.2g} rad\n",
        v.tracked->stayed_up ? "stayed up" : "fell", v.tracked->settled ? "settled" : "not settled",
        v.tracked->max_abs_theta_rad, v.tracked->max_abs_voltage_V,
        v.tracked->final_theta_error_rad);
  }
  if (v.cg_limit) {
    const PhysicalLimit& l = *v.cg_limit;
    if (l.capped) {
      fmt::print("  physical CG limit    at least {:.4g} rad (the search's cap)\n",
                 l.largest_feasible);
    } else {
      fmt::print(
          "  physical CG limit    at least {:.4g} rad (a bounded input shown; none found at "
          "{:.4g}{}; {} solves, {:.1f} s)\n",
          l.largest_feasible, l.smallest_not_feasible, l.upper_infeasible ? "" : ", undetermined",
          l.solves, l.solve_time_s);
    }
    if (envelope && envelope->stands_still) {
      fmt::print("  the LQR's CG bound   {:.4g} rad (the envelope above)\n",
                 envelope->cg_shift_rad.largest_survived);
    }
  }
  fmt::print("  stall bound          {:.4g} rad (closed form, necessary only)\n",
             v.stall_cg_limit_rad);
  fmt::print("Verdict: {}: {}\n", to_string(v.culprit), v.reason);
}

int run(const SimulateOptions& o) {
  const LqrWeights weights = lqr_weights(o.lqr);
  ParamSet params = ParamSet::load(o.params);
  print_warnings(params.warnings());
  // The plant: the design's files, with the --plant files layered on top.
  ParamSet plant_set = params;
  if (!o.plant.empty()) {
    ParamSet extra = ParamSet::load(o.plant);
    print_warnings(extra.warnings());
    plant_set.merge(extra);
  }
  const Scenario scenario = scenario_option(o.scenario);
  workflow::ClosedLoopSetup setup = workflow::closed_loop_setup(params, plant_set);
  apply_model(o.lqr, setup.design_robot);  // the plant keeps the physical mechanics
  setup.options.gain_scale = o.gain_scale;
  setup.options.actuation_delay_s = o.plant_latency_s;
  const RobotParams& plant_robot = setup.plant_robot;
  const SimulationParams& sim = setup.sim;
  const ClosedLoopOptions& options = setup.options;
  const std::string& plant_drive = setup.plant_drive;
  BalanceDesign design;
  try {
    design = design_balance_controller(setup.design_robot, o.lqr.ts_s, weights);
  } catch (const Error& e) {
    throw e.within(params.files());
  }
  // The firmware's step, the perturbations and the nonlinear margins (on the
  // design files' header): before the main run, which then runs on that step too.
  const PerturbationRuns perturbed = run_perturbations(o.perturb, design, setup, params, scenario);
  ClosedLoopResult result;
  try {
    result = simulate_closed_loop(design, plant_robot, sim, scenario, options);
  } catch (const Error& e) {
    throw e.within(o.scenario.empty() ? plant_set.files() : o.scenario);
  }
  std::optional<Envelope> envelope;
  if (o.envelope) envelope = find_envelope(design, plant_robot, sim, options);
  std::optional<workflow::FeasibilityVerdict> verdict;
  workflow::FeasibilityRequest feasibility;
  feasibility.truth_known = !o.plant.empty();
  if (o.feasibility) {
    try {
      verdict = workflow::judge_feasibility(design, weights, params, plant_set, setup, scenario,
                                            result, feasibility);
    } catch (const Error& e) {
      throw e.within("--feasibility");
    }
  }
  std::optional<RobustnessRun> robust;
  if (o.robustness.samples > 0) {
    robust = run_robustness(o.robustness, design, setup, plant_set, scenario);
  }
  if (!o.plot.empty()) {
    std::vector<std::string> files = o.params;
    files.insert(files.end(), o.plant.begin(), o.plant.end());
    write_plot(figures::simulate(result, scenario, figures::file_names(files)), o.plot);
  }
  if (!o.output.empty()) write_file_atomically(o.output, closed_loop_trace_csv(result.trace, true));

  if (o.json) {
    nlohmann::json j;
    j["stayed_up"] = result.stayed_up;
    j["max_abs_theta_rad"] = result.max_abs_theta_rad;
    j["settling_time_s"] = result.settling_time_s;
    j["final_x_error_m"] = result.final_x_error_m;
    j["saturation_fraction"] = result.saturation_fraction;
    j["duration_s"] = result.duration_s;
    j["fall_time_s"] = result.fall_time_s;
    j["max_abs_voltage_V"] = result.max_abs_voltage_V;
    j["voltage_limit_V"] = result.voltage_limit_V;
    j["gain_scale"] = o.gain_scale;
    j["K"] = vector_json(design.K.transpose());
    j["Nbar"] = design.Nbar;
    j["lqi"] = design.integral;
    j["K_integral_V_per_m_s"] = design.K_integral;
    j["latency_s"] = design.weights.latency_s;
    j["K_u_prev_V_per_V"] = design.K_u;
    j["plant_latency_s"] = o.plant_latency_s;
    j["ts_s"] = design.ts_s;
    j["plant_drive"] = plant_drive;
    j["drive_inverse"] = options.drive_inverse.has_value();
    j["firmware_step"] = options.firmware.has_value();
    if (options.firmware) j["imu"] = o.perturb.imu;
    add_perturbation_json(perturbed, j);
    if (!o.output.empty()) j["trace"] = o.output;
    if (envelope) {
      j["envelope"] = {{"max_tilt_rad", envelope->tilt_rad.largest_survived},
                       {"max_cg_shift_rad", envelope->cg_shift_rad.largest_survived},
                       {"max_push_rad_s", envelope->push_rad_s.largest_survived},
                       {"tilt_rad", bound_json(envelope->tilt_rad)},
                       {"cg_shift_rad", bound_json(envelope->cg_shift_rad)},
                       {"push_rad_s", bound_json(envelope->push_rad_s)},
                       {"push_width_s", kEnvelopePushWidth_s},
                       {"knock_duration_s", kKnockDuration_s},
                       {"disturbance_time_s", kEnvelopeStart_s},
                       {"duration_s", kEnvelopeDuration_s},
                       {"relative_resolution", envelope->relative_resolution},
                       {"stands_still", envelope->stands_still},
                       {"runs", envelope->runs}};
    }
    if (robust) j["robustness"] = robustness_json(*robust);
    if (verdict) {
      j["feasibility"] = feasibility_json(*verdict, feasibility.oracle);
      j["verdict"] = {{"culprit", to_string(verdict->culprit)},
                      {"reason", verdict->reason},
                      {"truth_known", verdict->truth_known},
                      {"true_design_stayed_up", optional_json(verdict->true_design_stayed_up)},
                      {"design_model_stayed_up", optional_json(verdict->design_model_stayed_up)}};
    }
    print_json(j);
  } else {
    fmt::print("Closed loop: {} under the LQR designed for {} (Ts = {} s, gain scale {})\n",
               plant_set.files(), params.files(), design.ts_s, o.gain_scale);
    fmt::print("  drive                {} plant, duty by {}\n", plant_drive,
               options.drive_inverse ? "the drive's inverse" : "v / supply");
    if (options.firmware) {
      fmt::print(
          "  controller           the firmware's step (Kalman filter on the {}, float gains, "
          "8-bit duties), acting {:.3g} ms after each sample\n",
          options.firmware->config.imu_mpu6050 != 0 ? "MPU-6050, one period old" : "analog IMU",
          options.actuation_delay_s * 1e3);
    }
    if (design.integral) {
      fmt::print("  integral action      K_integral {:.4g} V/(m s) (q_integral {})\n",
                 design.K_integral, design.weights.q_integral);
    }
    if (design.weights.latency_s > 0 || o.plant_latency_s > 0) {
      fmt::print(
          "  latency              designed for {:.3g} ms (K_u_prev {:.4g}), plant {:.3g} ms\n",
          design.weights.latency_s * 1e3, design.K_u, o.plant_latency_s * 1e3);
    }
    fmt::print("  stayed up            {}\n", result.stayed_up ? "yes" : "no");
    if (!result.stayed_up) fmt::print("  fell at              {:.3f} s\n", result.fall_time_s);
    fmt::print("  max |theta|          {:.4f} rad ({:.2f} deg)\n", result.max_abs_theta_rad,
               result.max_abs_theta_rad * 180 / kPi);
    if (std::isfinite(result.settling_time_s)) {
      fmt::print("  settling time        {:.3f} s (2 % of the x step, without disturbances)\n",
                 result.settling_time_s);
    } else if (scenario.x_step_m == 0) {
      fmt::print("  settling time        - (the scenario has no x step)\n");
    } else {
      fmt::print("  settling time        none (the x step never settled within 2 %)\n");
    }
    if (result.stayed_up) fmt::print("  final x error        {:.4f} m\n", result.final_x_error_m);
    fmt::print("  time in saturation   {:.1f} % of samples (limit {} V, max |v| asked {:.2f} V)\n",
               100 * result.saturation_fraction, result.voltage_limit_V, result.max_abs_voltage_V);
    fmt::print("  duration             {} s\n", result.duration_s);
    if (envelope) {
      fmt::print(
          "\nEnvelope: the largest single disturbance survived within the {} V supply, applied "
          "{} s after standing still, no reference step, {} s runs, to {:.0f} %:\n",
          result.voltage_limit_V, kEnvelopeStart_s, kEnvelopeDuration_s,
          100 * envelope->relative_resolution);
      if (!envelope->stands_still) {
        fmt::print("  none: the robot does not even stand still\n");
      } else {
        print_bound(fmt::format("tilt knock ({} s)", kKnockDuration_s).c_str(), envelope->tilt_rad,
                    "rad");
        print_bound("centre-of-gravity", envelope->cg_shift_rad, "rad");
        print_bound(fmt::format("push ({} s)", kEnvelopePushWidth_s).c_str(), envelope->push_rad_s,
                    "rad/s");
      }
      fmt::print("  ({} closed-loop runs)\n", envelope->runs);
    }
    if (robust) print_robustness(*robust);
    if (verdict) print_feasibility(*verdict, envelope ? &*envelope : nullptr);
    print_perturbation_runs(perturbed);
  }
  warn_perturbation_runs(perturbed, plant_set.files());
  if (result.saturation_fraction > workflow::kSaturationWarningShare) {
    fmt::print(stderr,
               "warning: {}: the loop spends {:.0f} % of the scenario's samples in saturation "
               "(above {:.0f} %): it runs on the supply's limit, not on its design\n",
               plant_set.files(), 100 * result.saturation_fraction,
               100 * workflow::kSaturationWarningShare);
  }
  if (!o.output.empty()) announce_written(o.output);
  if (!result.stayed_up) {
    fmt::print(stderr,
               "error: {}: the robot fell at t = {:.3f} s (|theta| reached 90 deg; max |v| asked "
               "{:.1f} V, limit {} V)\n",
               plant_set.files(), result.fall_time_s, result.max_abs_voltage_V,
               result.voltage_limit_V);
    return 1;
  }
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<SimulateOptions>();
  CLI::App* sub = root.add_subcommand(
      "simulate",
      "Closed-loop simulation of the balancing robot (nonlinear plant, discrete LQR "
      "as designed by `gains`); exit 1 when it falls");
  reads_files(sub->add_option(
                     "params", opts->params,
                     "Parameter files (TOML) the controller is designed for; a key in a later file "
                     "overrides an earlier one")
                  ->required());
  reads_files(
      sub->add_option("--plant", opts->plant,
                      "Extra parameter files layered on top for the simulated robot only (e.g. a "
                      "taller pendulum, without redesigning the controller)"));
  add_lqr_options(*sub, opts->lqr);
  sub->add_option("--gain-scale", opts->gain_scale,
                  "Multiply the designed K and Nbar by this factor (dimensionless, e.g. 0.5 "
                  "halves the gains)")
      ->capture_default_str()
      ->check(plausible("simulate.gain_scale"));
  sub->add_option("--plant-latency-s", opts->plant_latency_s,
                  "The simulated motors get each command this long after its sample (the "
                  "previous command until then), in seconds, below --ts; default 0")
      ->capture_default_str()
      ->check(plausible("lqr.latency_s"));
  reads_files(
      sub->add_option("--scenario", opts->scenario,
                      "Scenario file (TOML, docs/simulation.md); default: the paper's section 10"));
  writes_file(
      sub->add_option("-o,--output", opts->output,
                      "Write the trace (CSV: t_s, x_m, theta_rad, x_dot_m_s, theta_dot_rad_s, "
                      "v_left_V, v_right_V, x_ref_m, x_est_m) to this file"),
      output_kinds::csv("a trace CSV written by boram simulate", closed_loop_trace_header(true)));
  add_plot_option(sub, opts->plot, "x, theta and the voltage against time, saturation shaded");
  sub->add_flag("--envelope", opts->envelope,
                "Also find the largest tilt knock, centre-of-gravity shift and push (a 0.2 s "
                "body-rate pulse) the loop survives, each alone, 1 s after standing still, to 2 %");
  add_robustness_options(*sub, opts->robustness, "the same scenario");
  add_perturbation_options(*sub, opts->perturb, true);
  sub->add_flag("--feasibility", opts->feasibility,
                "Also ask the trajectory-optimisation oracle whether any input within the drive's "
                "voltage limit survives the scenario's theta step on the plant, bisect the largest "
                "CG shift any bounded input survives, and say which failed: the controller, the "
                "model (with --plant: the truth) or the physical limit (docs/feasibility.md)");
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(60, setup);

}  // namespace simulate_cmd
}  // namespace boram::cli
