// boram: system identification and LQR design for two-wheel balancing robots.
#include <fmt/core.h>

#include <algorithm>
#include <exception>
#include <new>

#include "cli/command.hpp"
#include "cli/paths.hpp"
#include "core/error.hpp"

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

void print_warnings(const std::vector<std::string>& warnings) {
  for (const std::string& w : warnings) fmt::print(stderr, "warning: {}\n", w);
}

}  // namespace boram::cli

int main(int argc, char** argv) {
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
