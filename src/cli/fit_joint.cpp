// boram fit joint LOG... : J, tau_f, K and R in one Ceres problem over a
// drop-weight log and torque-speed logs together (beyond the paper, which
// fits them one after the other), with their full covariance.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/motor_fit_common.hpp"
#include "cli/paths.hpp"
#include "cli/ranges.hpp"
#include "core/error.hpp"
#include "formats/identified_params.hpp"
#include "formats/log.hpp"
#include "formats/setup_metadata.hpp"
#include "workflow/drop_weight.hpp"
#include "workflow/torque_speed.hpp"
#include "workflow/wheel.hpp"

namespace boram::cli {
namespace fit_joint_cmd {

struct FitJointOptions {
  MotorFitOptions fit;
  double mass_kg = 0, pulley_radius_m = 0;
  CLI::Option* mass_flag = nullptr;
  CLI::Option* radius_flag = nullptr;
};

const char* kNames[4] = {"J_kgm2", "tau_f_Nm", "K_Nm_per_A", "R_ohm"};

int run(const FitJointOptions& o) {
  std::optional<ParamSet> params = load_params(o.fit);
  const ParamSet* p = params ? &*params : nullptr;
  Mechanics start = workflow::resolve_mechanics(mechanics_request(o.fit), p, false);
  workflow::RunDefaults defaults = workflow::run_defaults(p);
  const std::optional<std::string> wheel = wheel_request(o.fit);
  workflow::DropWeightRequest drop_request;
  drop_request.flags.mass_kg = "--mass-kg";
  drop_request.flags.pulley_radius_m = "--pulley-radius-m";
  if (o.mass_flag->count() > 0) drop_request.mass_kg = o.mass_kg;
  if (o.radius_flag->count() > 0) drop_request.pulley_radius_m = o.pulley_radius_m;
  std::vector<DropWeightRun> drops;
  std::vector<TorqueSpeedRun> runs;
  for (const Log& log : read_input_logs(o.fit.logs)) {
    const std::string& path = log.path;
    std::string w = workflow::choose_wheel(log, wheel);
    print_warnings(log_setup_disagreements(log, p, log.experiment == "torque-speed"));
    if (log.experiment == "drop-weight") {
      drops.push_back(workflow::drop_weight_run(log, w, drop_request));
    } else if (log.experiment == "torque-speed") {
      runs.push_back(workflow::torque_speed_run(log, w, defaults));
    } else {
      throw Error(
          fmt::format("{}: experiment = {}: the joint fit takes drop-weight and "
                      "torque-speed logs",
                      path, log.experiment));
    }
  }
  const bool loaded = std::any_of(runs.begin(), runs.end(),
                                  [](const TorqueSpeedRun& r) { return r.load_mass_kg > 0; });
  if (drops.empty() && loaded && !(start.inertia_kgm2 > 0)) {
    throw Error(
        "the joint fit needs a starting J: give --inertia-kgm2 or a parameter file with "
        "motor.inertia_kgm2 (there is no drop-weight log to take it from)");
  }
  JointFit fit = fit_joint(drops, runs, start);
  print_warnings(fit.warnings);
  Eigen::Vector4d sd = fit.covariance.diagonal().cwiseSqrt();

  if (!o.fit.write_params.empty()) {
    std::string logs;
    for (const std::string& l : o.fit.logs) logs += (logs.empty() ? "" : ", ") + l;
    IdentifiedUpdate update;
    update.values = {{"motor.inertia_kgm2", fit.values(0)},
                     {"motor.inertia_kgm2_stddev", sd(0)},
                     {"motor.friction_torque_Nm", fit.values(1)},
                     {"motor.friction_torque_Nm_stddev", sd(1)},
                     {"motor.torque_constant_Nm_per_A", fit.values(2)},
                     {"motor.torque_constant_Nm_per_A_stddev", sd(2)},
                     {"motor.resistance_ohm", fit.values(3)},
                     {"motor.resistance_ohm_stddev", sd(3)}};
    update.provenance_name = "joint";
    update.provenance = {{"command", invocation()},
                         {"logs", logs},
                         {"rmse_rad", fit.rmse_rad},
                         {"steps", static_cast<std::int64_t>(fit.curves.size())}};
    write_identified_params(o.fit.write_params, update);
  }
  if (o.fit.json) {
    nlohmann::json j;
    for (int i = 0; i < 4; ++i) {
      j[kNames[i]] = fit.values(i);
      j[std::string(kNames[i]) + "_stddev"] = sd(i);
    }
    j["parameters"] = {kNames[0], kNames[1], kNames[2], kNames[3]};
    j["covariance"] = matrix_json(fit.covariance);
    Eigen::Matrix4d corr =
        sd.cwiseInverse().asDiagonal() * fit.covariance * sd.cwiseInverse().asDiagonal();
    j["correlation"] = matrix_json(corr);
    j["rmse_rad"] = fit.rmse_rad;
    j["iterations"] = fit.iterations;
    j["drop_weight"] = nlohmann::json::array();
    for (std::size_t k = 0; k < drops.size(); ++k) {
      j["drop_weight"].push_back(
          {{"log", drops[k].source}, {"rmse_rad", fit.drop_weight_rmse_rad[k]}});
    }
    j["curves"] = nlohmann::json::array();
    for (const auto& c : fit.curves) j["curves"].push_back(curve_json(c));
    if (!o.fit.write_params.empty()) j["params_file"] = o.fit.write_params;
    print_json(j);
  } else {
    fmt::print(
        "Joint fit over {} drop-weight and {} torque-speed log(s), {} steps, {} iterations\n\n",
        drops.size(), runs.size(), fit.curves.size(), fit.iterations);
    const char* units[4] = {"kg m^2", "N m", "N m/A", "ohm"};
    const char* labels[4] = {"J", "tau_f", "K", "R"};
    for (int i = 0; i < 4; ++i) {
      fmt::print("  {:<6} = {:>12.6g} +- {:<10.3g} {}\n", labels[i], fit.values(i), sd(i),
                 units[i]);
    }
    fmt::print("\ncorrelation   {:>8} {:>8} {:>8} {:>8}\n", "J", "tau_f", "K", "R");
    for (int i = 0; i < 4; ++i) {
      fmt::print("  {:<11}", labels[i]);
      for (int k = 0; k < 4; ++k) {
        fmt::print(" {:>8.4f}", fit.covariance(i, k) / (sd(i) * sd(k)));
      }
      fmt::print("\n");
    }
    fmt::print("\nresidual RMS {:.4g} rad over every row", fit.rmse_rad);
    for (std::size_t k = 0; k < drops.size(); ++k) {
      fmt::print("; {} {:.4g} rad", drops[k].source, fit.drop_weight_rmse_rad[k]);
    }
    fmt::print("\n\n");
    print_curve_table(fit.curves, std::nullopt);
  }
  if (!o.fit.write_params.empty()) announce_written(o.fit.write_params);
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<FitJointOptions>();
  CLI::App& fit = group(root, "fit", "Identify the actuator's parameters from logs");
  CLI::App* sub = fit.add_subcommand(
      "joint",
      "Identify J, tau_f, K and R together, with their full covariance, in one fit over "
      "drop-weight and torque-speed logs (told apart by their experiment metadata)");
  reads_files(
      sub->add_option(
             "logs", opts->fit.logs,
             "Logs (CSV, boram-log/1): at least one torque-speed log, and a drop-weight log "
             "or a loaded torque-speed log")
          ->required());
  bind_motor_fit_flags(*sub, opts->fit, true);
  opts->mass_flag = sub->add_option("--mass-kg", opts->mass_kg,
                                    "Hanging weight of the drop-weight logs in kg (default: their "
                                    "load_mass_kg metadata)")
                        ->check(plausible("load.mass_kg"));
  opts->radius_flag = sub->add_option("--pulley-radius-m", opts->pulley_radius_m,
                                      "Pulley (rim) radius of the drop-weight logs in m (default: "
                                      "their pulley_radius_m metadata)")
                          ->check(plausible("load.pulley_radius_m"));
  writes_file(
      sub->add_option("--write-params", opts->fit.write_params,
                      "Write J, tau_f, K and R (and their standard deviations) to this parameter "
                      "file, updating only those keys if it exists"),
      output_kinds::identified_params());
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(22, setup);

}  // namespace fit_joint_cmd
}  // namespace boram::cli
