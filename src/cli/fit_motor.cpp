// boram fit motor LOG... --params P... : the motor's K and R identified
// together with its drive (the L293D's drop, clamp diodes, decay path and the
// motor's inductance; core/drive_model.hpp), over every row of every run,
// with the drive's structure chosen by evidence (docs/drive-model.md).
#include <fmt/format.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/paths.hpp"
#include "cli/plot_option.hpp"
#include "cli/ranges.hpp"
#include "core/error.hpp"
#include "formats/identified_params.hpp"
#include "present/figures.hpp"
#include "present/plot.hpp"
#include "workflow/gear.hpp"
#include "workflow/header_sensors.hpp"
#include "workflow/motor_model.hpp"

namespace boram::cli {
namespace fit_motor_cmd {

using namespace boram::workflow;

struct FitMotorOptions {
  std::vector<std::string> logs, params;
  std::string wheel;
  double measured_K = 0, measured_K_stddev = 0;
  CLI::Option* measured_K_flag = nullptr;
  std::vector<std::string> structures;
  bool json = false;
  std::string plot;
  std::string write_params;
};

const FittedValue* value(const StructureFit& f, const std::string& name) {
  for (const FittedValue& v : f.values) {
    if (v.name == name) return &v;
  }
  return nullptr;
}

nlohmann::json structure_json(const StructureFit& f) {
  nlohmann::json j;
  j["structure"] = to_string(f.structure);
  j["per_direction"] = f.per_direction;
  // The brake: a short, or through a sink transistor and a clamp diode (its
  // dead zone in brake_drop_V).
  j["brake"] = f.brake_dead_zone ? "dead-zone" : "short";
  j["converged"] = f.converged;
  if (!f.converged) j["message"] = f.message;
  j["parameters"] = f.values.size();
  j["rmse_counts"] = f.rmse_counts;
  j["bic"] = f.bic;
  j["aic"] = f.aic;
  j["residual_lag1_autocorrelation"] = f.residual_lag1_autocorrelation;
  j["iterations"] = f.iterations;
  for (const FittedValue& v : f.values) {
    j[v.name] = v.value;
    // With the drop held (no measured K) every value is the equivalent
    // drop-free motor's, fixed only up to the drive's scaling symmetry: its
    // statistical standard deviation is not the value's uncertainty.
    if (f.drop_held) {
      j[v.name + "_stddev"] = nullptr;
    } else {
      j[v.name + "_stddev"] = v.stddev;
    }
  }
  return j;
}

constexpr const char* kWheelName[] = {"left", "right"};

// One wheel's own values, as [drive_model.left] / [drive_model.right] keys.
std::vector<std::pair<std::string, double>> wheel_values(const MotorModelAnalysis& a) {
  const StructureFit& f = a.fit.candidates[a.fit.chosen];
  const Identifiability& id = a.fit.identifiability;
  std::vector<std::pair<std::string, double>> out;
  const FittedValue& K = *value(f, "K_Nm_per_A");
  const FittedValue& R = *value(f, "R_ohm");
  out.emplace_back("torque_constant_Nm_per_A", K.value);
  out.emplace_back("torque_constant_Nm_per_A_stddev", K.stddev);
  out.emplace_back("resistance_ohm", R.value);
  out.emplace_back("resistance_ohm_stddev", R.stddev);
  for (const char* name : {"driver_drop_V", "diode_drop_V", "inductance_H",
                           "driver_drop_asymmetry_V", "brake_drop_V"}) {
    const FittedValue* v = value(f, name);
    out.emplace_back(name, v ? v->value : 0.0);
    out.emplace_back(std::string(name) + "_stddev", v ? v->stddev : 0.0);
  }
  out.emplace_back("dead_band_duty_forward", a.fit.dead_band_duty[0]);
  out.emplace_back("dead_band_duty_backward", a.fit.dead_band_duty[1]);
  out.emplace_back("torque_per_volt_Nm_per_V", id.torque_per_volt_Nm_per_V);
  out.emplace_back("torque_per_volt_Nm_per_V_stddev", id.torque_per_volt_Nm_per_V_stddev);
  out.emplace_back("torque_per_volt_backward_Nm_per_V", id.torque_per_volt_backward_Nm_per_V);
  out.emplace_back("torque_per_volt_backward_Nm_per_V_stddev",
                   id.torque_per_volt_backward_Nm_per_V_stddev);
  out.emplace_back("damping_Nm_s_per_rad", id.damping_Nm_s_per_rad);
  out.emplace_back("damping_Nm_s_per_rad_stddev", id.damping_Nm_s_per_rad_stddev);
  return out;
}

void print_wheel_pair(const WheelPairAnalysis& p) {
  fmt::print("\nboth wheels ({} fitted over every structure, {} with its structure):\n",
             kWheelName[p.reference], kWheelName[1 - p.reference]);
  fmt::print("  {:<6} {:>10} {:>10} {:>13} {:>10} {:>14} {:>14} {:>9}\n", "wheel", "K [N m/A]",
             "R [ohm]", "drop f/b [V]", "diode [V]", "T/V [N m/V]", "K^2/R", "dead band f/b");
  for (std::size_t w = 0; w < 2; ++w) {
    const MotorModelAnalysis& a = p.wheel[w];
    const StructureFit& f = a.fit.candidates[a.fit.chosen];
    const FittedValue* diode = value(f, "diode_drop_V");
    const std::string drops = fmt::format("{:.3f}/{:.3f}", hbridge_drop_V(f.model.drive, 1),
                                          hbridge_drop_V(f.model.drive, -1));
    fmt::print("  {:<6} {:>10.5g} {:>10.5g} {:>13} {:>10.3g} {:>14.5g} {:>14.5g} {:>4.3f}/{:.3f}\n",
               kWheelName[w], value(f, "K_Nm_per_A")->value, value(f, "R_ohm")->value,
               f.model.drive.ideal ? std::string("-") : drops, diode ? diode->value : 0.0,
               a.fit.identifiability.torque_per_volt_Nm_per_V,
               a.fit.identifiability.damping_Nm_s_per_rad, a.fit.dead_band_duty[0],
               a.fit.dead_band_duty[1]);
  }
  fmt::print(
      "  mismatch (right / left - 1): torque per volt {:+.2f} +- {:.2f} %, damping {:+.2f} +- "
      "{:.2f} %; dead band right - left {:+.3f} forward, {:+.3f} backward (duty)\n",
      100 * p.torque_per_volt_mismatch, 100 * p.torque_per_volt_mismatch_stddev,
      100 * p.damping_mismatch, 100 * p.damping_mismatch_stddev, p.dead_band_difference_duty[0],
      p.dead_band_difference_duty[1]);
}

// The gear's reading of the values (workflow::read_for_gear): at the
// measured efficiency, or each value's interval over the efficiencies the
// data leave open.
nlohmann::json gear_json(const GearReading& g) {
  nlohmann::json j;
  j["wheel_inertia_from"] = g.wheel_from;
  auto pair = [](double lo, double hi) { return nlohmann::json::array({lo, hi}); };
  if (g.eta) {
    const GearValues& v = g.at_eta;
    j["efficiency"] = *g.eta;
    j["efficiency_stddev"] = g.eta_stddev;
    j["efficiency_from"] = g.eta_where;
    j["inertia_kgm2"] = v.inertia_kgm2;
    j["friction_torque_Nm"] = v.friction_torque_Nm;
    j["resistance_ohm"] = v.resistance_ohm;
    j["damping_Nm_s_per_rad"] = v.damping_Nm_s_per_rad;
    j["torque_per_volt_Nm_per_V"] = v.torque_per_volt_Nm_per_V;
    return j;
  }
  const GearValues &lo = g.range.low, &hi = g.range.high;
  j["efficiency"] = nullptr;
  j["efficiency_interval"] = pair(g.range.eta_min, 1.0);
  j["efficiency_min_from"] = g.range_from;
  j["inertia_kgm2_interval"] = pair(lo.inertia_kgm2, hi.inertia_kgm2);
  j["friction_torque_Nm_interval"] = pair(lo.friction_torque_Nm, hi.friction_torque_Nm);
  j["resistance_ohm_interval"] = pair(lo.resistance_ohm, hi.resistance_ohm);
  j["damping_Nm_s_per_rad_interval"] = pair(lo.damping_Nm_s_per_rad, hi.damping_Nm_s_per_rad);
  j["torque_per_volt_Nm_per_V_interval"] =
      pair(lo.torque_per_volt_Nm_per_V, hi.torque_per_volt_Nm_per_V);
  return j;
}

int run(const FitMotorOptions& o) {
  if (o.measured_K_flag->count() > 0 && !(o.measured_K > 0 && o.measured_K_stddev > 0)) {
    throw Error(fmt::format(
        "--measured-K-Nm-per-A {} needs a positive value and a positive --measured-K-stddev "
        "(got {})",
        o.measured_K, o.measured_K_stddev));
  }
  ParamSet params = ParamSet::load(o.params);
  print_warnings(params.warnings());
  // One drive model for all the logs: one robot, one PWM frequency.
  std::vector<Log> logs = read_input_logs(o.logs, true);
  MotorModelRequest request;
  if (o.measured_K_flag->count() > 0) {
    request.measured_K_Nm_per_A = o.measured_K;
    request.measured_K_Nm_per_A_stddev = o.measured_K_stddev;
  }
  if (!o.structures.empty()) {
    request.structures.clear();
    for (const std::string& name : o.structures) {
      bool found = false;
      std::vector<DriveStructure> known = MotorModelOptions{}.structures;
      known.push_back(DriveStructure::kShortBrake);
      for (DriveStructure s : known) {
        if (to_string(s) == name) {
          request.structures.push_back(s);
          found = true;
        }
      }
      if (!found) throw Error(fmt::format("--structure {}: unknown drive structure", name));
    }
  }
  std::optional<WheelPairAnalysis> pair;
  MotorModelAnalysis a;
  if (o.wheel == "both") {
    pair = analyse_both_wheels(logs, params, request);
    a = pair->wheel[pair->reference];
    print_warnings(pair->wheel[1 - pair->reference].warnings);
  } else {
    if (!o.wheel.empty()) request.wheel = o.wheel;
    a = analyse_motor_model(logs, params, request);
  }
  print_warnings(a.warnings);
  std::vector<std::string> gear_warnings;
  const std::optional<GearReading> gear = read_for_gear(a, params, &gear_warnings);
  print_warnings(gear_warnings);
  const StructureFit& best = a.fit.candidates[a.fit.chosen];
  const Identifiability& id = a.fit.identifiability;
  const FittedValue& K = *value(best, "K_Nm_per_A");
  const FittedValue& R = *value(best, "R_ohm");

  if (!o.plot.empty()) {
    write_plot(figures::motor_model(a.fit, a.runs, figures::file_names(o.logs)), o.plot);
  }
  if (!o.write_params.empty()) {
    IdentifiedUpdate update;
    update.values = {
        {"motor.torque_constant_Nm_per_A", K.value},
        {"motor.torque_constant_Nm_per_A_stddev", K.stddev},
        {"motor.resistance_ohm", R.value},
        {"motor.resistance_ohm_stddev", R.stddev},
        {"drive_model.dead_band_duty_forward", a.fit.dead_band_duty[0]},
        {"drive_model.dead_band_duty_backward", a.fit.dead_band_duty[1]},
        {"drive_model.torque_per_volt_Nm_per_V", id.torque_per_volt_Nm_per_V},
        {"drive_model.torque_per_volt_Nm_per_V_stddev", id.torque_per_volt_Nm_per_V_stddev},
        {"drive_model.torque_per_volt_backward_Nm_per_V", id.torque_per_volt_backward_Nm_per_V},
        {"drive_model.torque_per_volt_backward_Nm_per_V_stddev",
         id.torque_per_volt_backward_Nm_per_V_stddev},
        {"drive_model.damping_Nm_s_per_rad", id.damping_Nm_s_per_rad},
        {"drive_model.damping_Nm_s_per_rad_stddev", id.damping_Nm_s_per_rad_stddev}};
    // Every drive key, 0 where the structure has none, so that a fit
    // written over an earlier one leaves none of its values behind.
    for (const char* name : {"driver_drop_V", "diode_drop_V", "inductance_H",
                             "driver_drop_asymmetry_V", "brake_drop_V"}) {
      const FittedValue* v = value(best, name);
      update.values.push_back({std::string("drive_model.") + name, v ? v->value : 0.0});
      update.values.push_back(
          {std::string("drive_model.") + name + "_stddev", v ? v->stddev : 0.0});
    }
    // The on-resistance the short-brake structure held (0 for the others).
    update.values.push_back(
        {"drive_model.driver_on_resistance_ohm", best.model.drive.on_resistance_ohm});
    if (pair) {
      for (std::size_t w = 0; w < 2; ++w) {
        for (const auto& [key, v] : wheel_values(pair->wheel[w])) {
          update.values.push_back({std::string("drive_model.") + kWheelName[w] + "." + key, v});
        }
      }
    }
    update.strings = {{"drive_model.structure", to_string(best.structure)}};
    print_warnings(workflow::record_encoder_cpr(update, logs));
    update.provenance_name = "motor";
    update.provenance = {
        {"command", invocation()},
        {"logs", fmt::format("{}", fmt::join(o.logs, ", "))},
        {"inertia_kgm2", a.mech.inertia_kgm2},
        {"friction_torque_Nm", a.mech.friction_torque_Nm},
        {"rmse_counts", best.rmse_counts},
        {"K_R_correlation", id.K_R_correlation},
        {"K_and_R_rest_on_structure", std::string(id.K_and_R_rest_on_structure ? "yes" : "no")},
        {"gear_efficiency",
         gear && gear->eta
             ? fmt::format("{} ({}): these values are a lossless gear's; [gear] corrects them",
                           *gear->eta, gear->eta_where)
             : std::string("not measured: the values are a lossless gear's (fit motor's gear "
                           "intervals, or a lift and boram fit gear)")}};
    write_identified_params(o.write_params, update);
    announce_written(o.write_params);
  }

  if (o.json) {
    nlohmann::json j = structure_json(best);
    j["structure"] = to_string(best.structure);
    // The off-time's path of the chosen drive ("slow", "fast", "short-brake";
    // "none" for the paper's ideal drive) and a MOSFET bridge's held R_on.
    j["decay"] = best.model.drive.ideal ? std::string("none") : to_string(best.model.drive.decay);
    j["driver_on_resistance_ohm"] = best.model.drive.on_resistance_ohm;
    j["dead_band_duty"] = {{"forward", a.fit.dead_band_duty[0]},
                           {"backward", a.fit.dead_band_duty[1]}};
    j["identifiability"] = {
        {"K_R_correlation", id.K_R_correlation},
        {"condition_number", id.condition_number},
        {"K_relative_stddev", id.K_relative_stddev},
        {"R_relative_stddev", id.R_relative_stddev},
        {"torque_per_volt_Nm_per_V", id.torque_per_volt_Nm_per_V},
        {"torque_per_volt_Nm_per_V_stddev", id.torque_per_volt_Nm_per_V_stddev},
        {"torque_per_volt_backward_Nm_per_V", id.torque_per_volt_backward_Nm_per_V},
        {"torque_per_volt_backward_Nm_per_V_stddev", id.torque_per_volt_backward_Nm_per_V_stddev},
        {"damping_Nm_s_per_rad", id.damping_Nm_s_per_rad},
        {"damping_Nm_s_per_rad_stddev", id.damping_Nm_s_per_rad_stddev},
        {"K_and_R_rest_on_structure", id.K_and_R_rest_on_structure},
        {"K_and_R_undetermined", id.K_and_R_undetermined},
        {"explanation", id.explanation}};
    if (id.K_and_R_undetermined) {
      // What the runs do say of K and R: an interval from the structure (the
      // driver's drop between 0 and the L293D's largest), not a sigma.
      j["K_Nm_per_A_interval"] = {id.K_interval_Nm_per_A[0], id.K_interval_Nm_per_A[1]};
      j["R_ohm_interval"] = {id.R_interval_ohm[0], id.R_interval_ohm[1]};
    }
    j["inertia_kgm2"] = a.mech.inertia_kgm2;
    j["friction_torque_Nm"] = a.mech.friction_torque_Nm;
    j["gear"] = gear ? gear_json(*gear) : nlohmann::json(nullptr);
    j["viscous_friction_Nm_s_per_rad"] = a.mech.viscous_friction_Nm_s_per_rad;
    j["candidates"] = nlohmann::json::array();
    for (const StructureFit& f : a.fit.candidates) j["candidates"].push_back(structure_json(f));
    if (pair) {
      nlohmann::json wheels;
      for (std::size_t w = 0; w < 2; ++w) {
        nlohmann::json one;
        for (const auto& [key, v] : wheel_values(pair->wheel[w])) one[key] = v;
        const MotorModelFit& fw = pair->wheel[w].fit;
        if (fw.candidates[fw.chosen].drop_held) {
          for (const char* key :
               {"torque_constant_Nm_per_A_stddev", "resistance_ohm_stddev", "driver_drop_V_stddev",
                "diode_drop_V_stddev", "inductance_H_stddev", "driver_drop_asymmetry_V_stddev",
                "brake_drop_V_stddev"}) {
            one[key] = nullptr;
          }
        }
        one["rmse_counts"] = pair->wheel[w].fit.candidates[pair->wheel[w].fit.chosen].rmse_counts;
        wheels[kWheelName[w]] = one;
      }
      wheels["reference"] = kWheelName[pair->reference];
      wheels["mismatch"] = {{"torque_per_volt", pair->torque_per_volt_mismatch},
                            {"torque_per_volt_stddev", pair->torque_per_volt_mismatch_stddev},
                            {"damping", pair->damping_mismatch},
                            {"damping_stddev", pair->damping_mismatch_stddev},
                            {"dead_band_duty_forward", pair->dead_band_difference_duty[0]},
                            {"dead_band_duty_backward", pair->dead_band_difference_duty[1]}};
      j["wheels"] = wheels;
    }
    j["logs"] = o.logs;
    if (!o.write_params.empty()) j["params_file"] = o.write_params;
    print_json(j);
    return 0;
  }
  fmt::print(
      "Motor and drive fit over every row of {} run(s); J = {:.6g} kg m^2, tau_f = {:.6g} N m, "
      "b = {:.3g} N m s/rad (from {})\n\n",
      a.runs.size(), a.mech.inertia_kgm2, a.mech.friction_torque_Nm,
      a.mech.viscous_friction_Nm_s_per_rad, params.files());
  fmt::print("{:<37} {:>4} {:>12} {:>12} {:>10} {:>10}\n", "drive structure", "k", "RMSE [cnt]",
             "BIC", "K [N m/A]", "R [ohm]");
  for (std::size_t i = 0; i < a.fit.candidates.size(); ++i) {
    const StructureFit& f = a.fit.candidates[i];
    if (!f.converged) {
      fmt::print("{:<37} {:>4} {}\n", label(f), f.values.size(), f.message);
      continue;
    }
    fmt::print("{:<37} {:>4} {:>12.3f} {:>12.1f} {:>10.5g} {:>10.5g}{}\n", label(f),
               f.values.size(), f.rmse_counts, f.bic, value(f, "K_Nm_per_A")->value,
               value(f, "R_ohm")->value, i == a.fit.chosen ? "  <- chosen (smallest BIC)" : "");
  }
  fmt::print("\nchosen: {}\n", label(best));
  for (const FittedValue& v : best.values) {
    if (best.drop_held) {
      fmt::print("  {:<23} {:>12.5g}  (the equivalent drop-free motor's)\n", v.name, v.value);
    } else {
      fmt::print("  {:<23} {:>12.5g} +- {:.2g}\n", v.name, v.value, v.stddev);
    }
  }
  if (id.K_and_R_undetermined) {
    fmt::print(
        "  K and R not determined by these runs: K in [{:.4g}, {:.4g}] N m/A, R in [{:.4g}, "
        "{:.4g}] ohm (the driver's drop from {:.1f} V to 0)\n",
        id.K_interval_Nm_per_A[0], id.K_interval_Nm_per_A[1], id.R_interval_ohm[0],
        id.R_interval_ohm[1], kMaxDriverDrop_V);
  }
  if (best.model.drive.on_resistance_ohm > 0) {
    fmt::print(
        "  R_on (held)      {:.3g} ohm (drive.driver_on_resistance_ohm): the runs see R + R_on "
        "= {:.5g} ohm\n",
        best.model.drive.on_resistance_ohm,
        value(best, "R_ohm")->value + best.model.drive.on_resistance_ohm);
  }
  if (best.per_direction) {
    fmt::print("  driver drop      {:.3f} V forward, {:.3f} V backward\n",
               hbridge_drop_V(best.model.drive, 1), hbridge_drop_V(best.model.drive, -1));
  }
  fmt::print("  dead band        duty {:.3f} forward, {:.3f} backward (stall torque = tau_f)\n",
             a.fit.dead_band_duty[0], a.fit.dead_band_duty[1]);
  fmt::print(
      "  torque per volt  {:.5g} +- {:.2g} N m/V forward, {:.5g} +- {:.2g} backward (stall, half "
      "to full duty)\n",
      id.torque_per_volt_Nm_per_V, id.torque_per_volt_Nm_per_V_stddev,
      id.torque_per_volt_backward_Nm_per_V, id.torque_per_volt_backward_Nm_per_V_stddev);
  fmt::print("  damping K^2/R    {:.5g} +- {:.2g} N m s/rad\n", id.damping_Nm_s_per_rad,
             id.damping_Nm_s_per_rad_stddev);
  if (gear) fmt::print("\n{}\n", describe(*gear));
  fmt::print("\n{}\n", id.explanation);
  if (pair) print_wheel_pair(*pair);
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<FitMotorOptions>();
  CLI::App& fit = group(root, "fit", "Identify the actuator's parameters from logs");
  CLI::App* sub = fit.add_subcommand(
      "motor",
      "Identify K and R together with the drive (driver drop, clamp diodes, decay, inductance) "
      "over every row of torque-speed and validation logs; J and tau_f from the parameter files");
  reads_files(
      sub->add_option("logs", opts->logs, "Torque-speed or validation logs (CSV, boram-log/1)")
          ->required());
  reads_files(sub->add_option(
                     "--params", opts->params,
                     "Parameter files (J, tau_f and the supply; later files override earlier ones)")
                  ->required());
  sub->add_option("--wheel", opts->wheel,
                  "left, right, or both (each wheel's own K, R and drive, and their mismatch; "
                  "default: the one that turned the most)")
      ->check(CLI::IsMember({"left", "right", "both"}));
  opts->measured_K_flag = sub->add_option("--measured-K-Nm-per-A", opts->measured_K,
                                          "A torque constant measured directly (back-emf of a "
                                          "wheel turned at a known speed): pins K")
                              ->check(plausible("motor.measured_torque_constant_Nm_per_A"));
  sub->add_option("--measured-K-stddev", opts->measured_K_stddev, "Its standard deviation [N m/A]");
  sub->add_option("--structure", opts->structures,
                  "Drive structures to compare (ideal, resistive-drop, h-bridge-slow-decay, "
                  "h-bridge-fast-decay; default: all)");
  add_plot_option(sub, opts->plot,
                  "the steady speed and the motor's mean voltage against duty: the fitted drive, "
                  "the ideal drive and the speeds the runs settled at");
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  writes_file(
      sub->add_option("--write-params", opts->write_params,
                      "Write K, R and the [drive_model] table to this file of identified values"),
      output_kinds::identified_params());
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(23, setup);

}  // namespace fit_motor_cmd
}  // namespace boram::cli
