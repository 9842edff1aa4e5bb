// A program run in the background by a test (boram-simrig by default, or
// `boram capture`): its stdout read line by line, its stderr optionally kept
// in a file, stopped with SIGTERM at the end.
#pragma once

#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>

#include "present/subprocess.hpp"

namespace boram::testing {

class Simrig {
 public:
  // `stderr_path`: where the program's stderr goes ("" leaves it the test's).
  explicit Simrig(const std::vector<std::string>& args,
                  const std::string& program = BORAM_SIMRIG_EXE,
                  const std::string& stderr_path = "") {
    SpawnOptions o;
    o.out = ChildStream::kPipe;
    if (!stderr_path.empty()) {
      o.err = ChildStream::kFile;
      o.err_file = stderr_path;
    }
    child_.emplace(Child::spawn(program, args, o));
  }
  Simrig(const Simrig&) = delete;
  Simrig& operator=(const Simrig&) = delete;

  pid_t pid() const { return child_->pid(); }

  // The first line on stdout ("ready PATH"), or "" after `timeout_s`.
  std::string first_line(double timeout_s) {
    std::string line;
    pollfd p{child_->out_fd(), POLLIN, 0};
    const auto t0 = std::chrono::steady_clock::now();
    while (line.find('\n') == std::string::npos) {
      const double left =
          timeout_s - std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (left <= 0 || poll(&p, 1, static_cast<int>(left * 1000)) <= 0) return "";
      char c;
      if (read(child_->out_fd(), &c, 1) != 1) return "";
      line += c;
    }
    line.pop_back();
    return line;
  }

  // Waits up to `timeout_s` for the program to end by itself: its exit code
  // (128 + signal when killed), or -1 if it is still running.
  int wait(double timeout_s) { return child_->wait_for(timeout_s).value_or(-1); }

  int stop(int sig = SIGTERM) { return child_->stop(sig); }
  ~Simrig() { stop(); }

 private:
  std::optional<Child> child_;
};

}  // namespace boram::testing
