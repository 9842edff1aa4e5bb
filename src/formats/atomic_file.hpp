// Output files are written completely or not at all (docs/usage.md and docs/reliability.md):
// the contents go to a temporary file ".NAME.tmp-PID-XXXXXX" in the same
// folder, are flushed to disk (fsync), the temporary file is renamed over the
// target and the folder is flushed too. A write killed before the rename
// leaves its temporary file (never under the output's name); the next write
// of the same output removes those whose process is gone
// (docs/reliability.md, "Interrupted writes").
#pragma once

#include <string>
#include <string_view>

namespace boram {

// Throws boram::Error naming `path` when the file cannot be written; an
// existing file at `path` is then left untouched.
void write_file_atomically(const std::string& path, std::string_view contents);

// Moves the file at `path` to the first free name `PATH.~1~`, `PATH.~2~`,
// ... (as `cp --backup=numbered` names them) without ever replacing a file,
// and returns that name; throws boram::Error naming `path` when it cannot.
std::string move_to_numbered_backup(const std::string& path);

// The whole contents of a file; throws boram::Error naming `path`.
std::string read_file(const std::string& path);

}  // namespace boram
