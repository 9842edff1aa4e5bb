// Subcommands register themselves: one file per subcommand in src/cli/, each
// with an options struct, a setup function that binds the flags and a run
// function that calls the core and prints. main.cpp only parses and dispatches.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

#include "core/closed_loop.hpp"
#include "formats/log.hpp"

namespace boram::cli {

// Binds a subcommand's flags below `root`. Its callback stores the command's
// exit status in `exit_code`; expected failures throw boram::Error.
using SetupFn = std::function<void(CLI::App& root, int& exit_code)>;

struct Registration {
  // `order` sorts the subcommands in `boram --help`.
  Registration(int order, SetupFn setup);
};

struct RegisteredCommand {
  int order;
  SetupFn setup;
};
std::vector<RegisteredCommand>& registered_commands();

// The group subcommand `name` (e.g. "fit") below `root`, created on first use.
CLI::App& group(CLI::App& root, const std::string& name, const std::string& description);

// "wrote PATH" (and ` (note)` when a note is given) on stderr: every file a
// command writes is announced there, in text mode and with --json alike,
// so that stdout holds only the result.
void announce_written(const std::string& path, const std::string& note = "");

// Prints each parameter-file warning to stderr as "warning: ...".
void print_warnings(const std::vector<std::string>& warnings);

// read_log, and on stderr the warning for a run that did not end as `done`
// (formats/log.hpp incomplete_run_warning): every command that fits or
// uses a log reads it through this.
Log read_input_log(const std::string& path);
// The logs of one fit: each through read_input_log, then refused when they
// are of different robots, or with `one_drive` of different PWM frequencies
// (formats/setup_metadata.hpp refuse_mixed_setup).
std::vector<Log> read_input_logs(const std::vector<std::string>& paths, bool one_drive = false);

// The scenario of `--scenario PATH` (its warnings printed), or the paper's
// section 10 when `path` is empty.
Scenario scenario_option(const std::string& path);

// When the leading words of `args` (argv without the program) name a command
// that `app` does not have, the message that names it, the nearest known
// one when it is near, and the known ones; else empty.
std::string unknown_subcommand(const CLI::App& app, const std::vector<std::string>& args);

// The command line this run was started with, "boram ARGS...", each argument
// that a shell would split or expand in single quotes: what the fits record
// as `provenance.*.command` and the report as how it was made. Set by main.
const std::string& invocation();
void set_invocation(const std::vector<std::string>& args);

}  // namespace boram::cli
