// Runs the boram binary (or any program) as a user would, for end-to-end
// tests: captures exit status, stdout and stderr separately.
#pragma once

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "present/subprocess.hpp"

namespace boram::testing {

struct RunResult {
  int exit_code = -1;  // 128 + signal when killed by a signal
  std::string out, err;
};

// A program that cannot be started is exit code 127 with the reason on err,
// as a shell has it.
inline RunResult run_program(const std::string& program, const std::vector<std::string>& args) {
  try {
    Child::Output o = run_captured(program, args);
    return {o.exit_code, std::move(o.out), std::move(o.err)};
  } catch (const Error& e) {
    return {127, "", std::string(e.what()) + "\n"};
  }
}

// Runs `boram ARGS...`.
inline RunResult run_boram(const std::vector<std::string>& args) {
  return run_program(BORAM_EXE, args);
}

// A fresh empty folder for one test's files, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "boram-test-XXXXXX").string();
    path_ = mkdtemp(tmpl.data());
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return path_ + "/" + name; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

inline void write_text(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

inline std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The path of a file in the source tree.
inline std::string source_path(const std::string& relative) {
  return std::string(BORAM_SOURCE_DIR) + "/" + relative;
}

}  // namespace boram::testing
