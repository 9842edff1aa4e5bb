// boram fit drop-weight LOG: the actuator assembly's inertia J and Coulomb
// friction tau_f from one drop-weight run (the seed paper's section 6.1,
// eqs. 23-25), fitted on the encoder angle itself (core/drop_weight.hpp).
#include <fmt/format.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/paths.hpp"
#include "cli/plot_option.hpp"
#include "cli/ranges.hpp"
#include "core/drop_weight.hpp"
#include "core/error.hpp"
#include "formats/identified_params.hpp"
#include "formats/log.hpp"
#include "present/figures.hpp"
#include "workflow/drop_weight.hpp"
#include "workflow/header_sensors.hpp"

namespace boram::cli {
namespace fit_drop_weight_cmd {

struct DropWeightOptionsCli {
  std::string log;
  workflow::DropWeightRequest request;  // the flags; its defaults are the command's
  bool json = false;
  std::string write_params;
  std::string plot;
};

void print_human(const DropWeightFit& f, const Log& log, const std::string& wheel,
                 const DropWeightSetup& s) {
  fmt::print(
      "Drop-weight fit of {} ({} wheel, turning {}): m_w = {} kg, r_p = {} m, g = {} m/s^2\n",
      log.path, wheel, f.direction > 0 ? "forwards (counts up)" : "backwards (counts down)",
      s.load_mass_kg, s.pulley_radius_m, s.gravity_m_s2);
  fmt::print("(the seed paper's Table 2 layout; +- one standard deviation)\n\n");
  fmt::print("{:<16} {:>18} {:>18} {:>14} {:>14} {:>14}\n", "", "w_accel [rad/s^2]",
             "w_decel [rad/s^2]", "tau_g [N m]", "tau_f [N m]", "J [kg m^2]");
  fmt::print("{:<16} {:>18.5g} {:>18.5g} {:>14.5g} {:>14.5g} {:>14.5g}\n",
             fmt::format("Motor ({})", wheel), f.accel_rad_s2, f.decel_rad_s2, f.tau_g_Nm,
             f.friction_torque_Nm, f.inertia_kgm2);
  fmt::print("{:<16} {:>18.2g} {:>18.2g} {:>14.2g} {:>14.2g} {:>14.2g}\n\n", "  +-",
             f.accel_rad_s2_stddev, f.decel_rad_s2_stddev, f.tau_g_Nm_stddev,
             f.friction_torque_Nm_stddev, f.inertia_kgm2_stddev);
  fmt::print(
      "phases: rest {} samples, release at {:.5f} +- {:.2g} s; accelerating {} samples, "
      "detach at {:.5f} +- {:.2g} s;\n        coasting {} samples, stop at {:.5f} s; "
      "stopped {} samples\n",
      f.samples_rest, f.release_time_s, f.release_time_s_stddev, f.samples_accelerating,
      f.detach_time_s, f.detach_time_s_stddev, f.samples_coasting, f.stop_time_s,
      f.samples_stopped);
  fmt::print("friction: {}", drop_weight_friction_name(f.friction));
  if (f.friction == DropWeightFriction::kCoulombViscous) {
    fmt::print(", b = {:.5g} +- {:.2g} N m s/rad", f.viscous_friction_Nm_s_per_rad,
               f.viscous_friction_Nm_s_per_rad_stddev);
  }
  fmt::print(" (chosen by BIC and a likelihood-ratio test of b: p = {:.3g})\n", f.viscous_p_value);
  for (const DropWeightStructureFit& m : f.structures) {
    fmt::print("  {:<16} BIC {:>12.2f}  AIC {:>12.2f}  J {:.5g}  tau_f {:.5g}  b {:.3g}\n",
               drop_weight_friction_name(m.friction), m.bic, m.aic, m.inertia_kgm2,
               m.friction_torque_Nm, m.viscous_friction_Nm_s_per_rad);
  }
  fmt::print(
      "residual RMS {:.4g} rad = {:.3f} counts (quantisation alone: {:.3f}); "
      "Ceres converged in {} iterations{}\n",
      f.rmse_rad, f.rmse_rad / f.quantum_rad, 1 / std::sqrt(12.0), f.iterations,
      f.cell_likelihood ? " (least squares, then the quantiser's likelihood)" : " (least squares)");
}

int run(const DropWeightOptionsCli& o) {
  Log log = read_input_log(o.log);
  // A log of another named experiment is refused by the analysis; a "free"
  // one is fitted with a warning.
  workflow::DropWeightAnalysis a = workflow::analyse_drop_weight(log, o.request);
  if (log.experiment != "drop-weight") {
    fmt::print(stderr, "warning: {}: experiment = '{}', not drop-weight\n", log.path,
               log.experiment);
  }
  const std::string& wheel = a.wheel;
  const DropWeightSetup& setup = a.setup;
  const DropWeightFit& fit = a.fit;
  const EncoderTrace& trace = a.trace;
  print_warnings(a.warnings);
  if (!o.plot.empty()) write_plot(figures::drop_weight(fit, trace, o.log, wheel), o.plot);

  if (!o.write_params.empty()) {
    IdentifiedUpdate update;
    update.values = {
        {"motor.inertia_kgm2", fit.inertia_kgm2},
        {"motor.inertia_kgm2_stddev", fit.inertia_kgm2_stddev},
        {"motor.friction_torque_Nm", fit.friction_torque_Nm},
        {"motor.friction_torque_Nm_stddev", fit.friction_torque_Nm_stddev},
        {"motor.viscous_friction_Nm_s_per_rad", fit.viscous_friction_Nm_s_per_rad},
        {"motor.viscous_friction_Nm_s_per_rad_stddev", fit.viscous_friction_Nm_s_per_rad_stddev}};
    print_warnings(workflow::record_encoder_cpr(update, {log}));
    update.provenance_name = "drop_weight";
    update.provenance = {{"log", o.log},
                         {"wheel", wheel},
                         {"command", invocation()},
                         {"boram_version", std::string(BORAM_VERSION)},
                         {"load_mass_kg", setup.load_mass_kg},
                         {"pulley_radius_m", setup.pulley_radius_m},
                         {"gravity_m_s2", setup.gravity_m_s2},
                         {"accel_rad_s2", fit.accel_rad_s2},
                         {"decel_rad_s2", fit.decel_rad_s2},
                         {"friction_model", drop_weight_friction_name(fit.friction)},
                         {"rmse_rad", fit.rmse_rad}};
    write_identified_params(o.write_params, update);
  }

  if (o.json) {
    nlohmann::json j;
    j["J_kgm2"] = fit.inertia_kgm2;
    j["J_kgm2_stddev"] = fit.inertia_kgm2_stddev;
    j["tau_f_Nm"] = fit.friction_torque_Nm;
    j["tau_f_Nm_stddev"] = fit.friction_torque_Nm_stddev;
    j["viscous_friction_Nm_s_per_rad"] = fit.viscous_friction_Nm_s_per_rad;
    j["viscous_friction_Nm_s_per_rad_stddev"] = fit.viscous_friction_Nm_s_per_rad_stddev;
    j["friction_model"] = drop_weight_friction_name(fit.friction);
    nlohmann::json models = nlohmann::json::array();
    for (const DropWeightStructureFit& m : fit.structures) {
      models.push_back({{"friction_model", drop_weight_friction_name(m.friction)},
                        {"parameters", m.parameters},
                        {"chi2", m.chi2},
                        {"bic", m.bic},
                        {"aic", m.aic},
                        {"J_kgm2", m.inertia_kgm2},
                        {"tau_f_Nm", m.friction_torque_Nm},
                        {"viscous_friction_Nm_s_per_rad", m.viscous_friction_Nm_s_per_rad}});
    }
    j["friction_models"] = models;
    j["viscous_likelihood_ratio"] = fit.likelihood_ratio;
    j["viscous_p_value"] = fit.viscous_p_value;
    j["braking_detected"] = fit.braking.detected;
    if (fit.braking.detected) j["braked_above_rad_s"] = fit.braking.hinge_rate_rad_s;
    j["accel_rad_s2"] = fit.accel_rad_s2;
    j["accel_rad_s2_stddev"] = fit.accel_rad_s2_stddev;
    j["decel_rad_s2"] = fit.decel_rad_s2;
    j["decel_rad_s2_stddev"] = fit.decel_rad_s2_stddev;
    j["tau_g_Nm"] = fit.tau_g_Nm;
    j["tau_g_Nm_stddev"] = fit.tau_g_Nm_stddev;
    j["release_time_s"] = fit.release_time_s;
    j["release_time_s_stddev"] = fit.release_time_s_stddev;
    j["detach_time_s"] = fit.detach_time_s;
    j["detach_time_s_stddev"] = fit.detach_time_s_stddev;
    j["stop_time_s"] = fit.stop_time_s;
    j["rmse_rad"] = fit.rmse_rad;
    j["rmse_counts"] = fit.rmse_rad / fit.quantum_rad;
    j["chi2_per_dof"] = fit.chi2_per_dof;
    j["converged"] = fit.converged;
    j["quantiser_likelihood"] = fit.cell_likelihood;
    j["edge_jitter_counts"] = o.request.edge_jitter_counts;
    j["iterations"] = fit.iterations;
    j["samples_rest"] = fit.samples_rest;
    j["samples_accelerating"] = fit.samples_accelerating;
    j["samples_coasting"] = fit.samples_coasting;
    j["samples_stopped"] = fit.samples_stopped;
    j["wheel"] = wheel;
    j["direction"] = fit.direction;
    j["load_mass_kg"] = setup.load_mass_kg;
    j["pulley_radius_m"] = setup.pulley_radius_m;
    j["gravity_m_s2"] = setup.gravity_m_s2;
    j["log"] = o.log;
    if (!o.write_params.empty()) j["params_file"] = o.write_params;
    print_json(j);
  } else {
    print_human(fit, log, wheel, setup);
  }
  if (!o.write_params.empty()) {
    announce_written(o.write_params, fmt::format("layer it after your parameter file: boram "
                                                 "gains robot.toml {}",
                                                 o.write_params));
  }
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<DropWeightOptionsCli>();
  CLI::App& fit = group(root, "fit", "Identify actuator parameters from logged experiments");
  CLI::App* sub = fit.add_subcommand(
      "drop-weight",
      "Identify the actuator's inertia J and friction torque tau_f from a drop-weight log "
      "(eqs. 23-25), fitting the encoder angle of the whole run");
  reads_files(
      sub->add_option("log", opts->log, "The drop-weight log (boram-log/1 CSV)")->required());
  opts->request.flags = {"--mass-kg", "--pulley-radius-m", "--gravity-m-s2",
                         "--edge-jitter-counts"};
  sub->add_option("--wheel", opts->request.wheel,
                  "The wheel the weight turned: left or right (default: the one that turned most)")
      ->check(CLI::IsMember({"left", "right"}));
  sub->add_option("--mass-kg", opts->request.mass_kg,
                  "The hanging weight's mass, in kg (default: the log's load_mass_kg)")
      ->check(plausible("load.mass_kg"));
  sub->add_option("--pulley-radius-m", opts->request.pulley_radius_m,
                  "The radius of the rim the string is wound on, in m (default: the log's "
                  "pulley_radius_m)")
      ->check(plausible("load.pulley_radius_m"));
  sub->add_option("--gravity-m-s2", opts->request.gravity_m_s2, "Gravity, in m/s^2")
      ->capture_default_str()
      ->check(plausible("environment.gravity_m_s2"));
  sub->add_option("--edge-jitter-counts", opts->request.edge_jitter_counts,
                  "Encoder edge jitter assumed by the second, quantiser-likelihood stage of the "
                  "fit, in counts (standard deviation); 0 keeps the least-squares stage only")
      ->capture_default_str();
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  writes_file(
      sub->add_option("--write-params", opts->write_params,
                      "Write J, tau_f and their standard deviations to this file of identified "
                      "parameters (created, or updated if it is one; never a hand-written file)"),
      output_kinds::identified_params());
  add_plot_option(sub, opts->plot,
                  "the angle, rate and residuals against time with the fitted phases");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(20, setup);

}  // namespace fit_drop_weight_cmd
}  // namespace boram::cli
