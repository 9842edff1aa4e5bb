// boram validate LOG... --params P... : the identified model judged on runs it
// was not fitted on. The wheel is simulated under each log's recorded duties,
// open loop from the first row (core/drive_model.hpp simulate_wheel, the
// model the parameter files describe: motor, drive, friction), and its speed
// compared with the encoder's (docs/drive-model.md, "Validation").
#include <fmt/format.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/paths.hpp"
#include "cli/plot_option.hpp"
#include "core/error.hpp"
#include "formats/atomic_file.hpp"
#include "present/figures.hpp"
#include "workflow/motor_model.hpp"

namespace boram::cli {
namespace validate_cmd {

using namespace boram::workflow;

struct ValidateOptions {
  std::vector<std::string> logs, params;
  std::string wheel, trace, plot;
  bool json = false;
};

nlohmann::json comparison_json(const SpeedComparison& c) {
  nlohmann::json j;
  j["fit_percent"] = c.fit_percent;
  j["rmse_rad_s"] = c.rmse_rad_s;
  j["samples"] = c.samples;
  j["residual"] = {
      {"autocorrelation_max", c.autocorrelation_max}, {"bound_99", c.bound_99}, {"white", c.white}};
  return j;
}

constexpr std::string_view kTraceHeader =
    "log,t_s,duty,theta_measured_rad,theta_predicted_rad,w_measured_rad_s,w_predicted_rad_s";

std::string trace_csv(const ValidationAnalysis& a) {
  std::string out = std::string(kTraceHeader) + "\n";
  for (std::size_t k = 0; k < a.logs.size(); ++k) {
    const LogValidation& v = a.logs[k];
    for (std::size_t i = 0; i < v.run.t_s.size(); ++i) {
      auto num = [](double x) {
        return std::isfinite(x) ? fmt::format("{:.9g}", x) : std::string();
      };
      out += fmt::format("{},{:.6f},{:.6g},{:.9g},{:.9g},{},{}\n", k, v.run.t_s[i], v.run.duty[i],
                         v.run.angle_rad[i], v.predicted.angle_rad[i],
                         num(v.measured_speed_rad_s[i]), num(v.predicted_speed_rad_s[i]));
    }
  }
  return out;
}

int run(const ValidateOptions& o) {
  ParamSet params = ParamSet::load(o.params);
  print_warnings(params.warnings());
  std::vector<Log> logs = read_input_logs(o.logs);
  std::optional<std::string> wheel;
  if (!o.wheel.empty()) wheel = o.wheel;
  ValidationAnalysis a = validate_model(logs, params, wheel);
  print_warnings(a.warnings);
  if (!o.trace.empty()) {
    write_file_atomically(o.trace, trace_csv(a));
    announce_written(o.trace);
  }
  if (!o.plot.empty()) {
    std::vector<figures::ValidationTrace> traces;
    for (const LogValidation& v : a.logs) {
      traces.push_back({v.path, v.run.t_s, v.measured_speed_rad_s, v.predicted_speed_rad_s,
                        v.run.duty, v.comparison.fit_percent});
    }
    write_plot(figures::validation(traces, params.files()), o.plot);
  }
  if (o.json) {
    nlohmann::json j = comparison_json(a.pooled);
    j["wheel"] = a.logs.front().wheel;
    j["drive_model"] = a.drive_description;
    j["speed_estimator"] = fmt::format("centred difference over +-{} s ({} rows)",
                                       kValidationHalfWindow_s, a.logs.front().half_window_rows);
    // The residual against what the encoder alone would leave.
    j["quantisation_floor"] = {{"rmse_rad_s", a.pooled_floor_rmse_rad_s},
                               {"rmse_over_floor", a.pooled_rmse_over_floor},
                               {"tolerance", kFloorTolerance},
                               {"at_the_floor", a.at_the_floor}};
    j["logs"] = nlohmann::json::array();
    for (const LogValidation& v : a.logs) {
      nlohmann::json lj = comparison_json(v.comparison);
      lj["log"] = v.path;
      lj["wheel"] = v.wheel;
      lj["quantisation_floor"] = {{"rmse_rad_s", v.floor.rmse_rad_s},
                                  {"rmse_spread_rad_s", v.floor.rmse_spread_rad_s},
                                  {"rmse_over_floor", v.rmse_over_floor}};
      j["logs"].push_back(lj);
    }
    print_json(j);
    return 0;
  }
  fmt::print(
      "Validation: the model of {} (drive: {}) simulated open loop under each log's duties\n"
      "wheel speed: centred difference over +-{} s ({} rows), alike for measured and "
      "predicted\n\n",
      params.files(), a.drive_description, kValidationHalfWindow_s,
      a.logs.front().half_window_rows);
  fmt::print("{:<40} {:>6} {:>10} {:>12} {:>12} {:>8} {:>12} {:>9} {:>6}\n", "log", "wheel",
             "fit [%]", "RMSE [rad/s]", "floor", "/ floor", "max |r_k|", "99 % bnd", "white");
  for (const LogValidation& v : a.logs) {
    const SpeedComparison& c = v.comparison;
    fmt::print("{:<40} {:>6} {:>10.2f} {:>12.4g} {:>12.4g} {:>8.2f} {:>12.3f} {:>9.3f} {:>6}\n",
               v.path, v.wheel, c.fit_percent, c.rmse_rad_s, v.floor.rmse_rad_s, v.rmse_over_floor,
               c.autocorrelation_max, c.bound_99, c.white ? "yes" : "no");
  }
  if (a.logs.size() > 1) {
    fmt::print("{:<40} {:>6} {:>10.2f} {:>12.4g} {:>12.4g} {:>8.2f}\n", "all", "",
               a.pooled.fit_percent, a.pooled.rmse_rad_s, a.pooled_floor_rmse_rad_s,
               a.pooled_rmse_over_floor);
  }
  fmt::print(
      "\nfloor: the RMSE the model itself would leave through this encoder (its prediction "
      "quantised at 8 phases). {} ({:.2f} times the floor; a right model stays within {:.1f})\n",
      a.at_the_floor ? "The model explains the runs down to the encoder's quantisation"
                     : "The runs hold behaviour the model does not explain",
      a.pooled_rmse_over_floor, kFloorTolerance);
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<ValidateOptions>();
  CLI::App* sub = root.add_subcommand(
      "validate",
      "Judge the identified model on runs it was not fitted on: simulate the wheel under each "
      "log's recorded duties, open loop, and compare speeds (fit %, residual whiteness)");
  reads_files(
      sub->add_option("logs", opts->logs, "Torque-speed or validation logs (CSV, boram-log/1)")
          ->required());
  reads_files(
      sub->add_option("--params", opts->params,
                      "Parameter files describing the model (motor, [drive_model], friction)")
          ->required());
  sub->add_option("--wheel", opts->wheel, "left or right (default: the one that turned the most)")
      ->check(CLI::IsMember({"left", "right"}));
  writes_file(
      sub->add_option(
          "-o,--trace", opts->trace,
          "Write the measured and predicted angle and speed, one row per log row (CSV)"),
      output_kinds::csv("a trace CSV written by boram validate", std::string(kTraceHeader)));
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  add_plot_option(sub, opts->plot, "measured against predicted wheel speed, and the residual");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(40, setup);

}  // namespace validate_cmd
}  // namespace boram::cli
