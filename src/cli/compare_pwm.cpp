// boram compare-pwm LOG... : the paper's choice of PWM frequency (section 6.2,
// Table 3) from data. Every step of every log is fitted as in `boram fit
// torque-speed`; per PWM frequency, the relative spread of the curves'
// slopes (an ideal motor's are all -K^2/R); the frequency with the smallest
// spread is recommended, with its reference curve's K and R.
#include <fmt/format.h>

#include <cmath>
#include <map>
#include <nlohmann/json.hpp>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/motor_fit_common.hpp"
#include "cli/plot_option.hpp"
#include "core/error.hpp"
#include "io/figures.hpp"

namespace boram::cli {
namespace {

struct Frequency {
  double pwm_hz = 0;
  std::vector<TorqueSpeedCurve> curves;
  std::size_t reference = 0;
  double spread = 0;
};

int run(const MotorFitOptions& o) {
  std::optional<ParamSet> params = load_params(o);
  const ParamSet* p = params ? &*params : nullptr;
  Mechanics mech = resolve_mechanics(o, p, true);
  std::map<long long, Frequency> by_hz;
  for (const TorqueSpeedRun& run : torque_speed_runs(o, p)) {
    if (!(run.pwm_hz > 0)) {
      throw Error(
          fmt::format("{}: missing metadata 'pwm_hz' (and no drive.pwm_hz in the "
                      "parameter files): compare-pwm groups the curves by frequency",
                      run.source));
    }
    TorqueSpeedFit fit = fit_torque_speed(run, mech);
    print_warnings(fit.warnings);
    Frequency& f = by_hz[std::llround(run.pwm_hz)];
    f.pwm_hz = run.pwm_hz;
    f.curves.insert(f.curves.end(), fit.curves.begin(), fit.curves.end());
  }
  const Frequency* best = nullptr;
  for (auto& [hz, f] : by_hz) {
    f.reference = reference_curve(f.curves);
    f.spread = f.curves.size() >= 2 ? slope_spread(f.curves) : NAN;
    if (f.curves.size() >= 2 && (best == nullptr || f.spread < best->spread)) best = &f;
  }
  if (best == nullptr) {
    throw Error(
        "compare-pwm needs at least two curves (steps) at one PWM frequency to measure "
        "the spread of their slopes");
  }
  if (by_hz.size() < 2) {
    print_warnings({fmt::format("only one PWM frequency ({:g} Hz) in the logs: nothing to compare",
                                best->pwm_hz)});
  }
  const TorqueSpeedCurve& ref = best->curves[best->reference];
  if (!o.plot.empty()) {
    std::vector<figures::PwmGroup> groups;
    for (const auto& [hz, f] : by_hz) {
      groups.push_back({f.pwm_hz, f.curves, f.reference, f.spread, &f == best});
    }
    plot::write_figure(figures::compare_pwm(groups, figures::file_names(o.logs)), o.plot);
  }
  if (o.json) {
    nlohmann::json j;
    j["recommended_pwm_hz"] = hz_json(best->pwm_hz);
    j["reference_duty"] = ref.duty;
    j["K_Nm_per_A"] = ref.K_Nm_per_A;
    j["K_Nm_per_A_stddev"] = ref.K_Nm_per_A_stddev;
    j["R_ohm"] = ref.R_ohm;
    j["R_ohm_stddev"] = ref.R_ohm_stddev;
    j["inertia_kgm2"] = mech.inertia_kgm2;
    j["friction_torque_Nm"] = mech.friction_torque_Nm;
    j["frequencies"] = nlohmann::json::array();
    for (const auto& [hz, f] : by_hz) {
      nlohmann::json fj;
      fj["pwm_hz"] = hz_json(f.pwm_hz);
      if (std::isfinite(f.spread)) {
        fj["slope_spread"] = f.spread;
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
  for (const auto& [hz, f] : by_hz) {
    const TorqueSpeedCurve& r = f.curves[f.reference];
    fmt::print("{:>10g} {:>7} {:>14} {:>10.3f} {:>12.5g} {:>10.5g}{}\n", f.pwm_hz, f.curves.size(),
               std::isfinite(f.spread) ? fmt::format("{:.4f}", f.spread) : "-", r.duty,
               r.K_Nm_per_A, r.R_ohm, &f == best ? "  <- recommended" : "");
  }
  for (const auto& [hz, f] : by_hz) {
    fmt::print("\n{:g} Hz:\n", f.pwm_hz);
    print_curve_table(f.curves, f.reference);
  }
  fmt::print(
      "\nrecommended: {:g} Hz (smallest slope spread {:.4f}); reference curve duty {:.3f}: "
      "K = {:.5g} N m/A, R = {:.5g} ohm\n",
      best->pwm_hz, best->spread, ref.duty, ref.K_Nm_per_A, ref.R_ohm);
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
