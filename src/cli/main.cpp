// boram: system identification and LQR design for two-wheel balancing robots.
#include <fmt/core.h>
#include <glog/logging.h>

#include <algorithm>
#include <exception>
#include <new>
#include <string>
#include <vector>

#include "cli/command.hpp"
#include "cli/paths.hpp"
#include "core/error.hpp"
#include "formats/scenario.hpp"
#include "formats/setup_metadata.hpp"
#include "formats/toml_fields.hpp"

namespace boram::cli {

std::vector<RegisteredCommand>& registered_commands() {
  static std::vector<RegisteredCommand> commands;
  return commands;
}

Registration::Registration(int order, SetupFn setup) {
  registered_commands().push_back({order, std::move(setup)});
}

CLI::App& group(CLI::App& root, const std::string& name, const std::string& description) {
  for (CLI::App* sub : root.get_subcommands({})) {
    if (sub->get_name() == name) return *sub;
  }
  CLI::App* sub = root.add_subcommand(name, description);
  sub->require_subcommand(1);
  return *sub;
}

void announce_written(const std::string& path, const std::string& note) {
  fmt::print(stderr, "wrote {}{}\n", path, note.empty() ? "" : " (" + note + ")");
}

void print_warnings(const std::vector<std::string>& warnings) {
  for (const std::string& w : warnings) fmt::print(stderr, "warning: {}\n", w);
}

Log read_input_log(const std::string& path) {
  Log log = read_log(path);
  if (const auto warning = incomplete_run_warning(log)) print_warnings({*warning});
  return log;
}

std::vector<Log> read_input_logs(const std::vector<std::string>& paths, bool one_drive) {
  std::vector<Log> logs;
  for (const std::string& path : paths) logs.push_back(read_input_log(path));
  std::vector<const Log*> each;
  for (const Log& log : logs) each.push_back(&log);
  refuse_mixed_setup(each, one_drive);
  return logs;
}

Scenario scenario_option(const std::string& path) {
  if (path.empty()) return Scenario{};
  ScenarioFile file = read_scenario(path);
  print_warnings(file.warnings);
  return file.scenario;
}

namespace {

std::string& invocation_text() {
  static std::string text = "boram";
  return text;
}

}  // namespace

const std::string& invocation() { return invocation_text(); }

void set_invocation(const std::vector<std::string>& args) {
  std::string text = "boram";
  for (const std::string& a : args) {
    const bool plain = !a.empty() && a.find_first_not_of(
                                         "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                         "0123456789-_./=:,+@%") == std::string::npos;
    if (plain) {
      text += " " + a;
    } else {
      std::string quoted = "'";
      for (char c : a) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
      text += " " + quoted + "'";
    }
  }
  invocation_text() = text;
}

std::string unknown_subcommand(const CLI::App& app, const std::vector<std::string>& args) {
  const CLI::App* at = &app;
  std::string path = app.get_name();
  for (const std::string& word : args) {
    if (word.empty() || word[0] == '-') return "";  // a flag: CLI11 judges the rest
    const std::vector<const CLI::App*> subs = at->get_subcommands({});
    if (subs.empty()) return "";  // a command's positional argument
    const CLI::App* next = nullptr;
    for (const CLI::App* sub : subs) {
      if (sub->get_name() == word) next = sub;
    }
    if (next != nullptr) {
      at = next;
      path += " " + word;
      continue;
    }
    std::string names;
    std::vector<std::string> known;
    for (const CLI::App* sub : subs) {
      names += (names.empty() ? "" : ", ") + sub->get_name();
      known.push_back(sub->get_name());
    }
    const std::string closest = nearest_name(word, known);
    const bool near = !closest.empty();
    return fmt::format("'{} {}' is not a command{}; the commands of '{}' are: {}", path, word,
                       near ? fmt::format(" (did you mean '{} {}'?)", path, closest) : "", path,
                       names);
  }
  return "";
}

}  // namespace boram::cli

int main(int argc, char** argv) {
  // Ceres reports through glog: its solver notes and warnings never reach
  // stderr, where only boram's own lines belong (a failed fit reaches the
  // user as one "error:" line). Set once, before any command runs.
  FLAGS_minloglevel = google::GLOG_FATAL;
  CLI::App app{
      "boram: identify a two-wheel balancing robot (drop-weight and torque-speed runs),\n"
      "design its discrete LQR and write the balancing firmware's gains header.",
      "boram"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "boram " BORAM_VERSION);
  int exit_code = 0;
  auto& commands = boram::cli::registered_commands();
  std::stable_sort(commands.begin(), commands.end(),
                   [](const auto& a, const auto& b) { return a.order < b.order; });
  for (const auto& command : commands) command.setup(app, exit_code);
  boram::cli::verify_path_checks(app);
  // `boram help` is `boram --help`; a mistyped command is named, with the
  // nearest known one, before CLI11 can call it a missing subcommand.
  const std::vector<std::string> args(argv + std::min(argc, 1), argv + argc);
  boram::cli::set_invocation(args);
  if (args.size() == 1 && args[0] == "help") {
    fmt::print("{}", app.help());
    return 0;
  }
  if (const std::string unknown = boram::cli::unknown_subcommand(app, args); !unknown.empty()) {
    fmt::print(stderr, "error: {} (run with --help for usage)\n", unknown);
    return 2;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // Usage errors: unknown flag, missing argument, bad flag value (exit 2).
    fmt::print(stderr, "error: {} (run with --help for usage)\n", e.what());
    return 2;
  } catch (const boram::UsageError& e) {
    fmt::print(stderr, "error: {}\n", e.what());
    return 2;
  } catch (const boram::Error& e) {
    fmt::print(stderr, "error: {}\n", e.what());
    return 1;
  } catch (const std::bad_alloc&) {
    fmt::print(stderr, "error: out of memory\n");
    return 1;
  } catch (const std::exception& e) {
    fmt::print(stderr, "error: {}\n", e.what());
    return 1;
  }
  return exit_code;
}
