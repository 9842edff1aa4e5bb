// boram capture --port PATH --experiment FILE.toml -o LOG.csv: records one
// experiment from the logging firmware (docs/firmware.md). The set-up the
// log records and the firmware cannot tell (supply_V, encoder_cpr) comes from
// the flags, the experiment file or the parameter files, never from a guess.
#include "link/capture.hpp"

#include <fmt/format.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <cmath>

#include "cli/command.hpp"
#include "cli/paths.hpp"
#include "cli/ranges.hpp"
#include "core/drop_weight.hpp"
#include "core/error.hpp"
#include "core/servo_loop.hpp"
#include "formats/experiment.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "formats/setup_metadata.hpp"
#include "link/serial_port.hpp"

namespace boram::cli {
namespace capture_cmd {

struct CaptureOptions {
  std::string port;
  int baud = 250000;
  std::string experiment;
  std::string output;
  std::vector<std::string> params;
  double duration_s = 0;
  int encoder_cpr = 0;
  double supply_V = 0;
  double handshake_s = 3.0;
  CLI::Option* duration_flag = nullptr;
  CLI::Option* encoder_cpr_flag = nullptr;
  CLI::Option* supply_flag = nullptr;
  CLI::Option* force_flag = nullptr;
};

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop = true; }

// The experiment file (docs/formats.md, formats/experiment.hpp) as the
// capture's set-up.
CaptureSetup read_setup(const std::string& path, Experiment& x) {
  x = read_experiment(path);
  print_warnings(x.warnings);
  const ExperimentSpec& e = x.spec;
  CaptureSetup s;
  s.experiment = e.experiment;
  s.sample_rate_hz = e.sample_rate_hz;
  if (s.sample_rate_hz < 31 || s.sample_rate_hz > 10000) {
    throw Error(
        fmt::format("{}: sample_rate_hz = {} must be within 31..10000 Hz for the "
                    "logging firmware",
                    path, s.sample_rate_hz));
  }
  s.duration_s = e.duration_s;
  s.pwm_hz = e.pwm_hz;
  s.duties = e.duties;
  s.step_s = e.step_s;
  s.rest_s = e.rest_s;
  s.segment_s = e.segment_s;
  if (e.experiment == "drop-weight" || e.load_mass_kg > 0) {
    s.extra_metadata.emplace_back("load_mass_kg", fmt::format("{}", e.load_mass_kg));
    s.extra_metadata.emplace_back("pulley_radius_m", fmt::format("{}", e.pulley_radius_m));
  }
  if (e.experiment == "torque-speed" && e.load_mass_kg > 0) {
    // A lift (experiments/lift.toml): positive duty winds the weight up.
    s.extra_metadata.emplace_back("load_torque_sign", "-1");
    s.extra_metadata.emplace_back("load_wheel", e.drop_wheel == 0 ? "left" : "right");
  }
  if (e.experiment == "swing") {
    // The body that swung (docs/swing.md): the added mass and its distance
    // from the axle, 0 and 0 for the plain body, always written so that the
    // log alone says which run it is.
    s.extra_metadata.emplace_back("added_mass_kg", fmt::format("{}", e.added_mass_kg));
    s.extra_metadata.emplace_back("added_mass_distance_m",
                                  fmt::format("{}", e.added_mass_distance_m));
  }
  if (e.experiment == "servo") {
    s.controller = e.controller;
    s.step_rad = e.step_rad;
  }
  if (e.experiment == "drop-weight" && e.emf_divider_gain > 0) {
    // The back-emf channel (docs/drop-weight.md): A5 in place of the gyro.
    s.emf_a5 = true;
    s.extra_metadata.emplace_back("emf_divider_gain", fmt::format("{}", e.emf_divider_gain));
    s.extra_metadata.emplace_back("emf_wheel", e.emf_wheel == 0 ? "left" : "right");
    s.extra_metadata.emplace_back("adc_reference_V", "5");
  }
  s.extra_metadata.emplace_back("experiment_file", path);
  return s;
}

// supply_V and encoder_cpr for the log: the flag, else the experiment file,
// else the parameter files (a disagreement warns, naming both); none of them:
// a usage error (exit 2) naming what to give.
void resolve_metadata(const CaptureOptions& o, const Experiment& x, CaptureSetup& setup) {
  std::optional<ParamSet> params;
  if (!o.params.empty()) {
    params = ParamSet::load(o.params);
    print_warnings(params->warnings());
  }
  std::vector<std::string> warnings;
  auto from_flag = [](const CLI::Option* flag, double v,
                      const char* name) -> std::optional<SetupValue> {
    if (flag == nullptr || flag->count() == 0) return std::nullopt;
    return SetupValue{v, name};
  };
  auto supply = choose_setup_value(
      "supply_V", "V",
      {from_flag(o.supply_flag, o.supply_V, "--supply-v"),
       x.supply_V ? std::optional<SetupValue>(SetupValue{*x.supply_V, x.supply_V_where})
                  : std::nullopt,
       params ? params_supply_V(*params) : std::nullopt},
      warnings);
  auto cpr = choose_setup_value(
      "encoder_cpr", "counts/rev",
      {from_flag(o.encoder_cpr_flag, o.encoder_cpr, "--encoder-cpr"),
       x.encoder_cpr ? std::optional<SetupValue>(
                           SetupValue{static_cast<double>(*x.encoder_cpr), x.encoder_cpr_where})
                     : std::nullopt,
       params ? params_encoder_cpr(*params) : std::nullopt},
      warnings);
  if (!supply) {
    throw CLI::ValidationError(fmt::format(
        "no motor supply voltage for the log: give --supply-v V, supply_V in {}, or a parameter "
        "file with drive.supply_V (--params FILE){}",
        o.experiment, params ? " (not in " + params->files() + ")" : ""));
  }
  if (!cpr) {
    throw CLI::ValidationError(fmt::format(
        "no encoder counts per wheel revolution for the log: give --encoder-cpr N, encoder_cpr "
        "in {}, or a parameter file with sensors.encoder_cpr (--params FILE){}",
        o.experiment, params ? " (not in " + params->files() + ")" : ""));
  }
  print_warnings(warnings);
  setup.supply_V = supply->value;
  setup.encoder_cpr = static_cast<int>(cpr->value);
  if (setup.experiment == "servo") {
    // The firmware runs the step in whole counts of its 16-bit counter:
    // refused here, before the port is opened, naming the file's key.
    try {
      firmware_servo(setup.controller, setup.step_rad, setup.supply_V, setup.encoder_cpr);
    } catch (const Error& e) {
      throw e.within(fmt::format("{}: key 'step_rad' = {}", o.experiment, setup.step_rad));
    }
  }
}

// A drop-weight run in which neither wheel turned: most often a rig whose
// weight had already fallen (a second capture without winding it back).
// `backup`: where the file the log replaced was kept (--force), or empty.
void warn_if_nothing_turned(const std::string& path, const std::string& port,
                            const std::string& backup) {
  const Log log = read_log(path);
  auto travel = [](const std::vector<std::int64_t>& counts) {
    std::int64_t most = 0;
    for (const std::int64_t c : counts)
      most = std::max<std::int64_t>(most, std::llabs(c - counts.front()));
    return most;
  };
  const std::int64_t most =
      std::max<std::int64_t>(log.enc_left.empty() ? 0 : travel(log.enc_left),
                             log.enc_right.empty() ? 0 : travel(log.enc_right));
  if (most < kDropWeightMinMotionCounts) {
    fmt::print(stderr,
               "warning: {}: neither wheel turned in this drop-weight run (at most {} counts): "
               "was the weight already down? Wind the string back onto the rim (or restart "
               "boram-simrig) and capture again; this run is kept in {}{}\n",
               port, most, path,
               backup.empty() ? std::string() : fmt::format(", the log it replaced in {}", backup));
  }
}

int run(const CaptureOptions& o) {
  // Everything the command line and the files say is checked before the
  // port is opened.
  Experiment x;
  CaptureSetup setup = read_setup(o.experiment, x);
  if (o.duration_flag != nullptr && o.duration_flag->count() > 0) setup.duration_s = o.duration_s;
  setup.replace_existing = o.force_flag != nullptr && o.force_flag->count() > 0;
  resolve_metadata(o, x, setup);

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  SerialPort port(o.port, o.baud);
  fmt::print(stderr, "capture: {} at {} baud, {} experiment from {}\n", o.port, o.baud,
             setup.experiment, o.experiment);
  auto show = [](const CaptureProgress& p) {
    fmt::print(stderr,
               "capture: {} samples, {:.2f} s firmware time ({:.0f} samples per wall-clock "
               "second), lost {}, "
               "corrupt {}, skipped {}, out of order {}\n",
               p.samples, p.t_s, p.wall_s > 0 ? static_cast<double>(p.samples) / p.wall_s : 0.0,
               p.frames_lost, p.frames_corrupt, p.frames_skipped, p.frames_out_of_order);
  };
  CaptureResult r = run_capture(port, setup, o.output, g_stop, show, o.handshake_s);
  fmt::print(stderr, "capture: firmware {}; {} samples to {} ({})\n", r.firmware,
             r.progress.samples, o.output, capture_end_name(r.end));
  if (!r.backup.empty()) {
    fmt::print(stderr, "capture: the log that was in {} is kept in {} (--force)\n", o.output,
               r.backup);
  }
  const CaptureProgress& p = r.progress;
  // What the line did to the run, for the messages below.
  std::string damage;
  if (p.frames_lost + p.frames_corrupt + p.frames_out_of_order > 0) {
    damage = fmt::format("{} frames lost, {} corrupt, {} out of order", p.frames_lost,
                         p.frames_corrupt, p.frames_out_of_order);
  }
  const std::string kept = fmt::format("{} samples kept in {}{}", p.samples, o.output,
                                       damage.empty() ? std::string() : " (" + damage + ")");
  // A run cut short by the line or the firmware keeps its rows (a valid log
  // up to the fault) and exits 1 with one error line (docs/reliability.md).
  if (r.end == CaptureEnd::kPortLost) {
    throw Error(fmt::format("{}: the port went away; {}", o.port, kept));
  }
  if (r.end == CaptureEnd::kFirmwareError) {
    throw Error(fmt::format("{}: the firmware stopped the run: {}; {}", o.port,
                            r.firmware_error_text, kept));
  }
  if (r.end == CaptureEnd::kSilent) {
    throw Error(fmt::format("{}: no data from the firmware for 3 s; {}", o.port, kept));
  }
  if (r.end == CaptureEnd::kFirmwareReset) {
    throw Error(fmt::format(
        "{}: the firmware restarted mid-run (reset: it answers, but no longer logs); {}", o.port,
        kept));
  }
  if (!damage.empty()) {
    fmt::print(stderr, "warning: {}: {} on the line; their samples are not in {} (gaps in seq)\n",
               o.port, damage, o.output);
  }
  if (setup.experiment == "drop-weight") warn_if_nothing_turned(o.output, o.port, r.backup);
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<CaptureOptions>();
  CLI::App* cmd = root.add_subcommand(
      "capture", "Talk to the logging firmware over a serial port and record one experiment");
  cmd->add_option("--port", opts->port, "serial port (or boram-simrig's pty link)")->required();
  cmd->add_option("--baud", opts->baud, "baud rate (default 250000, the firmware's)")
      ->check(plausible("capture.baud"));
  reads_files(cmd->add_option("--experiment", opts->experiment,
                              "experiment file (TOML, boram-experiment/1)")
                  ->required());
  writes_file(
      cmd->add_option(
             "-o,--output", opts->output,
             "log file to write (CSV, boram-log/1); an existing one is refused unless --force, "
             "which keeps it as LOG.~N~")
          ->required(),
      output_kinds::captured_log());
  reads_files(cmd->add_option(
                     "--params", opts->params,
                     "parameter files (TOML), later ones override earlier ones: drive.supply_V and "
                     "sensors.encoder_cpr for the log")
                  ->expected(1, -1));
  opts->duration_flag =
      cmd->add_option("--duration", opts->duration_s,
                      "seconds of firmware time to log [s] (default: the experiment's duration_s)")
          ->check(plausible("experiment.duration_s"));
  opts->encoder_cpr_flag =
      cmd->add_option("--encoder-cpr", opts->encoder_cpr,
                      "encoder counts per wheel revolution, for the log (default: encoder_cpr of "
                      "the experiment file, else sensors.encoder_cpr of --params)")
          ->check(plausible("sensors.encoder_cpr"));
  opts->supply_flag =
      cmd->add_option("--supply-v", opts->supply_V,
                      "motor supply voltage for the log [V] (default: supply_V of the experiment "
                      "file, else drive.supply_V of --params)")
          ->check(plausible("drive.supply_V"));
  cmd->add_option("--handshake-timeout", opts->handshake_s,
                  "seconds to wait for the firmware to answer [s] (default 3)")
      ->check(plausible("capture.handshake_timeout_s"));
  set_run(cmd, exit_code, [opts] { return run(*opts); });
  opts->force_flag = cmd->get_option_no_throw("--force");
}

Registration registration(10, setup);

}  // namespace capture_cmd
}  // namespace boram::cli
