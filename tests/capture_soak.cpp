// The soak (docs/reliability.md, "Soak"): boram capture records the logging
// firmware at the highest rate it sustains at its default baud (1250 Hz at
// 250000 baud, docs/firmware.md) from boram-simrig --fast over a clean line,
// for BORAM_SOAK_MINUTES of firmware time (default below). Nothing may be
// lost, corrupt or skipped, every row must follow the one before, and the
// resident memory of capture and of simrig must stay flat after the warm-up.
//
// Long, so it is its own executable and CTest test (tests/CMakeLists.txt),
// in the release build only.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "background_program.hpp"
#include "cli_runner.hpp"

namespace boram::testing {
namespace {

constexpr double kRateHz = 1250;
// The 30 minutes: 320 s of wall time here (simavr runs this firmware
// at 1250 Hz 5.6 times faster than real time, with the machine shared).
// BORAM_SOAK_MINUTES=N runs N firmware minutes instead.
constexpr double kDefaultMinutes = 30;
// Growth of the resident set after the warm-up that still counts as flat.
constexpr long kFlatKiB = 1024;

double soak_minutes() {
  const char* v = std::getenv("BORAM_SOAK_MINUTES");
  if (v == nullptr || *v == 0) return kDefaultMinutes;
  return std::atof(v);
}

// VmRSS of a process in KiB, 0 if it is gone.
long rss_kib(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::atol(line.c_str() + 6);
  }
  return 0;
}

struct RssTrace {
  std::vector<long> kib;
  // The largest growth over the first sample after the warm-up (the first
  // fifth of the samples).
  long first = 0, warm = 0, peak = 0, last = 0;
  void finish() {
    if (kib.size() < 5) return;
    first = kib.front();
    const std::size_t w = kib.size() / 5;
    warm = kib[w];
    peak = *std::max_element(kib.begin() + static_cast<std::ptrdiff_t>(w), kib.end());
    last = kib.back();
  }
  long growth() const { return peak - warm; }
};

TEST(CaptureSoak, HighestRateForLongLosesNothingAndMemoryStaysFlat) {
  const double minutes = soak_minutes();
  ASSERT_GT(minutes, 0) << "BORAM_SOAK_MINUTES";
  const double duration_s = minutes * 60;
  TempDir dir;
  const std::string pty = dir.file("robot.pty");
  const std::string robot = source_path("datasets/boram-paper/robot.toml");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", robot, "--pty", pty, "--fast"},
             BORAM_SIMRIG_EXE, dir.file("simrig.err"));
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  // Four torque-speed steps with short rests fill the run: the encoders
  // turn (and wrap their 16 bits many times), the duty changes.
  const double rest_s = 2, step_s = (duration_s + rest_s) / 4 - rest_s;
  std::ostringstream exp;
  exp << "format = \"boram-experiment/1\"\nexperiment = \"torque-speed\"\n"
      << "sample_rate_hz = " << kRateHz << "\nduration_s = " << duration_s << "\n"
      << "duties = [0.25, 0.5, 0.75, 1.0]\nstep_s = " << step_s << "\nrest_s = " << rest_s << "\n";
  const std::string exp_path = dir.file("soak.toml");
  write_text(exp_path, exp.str());
  const std::string log = dir.file("soak.csv");
  const auto t0 = std::chrono::steady_clock::now();
  Simrig cap({"capture", "--port", pty, "--experiment", exp_path, "-o", log, "--supply-v", "9",
              "--encoder-cpr", "128"},
             BORAM_EXE, dir.file("capture.err"));
  RssTrace cap_rss, rig_rss;
  int status = -1;
  while ((status = cap.wait(2.0)) < 0) {
    const long c = rss_kib(cap.pid()), r = rss_kib(rig.pid());
    if (c > 0) cap_rss.kib.push_back(c);
    if (r > 0) rig_rss.kib.push_back(r);
  }
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(rig.stop(), 0);
  const std::string cap_err = read_text(dir.file("capture.err"));
  const std::string rig_err = read_text(dir.file("simrig.err"));
  EXPECT_EQ(status, 0) << cap_err;
  EXPECT_EQ(cap_err.find("warning:"), std::string::npos) << cap_err;
  EXPECT_NE(rig_err.find(", 0 bytes dropped"), std::string::npos) << rig_err;

  // The log, streamed (30 minutes are 2.25 million rows): the counters, and
  // every row the one after the one before, at its tick's time.
  std::ifstream in(log);
  std::string line;
  std::map<std::string, std::string> meta;
  bool header = false;
  long long rows = 0, bad = 0, prev_seq = -1;
  double period_s = 0;
  while (std::getline(in, line)) {
    if (!header) {
      if (line.rfind("# ", 0) == 0) {
        const std::size_t eq = line.find(" = ");
        std::string v = line.substr(eq + 3);
        v.erase(v.find_last_not_of(' ') + 1);
        meta[line.substr(2, eq - 2)] = v;
      } else {
        header = true;
        period_s = std::atof(meta["sample_period_s"].c_str());
      }
      continue;
    }
    if (line.empty() || line[0] == '#') continue;
    const double t_s = std::atof(line.c_str());
    const long long seq = std::atoll(line.c_str() + line.find(',') + 1);
    if (seq != prev_seq + 1 || std::fabs(t_s - static_cast<double>(seq) * period_s) > 1e-6) {
      if (++bad <= 5) ADD_FAILURE() << "row " << rows << ": " << line;
    }
    prev_seq = seq;
    ++rows;
  }
  const long long expected = std::llround(duration_s * kRateHz);
  EXPECT_EQ(rows, expected);
  EXPECT_EQ(bad, 0);
  EXPECT_EQ(meta["end"], "done");
  EXPECT_EQ(meta["samples"], std::to_string(expected));
  EXPECT_EQ(meta["frames_lost"], "0");
  EXPECT_EQ(meta["frames_corrupt"], "0");
  EXPECT_EQ(meta["frames_skipped"], "0");
  EXPECT_EQ(meta["frames_out_of_order"], "0");

  // Flat memory.
  cap_rss.finish();
  rig_rss.finish();
  ASSERT_GE(cap_rss.kib.size(), 5u) << "too short a run to sample memory";
  EXPECT_LT(cap_rss.growth(), kFlatKiB);
  EXPECT_LT(rig_rss.growth(), kFlatKiB);

  std::cout << "soak: " << minutes << " firmware minutes at " << kRateHz << " Hz, " << rows
            << " rows, lost " << meta["frames_lost"] << ", corrupt " << meta["frames_corrupt"]
            << ", skipped " << meta["frames_skipped"] << ", wall " << wall_s << " s ("
            << duration_s / wall_s << "x real time)\n"
            << "soak: capture RSS " << cap_rss.first << " KiB at first, " << cap_rss.warm
            << " after warm-up, peak " << cap_rss.peak << ", last " << cap_rss.last << " ("
            << cap_rss.kib.size() << " samples)\n"
            << "soak: simrig RSS " << rig_rss.first << " KiB at first, " << rig_rss.warm
            << " after warm-up, peak " << rig_rss.peak << ", last " << rig_rss.last << "\n";
}

}  // namespace
}  // namespace boram::testing
