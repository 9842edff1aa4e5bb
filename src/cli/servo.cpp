// boram servo PARAMS...: the seed paper's motor position servo (section 8.1,
// docs/servo.md): the identified motor with its wheel under u = C(z) (r -
// theta), a given controller or one designed for an overshoot and a settling
// time, simulated on the nonlinear plant (or the linear model alone).
#include "core/servo.hpp"

#include <fmt/format.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/paths.hpp"
#include "cli/plot_option.hpp"
#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "io/figures.hpp"
#include "io/output_guard.hpp"
#include "io/params.hpp"
#include "io/servo_header.hpp"
#include "workflow/closed_loop.hpp"

namespace boram::cli {
namespace servo_cmd {

struct ServoOptionsCli {
  std::vector<std::string> params;
  double ts_s = 0.02;
  double step_rad = ServoOptions{}.step_rad;
  std::string controller, design;
  bool linear = false;
  bool json = false;
  std::string plot;
  std::string output, check;  // -o HEADER, --check HEADER
};

std::vector<double> numbers(const std::string& list, const std::string& what) {
  std::vector<double> out;
  std::stringstream in(list);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (item.empty()) continue;
    try {
      std::size_t used = 0;
      const double v = std::stod(item, &used);
      if (used != item.size() || !std::isfinite(v)) throw std::invalid_argument(item);
      out.push_back(v);
    } catch (const std::exception&) {
      throw Error(fmt::format("--controller: {} '{}' is not a number", what, item));
    }
  }
  return out;
}

// "p:GAIN" or "zpk:GAIN:Z1,Z2,...:P1,P2,..." (an empty list: none).
ServoController parse_controller(const std::string& text) {
  ServoController c;
  if (text.rfind("p:", 0) == 0) {
    const auto v = numbers(text.substr(2), "the gain");
    if (v.size() != 1) throw Error("--controller p:GAIN takes one gain, e.g. p:2");
    c.gain = v[0];
    return c;
  }
  if (text.rfind("zpk:", 0) == 0) {
    std::vector<std::string> parts;
    std::stringstream in(text.substr(4));
    std::string part;
    while (std::getline(in, part, ':')) parts.push_back(part);
    if (text.back() == ':') parts.emplace_back();
    if (parts.size() != 3) {
      throw Error(
          "--controller zpk:GAIN:Z1,Z2,...:P1,P2,... takes a gain, the zeros and the poles, "
          "e.g. zpk:7.2686:-0.9733,0.9038:0.71,-0.98");
    }
    const auto g = numbers(parts[0], "the gain");
    if (g.size() != 1) throw Error("--controller zpk: one gain before the first ':'");
    c.gain = g[0];
    c.zeros = numbers(parts[1], "a zero");
    c.poles = numbers(parts[2], "a pole");
    return c;
  }
  throw Error(fmt::format("--controller '{}': expected p:GAIN or zpk:GAIN:ZEROS:POLES", text));
}

// "overshoot=PCT,settling=S".
ServoSpec parse_design(const std::string& text) {
  ServoSpec s;
  bool has_o = false, has_s = false;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    const auto eq = item.find('=');
    const std::string key = item.substr(0, eq);
    const auto v =
        eq == std::string::npos ? std::vector<double>{} : numbers(item.substr(eq + 1), key);
    if (v.size() != 1) throw Error(fmt::format("--design: '{}' is not KEY=NUMBER", item));
    if (key == "overshoot") {
      s.overshoot_percent = v[0];
      has_o = true;
    } else if (key == "settling") {
      s.settling_time_s = v[0];
      has_s = true;
    } else {
      throw Error(fmt::format("--design: unknown key '{}' (overshoot, settling)", key));
    }
  }
  if (!has_o || !has_s) throw Error("--design needs overshoot=PCT,settling=S");
  if (!(s.overshoot_percent >= 0) || !(s.settling_time_s > 0)) {
    throw Error("--design: the overshoot must be >= 0 % and the settling time > 0 s");
  }
  return s;
}

std::string list(const std::vector<double>& v) {
  std::string s;
  for (double x : v) s += fmt::format("{}{:.6g}", s.empty() ? "" : ", ", x);
  return s.empty() ? "none" : s;
}

nlohmann::json number_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nullptr; }

int run(const ServoOptionsCli& o) {
  if (o.controller.empty() && o.design.empty())
    throw CLI::RequiredError("--controller or --design");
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
    const ServoSpec spec = parse_design(o.design);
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
    controller = parse_controller(o.controller);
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
    if (design) j["design_evaluations"] = design->evaluations;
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
  sub->add_option("--ts", opts->ts_s, "Sample period, in seconds")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  sub->add_option("--step-rad", opts->step_rad, "The reference step, in rad (default pi/2)");
  auto* c = sub->add_option("--controller", opts->controller,
                            "p:GAIN, or zpk:GAIN:Z1,Z2,...:P1,P2,... (C(z) in volts per rad)");
  auto* d = sub->add_option("--design", opts->design,
                            "overshoot=PCT,settling=S: design a lead-lag C(z) for the step");
  c->excludes(d);
  d->excludes(c);
  sub->add_flag("--linear", opts->linear,
                "The linear model only: no friction, quantisation or saturation, an ideal drive");
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  add_plot_option(sub, opts->plot, "the step, the voltage asked and applied, the supply limit");
  writes_file(sub->add_option("-o,--output", opts->output,
                              "Write the controller's header (its difference equation, Ts and "
                              "the provenance) for the firmware"),
              output_kinds::servo_header());
  reads_files(sub->add_option("--check", opts->check,
                              "Check that this header is what these inputs give (exit 1 if stale)"))
      ->excludes("--output");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(35, setup);

}  // namespace servo_cmd
}  // namespace boram::cli
