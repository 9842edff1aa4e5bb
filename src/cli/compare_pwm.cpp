// boram compare-pwm LOG... : the paper's choice of PWM frequency (section 6.2,
// Table 3) from data. Every step of every log is fitted as in `boram fit
// torque-speed`; per PWM frequency, the relative spread of the curves'
// slopes (an ideal motor's are all -K^2/R); per frequency, the motor-and-drive
// model cross-validated (2-fold over steps, or on validation logs of that
// frequency given among the logs). The frequency whose model predicts its
// held-out data best is recommended (the smallest spread when one cannot be
// cross-validated), with its reference curve's K and R.
#include "workflow/compare_pwm.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/motor_fit_common.hpp"
#include "cli/paths.hpp"
#include "cli/plot_option.hpp"
#include "core/error.hpp"
#include "present/figures.hpp"
#include "workflow/torque_speed.hpp"

namespace boram::cli {
namespace compare_pwm_cmd {

nlohmann::json comparison_json(const SpeedComparison& c) {
  return {{"fit_percent", c.fit_percent},
          {"rmse_rad_s", c.rmse_rad_s},
          {"samples", c.samples},
          {"residual",
           {{"autocorrelation_max", c.autocorrelation_max},
            {"bound_99", c.bound_99},
            {"white", c.white}}}};
}

nlohmann::json validation_json(const workflow::PwmFrequency& f) {
  if (!f.validation) return {{"refused", f.validation_refused}};
  const workflow::CrossValidation& cv = *f.validation;
  nlohmann::json j = comparison_json(cv.pooled);
  j["method"] = cv.method;
  j["speed_estimator"] =
      fmt::format("centred difference over +-{} s", workflow::kValidationHalfWindow_s);
  if (!cv.split_time_s.empty()) j["split_time_s"] = cv.split_time_s;
  j["folds"] = nlohmann::json::array();
  for (const workflow::CrossValidationFold& fold : cv.folds) {
    nlohmann::json fj = comparison_json(fold.comparison);
    fj["fitted_on"] = fold.fitted_on;
    fj["held_out"] = fold.held_out;
    fj["structure"] = to_string(fold.structure);
    fj["K_Nm_per_A"] = fold.K_Nm_per_A;
    fj["R_ohm"] = fold.R_ohm;
    fj["training_rmse_counts"] = fold.training_rmse_counts;
    j["folds"].push_back(fj);
  }
  return j;
}

int run(const MotorFitOptions& o) {
  std::optional<ParamSet> params = load_params(o);
  const ParamSet* p = params ? &*params : nullptr;
  Mechanics mech = workflow::resolve_mechanics(mechanics_request(o), p, true);
  std::vector<Log> torque_speed_logs, validation_logs;
  for (Log& log : read_logs(o.logs, p)) {
    (log.experiment == "validation" ? validation_logs : torque_speed_logs)
        .push_back(std::move(log));
  }
  if (torque_speed_logs.empty()) {
    throw Error(
        fmt::format("{}: compare-pwm needs torque-speed logs (validation logs are only "
                    "held out)",
                    o.logs.front()));
  }
  workflow::TorqueSpeedAnalysis analysis =
      workflow::analyse_torque_speed(torque_speed_logs, wheel_request(o), p, mech);
  print_warnings(analysis.warnings);
  workflow::PwmComparison cmp = workflow::compare_pwm(analysis.curves, analysis.dead_band_steps);
  workflow::PwmValidationRequest vr;
  vr.wheel = wheel_request(o);
  vr.mech.inertia_kgm2 = mech.inertia_kgm2;
  vr.mech.friction_torque_Nm = mech.friction_torque_Nm;
  if (p != nullptr) {
    vr.mech.viscous_friction_Nm_s_per_rad =
        p->optional_number("motor.viscous_friction_Nm_s_per_rad").value_or(0);
  }
  if (cmp.recommended) {
    workflow::validate_pwm(cmp, torque_speed_logs, validation_logs, p, vr);
    print_warnings(cmp.warnings);
  }
  if (!cmp.recommended) {
    throw Error(
        "compare-pwm needs at least two curves (steps) at one PWM frequency to measure "
        "the spread of their slopes");
  }
  const workflow::PwmFrequency& best = cmp.frequencies[*cmp.recommended];
  if (cmp.frequencies.size() < 2) {
    print_warnings({fmt::format("only one PWM frequency ({:g} Hz) in the logs: nothing to compare",
                                best.pwm_hz)});
  }
  const TorqueSpeedCurve& ref = best.curves[best.reference];
  if (!o.plot.empty()) {
    write_plot(figures::compare_pwm(workflow::figure_groups(cmp), figures::file_names(o.logs)),
               o.plot);
  }
  if (o.json) {
    nlohmann::json j;
    j["recommended_pwm_hz"] = hz_json(best.pwm_hz);
    j["recommended_by"] = cmp.recommended_by;
    j["smallest_spread_pwm_hz"] = hz_json(cmp.frequencies[*cmp.smallest_spread].pwm_hz);
    j["viscous_friction_Nm_s_per_rad"] = vr.mech.viscous_friction_Nm_s_per_rad;
    j["warnings"] = cmp.warnings;
    j["reference_duty"] = ref.duty;
    j["K_Nm_per_A"] = ref.K_Nm_per_A;
    j["K_Nm_per_A_stddev"] = ref.K_Nm_per_A_stddev;
    j["R_ohm"] = ref.R_ohm;
    j["R_ohm_stddev"] = ref.R_ohm_stddev;
    j["inertia_kgm2"] = mech.inertia_kgm2;
    j["friction_torque_Nm"] = mech.friction_torque_Nm;
    j["frequencies"] = nlohmann::json::array();
    for (const workflow::PwmFrequency& f : cmp.frequencies) {
      nlohmann::json fj;
      fj["pwm_hz"] = hz_json(f.pwm_hz);
      if (std::isfinite(f.slope_spread)) {
        fj["slope_spread"] = f.slope_spread;
      } else {
        fj["slope_spread"] = nullptr;
      }
      if (f.validation) {
        fj["validated_fit_percent"] = f.validation->pooled.fit_percent;
      } else {
        fj["validated_fit_percent"] = nullptr;
      }
      fj["validation"] = validation_json(f);
      const TorqueSpeedCurve& r = f.curves[f.reference];
      fj["reference_duty"] = r.duty;
      fj["K_Nm_per_A"] = r.K_Nm_per_A;
      fj["R_ohm"] = r.R_ohm;
      fj["curves"] = nlohmann::json::array();
      for (const auto& c : f.curves) fj["curves"].push_back(curve_json(c));
      fj["dead_band_steps"] = nlohmann::json::array();
      for (const auto& b : f.dead_band_steps) fj["dead_band_steps"].push_back(dead_band_json(b));
      j["frequencies"].push_back(fj);
    }
    print_json(j);
    return 0;
  }
  fmt::print(
      "PWM frequency comparison (the paper's Table 3 from data), J = {:.6g} kg m^2, "
      "tau_f = {:.6g} N m\n\n",
      mech.inertia_kgm2, mech.friction_torque_Nm);
  fmt::print("{:>10} {:>7} {:>14} {:>14} {:>10} {:>12} {:>10}\n", "PWM [Hz]", "curves",
             "slope spread", "validated fit", "ref duty", "K [N m/A]", "R [ohm]");
  for (const workflow::PwmFrequency& f : cmp.frequencies) {
    const TorqueSpeedCurve& r = f.curves[f.reference];
    fmt::print("{:>10g} {:>7} {:>14} {:>14} {:>10.3f} {:>12.5g} {:>10.5g}{}\n", f.pwm_hz,
               f.curves.size(),
               std::isfinite(f.slope_spread) ? fmt::format("{:.4f}", f.slope_spread) : "-",
               f.validation ? fmt::format("{:.2f} %", f.validation->pooled.fit_percent) : "-",
               r.duty, r.K_Nm_per_A, r.R_ohm, &f == &best ? "  <- recommended" : "");
  }
  fmt::print(
      "\nvalidated fit: the motor-and-drive model (boram fit motor) fitted on part of the data "
      "and simulated open loop over the rest; wheel speed by a centred difference over +-{} "
      "s\n",
      workflow::kValidationHalfWindow_s);
  for (const workflow::PwmFrequency& f : cmp.frequencies) {
    if (!f.validation) {
      fmt::print("{:>10g} Hz: not cross-validated: {}\n", f.pwm_hz, f.validation_refused);
      continue;
    }
    fmt::print("{:>10g} Hz: {}, pooled fit {:.2f} % (RMSE {:.4g} rad/s)\n", f.pwm_hz,
               f.validation->method, f.validation->pooled.fit_percent,
               f.validation->pooled.rmse_rad_s);
    for (const workflow::CrossValidationFold& fold : f.validation->folds) {
      fmt::print("             fitted on {} ({}, K = {:.5g} N m/A, R = {:.5g} ohm)\n",
                 fold.fitted_on, to_string(fold.structure), fold.K_Nm_per_A, fold.R_ohm);
      fmt::print("             held out  {}: fit {:.2f} %\n", fold.held_out,
                 fold.comparison.fit_percent);
    }
  }
  for (const workflow::PwmFrequency& f : cmp.frequencies) {
    fmt::print("\n{:g} Hz:\n", f.pwm_hz);
    print_curve_table(f.curves, f.reference);
    print_dead_band_steps(f.dead_band_steps, mech);
  }
  double top_fit = -std::numeric_limits<double>::infinity();
  for (const workflow::PwmFrequency& f : cmp.frequencies) {
    if (f.validation) top_fit = std::max(top_fit, f.validation->pooled.fit_percent);
  }
  const std::string by =
      cmp.recommended_by == "validated_fit"
          ? fmt::format("best validated fit {:.2f} %; smallest slope spread at {:g} Hz",
                        best.validation->pooled.fit_percent,
                        cmp.frequencies[*cmp.smallest_spread].pwm_hz)
      : cmp.recommended_by == "validated_fit_tie_slope_spread"
          ? fmt::format(
                "validated fits within {:g} points of the best ({:.2f} %): the smallest "
                "slope spread {:.4f} among them",
                workflow::kValidatedFitTie_percent, top_fit, best.slope_spread)
          : fmt::format("smallest slope spread {:.4f}", best.slope_spread);
  fmt::print(
      "\nrecommended: {:g} Hz ({}); reference curve duty {:.3f}: K = {:.5g} N m/A, R = {:.5g} "
      "ohm\n",
      best.pwm_hz, by, ref.duty, ref.K_Nm_per_A, ref.R_ohm);
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<MotorFitOptions>();
  CLI::App* sub = root.add_subcommand(
      "compare-pwm",
      "Compare torque-speed logs taken at different PWM frequencies: fit every step, measure "
      "the spread of the slopes per frequency, cross-validate the motor-and-drive model per "
      "frequency, recommend the one whose model predicts best");
  reads_files(
      sub->add_option("logs", opts->logs,
                      "Torque-speed logs (CSV, boram-log/1) with pwm_hz metadata, and optionally "
                      "validation logs (held out for their frequency's model)")
          ->required());
  bind_motor_fit_flags(*sub, *opts, false);
  add_plot_option(sub, opts->plot, "the torque-speed lines per frequency and their slopes");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(30, setup);

}  // namespace compare_pwm_cmd
}  // namespace boram::cli
