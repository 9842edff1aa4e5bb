// boram report FILES... -o DIR : one self-contained HTML page from parameter
// files and logs: every identified value with its uncertainty, the gains and
// their figure, and the files (SHA-256) and version that produced it.
#include "io/report.hpp"

#include <fmt/format.h>

#include <chrono>
#include <ctime>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "core/balance_model.hpp"
#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "io/figures.hpp"
#include "io/log.hpp"
#include "io/params.hpp"
#include "io/plot.hpp"
#include "io/sha256.hpp"

namespace boram::cli {
namespace {

struct ReportOptions {
  std::vector<std::string> files;
  std::string output_dir;
  double ts_s = 0.02;
  std::vector<double> q{100, 100, 1, 1};
  double r = 1;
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

int run(const ReportOptions& o) {
  if (o.q.size() != 4) {
    throw Error(
        fmt::format("--q: expected 4 weights (x, theta, x_dot, theta_dot), got {}", o.q.size()));
  }
  report::Page page;
  page.title = "boram report";
  page.version = BORAM_VERSION;
  page.generated_utc = utc_now();
  page.command_line = "boram report";
  for (const std::string& f : o.files) page.command_line += " " + f;
  page.command_line += " -o " + o.output_dir;

  std::vector<std::string> param_files;
  std::vector<std::pair<std::string, Log>> logs;
  for (const std::string& path : o.files) {
    std::string bytes = read_file(path);
    if (looks_like_log(bytes)) {
      Log log = parse_log(bytes, path);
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

  page.sections.push_back(report::parameters_section(params));

  RobotParams robot = robot_params(params);
  LqrWeights weights;
  weights.q = Eigen::Vector4d(o.q[0], o.q[1], o.q[2], o.q[3]);
  weights.r = o.r;
  BalanceDesign design;
  try {
    design = design_balance_controller(robot, o.ts_s, weights);
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", params.files(), e.what()));
  }
  std::string svg =
      plot::render(figures::gains(design, names), plot::Format::kSvg, "report figure (gains)");
  page.sections.push_back(report::gains_section(design, names, svg));

  // Sections whose commands are not in this build yet.
  int drop_logs = 0, torque_logs = 0;
  for (const auto& [path, log] : logs) {
    drop_logs += log.experiment == "drop-weight";
    torque_logs += log.experiment == "torque-speed";
  }
  page.missing.push_back(fmt::format(
      "Drop-weight fit (J, tau_f): `boram fit drop-weight` is not in this build ({} drop-weight "
      "log(s) given).",
      drop_logs));
  page.missing.push_back(
      fmt::format("Torque-speed fit (K, R) and PWM comparison: `boram fit torque-speed` and `boram "
                  "compare-pwm` are not in this build ({} torque-speed log(s) given).",
                  torque_logs));
  page.missing.push_back(
      "Closed-loop simulation and its verdict: `boram simulate` is not in this build.");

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
    fmt::print(stderr, "wrote {}\n", out_path);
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
  sub->add_option("files", opts->files,
                  "Parameter files (TOML, layered in order) and experiment logs (CSV), in any "
                  "order; logs are recognised by their '# format = boram-log/1' line")
      ->required();
  sub->add_option("-o,--output", opts->output_dir,
                  "Folder to write report.html into (created if missing)")
      ->required();
  sub->add_option("--ts", opts->ts_s, "Controller sample period for the gains, in seconds")
      ->capture_default_str();
  sub->add_option("--q", opts->q, "LQR state weights, as for boram gains")
      ->delimiter(',')
      ->expected(4)
      ->default_str("100,100,1,1");
  sub->add_option("--r", opts->r, "LQR input weight on the motor voltage, in 1/V^2")
      ->capture_default_str();
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  sub->callback([opts, &exit_code] { exit_code = run(*opts); });
}

Registration registration(90, setup);

}  // namespace
}  // namespace boram::cli
