// The one check every command makes on its paths before it reads or writes
// anything (docs/reliability.md, "Outputs never destroy inputs"):
//   - an output that is one of the command's inputs (but for a file of
//     identified values that --write-params updates in place) (the same file, through
//     a symbolic or hard link or another spelling such as ./robot.toml) is
//     refused, and so are two outputs that are one file;
//   - an output that is a folder, or an input that is a folder, is refused;
//   - an existing file at an output's path that is not that output's own
//     kind (a boram log where a trace goes, a hand-written parameter file
//     where a gains header goes) is refused unless `force`.
// Every refusal is a boram::UsageError (exit 2) naming the path and the flag.
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace boram {

// What an output file is, and how to tell that an existing file is one
// (then it may be replaced: it is the command's own earlier output).
struct OutputKind {
  std::string description;  // "a trace CSV of boram kalman"
  // Given the path and up to the first 1 MiB of an existing file.
  std::function<bool(const std::string& path, const std::string& head)> recognises;
  // Whether the output is merged into the existing file rather than replacing
  // it (--write-params): then it may also be one of the inputs (README:
  // `--params robot.toml identified.toml --write-params identified.toml`),
  // and --force never lets it touch a file it does not recognise.
  bool updates_in_place = false;
  // For a refusal that --force cannot lift: the reason, from the same rule
  // the writer applies (formats/identified_params.hpp).
  std::function<std::string(const std::string& path, const std::string& head)> refusal;
  // Whether an existing file of this kind is precious too (a captured log:
  // the one thing a user cannot make again at a keyboard): refused unless
  // `force`, like a foreign file; `force_note` then says what --force does
  // with the old one at `path` ("; the old one is then kept as LOG.~N~").
  bool keeps_own_kind = false;
  std::function<std::string(const std::string& path)> force_note;
};

namespace output_kinds {
// A boram log: "# format = boram-log/1" first.
OutputKind log();
// A log `boram synth` wrote (a boram log with `# source = boram synth`): the
// only log synth replaces without --force, so that it never overwrites a
// captured one.
OutputKind synthetic_log();
// The log `boram capture` writes: any existing log is refused without
// --force (which keeps the old one as a numbered backup, link/capture.hpp).
OutputKind captured_log();
// A CSV whose first line is exactly `header` (without the newline).
OutputKind csv(std::string description, std::string header);
// The header written by `boram gains -o`.
OutputKind gains_header();
OutputKind servo_header();
// A figure (SVG, PNG or PDF by the path's extension, present/plot.hpp).
OutputKind figure();
// A file of identified values updated by --write-params.
OutputKind identified_params();
// A synthetic log's truth file (boram synth).
OutputKind synth_truth();
// The report page (boram report).
OutputKind report_page();
}  // namespace output_kinds

struct OutputTarget {
  std::string flag;  // "-o", "--plot": for messages
  std::string path;
  const OutputKind* kind = nullptr;
};

struct InputPath {
  std::string flag;  // "PARAMS", "--plant"
  std::string path;
};

// Throws boram::UsageError for the first rule above that is broken.
// Inputs that do not exist are left to their readers.
void check_output_paths(const std::vector<InputPath>& inputs,
                        const std::vector<OutputTarget>& outputs, bool force);

}  // namespace boram
