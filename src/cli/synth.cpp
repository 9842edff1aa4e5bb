// boram synth EXPERIMENT.toml --plant PARAMS... -o LOG.csv : a synthetic
// experiment log from the simulated robot, and its truth file beside it.
#include "core/synth.hpp"

#include <fmt/format.h>

#include <chrono>
#include <memory>
#include <nlohmann/json.hpp>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/paths.hpp"
#include "core/error.hpp"
#include "formats/atomic_file.hpp"
#include "formats/experiment.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "formats/setup_metadata.hpp"
#include "formats/simulation_params.hpp"
#include "formats/synth_output.hpp"

namespace boram::cli {
namespace synth_cmd {

struct SynthOptions {
  std::string experiment;
  std::vector<std::string> plant;
  std::string output;
  std::uint64_t seed = 1;
  bool json = false;
};

int run(const SynthOptions& o) {
  Experiment experiment = read_experiment(o.experiment);
  print_warnings(experiment.warnings);
  ParamSet params = ParamSet::load(o.plant);
  print_warnings(params.warnings());
  RobotParams robot = robot_params(params);
  SimulationParams sim = simulation_params(params);
  // The log records the simulated robot's supply and encoder; an experiment
  // file that states others is told so (capture would log its values).
  std::vector<std::string> setup_warnings;
  choose_setup_value("supply_V", "V",
                     {SetupValue{robot.supply_V, params.where("drive.supply_V") + " (the plant)"},
                      experiment.supply_V ? std::optional<SetupValue>(SetupValue{
                                                *experiment.supply_V, experiment.supply_V_where})
                                          : std::nullopt},
                     setup_warnings);
  choose_setup_value(
      "encoder_cpr", "counts/rev",
      {SetupValue{static_cast<double>(sim.sensors.encoder_cpr), "the plant's encoder"},
       experiment.encoder_cpr
           ? std::optional<SetupValue>(SetupValue{static_cast<double>(*experiment.encoder_cpr),
                                                  experiment.encoder_cpr_where})
           : std::nullopt},
      setup_warnings);
  print_warnings(setup_warnings);
  SynthRun run;
  try {
    // A long run says how far it has got, once a second on stderr.
    const auto t0 = std::chrono::steady_clock::now();
    auto last = t0;
    auto progress = [&](double t_s) {
      const auto now = std::chrono::steady_clock::now();
      if (now - last < std::chrono::seconds(1)) return;
      last = now;
      fmt::print(stderr, "synth: {:.0f} of {:g} s simulated ({:.0f} %)\n", t_s,
                 experiment.spec.duration_s, 100 * t_s / experiment.spec.duration_s);
    };
    run = synthesize(robot, sim, experiment.spec, o.seed, progress);
  } catch (const Error& e) {
    throw e.within(o.experiment);
  }
  SynthSource source{o.experiment, params.files()};
  Log log = synth_log(run, experiment.spec, robot, sim, source);
  log.path = o.output;
  const std::string truth_path = truth_path_for(o.output);
  write_log(o.output, log);
  write_file_atomically(truth_path, synth_truth_toml(run, experiment.spec, robot, sim, source));
  if (o.json) {
    nlohmann::json j;
    j["log"] = o.output;
    j["truth"] = truth_path;
    j["experiment"] = experiment.spec.experiment;
    j["rows"] = run.rows.size();
    j["seed"] = o.seed;
    j["J_kgm2"] = robot.motor_inertia_kgm2;
    j["tau_f_Nm"] = robot.friction_torque_Nm;
    j["K_Nm_per_A"] = robot.torque_constant_Nm_per_A;
    j["R_ohm"] = robot.resistance_ohm;
    if (run.truth.detach_time_s >= 0) j["detach_time_s"] = run.truth.detach_time_s;
    print_json(j);
  }
  announce_written(
      o.output, fmt::format("{} rows, {} experiment", run.rows.size(), experiment.spec.experiment));
  announce_written(truth_path, "its true values");
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<SynthOptions>();
  CLI::App* sub =
      root.add_subcommand("synth",
                          "Run an experiment file on the simulated robot and write its log (and a "
                          "LOG.truth.toml with the true values beside it)");
  reads_files(sub->add_option("experiment", opts->experiment,
                              "Experiment file (TOML, docs/formats.md): drop-weight, torque-speed, "
                              "validation, imu, swing or servo")
                  ->required());
  reads_files(
      sub->add_option("--plant", opts->plant,
                      "Parameter files of the simulated robot (TOML, with an optional [simulation] "
                      "table); a key in a later file overrides an earlier one")
          ->required());
  writes_files(sub->add_option("-o,--output", opts->output,
                               "The log to write (CSV, written whole or not at all)")
                   ->required(),
               {WrittenFile{{}, output_kinds::synthetic_log()},
                WrittenFile{truth_path_for, output_kinds::synth_truth()}});
  sub->add_option("--seed", opts->seed, "Seed of the noise generators (same seed, same log)")
      ->capture_default_str();
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(70, setup);

}  // namespace synth_cmd
}  // namespace boram::cli
