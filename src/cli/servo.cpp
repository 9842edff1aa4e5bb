// boram servo PARAMS...: the seed paper's motor position servo (section 8.1,
// docs/servo.md): the identified motor with its wheel under u = C(z) (r -
// theta), a given controller or one designed for an overshoot and a settling
// time, simulated on the nonlinear plant (or the linear model alone).
#include "core/servo.hpp"

#include <fmt/format.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/paths.hpp"
#include "cli/plot_option.hpp"
#include "core/error.hpp"
#include "formats/atomic_file.hpp"
#include "formats/log.hpp"
#include "formats/output_guard.hpp"
#include "formats/params.hpp"
#include "formats/servo_header.hpp"
#include "present/figures.hpp"
#include "workflow/closed_loop.hpp"
#include "workflow/servo.hpp"

namespace boram::cli {
namespace servo_cmd {

struct ServoOptionsCli {
  std::vector<std::string> params;
  double ts_s = ServoOptions{}.ts_s;
  double step_rad = ServoOptions{}.step_rad;
  std::string controller, design;
  bool linear = false;
  bool json = false;
  std::string plot;
  std::string output, check;  // -o HEADER, --check HEADER
  std::string compare;        // --compare LOG
};

std::string list(const std::vector<double>& v) {
  std::string s;
  for (double x : v) s += fmt::format("{}{:.6g}", s.empty() ? "" : ", ", x);
  return s.empty() ? "none" : s;
}

nlohmann::json number_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nullptr; }

nlohmann::json metrics_json(const StepMetrics& m) {
  return {{"overshoot_percent", m.overshoot_percent},
          {"rise_time_s", number_or_null(m.rise_time_s)},
          {"settling_time_s", number_or_null(m.settling_time_s)},
          {"final_error_rad", m.final_error_rad}};
}

// --compare LOG: the log's loop (its controller, step, ts, counts and
// supply) simulated on the parameter files' motor, wheel by wheel.
int run_compare(const ServoOptionsCli& o) {
  ParamSet params = ParamSet::load(o.params);
  print_warnings(params.warnings());
  const Log log = read_input_log(o.compare);
  const workflow::ServoComparison c = workflow::compare_servo(log, params, o.linear);
  print_warnings(c.warnings);
  const ServoRun& run = c.run;
  if (!o.plot.empty()) {
    write_plot(figures::servo_compare(run, c.wheels, c.plant_drive, params.files()), o.plot);
  }
  if (o.json) {
    nlohmann::json j;
    j["log"] = o.compare;
    j["params"] = params.files();
    j["model"] = c.plant_drive;
    j["linear"] = c.linear;
    j["ts_s"] = run.ts_s;
    j["step_rad"] = run.step_rad;
    j["supply_V"] = run.supply_V;
    j["encoder_cpr"] = run.encoder_cpr;
    j["controller"] = {{"gain", run.controller.gain},
                       {"zeros", run.controller.zeros},
                       {"poles", run.controller.poles}};
    nlohmann::json wheels = nlohmann::json::array();
    for (const ServoWheelComparison& w : c.wheels) {
      wheels.push_back({{"wheel", w.wheel == 0 ? "left" : "right"},
                        {"fit_percent", number_or_null(w.fit_percent)},
                        {"rms_error_rad", w.rms_error_rad},
                        {"measured", metrics_json(w.measured_metrics)},
                        {"simulated", metrics_json(w.simulated_metrics)}});
    }
    j["wheels"] = wheels;
    j["warnings"] = c.warnings;
    print_json(j);
    return 0;
  }
  fmt::print("Servo run {} ({} samples, ts {:g} s, step {:.4g} rad, {:g} V, {} counts)\n", run.name,
             run.t_s.size(), run.ts_s, run.step_rad, run.supply_V, run.encoder_cpr);
  fmt::print("controller C(z) = {:.6g} x zeros [{}] / poles [{}]\n", run.controller.gain,
             list(run.controller.zeros), list(run.controller.poles));
  fmt::print("against {} ({} model)\n", params.files(), c.plant_drive);
  auto t = [](double v) {
    return std::isfinite(v) ? fmt::format("{:.3f} s", v) : std::string("not reached");
  };
  auto row = [&](const char* what, const StepMetrics& m) {
    fmt::print(
        "  {:<9} overshoot {:6.2f} %, rise {:>11}, settling (2 %) {:>11}, final error "
        "{:+.4f} rad\n",
        what, m.overshoot_percent, t(m.rise_time_s), t(m.settling_time_s), m.final_error_rad);
  };
  for (const ServoWheelComparison& w : c.wheels) {
    fmt::print(
        "{} wheel: fit {} (RMS {:.4f} rad)\n", w.wheel == 0 ? "left" : "right",
        w.moved ? fmt::format("{:.1f} %", w.fit_percent) : std::string("none (it never moved)"),
        w.rms_error_rad);
    row("measured", w.measured_metrics);
    row("model", w.simulated_metrics);
  }
  return 0;
}

int run(const ServoOptionsCli& o) {
  if (!o.compare.empty()) return run_compare(o);
  if (o.controller.empty() && o.design.empty())
    throw CLI::RequiredError("--controller or --design (or --compare LOG)");
  ParamSet params = ParamSet::load(o.params);
  print_warnings(params.warnings());
  const workflow::ClosedLoopSetup setup = workflow::closed_loop_setup(params, params);
  ServoOptions so;
  so.ts_s = o.ts_s;
  so.step_rad = o.step_rad;
  so.linear = o.linear;
  ServoController controller;
  std::optional<ServoDesign> design;
  if (!o.design.empty()) {
    ServoSpec spec;
    try {
      spec = parse_servo_spec(o.design);
    } catch (const Error& e) {
      throw e.within("--design");
    }
    design = design_servo(setup.plant_robot, setup.sim, spec, so);
    if (!design->meets) {
      throw Error(
          fmt::format("--design overshoot={:g},settling={:g}: not reachable with this motor in the "
                      "nonlinear loop; {}",
                      spec.overshoot_percent, spec.settling_time_s, design->why_not));
    }
    controller = design->controller;
    so.duration_s = std::max(so.duration_s, 3 * spec.settling_time_s);
  } else {
    try {
      controller = parse_controller(o.controller);
    } catch (const Error& e) {
      throw e.within("--controller");
    }
  }
  const ServoResponse r = simulate_servo(setup.plant_robot, setup.sim, controller, so);
  if (!o.output.empty() || !o.check.empty()) {
    // The header's step is the nonlinear loop's, whatever --linear says.
    ServoOptions nonlinear = so;
    nonlinear.linear = false;
    const ServoResponse step =
        o.linear ? simulate_servo(setup.plant_robot, setup.sim, controller, nonlinear) : r;
    const std::string header = servo_header(setup.plant_robot, setup.sim.sensors.encoder_cpr,
                                            so.ts_s, so.step_rad, controller, step, params.files());
    if (!o.check.empty()) {
      const std::string why = servo_header_staleness(read_file(o.check), header);
      if (!why.empty()) throw Error(fmt::format("{}: stale servo header: {}", o.check, why));
      fmt::print(stderr, "{}: up to date\n", o.check);
    } else {
      write_file_atomically(o.output, header);
      announce_written(o.output, "the controller's difference equation");
    }
  }
  if (!o.plot.empty()) {
    write_plot(figures::servo(r, controller, setup.plant_robot.supply_V, o.linear, params.files()),
               o.plot);
  }
  if (o.json) {
    nlohmann::json j;
    j["overshoot_percent"] = r.overshoot_percent;
    j["rise_time_s"] = number_or_null(r.rise_time_s);
    j["settling_time_s"] = number_or_null(r.settling_time_s);
    j["peak_abs_voltage_V"] = r.peak_abs_voltage_V;
    j["saturated_fraction"] = r.saturated_fraction;
    j["final_error_rad"] = r.final_error_rad;
    j["ts_s"] = so.ts_s;
    j["step_rad"] = so.step_rad;
    j["linear"] = so.linear;
    j["supply_V"] = setup.plant_robot.supply_V;
    j["controller"] = {
        {"gain", controller.gain}, {"zeros", controller.zeros}, {"poles", controller.poles}};
    nlohmann::json poles = nlohmann::json::array();
    for (const auto& p : r.closed_loop_poles) poles.push_back({p.real(), p.imag()});
    j["closed_loop_poles"] = poles;
    if (r.margins) {
      j["margins"] = {{"gain_margin_upper", r.margins->gain_margin_upper},
                      {"gain_margin_lower", r.margins->gain_margin_lower},
                      {"phase_margin_deg", r.margins->phase_margin_deg},
                      {"delay_margin_s", r.margins->delay_margin_s}};
    } else {
      j["margins"] = nullptr;
    }
    if (design) {
      j["design_evaluations"] = design->evaluations;
      nlohmann::json cases = nlohmann::json::array();
      for (const ServoFrictionCase& c : design->friction_cases) {
        cases.push_back({{"friction_factor", c.factor},
                         {"overshoot_percent", c.response.overshoot_percent},
                         {"settling_time_s", number_or_null(c.response.settling_time_s)},
                         {"peak_abs_voltage_V", c.response.peak_abs_voltage_V},
                         {"meets", c.meets}});
      }
      j["design_friction"] = cases;
    }
    j["params"] = params.files();
    print_json(j);
    return 0;
  }
  fmt::print("Position servo of {} ({}; {} loop, ts {:g} s, step {:.4g} rad)\n", params.files(),
             setup.plant_drive, so.linear ? "linear" : "nonlinear", so.ts_s, so.step_rad);
  fmt::print("controller C(z) = {:.6g} x zeros [{}] / poles [{}]{}\n", controller.gain,
             list(controller.zeros), list(controller.poles),
             design ? fmt::format(" (designed: {} simulations)", design->evaluations) : "");
  const DifferenceEquation de = difference_equation(controller);
  fmt::print("difference equation: b = [{}], a = [{}]\n", list(de.b), list(de.a));
  auto t = [](double v) {
    return std::isfinite(v) ? fmt::format("{:.3f} s", v) : std::string("not reached");
  };
  if (design) {
    std::string cases;
    for (const ServoFrictionCase& c : design->friction_cases) {
      cases += fmt::format("{}{:g}x: {:.1f} %, {}", cases.empty() ? "" : "; ", c.factor,
                           c.response.overshoot_percent, t(c.response.settling_time_s));
    }
    fmt::print("the design with the friction from none to twice the identified: {}\n", cases);
  }
  fmt::print(
      "overshoot {:.2f} %, rise time {}, settling time (2 %) {}, peak |u| {:.3f} V of "
      "{:.3g} V ({:.1f} % of samples over), final error {:.4f} rad\n",
      r.overshoot_percent, t(r.rise_time_s), t(r.settling_time_s), r.peak_abs_voltage_V,
      setup.plant_robot.supply_V, 100 * r.saturated_fraction, r.final_error_rad);
  std::string poles;
  for (const auto& p : r.closed_loop_poles) {
    poles += fmt::format("{}{:.4f}{:+.4f}i", poles.empty() ? "" : ", ", p.real(), p.imag());
  }
  fmt::print("closed-loop poles (linear): {}\n", poles);
  if (r.margins) {
    fmt::print(
        "margins (linear, broken at the plant input): gain {:.3g} to {:.3g}, phase {:.1f} "
        "deg, delay {:.1f} ms\n",
        r.margins->gain_margin_lower, r.margins->gain_margin_upper, r.margins->phase_margin_deg,
        1e3 * r.margins->delay_margin_s);
  } else {
    fmt::print("margins: none (the linear closed loop is not stable)\n");
  }
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<ServoOptionsCli>();
  CLI::App* sub = root.add_subcommand(
      "servo",
      "The paper's motor position servo (section 8.1): the identified motor and wheel under "
      "u = C(z) (r - theta), its step, poles and margins; or C(z) designed for a spec");
  reads_files(sub->add_option("params", opts->params,
                              "Parameter files (the motor: K, R, J, tau_f, the drive model)")
                  ->required());
  auto* ts = sub->add_option("--ts", opts->ts_s, "Sample period, in seconds")
                 ->capture_default_str()
                 ->check(CLI::PositiveNumber);
  auto* step =
      sub->add_option("--step-rad", opts->step_rad, "The reference step, in rad (default pi/2)");
  auto* c = sub->add_option("--controller", opts->controller,
                            "p:GAIN, or zpk:GAIN:Z1,Z2,...:P1,P2,... (C(z) in volts per rad)");
  auto* d = sub->add_option("--design", opts->design,
                            "overshoot=PCT,settling=S: design a lead-lag C(z) for the step");
  c->excludes(d);
  d->excludes(c);
  auto* cmp = reads_files(sub->add_option(
      "--compare", opts->compare,
      "A servo log (experiment servo): simulate its loop (controller, step, ts, counts and "
      "supply from the log) on these files' motor and give each wheel's fit"));
  cmp->excludes(c);
  cmp->excludes(d);
  cmp->excludes(ts);  // the log's own
  cmp->excludes(step);
  sub->add_flag("--linear", opts->linear,
                "The linear model only: no friction, quantisation or saturation, an ideal drive");
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  add_plot_option(sub, opts->plot, "the step, the voltage asked and applied, the supply limit");
  writes_file(sub->add_option("-o,--output", opts->output,
                              "Write the controller's header (its difference equation, Ts and "
                              "the provenance) for the firmware"),
              output_kinds::servo_header())
      ->excludes(cmp);
  reads_files(sub->add_option("--check", opts->check,
                              "Check that this header is what these inputs give (exit 1 if stale)"))
      ->excludes("--output")
      ->excludes(cmp);
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(35, setup);

}  // namespace servo_cmd
}  // namespace boram::cli
