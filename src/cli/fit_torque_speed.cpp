// boram fit torque-speed LOG... : K and R from constant-duty steps (section
// 6.2 of the BoRam paper, eq. 26), each step's encoder angle fitted with the
// closed-form spin-up (core/torque_speed.hpp).
#include <fmt/format.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/motor_fit_common.hpp"
#include "cli/paths.hpp"
#include "cli/plot_option.hpp"
#include "core/error.hpp"
#include "formats/identified_params.hpp"
#include "present/figures.hpp"
#include "workflow/header_sensors.hpp"

namespace boram::cli {
namespace fit_torque_speed_cmd {

struct FitTorqueSpeedOptions {
  MotorFitOptions fit;
  double reference_duty = 0;
  CLI::Option* reference_flag = nullptr;
};

int run(const FitTorqueSpeedOptions& o) {
  std::optional<ParamSet> params = load_params(o.fit);
  const ParamSet* p = params ? &*params : nullptr;
  Mechanics mech = workflow::resolve_mechanics(mechanics_request(o.fit), p, true);
  const std::vector<Log> logs = read_logs(o.fit.logs, p);
  workflow::TorqueSpeedAnalysis analysis =
      workflow::analyse_torque_speed(logs, wheel_request(o.fit), p, mech);
  print_warnings(analysis.warnings);
  const std::vector<TorqueSpeedRun>& runs = analysis.runs;
  const std::vector<TorqueSpeedCurve>& curves = analysis.curves;
  std::optional<double> ref_duty;
  if (o.reference_flag->count() > 0) ref_duty = o.reference_duty;
  if (curves.empty()) throw Error("no torque-speed curve to choose a reference from");
  std::size_t ref = 0;
  try {
    ref = reference_curve(curves, ref_duty);
  } catch (const Error& e) {
    throw e.within(fmt::format("--reference-duty {}", o.reference_duty));
  }
  const TorqueSpeedCurve& r = curves[ref];
  if (!o.fit.plot.empty()) {
    write_plot(figures::torque_speed(runs, curves, ref, figures::file_names(o.fit.logs)),
               o.fit.plot);
  }

  if (!o.fit.write_params.empty()) {
    IdentifiedUpdate update;
    update.values = {{"motor.torque_constant_Nm_per_A", r.K_Nm_per_A},
                     {"motor.torque_constant_Nm_per_A_stddev", r.K_Nm_per_A_stddev},
                     {"motor.resistance_ohm", r.R_ohm},
                     {"motor.resistance_ohm_stddev", r.R_ohm_stddev}};
    print_warnings(workflow::record_encoder_cpr(update, logs));
    update.provenance_name = "torque_speed";
    update.provenance = {{"command", invocation()},
                         {"logs", fmt::format("{}", fmt::join(o.fit.logs, ", "))},
                         {"reference_duty", r.duty},
                         {"reference_log", r.source},
                         {"curves", static_cast<std::int64_t>(curves.size())},
                         {"inertia_kgm2", mech.inertia_kgm2},
                         {"friction_torque_Nm", mech.friction_torque_Nm}};
    write_identified_params(o.fit.write_params, update);
  }
  if (o.fit.json) {
    nlohmann::json j;
    j["K_Nm_per_A"] = r.K_Nm_per_A;
    j["K_Nm_per_A_stddev"] = r.K_Nm_per_A_stddev;
    j["R_ohm"] = r.R_ohm;
    j["R_ohm_stddev"] = r.R_ohm_stddev;
    j["reference_duty"] = r.duty;
    j["reference_log"] = r.source;
    j["inertia_kgm2"] = mech.inertia_kgm2;
    j["friction_torque_Nm"] = mech.friction_torque_Nm;
    j["curves"] = nlohmann::json::array();
    for (const auto& c : curves) j["curves"].push_back(curve_json(c));
    j["dead_band_steps"] = nlohmann::json::array();
    for (const auto& b : analysis.dead_band_steps)
      j["dead_band_steps"].push_back(dead_band_json(b));
    if (!o.fit.write_params.empty()) j["params_file"] = o.fit.write_params;
    print_json(j);
  } else {
    fmt::print(
        "Torque-speed curves (eq. 26: tau = (K/R) v - (K^2/R) w), J = {:.6g} kg m^2, "
        "tau_f = {:.6g} N m\n\n",
        mech.inertia_kgm2, mech.friction_torque_Nm);
    print_curve_table(curves, ref);
    print_dead_band_steps(analysis.dead_band_steps, mech);
    fmt::print(
        "\nK = {:.5g} +- {:.2g} N m/A, R = {:.5g} +- {:.2g} ohm (reference: duty {:.3f}, {})\n",
        r.K_Nm_per_A, r.K_Nm_per_A_stddev, r.R_ohm, r.R_ohm_stddev, r.duty,
        ref_duty ? "--reference-duty" : "the smallest |slope|");
  }
  if (!o.fit.write_params.empty()) announce_written(o.fit.write_params);
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<FitTorqueSpeedOptions>();
  CLI::App& fit = group(root, "fit", "Identify the actuator's parameters from logs");
  CLI::App* sub = fit.add_subcommand(
      "torque-speed",
      "Identify K and R from torque-speed logs: each constant-duty step's spin-up from rest is "
      "fitted (the paper's section 6.2, eq. 26); J and tau_f must be known");
  reads_files(
      sub->add_option("logs", opts->fit.logs, "Torque-speed logs (CSV, boram-log/1)")->required());
  bind_motor_fit_flags(*sub, opts->fit, false);
  opts->reference_flag = sub->add_option(
      "--reference-duty", opts->reference_duty,
      "Duty (signed, [-1, 1]) of the curve whose K and R are reported at the top (default: the "
      "curve with the smallest |slope|, the paper's choice)");
  writes_file(sub->add_option(
                  "--write-params", opts->fit.write_params,
                  "Write K and R (and their standard deviations) to this parameter file, updating "
                  "only those keys if it exists; layer it after the robot file"),
              output_kinds::identified_params());
  add_plot_option(sub, opts->fit.plot, "each spin-up against its fit and the torque-speed lines");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(21, setup);

}  // namespace fit_torque_speed_cmd
}  // namespace boram::cli
