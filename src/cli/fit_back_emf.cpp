// boram fit back-emf LOG: the motor's torque constant K from the back-emf of
// a wheel turned by the drop weight, read on A5 through a divider
// (docs/drop-weight.md, "Measuring K from the back-emf"; core/back_emf.hpp).
#include <fmt/format.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/paths.hpp"
#include "core/back_emf.hpp"
#include "core/error.hpp"
#include "formats/identified_params.hpp"
#include "formats/log.hpp"
#include "workflow/back_emf.hpp"
#include "workflow/header_sensors.hpp"

namespace boram::cli {
namespace fit_back_emf_cmd {

struct BackEmfOptionsCli {
  std::string log;
  std::string wheel;  // "", "left" or "right"
  std::optional<double> divider_gain;
  std::optional<double> divider_gain_stddev;
  bool json = false;
  std::string write_params;
};

int run(const BackEmfOptionsCli& o) {
  Log log = read_input_log(o.log);
  if (log.experiment != "drop-weight") {
    fmt::print(stderr, "warning: {}: experiment = '{}', not drop-weight\n", log.path,
               log.experiment);
  }
  workflow::BackEmfRequest request;
  request.wheel = o.wheel;
  request.divider_gain = o.divider_gain;
  request.divider_gain_stddev = o.divider_gain_stddev;
  const workflow::BackEmfAnalysis a = workflow::analyse_back_emf(log, request);
  print_warnings(a.warnings);
  const std::string& wheel = a.wheel;
  const BackEmfData& data = a.data;
  const BackEmfFit& fit = a.fit;

  if (!o.write_params.empty()) {
    IdentifiedUpdate update;
    update.values = {{"motor.measured_torque_constant_Nm_per_A", fit.K_Nm_per_A},
                     {"motor.measured_torque_constant_Nm_per_A_stddev", fit.K_Nm_per_A_stddev}};
    print_warnings(workflow::record_encoder_cpr(update, {log}));
    update.provenance_name = "back_emf";
    update.provenance = {{"log", o.log},
                         {"wheel", wheel},
                         {"command", invocation()},
                         {"boram_version", std::string(BORAM_VERSION)},
                         {"divider_gain", data.divider_gain},
                         {"divider_gain_stddev", data.divider_gain_stddev},
                         {"adc_reference_V", data.adc_reference_V},
                         {"a5_zero_emf_V", fit.a5_zero_emf_V},
                         {"filter_tau_s", fit.filter_tau_s},
                         {"rmse_V_s", fit.rmse_V_s},
                         {"samples", static_cast<std::int64_t>(fit.samples)}};
    write_identified_params(o.write_params, update);
  }
  if (o.json) {
    nlohmann::json j;
    j["K_Nm_per_A"] = fit.K_Nm_per_A;
    j["K_Nm_per_A_stddev"] = fit.K_Nm_per_A_stddev;
    j["K_Nm_per_A_stddev_fit"] = fit.K_Nm_per_A_stddev_fit;
    j["bias_V"] = fit.a5_zero_emf_V;
    j["bias_source_V"] = fit.bias_source_V;
    j["filter_tau_s"] = fit.filter_tau_s;
    j["rmse_V_s"] = fit.rmse_V_s;
    j["residual_lag1_correlation"] = fit.residual_lag1_correlation;
    j["variance_inflation"] = fit.variance_inflation;
    j["peak_emf_V"] = fit.peak_emf_V;
    j["reversed"] = fit.reversed;
    j["samples"] = fit.samples;
    j["wheel"] = wheel;
    j["divider_gain"] = data.divider_gain;
    j["divider_gain_stddev"] = data.divider_gain_stddev;
    j["adc_reference_V"] = data.adc_reference_V;
    j["log"] = o.log;
    if (!o.write_params.empty()) j["params_file"] = o.write_params;
    print_json(j);
  } else {
    fmt::print("Back-emf fit of {} ({} wheel, divider gain {}, Vref {} V)\n\n", log.path, wheel,
               data.divider_gain, data.adc_reference_V);
    fmt::print(
        "K = {:.6g} +- {:.2g} N m/A  (the residuals' part: {:.2g}; +- one standard "
        "deviation)\n",
        fit.K_Nm_per_A, fit.K_Nm_per_A_stddev, fit.K_Nm_per_A_stddev_fit);
    fmt::print(
        "A5 at zero emf {:.5g} V (bias source {:.4g} V), low-pass {:.3g} ms, peak emf "
        "{:.3g} V\n",
        fit.a5_zero_emf_V, fit.bias_source_V, 1e3 * fit.filter_tau_s, fit.peak_emf_V);
    fmt::print("{} rows; residual RMS {:.3g} V s, lag-1 correlation {:.3f} (variance x {:.3g})\n",
               fit.samples, fit.rmse_V_s, fit.residual_lag1_correlation, fit.variance_inflation);
  }
  if (!o.write_params.empty()) {
    announce_written(o.write_params,
                     "motor.measured_torque_constant_Nm_per_A: a prior for boram fit motor");
  }
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<BackEmfOptionsCli>();
  CLI::App& fit = group(root, "fit", "Identify actuator parameters from logged experiments");
  CLI::App* sub = fit.add_subcommand(
      "back-emf",
      "Measure the motor's torque constant K from a drop-weight log with the back-emf on A5 "
      "(the integral of the emf against the encoder angle)");
  reads_files(
      sub->add_option("log", opts->log, "The drop-weight log with an emf_adc column")->required());
  sub->add_option("--wheel", opts->wheel,
                  "The wheel whose motor is on the divider: left or right (default: the log's "
                  "emf_wheel)")
      ->check(CLI::IsMember({"left", "right"}));
  sub->add_option("--divider-gain", opts->divider_gain,
                  "The divider's gain R2 / (R1 + R2) (default: the log's emf_divider_gain)");
  sub->add_option("--divider-gain-stddev", opts->divider_gain_stddev,
                  "The divider gain's standard deviation (resistor tolerance or calibration), "
                  "added to K's");
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  writes_file(
      sub->add_option("--write-params", opts->write_params,
                      "Write motor.measured_torque_constant_Nm_per_A and its _stddev to this file "
                      "of identified parameters (created, or updated if it is one)"),
      output_kinds::identified_params());
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(23, setup);

}  // namespace fit_back_emf_cmd
}  // namespace boram::cli
