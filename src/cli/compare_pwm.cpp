// boram compare-pwm LOG... : the paper's choice of PWM frequency (section 6.2,
// Table 3) from data. Every step of every log is fitted as in `boram fit
// torque-speed`; per PWM frequency, the relative spread of the curves'
// slopes (an ideal motor's are all -K^2/R); the frequency with the smallest
// spread is recommended, with its reference curve's K and R.
#include "workflow/compare_pwm.hpp"

#include <fmt/format.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/motor_fit_common.hpp"
#include "cli/plot_option.hpp"
#include "core/error.hpp"
#include "io/figures.hpp"
#include "workflow/torque_speed.hpp"

namespace boram::cli {
namespace {

int run(const MotorFitOptions& o) {
  std::optional<ParamSet> params = load_params(o);
  const ParamSet* p = params ? &*params : nullptr;
  Mechanics mech = workflow::resolve_mechanics(mechanics_request(o), p, true);
  workflow::TorqueSpeedAnalysis analysis =
      workflow::analyse_torque_speed(read_logs(o.logs, p), wheel_request(o), p, mech);
  print_warnings(analysis.warnings);
  const workflow::PwmComparison cmp = workflow::compare_pwm(analysis.curves);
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
    plot::write_figure(
        figures::compare_pwm(workflow::figure_groups(cmp), figures::file_names(o.logs)), o.plot);
  }
  if (o.json) {
    nlohmann::json j;
    j["recommended_pwm_hz"] = hz_json(best.pwm_hz);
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
      const TorqueSpeedCurve& r = f.curves[f.reference];
      fj["reference_duty"] = r.duty;
      fj["K_Nm_per_A"] = r.K_Nm_per_A;
      fj["R_ohm"] = r.R_ohm;
      fj["curves"] = nlohmann::json::array();
      for (const auto& c : f.curves) fj["curves"].push_back(curve_json(c));
      j["frequencies"].push_back(fj);
    }
    print_json(j);
    return 0;
  }
  fmt::print(
      "PWM frequency comparison (the paper's Table 3 from data), J = {:.6g} kg m^2, "
      "tau_f = {:.6g} N m\n\n",
      mech.inertia_kgm2, mech.friction_torque_Nm);
  fmt::print("{:>10} {:>7} {:>14} {:>10} {:>12} {:>10}\n", "PWM [Hz]", "curves", "slope spread",
             "ref duty", "K [N m/A]", "R [ohm]");
  for (const workflow::PwmFrequency& f : cmp.frequencies) {
    const TorqueSpeedCurve& r = f.curves[f.reference];
    fmt::print("{:>10g} {:>7} {:>14} {:>10.3f} {:>12.5g} {:>10.5g}{}\n", f.pwm_hz, f.curves.size(),
               std::isfinite(f.slope_spread) ? fmt::format("{:.4f}", f.slope_spread) : "-", r.duty,
               r.K_Nm_per_A, r.R_ohm, &f == &best ? "  <- recommended" : "");
  }
  for (const workflow::PwmFrequency& f : cmp.frequencies) {
    fmt::print("\n{:g} Hz:\n", f.pwm_hz);
    print_curve_table(f.curves, f.reference);
  }
  fmt::print(
      "\nrecommended: {:g} Hz (smallest slope spread {:.4f}); reference curve duty {:.3f}: "
      "K = {:.5g} N m/A, R = {:.5g} ohm\n",
      best.pwm_hz, best.slope_spread, ref.duty, ref.K_Nm_per_A, ref.R_ohm);
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<MotorFitOptions>();
  CLI::App* sub = root.add_subcommand(
      "compare-pwm",
      "Compare torque-speed logs taken at different PWM frequencies: fit every step, measure "
      "the spread of the slopes per frequency, recommend the most linear one");
  sub->add_option("logs", opts->logs, "Torque-speed logs (CSV, boram-log/1) with pwm_hz metadata")
      ->required();
  bind_motor_fit_flags(*sub, *opts, false);
  add_plot_option(sub, opts->plot, "the torque-speed lines per frequency and their slopes");
  sub->callback([opts, &exit_code] { exit_code = run(*opts); });
}

Registration registration(30, setup);

}  // namespace
}  // namespace boram::cli
