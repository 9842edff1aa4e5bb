#include "present/subprocess.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <thread>

#include "core/error.hpp"

extern char** environ;

namespace boram {
namespace {

// A pipe whose ends close on exec (the child's copies are made by dup2).
void make_pipe(int fds[2], const std::string& program) {
  if (::pipe2(fds, O_CLOEXEC) != 0) {
    throw Error(fmt::format("cannot run {}: {}", program, std::strerror(errno)));
  }
}

void close_fd(int& fd) {
  if (fd >= 0) ::close(fd);
  fd = -1;
}

}  // namespace

int exit_code_of_wait_status(int status) {
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

Child Child::spawn(const std::string& program, const std::vector<std::string>& args,
                   const SpawnOptions& o) {
  if (::access(program.c_str(), X_OK) != 0) {
    throw Error(fmt::format("cannot run {}: {}", program, std::strerror(errno)));
  }
  int out[2] = {-1, -1}, err[2] = {-1, -1};
  if (o.out == ChildStream::kPipe) make_pipe(out, program);
  if (o.err == ChildStream::kPipe) {
    try {
      make_pipe(err, program);
    } catch (...) {
      close_fd(out[0]);
      close_fd(out[1]);
      throw;
    }
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (o.in == ChildStream::kNull) {
    posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  }
  auto route = [&](ChildStream s, int fd, int pipe_write_end) {
    switch (s) {
      case ChildStream::kNull:
        posix_spawn_file_actions_addopen(&actions, fd, "/dev/null", O_WRONLY, 0);
        break;
      case ChildStream::kPipe:
        posix_spawn_file_actions_adddup2(&actions, pipe_write_end, fd);
        break;
      case ChildStream::kFile:
        posix_spawn_file_actions_addopen(&actions, fd, o.err_file.c_str(),
                                         O_WRONLY | O_CREAT | O_TRUNC, 0644);
        break;
      case ChildStream::kInherit:
        break;
    }
  };
  route(o.out, 1, out[1]);
  route(o.err, 2, err[1]);
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(program.c_str()));
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = -1;
  const int rc = ::posix_spawn(&pid, program.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  close_fd(out[1]);
  close_fd(err[1]);
  if (rc != 0) {
    close_fd(out[0]);
    close_fd(err[0]);
    throw Error(fmt::format("cannot run {}: {}", program, std::strerror(rc)));
  }
  return Child(pid, out[0], err[0]);
}

Child::Child(Child&& other) noexcept
    : pid_(other.pid_),
      out_fd_(other.out_fd_),
      err_fd_(other.err_fd_),
      exit_code_(other.exit_code_) {
  other.pid_ = -1;
  other.out_fd_ = -1;
  other.err_fd_ = -1;
}

Child::~Child() { close_pipes(); }

void Child::close_pipes() {
  close_fd(out_fd_);
  close_fd(err_fd_);
}

Child::Output Child::communicate() {
  Output r;
  pollfd fds[2] = {{out_fd_, POLLIN, 0}, {err_fd_, POLLIN, 0}};
  int open_fds = (out_fd_ >= 0) + (err_fd_ >= 0);
  char buf[65536];
  while (open_fds > 0) {
    if (::poll(fds, 2, -1) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    for (int i = 0; i < 2; ++i) {
      if (fds[i].fd < 0 || !(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      const ssize_t n = ::read(fds[i].fd, buf, sizeof buf);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        fds[i].fd = -1;
        --open_fds;
      } else {
        (i == 0 ? r.out : r.err).append(buf, static_cast<std::size_t>(n));
      }
    }
  }
  close_pipes();
  r.exit_code = wait();
  return r;
}

int Child::wait() {
  if (exit_code_) return *exit_code_;
  int status = 0;
  while (::waitpid(pid_, &status, 0) < 0) {
    if (errno != EINTR) return -1;
  }
  exit_code_ = exit_code_of_wait_status(status);
  return *exit_code_;
}

std::optional<int> Child::wait_for(double timeout_s) {
  if (exit_code_) return exit_code_;
  const auto t0 = std::chrono::steady_clock::now();
  for (;;) {
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      exit_code_ = exit_code_of_wait_status(status);
      return exit_code_;
    }
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >= timeout_s) {
      return std::nullopt;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

int Child::stop(int sig) {
  if (!exit_code_ && pid_ > 0) ::kill(pid_, sig);
  return wait();
}

Child::Output run_captured(const std::string& program, const std::vector<std::string>& args,
                           ChildStream in) {
  SpawnOptions o;
  o.in = in;
  o.out = ChildStream::kPipe;
  o.err = ChildStream::kPipe;
  return Child::spawn(program, args, o).communicate();
}

std::optional<std::string> find_on_path(const std::string& program) {
  const char* path = std::getenv("PATH");
  if (path == nullptr) return std::nullopt;
  std::stringstream dirs(path);
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    if (dir.empty()) dir = ".";
    std::string candidate = dir + "/" + program;
    if (::access(candidate.c_str(), X_OK) == 0 && !std::filesystem::is_directory(candidate)) {
      return candidate;
    }
  }
  return std::nullopt;
}

}  // namespace boram
