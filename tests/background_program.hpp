// A program run in the background by a test (boram-simrig by default, or
// `boram capture`): its stdout read line by line, its stderr optionally kept
// in a file, stopped with SIGTERM at the end.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

namespace boram::testing {

class Simrig {
 public:
  // `stderr_path`: where the program's stderr goes ("" leaves it the test's).
  explicit Simrig(const std::vector<std::string>& args,
                  const std::string& program = BORAM_SIMRIG_EXE,
                  const std::string& stderr_path = "") {
    int out[2];
    if (pipe2(out, O_CLOEXEC) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(out[1], 1);
      if (!stderr_path.empty()) {
        const int err = open(stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (err >= 0) {
          dup2(err, 2);
          close(err);
        }
      }
      std::vector<char*> argv;
      const std::string exe = program;
      argv.push_back(const_cast<char*>(exe.c_str()));
      for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(exe.c_str(), argv.data());
      _exit(127);
    }
    close(out[1]);
    out_ = out[0];
  }
  Simrig(const Simrig&) = delete;
  Simrig& operator=(const Simrig&) = delete;

  pid_t pid() const { return pid_; }

  // The first line on stdout ("ready PATH"), or "" after `timeout_s`.
  std::string first_line(double timeout_s) {
    std::string line;
    pollfd p{out_, POLLIN, 0};
    const auto t0 = std::chrono::steady_clock::now();
    while (line.find('\n') == std::string::npos) {
      const double left =
          timeout_s - std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (left <= 0 || poll(&p, 1, static_cast<int>(left * 1000)) <= 0) return "";
      char c;
      if (read(out_, &c, 1) != 1) return "";
      line += c;
    }
    line.pop_back();
    return line;
  }

  // Waits up to `timeout_s` for the program to end by itself: its exit code
  // (128 + signal when killed), or -1 if it is still running.
  int wait(double timeout_s) {
    if (pid_ <= 0) return status_;
    const auto t0 = std::chrono::steady_clock::now();
    for (;;) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        return status_;
      }
      if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >
          timeout_s) {
        return -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }

  int stop(int sig = SIGTERM) {
    if (pid_ <= 0) return status_;
    kill(pid_, sig);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    return status_;
  }
  ~Simrig() {
    stop();
    if (out_ >= 0) close(out_);
  }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  int status_ = -1;
};

}  // namespace boram::testing
