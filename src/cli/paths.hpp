// The files a subcommand reads and writes, declared where its flags are
// bound, and checked in one place before the subcommand runs
// (formats/output_guard.hpp, docs/reliability.md "Outputs never destroy inputs"):
//
//   reads_files(sub->add_option("params", ...));
//   writes_file(sub->add_option("-o,--output", ...), output_kinds::gains_header());
//   set_run(sub, exit_code, [opts] { return run(*opts); });
//
// set_run also gives a subcommand that writes files a --force flag (replace an existing
// file that is not the output's own kind, or a captured log), and one that reads files
// --allow-unknown-keys (formats/toml_fields.hpp: unknown keys warn instead of refusing).
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

#include "formats/output_guard.hpp"

namespace boram::cli {

// One file written from an option's value: `path` maps the value to the
// file (empty: the value itself), `kind` says what the file is.
struct WrittenFile {
  std::function<std::string(const std::string& value)> path;
  OutputKind kind;
};

// Marks an option whose values are files the subcommand reads.
CLI::Option* reads_files(CLI::Option* option);
// Marks an option whose value is a file the subcommand writes.
CLI::Option* writes_file(CLI::Option* option, OutputKind kind);
// The same, for an option from which several files are written.
CLI::Option* writes_files(CLI::Option* option, std::vector<WrittenFile> files);

// The subcommand's callback: checks its paths (a boram::UsageError, exit 2,
// before anything is read or written), then stores run()'s exit status.
void set_run(CLI::App* sub, int& exit_code, std::function<int()> run);

// Throws std::logic_error naming a subcommand below `root` that marked
// files but runs without set_run (main.cpp calls it once the subcommands are
// set up, so that a forgotten check fails every run, tests included).
void verify_path_checks(const CLI::App& root);

}  // namespace boram::cli
