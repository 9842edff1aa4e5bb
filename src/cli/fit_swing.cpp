// boram fit swing LOG... --params PARAMS...: the body's inertia about its
// centre of gravity and the centre of gravity's distance from the axle, from
// swing tests (docs/swing.md, core/swing.hpp): one run with the files'
// body.cg_distance_m, or two set-ups (the plain body and a known added mass)
// without it.
#include <fmt/format.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/lqr_options.hpp"
#include "cli/paths.hpp"
#include "cli/plot_option.hpp"
#include "core/error.hpp"
#include "core/swing.hpp"
#include "formats/identified_params.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "present/figures.hpp"
#include "workflow/header_sensors.hpp"
#include "workflow/swing.hpp"

namespace boram::cli {
namespace fit_swing_cmd {

struct SwingOptionsCli {
  std::vector<std::string> logs, params;
  bool json = false;
  std::string write_params;
  std::string plot;
  LqrOptions lqr;  // the design the effect is shown on
};

// The LQR from the files' I and l and from the swing's (nullopt, and why,
// when the files do not describe the whole robot).
std::optional<SwingEffect> effect_of(const SwingFit& fit, const ParamSet& params,
                                     const LqrOptions& lqr, std::string& why_not) {
  try {
    return swing_effect(robot_params(params), fit, lqr.ts_s, lqr_weights(lqr));
  } catch (const Error& e) {
    why_not = e.what();
    return std::nullopt;
  }
}

void print_effect(const SwingEffect& e, const LqrOptions& lqr) {
  fmt::print(
      "\nWhat it changes: the LQR (ts {:g} s, the gains command's weights) from the files' "
      "I, l and from the swing's\n",
      lqr.ts_s);
  fmt::print("{:<10} {:>10} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>8} {:>10}\n", "", "I", "l",
             "K_x", "K_theta", "K_xdot", "K_thdot", "GM low", "GM up", "PM [deg]");
  auto row = [](const char* what, const RobotParams& p, const BalanceDesign& d) {
    fmt::print(
        "{:<10} {:>10.5g} {:>9.4g} {:>9.4g} {:>9.4g} {:>9.4g} {:>8.4g} {:>8.3f} {:>8.3f} "
        "{:>10.1f}\n",
        what, p.body_inertia_kgm2, p.body_cg_distance_m, d.K(0), d.K(1), d.K(2), d.K(3),
        d.margins.gain_margin_lower, d.margins.gain_margin_upper, d.margins.phase_margin_deg);
  };
  row("files", e.files, e.before);
  row("swing", e.measured, e.after);
  if (e.files_gains_on_measured) {
    const LoopMargins& m = *e.files_gains_on_measured;
    fmt::print(
        "the files' gains on the swing's body: gain margins {:.3f} to {:.3f}, phase margin "
        "{:.1f} deg, delay margin {:.1f} ms\n",
        m.gain_margin_lower, m.gain_margin_upper, m.phase_margin_deg, 1e3 * m.delay_margin_s);
  } else {
    fmt::print("the files' gains on the swing's body: the loop is NOT stable\n");
  }
  fmt::print("delay margin {:.1f} ms (files) and {:.1f} ms (swing)\n",
             1e3 * e.before.margins.delay_margin_s, 1e3 * e.after.margins.delay_margin_s);
}

nlohmann::json design_json(const RobotParams& p, const BalanceDesign& d) {
  return {{"inertia_kgm2", p.body_inertia_kgm2},
          {"cg_distance_m", p.body_cg_distance_m},
          {"K", {d.K(0), d.K(1), d.K(2), d.K(3)}},
          {"gain_margin_lower", d.margins.gain_margin_lower},
          {"gain_margin_upper", d.margins.gain_margin_upper},
          {"phase_margin_deg", d.margins.phase_margin_deg},
          {"delay_margin_s", d.margins.delay_margin_s}};
}

void print_human(const workflow::SwingAnalysis& a, const ParamSet& params) {
  const SwingFit& f = a.fit;
  fmt::print("Swing fit of {} run{} ({}; +- one standard deviation)\n", f.runs.size(),
             f.runs.size() == 1 ? "" : "s",
             f.cg_identified ? "two set-ups: I and l together"
                             : fmt::format("l = {:.5g} m from {}", f.cg_distance_m,
                                           params.where("body.cg_distance_m")));
  fmt::print("\n{:<34} {:>14} {:>12}\n", "", "value", "+-");
  auto row = [](const std::string& what, double v, double sd) {
    fmt::print("{:<34} {:>14.5g} {:>12.2g}\n", what, v, sd);
  };
  row("I, about the CG [kg m^2]", f.inertia_kgm2, f.inertia_kgm2_stddev);
  row("l, axle to CG [m]", f.cg_distance_m, f.cg_distance_m_stddev);
  row("I + M l^2, about the axle [kg m^2]", f.axle_inertia_kgm2, f.axle_inertia_kgm2_stddev);
  row("pendulum, with the drives [kg m^2]", f.swing_inertia_kgm2, f.swing_inertia_kgm2_stddev);
  row("M g l [N m]", f.gravity_moment_Nm, f.gravity_moment_Nm_stddev);
  row("Coulomb friction, both drives [N m]", f.friction_torque_Nm, f.friction_torque_Nm_stddev);
  if (f.viscous) {
    row("viscous friction [N m s/rad]", f.viscous_friction_Nm_s_per_rad,
        f.viscous_friction_Nm_s_per_rad_stddev);
  }
  if (f.gyro_used) row("gyro scale", f.gyro_scale, f.gyro_scale_stddev);
  fmt::print(
      "\nviscous friction {} (chi-square {:.1f} lower with it; kept above 10.83, p = 0.001)\n",
      f.viscous ? "kept" : "not needed", std::max(f.viscous_chi2_drop, 0.0));
  fmt::print("chi-square per degree of freedom {:.3f}, residual lag-1 autocorrelation {:.2f}\n",
             f.chi2_per_dof, f.residual_lag1_autocorrelation);
  std::size_t w = 32;
  for (const SwingRunFit& r : f.runs) w = std::max(w, r.name.size() + 1);
  fmt::print("\n{:<{}} {:>9} {:>9} {:>9} {:>9} {:>8} {:>10} {:>10}\n", "log", w, "added kg", "at m",
             "from s", "to s", "held at", "enc RMS", "gyro RMS");
  fmt::print("{:<{}} {:>9} {:>9} {:>9} {:>9} {:>8} {:>10} {:>10}\n", "", w, "", "", "", "", "[rad]",
             "[counts]", "[rad/s]");
  for (const SwingRunFit& r : f.runs) {
    fmt::print("{:<{}} {:>9.4g} {:>9.4g} {:>9.3f} {:>9.3f} {:>8.3f} {:>10.3f} {:>10.3g}\n", r.name,
               w, r.added_mass_kg, r.added_mass_distance_m, r.start_s, r.end_s, r.deflection_rad,
               r.enc_rms_rad / r.encoder_quantum_rad, r.gyro_rms_rad_s);
  }
  fmt::print(
      "\nThe stopwatch method (zero-crossing periods, small-angle pendulum) gives I = {:.5g} "
      "kg m^2, l = {:.5g} m.\n",
      a.period.inertia_kgm2, a.period.cg_distance_m);
}

int run(const SwingOptionsCli& o) {
  ParamSet params = ParamSet::load(o.params);
  print_warnings(params.warnings());
  std::vector<Log> logs = read_input_logs(o.logs);
  const workflow::SwingAnalysis a = workflow::analyse_swing(logs, params);
  print_warnings(a.warnings);
  const SwingFit& f = a.fit;
  if (!o.plot.empty()) {
    write_plot(figures::swing(f, figures::file_names(o.logs)), o.plot);
  }
  std::string no_effect;
  const std::optional<SwingEffect> effect = effect_of(f, params, o.lqr, no_effect);

  if (!o.write_params.empty()) {
    IdentifiedUpdate update;
    update.values = {{"body.inertia_kgm2", f.inertia_kgm2},
                     {"body.inertia_kgm2_stddev", f.inertia_kgm2_stddev},
                     {"body.cg_distance_m", f.cg_distance_m}};
    // Given l (one set-up): its deviation is the files' own, so that a
    // deviation an earlier two-set-up fit wrote does not stay beside it.
    update.values.push_back(
        {"body.cg_distance_m_stddev",
         f.cg_identified ? f.cg_distance_m_stddev
                         : params.optional_number("body.cg_distance_m_stddev").value_or(0)});
    print_warnings(workflow::record_encoder_cpr(update, logs));
    update.provenance_name = "swing";
    std::string names;
    for (const std::string& p : o.logs) names += (names.empty() ? "" : ", ") + p;
    update.provenance = {{"logs", names},
                         {"params", params.files()},
                         {"command", invocation()},
                         {"boram_version", std::string(BORAM_VERSION)},
                         {"cg_identified", std::string(f.cg_identified ? "yes" : "no")},
                         {"axle_inertia_kgm2", f.axle_inertia_kgm2},
                         {"swing_inertia_kgm2", f.swing_inertia_kgm2},
                         {"friction_torque_Nm", f.friction_torque_Nm},
                         {"chi2_per_dof", f.chi2_per_dof}};
    write_identified_params(o.write_params, update);
  }

  if (o.json) {
    nlohmann::json j;
    j["inertia_kgm2"] = f.inertia_kgm2;
    j["inertia_kgm2_stddev"] = f.inertia_kgm2_stddev;
    j["cg_distance_m"] = f.cg_distance_m;
    j["cg_distance_m_stddev"] = f.cg_distance_m_stddev;
    j["cg_identified"] = f.cg_identified;
    j["axle_inertia_kgm2"] = f.axle_inertia_kgm2;
    j["axle_inertia_kgm2_stddev"] = f.axle_inertia_kgm2_stddev;
    j["swing_inertia_kgm2"] = f.swing_inertia_kgm2;
    j["swing_inertia_kgm2_stddev"] = f.swing_inertia_kgm2_stddev;
    j["gravity_moment_Nm"] = f.gravity_moment_Nm;
    j["gravity_moment_Nm_stddev"] = f.gravity_moment_Nm_stddev;
    j["friction_torque_Nm"] = f.friction_torque_Nm;
    j["friction_torque_Nm_stddev"] = f.friction_torque_Nm_stddev;
    j["viscous"] = f.viscous;
    j["viscous_friction_Nm_s_per_rad"] = f.viscous_friction_Nm_s_per_rad;
    j["viscous_friction_Nm_s_per_rad_stddev"] = f.viscous_friction_Nm_s_per_rad_stddev;
    j["viscous_chi2_drop"] = f.viscous_chi2_drop;
    j["gyro_used"] = f.gyro_used;
    j["gyro_scale"] = f.gyro_scale;
    j["gyro_scale_stddev"] = f.gyro_scale_stddev;
    j["chi2_per_dof"] = f.chi2_per_dof;
    j["residual_lag1_autocorrelation"] = f.residual_lag1_autocorrelation;
    j["iterations"] = f.iterations;
    j["converged"] = f.converged;
    j["period_method"] = {{"inertia_kgm2", a.period.inertia_kgm2},
                          {"cg_distance_m", a.period.cg_distance_m},
                          {"period_s", a.period.period_s}};
    nlohmann::json runs = nlohmann::json::array();
    for (const SwingRunFit& r : f.runs) {
      runs.push_back({{"log", r.name},
                      {"added_mass_kg", r.added_mass_kg},
                      {"added_mass_distance_m", r.added_mass_distance_m},
                      {"start_s", r.start_s},
                      {"end_s", r.end_s},
                      {"deflection_rad", r.deflection_rad},
                      {"zero_crossings", r.zero_crossings},
                      {"period_s", r.period_s},
                      {"gyro_bias_rad_s", r.gyro_bias_rad_s},
                      {"enc_rms_rad", r.enc_rms_rad},
                      {"enc_rms_counts", r.enc_rms_rad / r.encoder_quantum_rad},
                      {"gyro_rms_rad_s", r.gyro_rms_rad_s},
                      {"wheel_disagreement_rad", r.wheel_disagreement_rad}});
    }
    j["runs"] = runs;
    if (effect) {
      j["effect"] = {{"ts_s", o.lqr.ts_s},
                     {"files", design_json(effect->files, effect->before)},
                     {"swing", design_json(effect->measured, effect->after)}};
      if (effect->files_gains_on_measured) {
        const LoopMargins& m = *effect->files_gains_on_measured;
        j["effect"]["files_gains_on_swing"] = {{"gain_margin_lower", m.gain_margin_lower},
                                               {"gain_margin_upper", m.gain_margin_upper},
                                               {"phase_margin_deg", m.phase_margin_deg},
                                               {"delay_margin_s", m.delay_margin_s}};
      } else {
        j["effect"]["files_gains_on_swing"] = nullptr;
      }
    }
    j["params"] = params.files();
    if (!o.write_params.empty()) j["params_file"] = o.write_params;
    print_json(j);
  } else {
    print_human(a, params);
    if (effect) {
      print_effect(*effect, o.lqr);
    } else {
      fmt::print("\nWhat it changes: not shown ({})\n", no_effect);
    }
  }
  if (!o.write_params.empty()) {
    announce_written(o.write_params,
                     fmt::format("layer it after your parameter file: boram gains robot.toml {}",
                                 o.write_params));
  }
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<SwingOptionsCli>();
  CLI::App& fit = group(root, "fit", "Identify actuator parameters from logged experiments");
  CLI::App* sub = fit.add_subcommand(
      "swing",
      "Identify the body's inertia I and centre of gravity l from swing tests: the robot held "
      "by its axle, wheels clamped, the body swinging below (one run with a known l, or the "
      "plain body and the body with a known added mass)");
  reads_files(sub->add_option("logs", opts->logs, "Swing logs (boram-log/1 CSV)")->required());
  reads_files(sub->add_option("--params", opts->params,
                              "Parameter files: body.mass_kg, wheel, motor.inertia_kgm2 (the "
                              "drop-weight J), and body.cg_distance_m for a single set-up")
                  ->required());
  add_lqr_options(*sub, opts->lqr);
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  writes_file(sub->add_option("--write-params", opts->write_params,
                              "Write body.inertia_kgm2, body.cg_distance_m and their standard "
                              "deviations to this file of identified parameters (created, or "
                              "updated if it is one; never a hand-written file)"),
              output_kinds::identified_params());
  add_plot_option(sub, opts->plot,
                  "each run's body angle, measured and as the fitted pendulum swings it, and the "
                  "residual");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(24, setup);

}  // namespace fit_swing_cmd
}  // namespace boram::cli
