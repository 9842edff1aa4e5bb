// boram capture --port PATH --experiment FILE.toml -o LOG.csv: records one
// experiment from the logging firmware (../CONTRACT.md section 5).
#include "io/capture.hpp"

#include <fmt/format.h>
#include <signal.h>
#include <toml++/toml.h>

#include <atomic>
#include <cmath>

#include "cli/command.hpp"
#include "core/error.hpp"
#include "io/serial_port.hpp"

namespace boram::cli {
namespace {

struct CaptureOptions {
  std::string port;
  int baud = 250000;
  std::string experiment;
  std::string output;
  double duration_s = 0;
  int encoder_cpr = 128;
  double supply_V = 9.0;
  double handshake_s = 3.0;
};

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop = true; }

// The experiment file (../CONTRACT.md section 5). Errors name the file, the
// line and the key.
CaptureSetup read_setup(const std::string& path) {
  toml::table t;
  try {
    t = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}:{}: {}", path, e.source().begin.line, e.description()));
  }
  auto where = [&](std::string_view key) {
    const toml::node* n = t.get(key);
    return n != nullptr ? fmt::format("{}:{}", path, n->source().begin.line) : path;
  };
  auto str = [&](std::string_view key) -> std::optional<std::string> {
    const toml::node* n = t.get(key);
    if (n == nullptr) return std::nullopt;
    if (!n->is_string()) throw Error(fmt::format("{}: '{}' must be a string", where(key), key));
    return n->value<std::string>();
  };
  auto num = [&](std::string_view key) -> std::optional<double> {
    const toml::node* n = t.get(key);
    if (n == nullptr) return std::nullopt;
    auto v = n->value<double>();
    if (!v || !std::isfinite(*v)) {
      throw Error(fmt::format("{}: '{}' must be a finite number", where(key), key));
    }
    return v;
  };
  auto positive = [&](std::string_view key, bool required) -> std::optional<double> {
    auto v = num(key);
    if (!v && required) throw Error(fmt::format("{}: missing required key '{}'", path, key));
    if (v && *v <= 0)
      throw Error(fmt::format("{}: '{}' = {} must be positive", where(key), key, *v));
    return v;
  };
  auto format = str("format");
  if (!format) throw Error(fmt::format("{}: missing required key 'format'", path));
  if (*format != "boram-experiment/1") {
    throw Error(fmt::format("{}: unknown format '{}' (expected boram-experiment/1)",
                            where("format"), *format));
  }
  CaptureSetup s;
  auto experiment = str("experiment");
  if (!experiment) throw Error(fmt::format("{}: missing required key 'experiment'", path));
  if (*experiment != "drop-weight" && *experiment != "torque-speed" && *experiment != "imu" &&
      *experiment != "free") {
    throw Error(fmt::format("{}: experiment = '{}' must be drop-weight, torque-speed, imu or free",
                            where("experiment"), *experiment));
  }
  s.experiment = *experiment;
  s.sample_rate_hz = *positive("sample_rate_hz", true);
  if (s.sample_rate_hz < 31 || s.sample_rate_hz > 10000) {
    throw Error(fmt::format("{}: sample_rate_hz = {} must be within 31..10000 Hz",
                            where("sample_rate_hz"), s.sample_rate_hz));
  }
  s.duration_s = positive("duration_s", false).value_or(0);
  s.pwm_hz = num("pwm_hz").value_or(31370);
  if (std::fabs(s.pwm_hz - 31370) > 10 && std::fabs(s.pwm_hz - 3921) > 10) {
    throw Error(fmt::format("{}: pwm_hz = {} must be 31370 or 3921", where("pwm_hz"), s.pwm_hz));
  }
  if (const toml::node* d = t.get("duties")) {
    const toml::array* a = d->as_array();
    if (a == nullptr) throw Error(fmt::format("{}: 'duties' must be an array", where("duties")));
    for (const toml::node& e : *a) {
      auto v = e.value<double>();
      if (!v || !std::isfinite(*v) || *v < -1 || *v > 1) {
        throw Error(fmt::format("{}: every duty must be a number in [-1, 1]", where("duties")));
      }
      s.duties.push_back(*v);
    }
  }
  s.step_s = num("step_s").value_or(0);
  s.rest_s = num("rest_s").value_or(0);
  if (s.experiment == "torque-speed") {
    if (s.duties.empty()) throw Error(fmt::format("{}: torque-speed needs 'duties'", path));
    positive("step_s", true);
    if (s.rest_s < 0)
      throw Error(fmt::format("{}: 'rest_s' must not be negative", where("rest_s")));
  }
  for (std::string_view key : {"load_mass_kg", "pulley_radius_m"}) {
    if (auto v = positive(key, s.experiment == "drop-weight")) {
      s.extra_metadata.emplace_back(std::string(key), fmt::format("{}", *v));
    }
  }
  s.extra_metadata.emplace_back("experiment_file", path);
  return s;
}

int run(const CaptureOptions& o) {
  CaptureSetup setup = read_setup(o.experiment);
  if (o.duration_s > 0) setup.duration_s = o.duration_s;
  setup.encoder_cpr = o.encoder_cpr;
  setup.supply_V = o.supply_V;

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
               "capture: {} samples, {:.2f} s firmware time ({:.0f} Hz), lost {}, "
               "corrupt {}, skipped {}\n",
               p.samples, p.t_s, p.wall_s > 0 ? static_cast<double>(p.samples) / p.wall_s : 0.0,
               p.frames_lost, p.frames_corrupt, p.frames_skipped);
  };
  CaptureResult r = run_capture(port, setup, o.output, g_stop, show, o.handshake_s);
  fmt::print(stderr, "capture: firmware {}; {} samples to {} ({})\n", r.firmware,
             r.progress.samples, o.output, r.end);
  if (r.end == "port-lost") {
    throw Error(fmt::format("{}: the port went away; {} samples kept in {}", o.port,
                            r.progress.samples, o.output));
  }
  if (r.end == "firmware-error") {
    throw Error(fmt::format("{}: the firmware stopped the run: {}; {} samples kept in {}", o.port,
                            r.firmware_error_text, r.progress.samples, o.output));
  }
  if (r.end == "silent") {
    throw Error(fmt::format("{}: no data from the firmware for 3 s; {} samples kept in {}", o.port,
                            r.progress.samples, o.output));
  }
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<CaptureOptions>();
  CLI::App* cmd = root.add_subcommand(
      "capture", "talk to the logging firmware over a serial port and record one experiment");
  cmd->add_option("--port", opts->port, "serial port (or boram-simrig's pty link)")->required();
  cmd->add_option("--baud", opts->baud, "baud rate (default 250000, the firmware's)");
  cmd->add_option("--experiment", opts->experiment, "experiment file (TOML, boram-experiment/1)")
      ->required();
  cmd->add_option("-o,--output", opts->output, "log file to write (CSV, boram-log/1)")->required();
  cmd->add_option("--duration", opts->duration_s,
                  "seconds of firmware time to log [s] (default: the experiment's duration_s)");
  cmd->add_option("--encoder-cpr", opts->encoder_cpr,
                  "encoder counts per wheel revolution, for the log (default 128)");
  cmd->add_option("--supply-v", opts->supply_V, "motor supply voltage for the log [V] (default 9)");
  cmd->add_option("--handshake-timeout", opts->handshake_s,
                  "seconds to wait for the firmware to answer [s] (default 3)");
  cmd->callback([opts, &exit_code]() { exit_code = run(*opts); });
}

Registration registration(10, setup);

}  // namespace
}  // namespace boram::cli
