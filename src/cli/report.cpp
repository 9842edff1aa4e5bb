// boram report FILES... -o DIR : one self-contained HTML page from parameter
// files and logs: every identified value with its uncertainty, the gains and
// their figure, and the files (SHA-256) and version that produced it.
#include "present/report.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/lqr_options.hpp"
#include "cli/paths.hpp"
#include "cli/robustness_out.hpp"
#include "core/balance_model.hpp"
#include "core/closed_loop.hpp"
#include "core/drop_weight.hpp"
#include "core/envelope.hpp"
#include "core/error.hpp"
#include "core/torque_speed.hpp"
#include "formats/atomic_file.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "formats/setup_metadata.hpp"
#include "formats/sha256.hpp"
#include "formats/simulation_params.hpp"
#include "formats/trace_csv.hpp"
#include "present/figures.hpp"
#include "present/plot.hpp"
#include "workflow/back_emf.hpp"
#include "workflow/closed_loop.hpp"
#include "workflow/compare_pwm.hpp"
#include "workflow/drop_weight.hpp"
#include "workflow/feasibility.hpp"
#include "workflow/gear.hpp"
#include "workflow/motor_model.hpp"
#include "workflow/swing.hpp"
#include "workflow/torque_speed.hpp"

namespace boram::cli {
namespace report_cmd {

struct ReportOptions {
  std::vector<std::string> files;
  std::string firmware_trace;
  bool envelope = false;
  bool feasibility = false;
  std::vector<std::string> plant;
  std::string output_dir;
  LqrOptions lqr;
  RobustnessOptions robustness;
  bool json = false;
};

// A log starts with its "# format = boram-log/1" metadata line; anything
// else is taken for a parameter file (whose reader names what is wrong).
bool looks_like_log(const std::string& bytes) {
  std::size_t start = bytes.find_first_not_of(" \t\r\n");
  if (start == std::string::npos || bytes[start] != '#') return false;
  std::string first = bytes.substr(start, bytes.find('\n', start) - start);
  return first.find("format") != std::string::npos && first.find("boram-log") != std::string::npos;
}

std::string utc_now() {
  std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S UTC", &tm);
  return buf;
}

std::string base_name(const std::string& path) { return path.substr(path.find_last_of('/') + 1); }

// A section whose analysis was refused: the page says why, and so does
// stderr, as the command would.
report::Section refused_section(const std::string& id, const std::string& title,
                                const std::string& what, const Error& e) {
  print_warnings(
      {fmt::format("report: {}: the {} was refused, so the page has no values from it: {}", title,
                   what, e.what())});
  report::Section failed;
  failed.id = id;
  failed.title = title;
  failed.paragraphs.push_back(
      fmt::format("The {} was refused, so no values are reported: {}", what, e.what()));
  return failed;
}

int run(const ReportOptions& o) {
  const LqrWeights weights = lqr_weights(o.lqr);
  report::Page page;
  page.title = "boram report";
  page.version = BORAM_VERSION;
  page.generated_utc = utc_now();
  page.command_line = invocation();  // as typed, every flag included

  std::vector<std::string> param_files;
  std::vector<std::pair<std::string, Log>> logs;
  for (const std::string& path : o.files) {
    std::string bytes = read_file(path);
    if (looks_like_log(bytes)) {
      Log log = parse_log(bytes, path);
      if (const auto warning = incomplete_run_warning(log)) print_warnings({*warning});
      page.inputs.push_back(report::log_input(path, log, bytes));
      page.inputs.back().sha256 = sha256_hex(bytes);
      logs.emplace_back(path, std::move(log));
    } else {
      param_files.push_back(path);
      report::InputFile f;
      f.path = path;
      f.kind = "parameters";
      f.bytes = bytes.size();
      f.sha256 = sha256_hex(bytes);
      page.inputs.push_back(f);
    }
  }
  {
    // One robot on one page: logs of different set-ups are refused.
    std::vector<const Log*> all;
    for (const auto& entry : logs) all.push_back(&entry.second);
    refuse_mixed_setup(all, false);
  }
  if (param_files.empty()) {
    throw Error(fmt::format("{}: no parameter file among the inputs (a report needs at least one)",
                            o.files.empty() ? std::string("report") : o.files.front()));
  }
  ParamSet params = ParamSet::load(param_files);
  print_warnings(params.warnings());
  std::string names;
  for (const std::string& path : param_files)
    names += (names.empty() ? "" : ", ") + base_name(path);
  if (!logs.empty()) {
    std::string log_names;
    for (const auto& [path, log] : logs)
      log_names += (log_names.empty() ? "" : ", ") + base_name(path);
    page.title = fmt::format("boram report: {}; {}", names, log_names);
  } else {
    page.title = "boram report: " + names;
  }

  // The full parameter table goes at the end of the page (issue 30, item 11).
  RobotParams robot = robot_params(params);
  apply_model(o.lqr, robot);
  BalanceDesign design;
  try {
    design = design_balance_controller(robot, o.lqr.ts_s, weights);
  } catch (const Error& e) {
    throw e.within(params.files());
  }
  std::string svg =
      plot::render(figures::gains(design, names), plot::Format::kSvg, "report figure (gains)");

  // Drop-weight logs: J and tau_f, as `boram fit drop-weight` finds them.
  std::optional<Mechanics> identified;
  std::string identified_from;
  std::vector<report::Section> fit_sections;
  std::vector<DropWeightRunFit> drop_weight_runs;  // for the cross-checks
  for (const auto& [path, log] : logs) {
    if (log.experiment != "drop-weight") continue;
    try {
      // As `boram fit drop-weight` runs it, with its defaults; g from the
      // parameter files.
      workflow::DropWeightRequest request;
      request.gravity_m_s2 = robot.gravity_m_s2;
      const workflow::DropWeightAnalysis a = workflow::analyse_drop_weight(log, request);
      const DropWeightFit& fit = a.fit;
      const std::string& wheel = a.wheel;
      print_warnings(a.warnings);
      std::string fig = plot::render(figures::drop_weight(fit, a.trace, path, wheel),
                                     plot::Format::kSvg, "report figure (drop-weight)");
      fit_sections.push_back(report::drop_weight_section(fit, path, wheel, fig));
      drop_weight_runs.push_back({base_name(path), a.setup.load_mass_kg, fit, wheel});
      if (!identified) {
        Mechanics m;
        m.inertia_kgm2 = fit.inertia_kgm2;
        m.friction_torque_Nm = fit.friction_torque_Nm;
        m.inertia_kgm2_stddev = fit.inertia_kgm2_stddev;
        m.friction_torque_Nm_stddev = fit.friction_torque_Nm_stddev;
        m.gravity_m_s2 = robot.gravity_m_s2;
        identified = m;
        identified_from = "from the drop-weight fit of " + base_name(path);
      }
    } catch (const Error& e) {
      fit_sections.push_back(
          refused_section("drop-weight-refused", "Drop-weight fit: " + base_name(path), "fit", e));
    }
    // Its back-emf channel, as `boram fit back-emf` measures K from it.
    if (!log.emf_adc.empty()) {
      try {
        const workflow::BackEmfAnalysis a = workflow::analyse_back_emf(log, {});
        print_warnings(a.warnings);
        fit_sections.push_back(report::back_emf_section(a.fit, path, a.wheel, a.data.divider_gain,
                                                        a.data.adc_reference_V));
      } catch (const Error& e) {
        fit_sections.push_back(
            refused_section("back-emf-refused", "Back-emf K: " + base_name(path), "fit", e));
      }
    }
  }

  // Two or more drop-weight runs (two weights, or one twice): J and tau_f of
  // each against the first's.
  const std::vector<CrossCheck> checks = drop_weight_mass_checks(drop_weight_runs);
  for (const CrossCheck& c : checks) {
    if (!c.agrees) print_warnings({c.message});
  }
  if (!checks.empty()) fit_sections.push_back(report::cross_checks_section(checks));

  // Swing logs: I and l, as `boram fit swing` finds them, and what they
  // change in the LQR designed with this page's options.
  std::vector<Log> swing_logs;
  std::vector<std::string> swing_paths;
  for (const auto& [path, log] : logs) {
    if (log.experiment == "swing") {
      swing_logs.push_back(log);
      swing_paths.push_back(path);
    }
  }
  if (!swing_logs.empty()) {
    try {
      const workflow::SwingAnalysis a = workflow::analyse_swing(swing_logs, params);
      print_warnings(a.warnings);
      const SwingEffect effect = swing_effect(robot, a.fit, o.lqr.ts_s, weights);
      const std::string fig = plot::render(figures::swing(a.fit, figures::file_names(swing_paths)),
                                           plot::Format::kSvg, "report figure (swing)");
      fit_sections.push_back(report::swing_section(a.fit, a.period, &effect, fig));
    } catch (const Error& e) {
      fit_sections.push_back(refused_section("swing", "Swing test", "fit", e));
    }
  } else {
    page.missing.push_back("Swing test (body I and l): no swing log among the inputs.");
  }

  // Torque-speed logs: K and R per curve, and the PWM comparison.
  std::vector<std::string> torque_logs;
  std::vector<Log> torque_speed_logs, validation_logs;
  for (const auto& [path, log] : logs) {
    if (log.experiment == "validation") validation_logs.push_back(log);
    if (log.experiment != "torque-speed" || workflow::is_lift_log(log)) continue;
    torque_logs.push_back(path);
    torque_speed_logs.push_back(log);
  }
  if (!torque_logs.empty()) {
    try {
      Mechanics mech;
      std::string from = "from the parameter files";
      if (identified) {
        mech = *identified;
        from = identified_from;
      } else {
        mech = workflow::resolve_mechanics({}, &params, true);
      }
      const workflow::TorqueSpeedAnalysis analysis =
          workflow::analyse_torque_speed(torque_speed_logs, std::nullopt, &params, mech);
      print_warnings(analysis.warnings);
      const std::vector<TorqueSpeedCurve>& curves = analysis.curves;
      std::size_t ref = reference_curve(curves);
      std::vector<report::Figure> figs;
      // The PWM comparison, as `boram compare-pwm` makes it, when the logs
      // hold two frequencies or more.
      std::vector<report::PwmSpread> spreads;
      report::PwmRecommendation recommendation;
      if (workflow::several_pwm_frequencies(curves)) {
        workflow::PwmComparison cmp = workflow::compare_pwm(curves);
        if (cmp.recommended) {
          // The one rule of `boram compare-pwm`: by the validated fit.
          workflow::PwmValidationRequest vr;
          vr.mech.inertia_kgm2 = mech.inertia_kgm2;
          vr.mech.friction_torque_Nm = mech.friction_torque_Nm;
          vr.mech.viscous_friction_Nm_s_per_rad =
              params.optional_number("motor.viscous_friction_Nm_s_per_rad").value_or(0);
          workflow::validate_pwm(cmp, torque_speed_logs, validation_logs, &params, vr);
          print_warnings(cmp.warnings);
        }
        recommendation = {cmp.recommended_by, cmp.warnings};
        // The headline curve is the recommended frequency's, as in compare-pwm.
        ref = workflow::recommended_reference(cmp, curves);
        for (std::size_t i = 0; i < cmp.frequencies.size(); ++i) {
          const workflow::PwmFrequency& f = cmp.frequencies[i];
          report::PwmSpread x;
          x.pwm_hz = f.pwm_hz;
          x.curves = f.curves.size();
          x.slope_spread = f.slope_spread;
          x.recommended = cmp.recommended == i;
          if (f.validation) {
            x.validated_fit_percent = f.validation->pooled.fit_percent;
            x.validation_method = f.validation->method;
          }
          x.validation_refused = f.validation_refused;
          spreads.push_back(x);
        }
        figs.push_back({plot::render(figures::compare_pwm(workflow::figure_groups(cmp),
                                                          figures::file_names(torque_logs)),
                                     plot::Format::kSvg, "report figure (compare-pwm)"),
                        "Torque-speed lines per PWM frequency on shared axes, and the slopes "
                        "against duty (an ideal motor's are all -K²/R)."});
      }
      figs.insert(figs.begin(),
                  {plot::render(figures::torque_speed(analysis.runs, curves, ref,
                                                      figures::file_names(torque_logs)),
                                plot::Format::kSvg, "report figure (torque-speed)"),
                   "Each step's measured spin-up (points) against its fit (lines), and the "
                   "torque-speed line of each duty (the paper's Figures 10 and 11)."});
      fit_sections.push_back(
          report::torque_speed_section(curves, ref, mech, from, spreads, recommendation, figs));
    } catch (const Error& e) {
      fit_sections.push_back(refused_section("torque-speed", "Torque-speed fit (K, R)", "fit", e));
    }
  }
  // The motor and its drive, as `boram fit motor`: one fit for each PWM
  // frequency among the torque-speed logs, since each is its own drive (fit
  // motor refuses a mix, formats/setup_metadata.hpp).
  std::vector<std::pair<std::optional<double>, std::vector<Log>>> drives;
  for (const Log& log : torque_speed_logs) {
    const std::optional<double> hz = log.meta_number("pwm_hz");
    auto same =
        std::find_if(drives.begin(), drives.end(), [&](const auto& d) { return d.first == hz; });
    if (same == drives.end()) {
      drives.push_back({hz, {log}});
    } else {
      same->second.push_back(log);
    }
  }
  for (const auto& [pwm_hz, drive_logs] : drives) {
    const std::string at =
        drives.size() > 1 && pwm_hz ? fmt::format(" at {:g} Hz PWM", *pwm_hz) : std::string();
    const std::string id_suffix =
        drives.size() > 1 && pwm_hz ? fmt::format("-{:g}hz", *pwm_hz) : std::string();
    try {
      ParamSet motor_params = params;
      std::string from = "from the parameter files";
      if (identified) {
        // J and tau_f of the drop-weight fit, as the torque-speed section uses them.
        motor_params.merge(ParamSet::parse(
            fmt::format("format = \"boram-params/1\"\n[motor]\ninertia_kgm2 = {:.17g}\n"
                        "friction_torque_Nm = {:.17g}\n",
                        identified->inertia_kgm2, identified->friction_torque_Nm),
            identified_from));
        from = identified_from;
      }
      const workflow::MotorModelAnalysis a =
          workflow::analyse_motor_model(drive_logs, motor_params, {});
      print_warnings(a.warnings);
      std::string names_of_logs;
      for (const MotorRun& r : a.runs)
        names_of_logs += (names_of_logs.empty() ? "" : ", ") + r.source;
      std::vector<std::string> notes = a.warnings;
      const std::optional<workflow::GearReading> gear =
          workflow::read_for_gear(a, motor_params, &notes);
      report::Section section =
          report::motor_model_section(a.fit, a.mech, names_of_logs, from, notes);
      if (gear) section.paragraphs.push_back(workflow::describe(*gear));
      section.id += id_suffix;
      section.title += at;
      fit_sections.push_back(std::move(section));
    } catch (const Error& e) {
      fit_sections.push_back(refused_section("motor-model" + id_suffix,
                                             "Motor and drive (boram fit motor)" + at, "fit", e));
    }
  }
  if (torque_speed_logs.empty()) {
    page.missing.push_back("Motor and drive: no torque-speed log among the inputs.");
  }
  // Every log has its section above, or a line here saying why not.
  for (const auto& [path, log] : logs) {
    const std::string& x = log.experiment;
    const bool lift = workflow::is_lift_log(log);
    if (!lift && (x == "drop-weight" || x == "swing" || x == "torque-speed" || x == "validation")) {
      continue;
    }
    std::string why;
    if (lift) {
      why = fmt::format(
          "a lift, which the motor fits leave out; the report has no gear section: `boram fit "
          "gear {} TORQUE_SPEED... --params ...` gives the gear's efficiency from it",
          path);
    } else if (x == "imu") {
      why = fmt::format(
          "the report has no attitude-filter section: `boram kalman {}` estimates the IMU's "
          "noise and runs the filter on it",
          path);
    } else if (x == "servo") {
      why = fmt::format(
          "the report has no servo section: `boram servo ... --compare {}` sets the run against "
          "its model",
          path);
    } else {
      why = "a free run is recorded for inspection; no fit or section uses it";
    }
    page.missing.push_back(
        fmt::format("{} ({} log): {}.", base_name(path), lift ? "lift" : x, why));
  }

  // The model of the parameter files judged on the validation logs.
  std::string validation_svg;  // also in the page's first section
  if (!validation_logs.empty()) {
    try {
      const workflow::ValidationAnalysis a =
          workflow::validate_model(validation_logs, params, std::nullopt);
      print_warnings(a.warnings);
      std::vector<report::ValidationRow> rows;
      std::vector<figures::ValidationTrace> traces;
      for (const workflow::LogValidation& v : a.logs) {
        rows.push_back({v.path, v.wheel, v.comparison});
        traces.push_back({v.path, v.run.t_s, v.measured_speed_rad_s, v.predicted_speed_rad_s,
                          v.run.duty, v.comparison.fit_percent});
      }
      const std::string fig = plot::render(figures::validation(traces, params.files()),
                                           plot::Format::kSvg, "report figure (validation)");
      validation_svg = fig;
      fit_sections.push_back(report::validation_section(params.files(), a.drive_description,
                                                        a.logs.front().half_window_rows, rows,
                                                        a.pooled, fig));
    } catch (const Error& e) {
      fit_sections.push_back(
          refused_section("validation", "Validation (boram validate)", "validation", e));
    }
  } else {
    page.missing.push_back("Validation: no validation log among the inputs.");
  }
  if (fit_sections.empty()) {
    page.missing.push_back(
        "Drop-weight and torque-speed fits: no drop-weight or torque-speed log among the inputs.");
  }
  for (auto& section : fit_sections) page.sections.push_back(std::move(section));
  page.sections.push_back(report::gains_section(design, names, svg));

  // The closed loop through the paper's section 10 scenario.
  Scenario scenario;
  // The plant and the drive's inverse as `boram simulate` sets them up.
  const workflow::ClosedLoopSetup setup = workflow::closed_loop_setup(params, params);
  ClosedLoopResult sim =
      simulate_closed_loop(design, setup.plant_robot, setup.sim, scenario, setup.options);
  page.verdict.present = true;
  page.verdict.ok = sim.stayed_up;
  page.verdict.text =
      sim.stayed_up
          ? fmt::format(
                "Simulation: the robot stays up through the paper's scenario (max |θ| "
                "{:.3g} rad, {:.1f} % of samples saturated).",
                sim.max_abs_theta_rad, 100 * sim.saturation_fraction)
          : fmt::format("Simulation: the robot FALLS at t = {:.3f} s in the paper's scenario.",
                        sim.fall_time_s);
  std::string sim_svg = plot::render(figures::simulate(sim, scenario, names), plot::Format::kSvg,
                                     "report figure (simulate)");
  page.sections.push_back(report::simulation_section(sim, sim_svg));
  page.sections.back().paragraphs.push_back(
      "The plant's drive: " + setup.plant_drive +
      (setup.options.drive_inverse ? "; the controller's voltage goes through the drive's inverse "
                                     "that the gains header carries."
                                   : "; duty = v / supply."));
  if (o.robustness.samples > 0) {
    const RobustnessRun robust = run_robustness(o.robustness, design, setup, params, scenario);
    const workflow::RobustnessResult& r = robust.result;
    page.verdict.text += fmt::format(
        " Robustness: {} of {} plants within the files' error bars "
        "stay up.",
        r.stayed_up, r.samples.size());
    page.sections.push_back(report::robustness_section(r, robust.seed));
  }
  std::optional<Envelope> envelope;
  if (o.envelope) {
    envelope = find_envelope(design, setup.plant_robot, setup.sim, setup.options);
    const Envelope& e = *envelope;
    page.sections.push_back(report::envelope_section(e, scenario));
    if (e.stands_still) {
      page.verdict.text += fmt::format(
          " Envelope: a tilt knock of {:.3g} rad, a centre-of-gravity shift of {:.3g} rad, a push "
          "of {:.3g} rad/s.",
          e.tilt_rad.largest_survived, e.cg_shift_rad.largest_survived,
          e.push_rad_s.largest_survived);
    }
  }
  if (o.feasibility) {
    // The same verdict as `simulate --feasibility`, on the --plant files (the
    // truth) layered on the design's when given, else on the design's model.
    ParamSet plant_set = params;
    if (!o.plant.empty()) {
      ParamSet extra = ParamSet::load(o.plant);
      print_warnings(extra.warnings());
      plant_set.merge(extra);
      for (const std::string& path : o.plant) {
        const std::string bytes = read_file(path);
        report::InputFile f;
        f.path = path;
        f.kind = "parameters (--plant)";
        f.bytes = bytes.size();
        f.sha256 = sha256_hex(bytes);
        page.inputs.push_back(f);
      }
    }
    const workflow::ClosedLoopSetup truth = workflow::closed_loop_setup(params, plant_set);
    const ClosedLoopResult on_plant =
        o.plant.empty()
            ? sim
            : simulate_closed_loop(design, truth.plant_robot, truth.sim, scenario, truth.options);
    workflow::FeasibilityRequest request;
    request.truth_known = !o.plant.empty();
    workflow::FeasibilityVerdict v;
    try {
      v = workflow::judge_feasibility(design, weights, params, plant_set, truth, scenario, on_plant,
                                      request);
    } catch (const Error& e) {
      throw e.within("--feasibility");
    }
    page.verdict.text +=
        fmt::format(" Which failed{}: {}: {}.",
                    o.plant.empty() ? " (on the design's model)" : " (on the plant)",
                    workflow::to_string(v.culprit), v.reason);
    page.sections.push_back(report::feasibility_section(
        v.oracle, v.tracked ? &*v.tracked : nullptr, v.cg_limit ? &*v.cg_limit : nullptr,
        v.stall_cg_limit_rad, envelope ? &*envelope : nullptr,
        o.plant.empty() ? "the design's model" : "the plant " + plant_set.files(),
        workflow::to_string(v.culprit), v.reason));
  }
  if (!o.firmware_trace.empty()) {
    const std::string bytes = read_file(o.firmware_trace);
    const TraceSummary fw = summarise_trace(read_closed_loop_trace(o.firmware_trace));
    report::InputFile f;
    f.path = o.firmware_trace;
    f.kind = "firmware trace (boram-simrig)";
    f.bytes = bytes.size();
    f.sha256 = sha256_hex(bytes);
    page.inputs.push_back(f);
    page.verdict.text +=
        fw.stayed_up ? fmt::format(" Firmware in simavr: stays up (max |θ| {:.3g} rad).",
                                   fw.max_abs_theta_rad)
                     : fmt::format(" Firmware in simavr: FALLS at t = {:.3f} s.", fw.fall_time_s);
    page.verdict.ok = page.verdict.ok && fw.stayed_up;
    page.sections.push_back(report::firmware_section(fw, sim, base_name(o.firmware_trace)));
  }

  // What a person looks at first, ahead of the sections; the full parameter
  // table last.
  page.sections.insert(page.sections.begin(),
                       report::glance_section(params, design, sim, sim_svg, validation_svg,
                                              envelope ? &*envelope : nullptr));
  page.sections.push_back(report::parameters_section(params));

  std::filesystem::path dir(o.output_dir);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error(fmt::format("{}: cannot create the folder: {}", o.output_dir, ec.message()));
  std::string out_path = (dir / "report.html").string();
  write_file_atomically(out_path, report::html(page));

  if (o.json) {
    nlohmann::json j;
    j["report"] = out_path;
    j["sections"] = nlohmann::json::array();
    for (const auto& s : page.sections) j["sections"].push_back(s.id);
    j["missing"] = page.missing;
    j["inputs"] = nlohmann::json::array();
    for (const auto& f : page.inputs) {
      j["inputs"].push_back({{"path", f.path}, {"kind", f.kind}, {"sha256", f.sha256}});
    }
    print_json(j);
  } else {
    announce_written(out_path);
    for (const std::string& m : page.missing) fmt::print(stderr, "not in the report: {}\n", m);
  }
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<ReportOptions>();
  CLI::App* sub = root.add_subcommand(
      "report",
      "Write one self-contained HTML page (figures, identified values with uncertainties, "
      "gains, simulation verdict, input files with SHA-256) from parameter files and logs");
  reads_files(
      sub->add_option("files", opts->files,
                      "Parameter files (TOML, layered in order) and experiment logs (CSV), in any "
                      "order; logs are recognised by their '# format = boram-log/1' line")
          ->required());
  reads_files(sub->add_option("--firmware-trace", opts->firmware_trace,
                              "The balancing firmware's run in simavr (boram-simrig --apparatus "
                              "balance --trace FILE), shown beside the host simulation"));
  writes_files(
      sub->add_option("-o,--output", opts->output_dir,
                      "Folder to write report.html into (created if missing)")
          ->required()
          ->check(CLI::Validator(
              [](const std::string& dir) -> std::string {
                std::error_code ec;
                if (std::filesystem::exists(dir, ec) && !std::filesystem::is_directory(dir, ec)) {
                  return dir +
                         ": is a file; -o names the folder to write report.html "
                         "into";
                }
                return {};
              },
              "FOLDER")),
      {WrittenFile{[](const std::string& dir) {
                     return (std::filesystem::path(dir) / "report.html").string();
                   },
                   output_kinds::report_page()}});
  add_lqr_options(*sub, opts->lqr);
  add_robustness_options(*sub, opts->robustness, "the paper's section 10 scenario");
  sub->add_flag("--envelope", opts->envelope,
                "Add the envelope: the largest tilt knock, centre-of-gravity shift and push the "
                "loop survives, each alone (as simulate --envelope), against the scenario's step");
  CLI::Option* feasibility =
      sub->add_flag("--feasibility", opts->feasibility,
                    "Add the feasibility section and say in the verdict which failed: the "
                    "controller, the model or the physical limit (as simulate --feasibility)");
  reads_files(sub->add_option("--plant", opts->plant,
                              "With --feasibility: parameter files layered on top for the plant "
                              "(the truth of a simulated robot, e.g. sim-hardware.toml)")
                  ->needs(feasibility));
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(90, setup);

}  // namespace report_cmd
}  // namespace boram::cli
