// Running another program: boram runs gnuplot for its figures, and the tests
// run boram, boram-simrig and strace as a user would. One implementation
// (posix_spawn, pipes read with poll) for all of them.
#pragma once

#include <sys/types.h>

#include <optional>
#include <string>
#include <vector>

namespace boram {

// Where one of the child's standard streams goes.
enum class ChildStream {
  kInherit,  // this process's own
  kNull,     // /dev/null
  kPipe,     // a pipe this process reads (Child::out_fd, Child::err_fd)
  kFile,     // SpawnOptions::err_file, created or truncated (stderr only)
};

struct SpawnOptions {
  ChildStream in = ChildStream::kInherit;  // kInherit or kNull
  ChildStream out = ChildStream::kInherit;
  ChildStream err = ChildStream::kInherit;
  std::string err_file;
};

// The exit code a shell would report: the program's, or 128 + the signal
// that ended it.
int exit_code_of_wait_status(int status);

// `program` found on $PATH: the first executable file of that name (not a
// directory), or nothing.
std::optional<std::string> find_on_path(const std::string& program);

// A started program. Not copyable; the destructor does not stop it (call
// stop() or wait()), but closes this side's pipes.
class Child {
 public:
  // Starts `program` (a path, not searched on PATH) with `args`. Throws
  // boram::Error when it cannot be started (the program is missing or not
  // executable, or no pipe or process can be made).
  static Child spawn(const std::string& program, const std::vector<std::string>& args,
                     const SpawnOptions& options = {});
  Child(Child&& other) noexcept;
  Child& operator=(Child&&) = delete;
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  ~Child();

  pid_t pid() const { return pid_; }
  int out_fd() const { return out_fd_; }  // -1 unless out was kPipe
  int err_fd() const { return err_fd_; }  // -1 unless err was kPipe

  // Reads every pipe to its end, then waits: the exit code.
  struct Output {
    int exit_code = -1;
    std::string out, err;
  };
  Output communicate();
  // Blocks until the program ends: its exit code (the same again later).
  int wait();
  // Its exit code if it has ended within `timeout_s` (0: just look), else
  // nothing.
  std::optional<int> wait_for(double timeout_s);
  // Sends `sig` (if it still runs) and waits: the exit code.
  int stop(int sig);

 private:
  Child(pid_t pid, int out_fd, int err_fd) : pid_(pid), out_fd_(out_fd), err_fd_(err_fd) {}
  void close_pipes();
  pid_t pid_ = -1;
  int out_fd_ = -1, err_fd_ = -1;
  std::optional<int> exit_code_;
};

// Runs `program args...` to its end with stdout and stderr captured (stdin
// as `options.in`): Child::spawn and communicate.
Child::Output run_captured(const std::string& program, const std::vector<std::string>& args,
                           ChildStream in = ChildStream::kInherit);

}  // namespace boram
