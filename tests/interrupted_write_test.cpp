// Interrupted writes (docs/reliability.md, "Interrupted writes"):
// `boram fit ... --write-params` and `boram gains -o` killed with
// SIGKILL at many points of their run never leave a half-written output. After
// every kill the output is absent (nothing was there before), byte for byte
// the previous complete version, or the new complete version; every other
// file in the folder is a temporary ".NAME.tmp-PID-XXXXXX", and the next
// complete run removes those.
//
// Kill points: a sweep of delays over the whole run (measured first), denser
// over its last fifth where the write happens, and, where strace works, a kill
// exactly at the entry of every traced system call from the first touch of
// the output's folder on (open, write, fsync, close, rename, ...).
#include <gtest/gtest.h>
#include <signal.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "cli_runner.hpp"
#include "core/error.hpp"
#include "formats/atomic_file.hpp"
#include "formats/params.hpp"
#include "present/subprocess.hpp"

namespace boram {
namespace interrupted_write_test {

using testing::read_text;
using testing::run_boram;
using testing::run_program;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

const char* kStrace = "/usr/bin/strace";
// LeakSanitizer refuses to run under ptrace: in the sanitizer build, a traced
// boram would fail at exit for that alone.
const char* kNoLeakCheck = "ASAN_OPTIONS=detect_leaks=0";

// Starts `program args...` with its output discarded.
Child spawn(const std::string& program, const std::vector<std::string>& args) {
  SpawnOptions o;
  o.out = ChildStream::kNull;
  o.err = ChildStream::kNull;
  return Child::spawn(program, args, o);
}

// Runs boram, SIGKILLed after `delay_s`; true when the kill landed (the
// program had not finished).
bool run_killed_after(const std::vector<std::string>& args, double delay_s) {
  Child child = spawn(BORAM_EXE, args);
  timespec t{static_cast<time_t>(delay_s),
             static_cast<long>((delay_s - std::floor(delay_s)) * 1e9)};
  nanosleep(&t, nullptr);
  return child.stop(SIGKILL) == 128 + SIGKILL;
}

double seconds_of(const std::vector<std::string>& args) {
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(spawn(BORAM_EXE, args).wait(), 0);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

struct Case {
  std::string name;
  std::vector<std::string> args;  // writes dir/output
  std::string output;             // file name in dir
  // The previous complete version (empty: no file before the run).
  std::string previous;
};

struct Tally {
  int kill_points = 0;     // kills attempted
  int killed_mid_run = 0;  // the program was still running
  int left_previous = 0;   // output byte-identical to the previous version
  int left_new = 0;        // output complete, the new version
  int left_absent = 0;     // no output (none before)
  int left_temporary = 0;  // a temporary file was left beside it
};

class InterruptedWrite {
 public:
  InterruptedWrite(const Case& c, const TempDir& dir) : c_(c), dir_(dir) {}

  // The new version, from a run that is not interrupted.
  void reference() {
    restore();
    auto r = run_boram(c_.args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    fresh_ = read_text(path());
    ASSERT_FALSE(fresh_.empty());
    ASSERT_NE(fresh_, c_.previous) << "the case must change the file";
    restore();
  }

  // Checks the folder after a kill, then puts the previous version back.
  void check_and_restore(const std::string& point) {
    ++tally_.kill_points;
    const std::string out = path();
    if (!std::filesystem::exists(out)) {
      EXPECT_TRUE(c_.previous.empty()) << c_.name << " " << point << ": the existing file is gone";
      ++tally_.left_absent;
    } else {
      const std::string now = read_text(out);
      if (now == fresh_) {
        ++tally_.left_new;
      } else if (!c_.previous.empty() && now == c_.previous) {
        ++tally_.left_previous;
      } else {
        ADD_FAILURE() << c_.name << " " << point << ": " << c_.output << " is neither the "
                      << "previous nor the new version (" << now.size() << " bytes)";
      }
    }
    bool temporary = false;
    for (const auto& e : std::filesystem::directory_iterator(dir_.path())) {
      const std::string name = e.path().filename().string();
      if (name == c_.output || name == "previous") continue;
      EXPECT_EQ(name.rfind("." + c_.output + ".tmp-", 0), 0u)
          << c_.name << " " << point << ": unexpected file " << name;
      temporary = true;
    }
    tally_.left_temporary += temporary;
    restore();
  }

  // A complete run after the kills removes every temporary they left.
  void check_cleanup() {
    auto r = run_boram(c_.args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(read_text(path()), fresh_);
    for (const auto& e : std::filesystem::directory_iterator(dir_.path())) {
      const std::string name = e.path().filename().string();
      EXPECT_TRUE(name == c_.output || name == "previous") << "left after a complete run: " << name;
    }
  }

  std::string path() const { return dir_.file(c_.output); }
  const std::string& fresh() const { return fresh_; }
  Tally& tally() { return tally_; }

 private:
  void restore() {
    std::filesystem::remove(path());
    if (!c_.previous.empty()) write_text(path(), c_.previous);
  }
  const Case& c_;
  const TempDir& dir_;
  std::string fresh_;
  Tally tally_;
};

// The traced system calls of a complete run from the first that names `dir`
// (a folder, or the start of a path; after the execve, whose arguments name the folder) on, each as
// {name, its occurrence among the calls of that name}.
std::vector<std::pair<std::string, int>> syscalls_after(const std::vector<std::string>& args,
                                                        const std::string& dir,
                                                        const std::string& trace) {
  std::vector<std::string> strace_args = {"-f", "-qq", "-E", kNoLeakCheck, "-o", trace, BORAM_EXE};
  strace_args.insert(strace_args.end(), args.begin(), args.end());
  if (run_program(kStrace, strace_args).exit_code != 0) return {};
  std::istringstream in(read_text(trace));
  std::vector<std::pair<std::string, int>> out;
  std::map<std::string, int> seen;
  std::set<int> probe_fds;
  bool on = false;
  for (std::string line; std::getline(in, line);) {
    // "PID name(args) = result"
    const auto start = line.find_first_not_of(' ', line.find(' '));
    const auto paren = line.find('(');
    if (start == std::string::npos || paren == std::string::npos || paren < start) continue;
    const std::string name = line.substr(start, paren - start);
    if (name.empty() ||
        name.find_first_not_of("abcdefghijklmnopqrstuvwxyz0123456789_") != std::string::npos) {
      continue;
    }
    const int k = ++seen[name];
    on = on || (name != "execve" && line.find(dir) != std::string::npos);
    // Memory management touches no file (and the sanitizer build makes many
    // such calls): a kill there is one of the delays'. So do the sanitizers'
    // probes of whether memory is readable: a pipe2, a write into the pipe,
    // and two closes, over a hundred times in a run.
    static const std::set<std::string> kMemory = {"mmap",    "munmap", "mprotect",  "brk",
                                                  "madvise", "mremap", "exit_group"};
    if (name == "pipe2") {
      int a = -1, b = -1;
      if (std::sscanf(line.c_str() + paren, "([%d, %d]", &a, &b) == 2) {
        probe_fds.insert(a);
        probe_fds.insert(b);
      }
      continue;
    }
    int fd = -1;
    if ((name == "write" || name == "close") &&
        std::sscanf(line.c_str() + paren, "(%d", &fd) == 1 && probe_fds.count(fd) != 0) {
      if (name == "close") probe_fds.erase(fd);
      continue;
    }
    if (on && kMemory.count(name) == 0) out.emplace_back(name, k);
  }
  return out;
}

void run_case(const Case& c, const TempDir& dir) {
  InterruptedWrite w(c, dir);
  ASSERT_NO_FATAL_FAILURE(w.reference());
  // The run's length, without the output in place or with it, as measured.
  std::vector<double> times;
  for (int i = 0; i < 3; ++i) times.push_back(seconds_of(c.args));
  std::sort(times.begin(), times.end());
  const double run_s = times[1];
  w.check_and_restore("after the timing runs");
  w.tally() = Tally{};

  // 1. Delays over the whole run, denser over its last fifth, a little past it.
  // Under the sanitizers a run is about ten times longer (fit drop-weight
  // now fits two friction structures): fewer delays there.
  const int sweep = std::getenv("BORAM_SANITIZED") ? 8 : 50;
  std::vector<double> delays;
  for (int i = 0; i < sweep; ++i) delays.push_back(run_s * 1.1 * i / sweep);
  for (int i = 0; i < sweep; ++i) delays.push_back(run_s * (0.8 + 0.3 * i / sweep));
  for (double d : delays) {
    w.tally().killed_mid_run += run_killed_after(c.args, d);
    w.check_and_restore("after " + std::to_string(d) + " s");
  }

  // 2. At the entry of each system call of the write, where strace works.
  const std::string trace =
      dir.path() + "/../" + std::filesystem::path(dir.path()).filename().string() + ".trace";
  // Under the sanitizers a run is up to twenty times longer and each kill
  // point is a whole run: there the points start at the creation of the
  // temporary, the write proper, rather than at the first touch of the folder.
  const std::string from =
      std::getenv("BORAM_SANITIZED") ? dir.path() + "/." + c.output + ".tmp-" : dir.path();
  const auto calls = syscalls_after(c.args, from, trace);
  std::filesystem::remove(trace);
  const Tally before_trace = w.tally();
  w.check_and_restore("after the traced run");
  w.tally() = before_trace;
  if (calls.empty()) {
    std::printf("[ NOTE     ] %s: strace unavailable, no kills at chosen system calls\n",
                c.name.c_str());
  }
  int syscall_points = 0;
  for (const auto& [name, k] : calls) {
    std::vector<std::string> args = {
        "-f",     "-qq",
        "-E",     kNoLeakCheck,
        "-o",     "/dev/null",
        "-e",     "trace=" + name,
        "-e",     "inject=" + name + ":signal=KILL:when=" + std::to_string(k),
        BORAM_EXE};
    args.insert(args.end(), c.args.begin(), c.args.end());
    const auto r = run_program(kStrace, args);
    w.tally().killed_mid_run += r.exit_code == 128 + SIGKILL || r.exit_code == 137;
    w.check_and_restore(name + " #" + std::to_string(k));
    ++syscall_points;
  }
  ASSERT_NO_FATAL_FAILURE(w.check_cleanup());
  const Tally& t = w.tally();
  std::printf(
      "[ FIGURES  ] %s: run %.3f s; %d kill points (%zu delays, %d at system calls), %d killed "
      "mid-run; left: %d previous, %d new, %d absent; %d with a temporary file\n",
      c.name.c_str(), run_s, t.kill_points, delays.size(), syscall_points, t.killed_mid_run,
      t.left_previous, t.left_new, t.left_absent, t.left_temporary);
  EXPECT_GT(t.killed_mid_run, t.kill_points / 3) << "the kills mostly missed the run";
  if (!calls.empty()) {
    EXPECT_GT(t.left_temporary, 0) << "no kill landed inside the write";
  }
}

// The temporaries of killed writers are removed by the next write of the same
// output; those of a writer still running, and of other outputs, stay.
TEST(InterruptedWrite, NextWriteRemovesOnlyDeadWritersTemporaries) {
  TempDir dir;
  Child finished = Child::spawn("/bin/true", {});
  finished.wait();
  const pid_t dead = finished.pid();  // reaped: no process has it now
  const std::string stale = dir.file(".out.csv.tmp-" + std::to_string(dead) + "-aaaaaa");
  const std::string alive = dir.file(".out.csv.tmp-" + std::to_string(getppid()) + "-bbbbbb");
  const std::string other = dir.file(".other.csv.tmp-" + std::to_string(dead) + "-cccccc");
  for (const std::string& f : {stale, alive, other}) write_text(f, "half");
  write_file_atomically(dir.file("out.csv"), "whole\n");
  EXPECT_EQ(read_text(dir.file("out.csv")), "whole\n");
  EXPECT_FALSE(std::filesystem::exists(stale));
  EXPECT_TRUE(std::filesystem::exists(alive));
  EXPECT_TRUE(std::filesystem::exists(other));
}

TEST(InterruptedWrite, FitDropWeightUpdatingAnExistingParameterFile) {
  TempDir dir;
  // The previous version: a file of identified values from a torque-speed fit.
  auto first =
      run_boram({"fit", "torque-speed", source_path("datasets/boram-paper/torque-speed-31370.csv"),
                 "--params", source_path("datasets/boram-paper/robot.toml"), "--write-params",
                 dir.file("identified.toml")});
  ASSERT_EQ(first.exit_code, 0) << first.err;
  Case c{"fit drop-weight",
         {"fit", "drop-weight", source_path("datasets/boram-paper/drop-weight.csv"),
          "--write-params", dir.file("identified.toml")},
         "identified.toml",
         read_text(dir.file("identified.toml"))};
  // Under the sanitizers the quantiser-likelihood stage makes the run five
  // times longer (10 s); the least-squares stage alone writes the same way.
  if (std::getenv("BORAM_SANITIZED")) {
    c.args.insert(c.args.end(), {"--edge-jitter-counts", "0"});
  }
  run_case(c, dir);
  // Both versions are parameter files.
  EXPECT_NO_THROW(ParamSet::parse(c.previous, "previous"));
  EXPECT_NO_THROW(ParamSet::load({dir.file("identified.toml")}));
}

TEST(InterruptedWrite, FitTorqueSpeedWritingANewParameterFile) {
  TempDir dir;
  Case c{"fit torque-speed",
         {"fit", "torque-speed", source_path("datasets/boram-paper/torque-speed-31370.csv"),
          "--params", source_path("datasets/boram-paper/robot.toml"), "--write-params",
          dir.file("identified.toml")},
         "identified.toml",
         ""};
  run_case(c, dir);
  EXPECT_NO_THROW(ParamSet::load({dir.file("identified.toml")}));
}

TEST(InterruptedWrite, GainsReplacingAnExistingHeader) {
  TempDir dir;
  const std::string robot = source_path("datasets/boram-paper/robot.toml");
  auto first = run_boram({"gains", robot, "--q", "10,10,1,1", "-o", dir.file("gains.h")});
  ASSERT_EQ(first.exit_code, 0) << first.err;
  Case c{"gains",
         {"gains", robot, "-o", dir.file("gains.h")},
         "gains.h",
         read_text(dir.file("gains.h"))};
  run_case(c, dir);
  auto check = run_boram({"gains", robot, "--check", dir.file("gains.h")});
  EXPECT_EQ(check.exit_code, 0) << check.err;
}

}  // namespace interrupted_write_test
}  // namespace boram
