// boram fit gear LIFT TORQUE_SPEED... --params P...: the gear's efficiency
// eta from a lift (experiments/lift.toml) against the same duty's unloaded
// step, and J, tau_f, R, K^2/R and the torque per volt corrected for it
// (docs/drop-weight.md, "Lifting the weight: the gear's efficiency";
// core/gear_efficiency.hpp, workflow/gear.hpp).
#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/paths.hpp"
#include "core/error.hpp"
#include "formats/identified_params.hpp"
#include "formats/params.hpp"
#include "workflow/gear.hpp"

namespace boram::cli {
namespace fit_gear_cmd {

struct FitGearOptions {
  std::string lift;
  std::vector<std::string> logs, params;
  bool json = false;
  std::string write_params;
};

nlohmann::json estimate(const Estimate& e) { return {{"value", e.value}, {"stddev", e.stddev}}; }

int run(const FitGearOptions& o) {
  const ParamSet params = ParamSet::load(o.params);
  print_warnings(params.warnings());
  const Log lift = read_input_log(o.lift);
  std::vector<Log> logs;
  for (const std::string& p : o.logs) logs.push_back(read_input_log(p));
  const workflow::GearAnalysis a = workflow::analyse_gear(lift, logs, params);
  print_warnings(a.warnings);
  const GearFit& f = a.fit;
  const std::pair<const char*, const Estimate*> corrected[] = {
      {"inertia_kgm2", &f.inertia_kgm2},
      {"rotor_inertia_kgm2", &f.rotor_inertia_kgm2},
      {"friction_torque_Nm", &f.friction_torque_Nm},
      {"resistance_ohm", &f.resistance_ohm},
      {"damping_Nm_s_per_rad", &f.damping_Nm_s_per_rad},
      {"torque_per_volt_Nm_per_V", &f.torque_per_volt_Nm_per_V},
      {"forward_inertia_kgm2", &f.forward_inertia_kgm2},
      {"forward_friction_torque_Nm", &f.forward_friction_torque_Nm},
      {"forward_damping_Nm_s_per_rad", &f.forward_damping},
      {"forward_torque_per_volt_Nm_per_V", &f.forward_torque_per_volt_Nm_per_V}};
  if (!o.write_params.empty()) {
    IdentifiedUpdate update;
    update.values = {{"motor.gear_efficiency", f.eta},
                     {"motor.gear_efficiency_stddev", f.eta_raw.stddev}};
    for (const auto& [name, e] : corrected) {
      update.values.push_back({std::string("gear.") + name, e->value});
      update.values.push_back({std::string("gear.") + name + "_stddev", e->stddev});
    }
    update.provenance_name = "gear";
    update.provenance = {{"lift_log", o.lift},
                         {"unloaded_log", a.unloaded_log},
                         {"wheel", a.wheel},
                         {"duty", a.duty},
                         {"command", invocation()},
                         {"boram_version", std::string(BORAM_VERSION)},
                         {"gear_efficiency_unclipped", f.eta_raw.value},
                         {"lift_speed_rad_s", a.lift.speed_rad_s},
                         {"unloaded_speed_rad_s", a.unloaded.speed_rad_s}};
    write_identified_params(o.write_params, update);
  }
  if (o.json) {
    nlohmann::json j;
    j["gear_efficiency"] = f.eta;
    j["gear_efficiency_stddev"] = f.eta_raw.stddev;
    j["gear_efficiency_unclipped"] = f.eta_raw.value;
    j["gear_efficiency_clipped"] = f.eta_clipped;
    j["gear_efficiency_interval"] = {f.eta_interval[0], f.eta_interval[1]};
    for (const auto& [name, e] : corrected) j[name] = estimate(*e);
    j["wheel"] = a.wheel;
    j["duty"] = a.duty;
    auto speed = [](const SteadySpeed& s) {
      return nlohmann::json{
          {"speed_rad_s", s.speed_rad_s},     {"speed_rad_s_stddev", s.speed_rad_s_stddev},
          {"window_s", {s.begin_s, s.end_s}}, {"samples", s.samples},
          {"drift_rad_s", s.drift_rad_s},     {"drift_rad_s_stddev", s.drift_rad_s_stddev},
          {"rmse_counts", s.rmse_counts}};
    };
    j["lift"] = speed(a.lift);
    j["unloaded"] = speed(a.unloaded);
    j["residuals"] = {{"damping", f.damping_residual}, {"lift", f.lift_residual}};
    j["lift_log"] = o.lift;
    j["unloaded_log"] = a.unloaded_log;
    if (!o.write_params.empty()) j["params_file"] = o.write_params;
    print_json(j);
  } else {
    fmt::print("Gear efficiency from the lift {} ({} wheel, duty {}, {} kg on {} m)\n\n", lift.path,
               a.wheel, a.duty, a.inputs.load_mass_kg, a.inputs.pulley_radius_m);
    fmt::print(
        "steady speeds: lifting {:.5g} +- {:.2g} rad/s ({:.3g}-{:.3g} s, {:.2g} counts "
        "RMS), unloaded {:.5g} +- {:.2g} rad/s ({})\n",
        a.lift.speed_rad_s, a.lift.speed_rad_s_stddev, a.lift.begin_s, a.lift.end_s,
        a.lift.rmse_counts, a.unloaded.speed_rad_s, a.unloaded.speed_rad_s_stddev, a.unloaded_log);
    fmt::print(
        "forward damping eta K^2/R = m g r_p / (w_0 - w_lift) = {:.6g} +- {:.2g} N m s/rad\n",
        f.forward_damping.value, f.forward_damping.stddev);
    if (f.eta_clipped) {
      fmt::print(
          "eta = 1 (solved {:.4f} +- {:.4f}, above 1 within its error; 2-sigma interval "
          "[{:.4f}, 1])\n",
          f.eta_raw.value, f.eta_raw.stddev, f.eta_interval[0]);
    } else {
      fmt::print("eta = {:.4f} +- {:.4f} (2-sigma interval [{:.4f}, {:.4f}])\n", f.eta,
                 f.eta_raw.stddev, f.eta_interval[0], f.eta_interval[1]);
    }
    fmt::print("\ncorrected (the lossless plant's values):\n");
    for (const auto& [name, e] : corrected) {
      fmt::print("  {:<34} {:.6g} +- {:.2g}\n", name, e->value, e->stddev);
    }
    fmt::print("residuals put back: fit motor's K^2/R {:+.2g}, the lift's balance {:+.2g}\n",
               f.damping_residual, f.lift_residual);
  }
  if (!o.write_params.empty()) {
    announce_written(o.write_params, "motor.gear_efficiency and the [gear] table");
  }
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<FitGearOptions>();
  CLI::App& fit = group(root, "fit", "Identify the actuator's parameters from logs");
  CLI::App* sub = fit.add_subcommand(
      "gear",
      "The gear's efficiency from a lift (experiments/lift.toml) against the unloaded step at "
      "its duty, with the drop weight's J' and fit motor's values from the parameter files");
  reads_files(sub->add_option("lift", opts->lift, "The lift log (CSV, boram-log/1)")->required());
  reads_files(sub->add_option("logs", opts->logs,
                              "Unloaded torque-speed logs of the same wheel, one with a step at "
                              "the lift's duty")
                  ->required());
  reads_files(sub->add_option("--params", opts->params,
                              "Parameter files: the robot, and the identified J', tau_f' (fit "
                              "drop-weight), K^2/R and torque per volt (fit motor), K (fit "
                              "back-emf)")
                  ->required());
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  writes_file(sub->add_option("--write-params", opts->write_params,
                              "Write motor.gear_efficiency and the [gear] table to this file of "
                              "identified values"),
              output_kinds::identified_params());
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(24, setup);

}  // namespace fit_gear_cmd
}  // namespace boram::cli
